"""Can the corrector's solve use the predictor's factor with a truncated CG? A measurement
(issue 13: "reuse one factorization for the predictor and corrector solves with a few steps of
preconditioned CG"; here with a loose stopping rule instead of DirectSolver(reuse=...)'s 1e-12).

Run:  python benchmarks/scaling/corrector_cg.py N PHI TORQUE MAX_DISPLACEMENT SPRINGS [--warm 1] [--iterations 5]
(SPRINGS: explicit or implicit; output of the study's settings: corrector_cg.txt)

The study's scene (examples/study/stripes.toml) at N, phi, T~_A and the step bound is warmed to
strain WARM (default 1) on the compiled step; then a few steps run on the generic step with a
solver that records both systems of every step: the predictor's at x_n and the corrector's at
the Euler prediction x_p, put on the union of their pair patterns. With the block LDL^T of the
predictor's matrix, CG on the corrector's system from x0 = M^-1 b: after k iterations the
velocity error |U_k - U_p| (the largest particle translation error) is printed relative to
|U_p - U_n| (what the corrector adds, the scale of the step's own truncation error), with the
relative residual. A truncated corrector can pay only if a few iterations bring the error
well under |U_p - U_n|: the factorization costs ~4 CG iterations at phi 0.5 and ~15 at phi 0.7
(factor_reuse.txt).
"""

from __future__ import annotations

import os

for _v in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_v, "1")

import argparse  # noqa: E402
import itertools  # noqa: E402
import pathlib  # noqa: E402
import sys  # noqa: E402

import numpy as np  # noqa: E402

sys.path.insert(0, str(pathlib.Path(__file__).resolve().parent))
from factor_reuse import on_union, pcg_iterates  # noqa: E402
from full_model import recorded_solves  # noqa: E402

from activesusp.scene import Scene  # noqa: E402
from activesusp.solve import BlockSymbolic  # noqa: E402

ROOT = pathlib.Path(__file__).resolve().parents[2]


def largest_translation(v):
    v = v.reshape(-1, 3)
    return float(np.sqrt((v[:, :2] ** 2).sum(1)).max())


def record_steps(sim, strain):
    """Both systems of every generic step over ``strain``: dicts as factor_reuse.capture_state."""
    out = []

    def record(system, rhs):
        pi, pj, blocks = system._pairs()
        out.append(dict(diag=np.ascontiguousarray(system.diag).copy(), blocks=np.array(blocks), pi=pi.copy(),
                        pj=pj.copy(), b=np.ascontiguousarray(rhs, dtype=np.float64).ravel().copy(),
                        step=sim.steps_run))

    sim.fast_path = None
    with recorded_solves(sim, record):
        sim.run(strain=sim.state.strain + strain)
    return out


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("n", type=int)
    ap.add_argument("phi", type=float)
    ap.add_argument("torque", type=float)
    ap.add_argument("max_displacement", type=float)
    ap.add_argument("springs", choices=("explicit", "implicit"))
    ap.add_argument("--warm", type=float, default=1.0)
    ap.add_argument("--iterations", type=int, default=5)
    a = ap.parse_args(argv)
    n, phi, torque, md, springs, warm, iterations = (a.n, a.phi, a.torque, a.max_displacement, a.springs, a.warm,
                                                     a.iterations)
    sim = Scene.load(ROOT / "examples" / "study" / "stripes.toml").with_overrides(
        [f"system.n={n}", f"system.phi={phi}", f"interactions.active_torque.torque={torque}",
         f"run.max_displacement={md}", f"interactions.frictional_contact.tangential_springs={springs}"]
    ).build_simulation()
    sim.run(strain=warm)
    systems = record_steps(sim, 0.4 * md)
    print(f"N = {n}, phi = {phi}, T~_A = {torque}, max_displacement {md}, {springs} springs, warmed to strain "
          f"{warm}: error of the corrector's velocities after k CG iterations with the predictor's factor, "
          f"|U_k - U_p| / |U_p - U_n| (relative residual)")
    print("| step | \\|U_p - U_n\\| / \\|U_p\\| | " + " | ".join(f"k = {k}" for k in range(iterations + 1)) + " |")
    print("|---|---|" + "---|" * (iterations + 1))
    for q in range(len(systems) - 1):
        s0, s1 = systems[q], systems[q + 1]
        if s0["step"] != s1["step"] or (q > 0 and systems[q - 1]["step"] == s0["step"]):
            continue  # the two solves of one step (a retried prediction adds a third)
        on_union([s0, s1])
        f0 = BlockSymbolic(n, s0["pi"], s0["pj"])
        f0.factor(s0["diag"], s0["blocks"])
        f1 = BlockSymbolic(n, s1["pi"], s1["pj"])
        f1.factor(s1["diag"], s1["blocks"])
        u0, u1 = f0.solve(s0["b"]).copy(), f1.solve(s1["b"]).copy()
        du = largest_translation(u1 - u0)
        its = itertools.islice(pcg_iterates(f0, s1), iterations + 1)
        cells = " | ".join(f"{largest_translation(x - u1) / du:.1e} ({r:.0e})" for x, r in its)
        print(f"| {s0['step']} | {du / largest_translation(u1):.2f} | {cells} |", flush=True)


if __name__ == "__main__":
    main()
