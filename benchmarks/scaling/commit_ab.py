"""The compiled step of two commits side by side (issue 13: what one change bought).

Each commit is checked out in a temporary git worktree; every round runs one child process
per commit (interleaved, so both see the same machine load), which builds the scene, warms
it up to strain ``WARM`` and times ``SEG`` units of strain (CPU time, time.process_time).
Reported per scene: median CPU ms/step and steps/strain for each commit, and their ratio.

Run:  python benchmarks/scaling/commit_ab.py BASE [HEAD] [--rounds 3] [--only NAME ...]
"""

from __future__ import annotations

import argparse
import json
import os
import pathlib
import statistics
import subprocess
import sys
import tempfile
import time

HERE = pathlib.Path(__file__).resolve().parent
ROOT = HERE.parents[1]
FULL = {"stokes_drag": {}, "lubrication": {}, "frictional_contact": {"mu": 1.0}, "active_torque": {"torque": 20.0}}
#: name: (N, phi, T~_A, warm strain, timed strain)
SCENES = {
    "full N=500": (500, 0.5, 20.0, 0.3, 0.3),
    "full N=3000": (3000, 0.5, 20.0, 0.2, 0.1),
    "full N=10000": (10000, 0.5, 20.0, 0.1, 0.03),
    "full N=3000 T+110": (3000, 0.5, 110.0, 0.1, 0.03),
    "full N=3000 phi 0.7": (3000, 0.7, 20.0, 0.05, 0.01),
    "contact N=3000": (3000, 0.5, 20.0, 0.2, 0.1),
}
#: the interactions of a scene, where not FULL
CONTACT = {"stokes_drag": {}, "frictional_contact": {"mu": 1.0}, "active_torque": {"torque": 20.0}}
INTER = {"contact N=3000": CONTACT}
CHILD = r"""
import json, sys, time, copy
from activesusp.scene import Scene
inter, n, phi, torque, warm, seg = json.loads(sys.argv[1])
inter = copy.deepcopy(inter); inter["active_torque"]["torque"] = torque
data = {"system": {"n": n, "phi": phi, "seed": 1}, "flow": {"kind": "simple_shear", "rate": 1.0},
        "interactions": inter, "run": {"strain": 1.0}}
sim = Scene.from_dict(data).build_simulation()
sim.run(strain=warm)
k0, g0 = sim.steps_run, sim.state.strain
c0 = time.process_time()
sim.run(strain=g0 + seg)
c = time.process_time() - c0
k = sim.steps_run - k0
print(json.dumps({"ms_step": 1e3 * c / k, "steps_strain": k / (sim.state.strain - g0)}))
"""


def worktree(commit: str, where: pathlib.Path) -> pathlib.Path:
    path = where / commit
    subprocess.run(["git", "worktree", "add", "--detach", "-f", str(path), commit], cwd=ROOT, check=True,
                   capture_output=True)
    return path


def child(src: pathlib.Path, spec) -> dict:
    env = dict(os.environ, PYTHONPATH=str(src / "src"), OMP_NUM_THREADS="1", OPENBLAS_NUM_THREADS="1")
    out = subprocess.run([sys.executable, "-c", CHILD, json.dumps(spec)], env=env, capture_output=True, text=True,
                         check=True, cwd=src)
    return json.loads(out.stdout.strip().splitlines()[-1])


def main(argv=None):
    ap = argparse.ArgumentParser()
    ap.add_argument("base")
    ap.add_argument("head", nargs="?", default="HEAD")
    ap.add_argument("--rounds", type=int, default=3)
    ap.add_argument("--only", nargs="*", default=None)
    args = ap.parse_args(argv)
    names = args.only or list(SCENES)
    commits = [subprocess.run(["git", "rev-parse", "--short", c], cwd=ROOT, capture_output=True, text=True,
                              check=True).stdout.strip() for c in (args.base, args.head)]
    print(f"# {time.strftime('%Y-%m-%d %H:%M UTC', time.gmtime())}, {commits[0]} -> {commits[1]}, "
          f"load {os.getloadavg()[0]:.2f}", flush=True)
    with tempfile.TemporaryDirectory() as tmp:
        trees = [worktree(c, pathlib.Path(tmp)) for c in commits]
        try:
            for t in trees:  # compile (numba caches in each tree) outside the timing
                child(t, [FULL, 200, 0.5, 20.0, 0.01, 0.01])
            print("| scene | " + " | ".join(f"{c} ms/step" for c in commits) + " | ratio | "
                  + " | ".join(f"{c} steps/strain" for c in commits) + " |")
            print("|---|---|---|---|---|---|")
            for name in names:
                spec = [INTER.get(name, FULL), *SCENES[name]]
                res = {c: [] for c in commits}
                for _ in range(args.rounds):
                    for c, t in zip(commits, trees):
                        res[c].append(child(t, spec))
                ms = [statistics.median(r["ms_step"] for r in res[c]) for c in commits]
                sps = [statistics.median(r["steps_strain"] for r in res[c]) for c in commits]
                print(f"| {name} | {ms[0]:.3g} | {ms[1]:.3g} | {ms[1] / ms[0]:.2f} | {sps[0]:.0f} | {sps[1]:.0f} |",
                      flush=True)
        finally:
            for t in trees:
                subprocess.run(["git", "worktree", "remove", "--force", str(t)], cwd=ROOT, capture_output=True)


if __name__ == "__main__":
    main()
