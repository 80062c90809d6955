"""The convergence study of issue 17: which results depend on the numerical knobs.

Two scenes, both the demo's composition (drag + lubrication + frictional contact mu = 1 +
active torque, simple shear, phi = 0.5):

* stripes: N = 2000 (a box that holds several bands), T~_A = +20, strain 60, seeds 1 and 2;
* rheology: N = 500, T~_A = +20, 0, -20, strain 30, seed 1.

Each is run with the defaults and with one knob changed at a time (:data:`VARIANTS`): the
contact model, the stiffness rule, the step bound, the lubrication regularization and the
initial packing. Runs go to ``--runs DIR`` (default ``runs/convergence``), one directory per
run named ``{scene}_{variant}_{seed or torque}``; an interrupted run is resumed from its
checkpoint and a completed one skipped, so the command can be repeated until all are done
(or split across machines with ``--only``); a run whose compact result is already committed
in ``benchmarks/convergence/results/`` is skipped too, so a later session runs only what is
missing. ``report.py`` turns the directories into the tables of docs/convergence.md.

    python benchmarks/convergence/run.py --list
    python benchmarks/convergence/run.py --only 'stripe_*_s1' --runs runs/convergence
    python benchmarks/convergence/report.py runs/convergence
"""

from __future__ import annotations

import argparse
import fnmatch
import json
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
RESULTS = Path(__file__).resolve().parent / "results"  # the committed compact results (report.py)
SCENE = ROOT / "examples" / "demo.toml"
FC = "interactions.frictional_contact."
STUDY = [f"{FC}damping=relaxation_time", f"{FC}stiffness_scaling=mean_radius"]

#: the study's baseline: the demo scene with the automatic stiffness at 2% (the default when the
#: study ran; the default is now 0.1% with lubrication, chosen by this study)
BASE = [f"{FC}target_overlap=0.02", f"{FC}target_stretch=0.02"]

#: one knob changed at a time (scene overrides, after BASE); "default" is the baseline
VARIANTS: dict[str, list[str]] = {
    "default": [],
    # (a) contact model: the study's (LF_DEM's relaxation-time dashpot) at three t_n
    "study_tn1e-3": STUDY + [f"{FC}relaxation_time=1e-3"],
    "study_tn1e-2": STUDY + [f"{FC}relaxation_time=1e-2"],
    "study_tn0": STUDY + [f"{FC}relaxation_time=0"],
    # (b) stiffness: the automatic rule at 1% and 0.5% targets (default 2%), fixed k_n
    "auto1pct": [f"{FC}target_overlap=0.01", f"{FC}target_stretch=0.01"],
    "auto0.5pct": [f"{FC}target_overlap=0.005", f"{FC}target_stretch=0.005"],
    "auto0.2pct": [f"{FC}target_overlap=0.002", f"{FC}target_stretch=0.002"],
    "auto0.1pct": [f"{FC}target_overlap=0.001", f"{FC}target_stretch=0.001"],
    "kn1e4": [f"{FC}stiffness=fixed", f"{FC}kn=1e4"],
    "kn1e5": [f"{FC}stiffness=fixed", f"{FC}kn=1e5"],
    # (c) the step bound (default 1e-2)
    "md5e-3": ["run.max_displacement=5e-3"],
    "md2e-3": ["run.max_displacement=2e-3"],
    # (d) lubrication regularization (default 1e-3)
    "delta1e-4": ["interactions.lubrication.delta=1e-4"],
    # (e) the initial state (default "relax")
    "rsa": ["system.packing=rsa"],
    "compress": ["system.packing=compress"],
}

STRIPES = ["system.n=2000", "run.strain=60", "output.trajectory_every=0.5", "output.log_every=0.1",
           "output.checkpoint_every=2"]
RHEOLOGY = ["system.n=500", "run.strain=30", "output.trajectory_every=0.5", "output.log_every=0.05",
            "output.checkpoint_every=2", "system.seed=1"]
SEEDS = (1, 2)
TORQUES = {"Tp20": 20.0, "T0": 0.0, "Tm20": -20.0}


def runs() -> dict[str, list[str]]:
    """name -> scene overrides, for every run of the study."""
    out = {}
    for v, over in VARIANTS.items():
        for seed in SEEDS:
            out[f"stripe_{v}_s{seed}"] = STRIPES + [f"system.seed={seed}"] + BASE + over
        for tag, torque in TORQUES.items():
            out[f"rheo_{v}_{tag}"] = RHEOLOGY + [f"interactions.active_torque.torque={torque:g}"] + BASE + over
    return out


def strain_of(over: list[str]) -> float:
    return float(next(o.split("=", 1)[1] for o in over if o.startswith("run.strain=")))


def status(d: Path) -> str:
    try:
        return json.loads((d / "summary.json").read_text()).get("status", "unknown")
    except (OSError, ValueError):
        return "absent"


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--runs", default="runs/convergence", help="directory of the run directories")
    ap.add_argument("--only", default="*", help="fnmatch pattern on run names")
    ap.add_argument("--list", action="store_true", help="print the runs and their status, run nothing")
    args = ap.parse_args(argv)
    base = Path(args.runs)
    todo = {k: v for k, v in runs().items() if fnmatch.fnmatch(k, args.only)}
    for name, over in todo.items():
        d = base / name
        st = status(d)
        if args.list:
            st = "committed" if (RESULTS / f"{name}.json").is_file() else st
            print(f"{name:28s} {st:10s} {' '.join(over)}")
            continue
        if st == "completed" or (RESULTS / f"{name}.json").is_file():  # done here, or its result is committed
            continue
        if (d / "checkpoint.npz").is_file():
            cmd = ["activesusp", "resume", str(d), "--strain", str(strain_of(over)), "--quiet"]
        else:
            cmd = ["activesusp", "run", str(SCENE), "-o", str(d), "--overwrite", "--quiet"]
            for o in over:
                cmd += ["--set", o]
        print(" ".join(cmd), flush=True)
        rc = subprocess.call(cmd)
        if rc != 0:
            print(f"{name}: exit {rc}", file=sys.stderr, flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
