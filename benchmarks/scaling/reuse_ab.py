"""The predictor's solve with the start's factor (DirectSolver reuse, issue 13), before / after on
the same state.

Run:  python benchmarks/scaling/reuse_ab.py [--rounds 3]   (output: reuse_ab.txt)

Each scene is built and warmed with reuse="auto", then deep-copied onto reuse="never" (a
factorization for every solve, the default); segments of both are
interleaved round by round (CPU time, time.process_time, robust to other jobs), and the table
gives the median CPU ms per step, the ratio, the predictor solves that reused the factor, and
the largest position difference between the two at the end (the CG tolerance, amplified by
the dynamics over the segments).
"""

from __future__ import annotations

import os

for _v in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_v, "1")

import argparse  # noqa: E402
import copy  # noqa: E402
import pathlib  # noqa: E402
import statistics  # noqa: E402
import sys  # noqa: E402
import time  # noqa: E402

import numpy as np  # noqa: E402

sys.path.insert(0, str(pathlib.Path(__file__).resolve().parent))
from full_model import FULL, build  # noqa: E402

from activesusp.scene import Scene  # noqa: E402
from activesusp.solve import DirectSolver  # noqa: E402

STUDY = pathlib.Path(__file__).resolve().parents[2] / "examples" / "study" / "stripes.toml"


def study(phi, torque):
    return Scene.load(STUDY).with_overrides([f"system.phi={phi}", f"interactions.active_torque.torque={torque}",
                                             "system.seed=1"]).build_simulation()


#: name: (builder, warm strain, segment strain)
SCENES = {
    "full N=3000 phi 0.7 T~_A 20": (lambda: build(FULL, 3000, 0.7, 20.0), 0.1, 0.01),
    "study N=3000 phi 0.7 T~_A 20": (lambda: study(0.7, 20.0), 0.1, 0.01),
    "study N=3000 phi 0.6 T~_A 60": (lambda: study(0.6, 60.0), 0.2, 0.02),
    "full N=3000 phi 0.5 T~_A 20": (lambda: build(FULL, 3000, 0.5, 20.0), 0.3, 0.03),
}


def segment(sim, strain):
    k0, c0 = sim.steps_run, time.process_time()
    sim.run(strain=sim.state.strain + strain)
    return (time.process_time() - c0) / max(sim.steps_run - k0, 1)


def main():
    p = argparse.ArgumentParser()
    p.add_argument("--rounds", type=int, default=3)
    p.add_argument("--only", nargs="*")
    args = p.parse_args()
    print("| scene | reuse limit (iterations) | never: CPU ms/step | auto: CPU ms/step | ratio | predictor solves "
          "reused / fell back | max |dx| after (a) |")
    print("|---|---|---|---|---|---|---|")
    for name, (make, warm, seg) in SCENES.items():
        if args.only and name not in args.only:
            continue
        new = make()
        new.solver = DirectSolver("blockldl", reuse="auto")
        new.run(strain=warm)
        old = copy.deepcopy(new)
        old.solver = DirectSolver("blockldl", reuse="never")
        r0, f0 = new.solver.reused, new.solver.reuse_fallbacks
        t = {"never": [], "auto": []}
        for _ in range(args.rounds):
            t["never"].append(segment(old, seg))
            t["auto"].append(segment(new, seg))
        a, b = (1e3 * statistics.median(t[k]) for k in ("never", "auto"))
        limit = new.solver.reuse_limit()
        dx = float(np.abs(new.state.pos - old.state.pos).max()) if new.state.step == old.state.step else float("nan")
        print(f"| {name} | {limit} | {a:.2f} | {b:.2f} | {b / a:.2f} | {new.solver.reused - r0} / "
              f"{new.solver.reuse_fallbacks - f0} | {dx:.1e} |", flush=True)


if __name__ == "__main__":
    main()
