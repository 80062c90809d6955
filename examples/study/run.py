"""The study's driver (issue 16): the grid in the order of its value, resumable across
sessions, every finished point's compact results saved into the repository as it completes.

    python examples/study/run.py --list                     # the plan: points, status, CPU hours
    python examples/study/run.py --stage width_fit --workers 2
    python examples/study/run.py --stage width_fit --index 3   # one point (a cluster array task)

Stages, highest value first (the issue's budget note): ``width_fit`` (the stripe width against
T~_A at phi 0.4 and 0.5, the points of the linear fit), ``width_more`` (phi 0.3),
``width_seed2`` (the fit points' second seeds), ``signs`` (T~_A = 0 and < 0 at phi 0.5, where
the study finds no stripes), ``phase_06`` and ``phase_07`` (the phase boundary at phi 0.6, 0.7,
T~_A 20-110), ``long`` (phi 0.4 at T~_A 40-80 to strain 200: their onset is late), ``long_03`` (phi 0.3 to
strain 300: at strain 100 the band signal still grows),
``reverse`` (phi 0.5 at -gammadot with the same *relative* torque: the mirror image of the
+gammadot points, a check of the mirror symmetry; lambda_odd and lambda_even need Psi_1 at the
same T_A at both rates, i.e. the points at -T~_A, which the mirror supplies from ``signs``), ``relax`` (the thick stripes of
phi 0.5, T~_A = 60 with the torque suddenly weakened to 40, 20, 10), ``protocol`` (the striped
phi 0.6, T~_A = 60 state with the torque switched to 0 and -60), ``extension`` (the
planar-extension control at phi 0.6, T~_A = 60). The protocol stages start from the final state
of their source point's run directory, so they run in the session that ran the source.
A point whose results are committed (docs/reproduction/data/<stage>/<point>/summary.json at the
scene's strain) is "saved" and never run again, whatever the run directories hold. Every point is examples/study/stripes.toml (N = 3000, the study's
contact model, strain 100) with its overrides, run by the resumable study driver
(``activesusp sweep``: docs/studies.md) into ``--runs`` (default runs/study/<stage>); after each
point its summary, scene and snapshot go to docs/reproduction/data/<stage>/<point>/ with the
stage's manifest and table (examples/study/save_results.py), so a point is never computed twice.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))

from report import main as report_main  # noqa: E402
from save_results import main as save_results  # noqa: E402

from activesusp.runner import _read_summary  # noqa: E402
from activesusp.scene import Scene  # noqa: E402
from activesusp.sweep import list_points, parse_grid, sweep  # noqa: E402

#: stage: (grid, fixed overrides), highest value first
STAGES = {
    "width_fit": (["interactions.active_torque.torque=20,40,60,80", "system.phi=0.5,0.4"], []),
    "width_more": (["interactions.active_torque.torque=20,40,60,80", "system.phi=0.3"], []),
    "width_seed2": (["interactions.active_torque.torque=20,40,60,80", "system.phi=0.5,0.4"], ["system.seed=2"]),
    # the band count at one (phi, T~_A) differs between seeds (7 and 9 bands at T~_A 20, 6 and 4 at 40,
    # phi 0.5): the width needs more seeds, and seed 1 of width_fit predates the saved series (no
    # conservation width)
    "width_seed3": (["interactions.active_torque.torque=20,40,60,80", "system.phi=0.5,0.4"], ["system.seed=3"]),
    "signs": (["interactions.active_torque.torque=0,-20,-60", "system.phi=0.5"], []),
    "phase_06": (["interactions.active_torque.torque=60,20,110", "system.phi=0.6"], []),
    "long": (["interactions.active_torque.torque=40,60,80", "system.phi=0.4"], ["run.strain=200"]),
    "long_03": (["interactions.active_torque.torque=20,40,60,80", "system.phi=0.3"], ["run.strain=300"]),
    "phase_07": (["interactions.active_torque.torque=20,60,110", "system.phi=0.7"], []),
    # the mirror check: the relative torque at -gammadot is the mirror image of the same point at +gammadot
    "reverse": (["interactions.active_torque.torque=20,60", "system.phi=0.5"], ["flow.rate=-1"]),
    # protocols from a finished point's final state (system.initial = its run directory)
    # (the state keeps its clock: 30 units of strain after the source's 100)
    "relax": (["interactions.active_torque.torque=40,20,10"], ["run.strain=130"], ("width_seed2", "torque=60_phi=0.5")),
    "protocol": (["interactions.active_torque.torque=0,-60"], ["run.strain=130"], ("phase_06", "torque=60_phi=0.6")),
    "extension": (["interactions.active_torque.torque=60", "system.phi=0.6"], ["flow.kind=planar_extension",
                                                                              "run.strain=60"]),
}
DATA = HERE.parent.parent / "docs" / "reproduction" / "data"


def committed(stage: str, name: str, scene: Scene) -> bool:
    """The point's results are in the repository (save_results.py) at the scene's strain."""
    s = _read_summary(DATA / stage / name)
    target = scene.run.strain
    return s.get("status") == "completed" and (target is None or s.get("strain", 0.0) >= target * (1 - 1e-9))


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--stage", choices=list(STAGES), nargs="+", default=["width_fit"],
                   help="one or more stages, run in the order given")
    p.add_argument("--runs", default=None, help="where the run directories go: RUNS/STAGE/POINT (default runs/study)")
    p.add_argument("--workers", type=int, default=1)
    p.add_argument("--index", type=int, default=None)
    p.add_argument("--list", action="store_true", help="the plan of every stage, and exit")
    args = p.parse_args(argv)
    base = Scene.load(HERE / "stripes.toml")
    stages = list(STAGES) if args.list else args.stage
    total = 0.0
    for stage in stages:
        grid_items, fixed, *source = STAGES[stage]
        runs = Path(args.runs or "runs/study") / stage
        if source:  # a protocol: starts from another stage's finished point
            src = runs.parent / source[0][0] / source[0][1]
            done = _read_summary(src).get("status") == "completed"
            if not (done and (src / "checkpoint.npz").is_file()):
                print(f"== {stage}: waits for {source[0][0]}/{source[0][1]} (its run directory {src} "
                      "holds no completed run yet: run that stage first, in the same session)")
                continue
            fixed = fixed + [f"system.initial={src.resolve()}"]
        scene = base.with_overrides(fixed) if fixed else base
        grid = parse_grid(grid_items)
        rows = list_points(scene, grid, runs)
        for r in rows:
            if committed(stage, r["name"], scene.with_overrides([f"{k}={v}" for k, v in r["point"].items()])):
                r.update(status="saved", next="skip", cpu_s=0.0)
        cost = sum(r["cpu_s"] for r in rows)
        total += cost
        print(f"== {stage}: {len(rows)} points, ~{cost / 3600:.2g} CPU hours left ({runs})")
        for r in rows:
            print(f"   {r['index']:3d} {r['name']:32s} {r['status']:11s} next: {r['next']}"
                  + (f" ~{r['cpu_s'] / 60:.3g} CPU min" if r["cpu_s"] else ""))
        if args.list:
            continue
        todo = [r["index"] for r in rows if r["next"] != "skip" and (args.index is None or r["index"] == args.index)]
        if not todo:
            print(f"   {stage}: nothing left to run")
            continue

        def saved(done, n, name, status, runs=runs, stage=stage):
            print(f"[{done}/{n}] {name}: {status}", flush=True)
            save_results([str(runs), "--name", stage])
            report_main([])  # docs/reproduction.md always matches the committed data

        sweep(scene, grid, runs, workers=args.workers, analyze=True, index=todo, progress=saved)
    if args.list:
        print(f"== every stage: ~{total / 3600:.2g} CPU hours left")


if __name__ == "__main__":
    main()
