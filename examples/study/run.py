"""The study's driver (issue 16): the grid in the order of its value, resumable across
sessions, every finished point's compact results saved into the repository as it completes.

    python examples/study/run.py --list                     # the plan: points, status, CPU hours (measured)
    python examples/study/run.py --stage width_fit --workers 2
    python examples/study/run.py --stage width_fit --index 3   # one point (a cluster array task)

Stages, highest value first (the issue's budget note): ``width_fit`` (the stripe width against
T~_A at phi 0.4 and 0.5, the points of the linear fit), ``width_more`` (phi 0.3),
``width_seed2`` (the fit points' second seeds), ``signs`` (T~_A = 0 and < 0 at phi 0.5, where
the study finds no stripes), ``signs_more`` (T~_A = -20, -60 at phi 0.4 and 0.3: the rheology for
both signs of the torque at every phi of the fit), ``phase_06`` and ``phase_07`` (the phase boundary at phi 0.6, 0.7,
T~_A 20-110), ``long`` (phi 0.4 at T~_A 40-80 to strain 200: their onset is late), ``long_03`` (phi 0.3 to
strain 300: at strain 100 the band signal still grows), ``long_seed2`` (phi 0.4, T~_A 80, seed 2 to strain 200: the
seeds disagree there), ``signs_06`` (T~_A = -60, -20 at phi 0.6), ``threshold`` (T~_A = 10 at phi 0.3-0.5:
the lower end of the striped range; ``threshold_long``, ``threshold_low`` and ``threshold_seed2`` take
it to strain 300, T~_A 5 and a second seed) and ``threshold_06`` (T~_A = 40 at phi 0.6, between the unstriped 20
and the striped 60), ``passive`` (T~_A = 0 at phi 0.4, 0.3, 0.6: the passive reference of the
contact and viscosity claims),
``reverse`` (phi 0.5 at -gammadot with the same *relative* torque: the mirror image of the
+gammadot points, a check of the mirror symmetry; lambda_odd and lambda_even need Psi_1 at the
same T_A at both rates, i.e. the points at -T~_A, which the mirror supplies from ``signs``), ``relax`` (the thick stripes of
phi 0.5, T~_A = 60 with the torque suddenly weakened to 40, 20, 10), ``strengthen`` (the striped phi 0.3,
T~_A = 60 state at strain 300 with the torque raised to 80 and 110, where a random start forms no
bands by strain 300), ``protocol`` (the striped
phi 0.6, T~_A = 60 state with the torque switched to 0 and -60), ``extension`` (the
planar-extension control at phi 0.6, T~_A = 60), ``phase_07_implicit`` and ``phase_06_implicit`` (T~_A = 20 at
phi 0.7 and 0.6 with the implicit tangential springs at 5e-3: the default step's bias there). The protocol stages start from the final state
of their source point (its run directory, or its saved results, which keep the final checkpoint);
a source saved without it (before sources kept it) is run again while its protocol waits.

The plan's cost of a point (``--list``, and before each point starts) is the measured wall time
per unit strain of the saved points (one run per core): at the same point, else linear in the
torque between the torques measured at the same phi, else runner.estimate's model scaled to the
measurements at the nearest phi (``measured_rate``).
A point whose results are committed (docs/reproduction/data/<stage>/<point>/summary.json at the
scene's strain) is "saved" and never run again, whatever the run directories hold. Every point is examples/study/stripes.toml (N = 3000, the study's
contact model, strain 100) with its overrides, run by the resumable study driver
(``activesusp sweep``: docs/studies.md) into ``--runs`` (default runs/study/<stage>); after each
point its summary, scene and snapshot go to docs/reproduction/data/<stage>/<point>/ with the
stage's manifest and table (examples/study/save_results.py), so a point is never computed twice.

A point that does not finish within a session is parked: stop the drivers (SIGTERM: each run
ends after its current step with a checkpoint), then

    python examples/study/run.py --park --runs RUNS      # every stage's unfinished points

packs each unfinished run directory (checkpoint, trajectory, log, scene, summary) into
docs/reproduction/parked/<stage>/<point>.tar.xz, to be committed; a later session's driver
unpacks it into its run directory and resumes it where it stopped (a point of several
sessions' cost, e.g. phi 0.7, is run in pieces), and removes the archive once the point is
saved. A protocol's source point keeps its final checkpoint with its saved results, so the
protocol can start from it in any later session.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))

from report import main as report_main  # noqa: E402
from save_results import main as save_results  # noqa: E402

from activesusp.errors import SceneError  # noqa: E402
from activesusp.runner import _read_summary, estimate, holds_run, pack_run, parked_summary, unpack_run  # noqa: E402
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
    # the rheology against the torque of both signs at every phi of the fit (and lambda_odd / even
    # there: Psi_1 at -T~_A beside the +T~_A points of width_fit / width_more)
    "signs_more": (["interactions.active_torque.torque=-20,-60", "system.phi=0.4,0.3"], []),
    "phase_06": (["interactions.active_torque.torque=60,20,110", "system.phi=0.6"], []),
    "long": (["interactions.active_torque.torque=40,60,80", "system.phi=0.4"], ["run.strain=200"]),
    "long_03": (["interactions.active_torque.torque=20,40,60,80", "system.phi=0.3"], ["run.strain=300"]),
    # a second seed for the phi 0.3 width-fit points (the issue asks two per fit point; seed 1 is long_03's):
    # the striped torques only (80 formed no bands by strain 300), at ~25-30 CPU minutes each
    "long_03_seed2": (["interactions.active_torque.torque=20,40,60", "system.phi=0.3"], ["run.strain=300",
                                                                                        "system.seed=2"]),
    # the dense points with a smaller neighbour-list skin (the same dynamics to round-off, a smaller
    # factorization pattern): the values simulation.default_skin now gives these scenes (measured
    # there), kept explicit because points of these stages were run or parked with them in their scenes
    "phase_07": (["interactions.active_torque.torque=20,60,110", "system.phi=0.7"], ["run.skin=0.05"]),
    # the seeds disagree at phi 0.4, T~_A 80 (seed 1 striped at strain 200, seed 2 not at 100):
    # seed 2 to strain 200
    "long_seed2": (["interactions.active_torque.torque=80", "system.phi=0.4"], ["run.strain=200", "system.seed=2"]),
    # the rheology for both signs of the torque at phi 0.6 too (the protocol stage's T~_A -60 starts
    # from a striped state and runs 30 units: not a steady state from a random start)
    "signs_06": (["interactions.active_torque.torque=-60,-20", "system.phi=0.6"], ["run.skin=0.1"]),
    # the lower threshold: every phi <= 0.5 is striped at T~_A 20 (phi 0.6 is not): T~_A 10 from a random start
    "threshold": (["interactions.active_torque.torque=10", "system.phi=0.5,0.4,0.3"], []),
    # the passive reference at the phi where only active points were run: "active rotors are less in
    # contact than passive ones" and the lowering of eta need T~_A = 0 beside them
    "passive": (["interactions.active_torque.torque=0", "system.phi=0.4,0.3,0.6"], []),
    # the T~_A 10 points at phi 0.3 and 0.4 formed bands only at strain 83-84 of 100: the same scenes (seed and
    # start) to strain 300, to see whether the bands last (the threshold then lies between 0 and 10 there). The
    # first 100 units repeat the first run (phi 0.3: its logged rheology to every printed digit), so the report
    # takes the longer run of the seed
    "threshold_long": (["interactions.active_torque.torque=10", "system.phi=0.3,0.4"], ["run.strain=300"]),
    # both formed bands that lasted (strain 300): below 10 at phi 0.3 and 0.4, and 10 at phi 0.5 to strain 300
    "threshold_low": (["interactions.active_torque.torque=5", "system.phi=0.3,0.4"], ["run.strain=300"]),
    "threshold_long_05": (["interactions.active_torque.torque=10", "system.phi=0.5"], ["run.strain=300"]),
    # a second seed at the low-torque points (the issue asks two seeds per fit point: phi 0.3 T~_A 5 and 10 and
    # phi 0.4 T~_A 10 are striped fit points of threshold_long / threshold_low, seed 1 only; phi 0.4 T~_A 5, not
    # striped there, is the phase boundary's lowest point), the same strain 300
    "threshold_seed2": (["interactions.active_torque.torque=10,5", "system.phi=0.3,0.4"], ["run.strain=300",
                                                                                          "system.seed=2"]),
    # phi 0.6: not striped at T~_A 20, striped at 60
    "threshold_06": (["interactions.active_torque.torque=40", "system.phi=0.6"], ["run.skin=0.1"]),
    # phi 0.6, T~_A 40 formed bands only at strain 82 of 100 as well: the same scene to strain 300
    "threshold_06_long": (["interactions.active_torque.torque=40", "system.phi=0.6"], ["run.skin=0.1",
                                                                                      "run.strain=300"]),
    # the mirror check: the relative torque at -gammadot is the mirror image of the same point at +gammadot
    "reverse": (["interactions.active_torque.torque=20,60", "system.phi=0.5"], ["flow.rate=-1"]),
    # protocols from a finished point's final state (system.initial = its run directory)
    # (the state keeps its clock: 30 units of strain after the source's 100)
    "relax": (["interactions.active_torque.torque=40,20,10"], ["run.strain=130"], ("width_seed2", "torque=60_phi=0.5")),
    # phi 0.3 is striped from a random start at T~_A 20-60 but not at 80 by strain 300 (onsets 65, 118, 162):
    # does a striped state survive the stronger torque (slow formation) or dissolve (no stripes there)?
    # The striped T~_A 60 state at strain 300, strengthened to 80 and 110, 100 units of strain
    "strengthen": (["interactions.active_torque.torque=80,110"], ["run.strain=400"], ("long_03", "torque=60_phi=0.3")),
    "protocol": (["interactions.active_torque.torque=0,-60"], ["run.strain=130"], ("phase_06", "torque=60_phi=0.6")),
    "extension": (["interactions.active_torque.torque=60", "system.phi=0.6"], ["flow.kind=planar_extension",
                                                                              "run.strain=60"]),
    # phi 0.7 at low torque with the implicit tangential springs at 5e-3, the setting that is as accurate as the
    # resolved step there (benchmarks/work_precision/implicit_springs.md); phase_07's T~_A 20 ran at the default
    # step, 16-19% low in eta and eta_rot
    "phase_07_implicit": (["interactions.active_torque.torque=20", "system.phi=0.7"],
                          ["run.skin=0.05", "interactions.frictional_contact.tangential_springs='implicit'",
                           "run.max_displacement=0.005"]),
    # phi 0.6 lies between phi 0.5 (the default step converged) and 0.7 (16-19% low at low torque): T~_A 20, the
    # torque below phi 0.6's threshold bracket, with the same implicit setting beside phase_06's default-step twin
    "phase_06_implicit": (["interactions.active_torque.torque=20", "system.phi=0.6"],
                          ["interactions.frictional_contact.tangential_springs='implicit'",
                           "run.max_displacement=0.005"]),
}
DATA = HERE.parent.parent / "docs" / "reproduction" / "data"
PARKED = DATA.parent / "parked"


def archive(stage: str, name: str) -> Path:
    """Where an unfinished point's run directory is parked between sessions."""
    return PARKED / stage / f"{name}.tar.xz"


def sources(stage: str) -> list[str]:
    """The points of ``stage`` that a protocol stage starts from (their checkpoints are saved)."""
    return [src[0][1] for _, _, *src in STAGES.values() if src and src[0][0] == stage]


def source_directory(runs: Path | None, stage: str, name: str) -> Path | None:
    """A protocol's initial state: the source's run directory if it finished in this session,
    else its saved results if they keep the final checkpoint; None if neither (``runs`` None:
    the saved results only)."""
    for d in ((runs.parent / stage / name,) if runs is not None else ()) + (DATA / stage / name,):
        if _read_summary(d).get("status") == "completed" and (d / "checkpoint.npz").is_file():
            return d
    return None


def park(stages, runs_base: Path) -> list[str]:
    """Pack every unfinished run directory of ``stages`` into its archive (see the module's note);
    returns the points that could not be packed (a live run)."""
    failed = []
    for stage in stages:
        runs = runs_base / stage
        for d in sorted(runs.iterdir()) if runs.is_dir() else ():
            if not d.is_dir() or not holds_run(d):
                continue
            s = _read_summary(d)
            if s.get("status") == "completed":
                if not (DATA / stage / d.name / "summary.json").is_file():
                    print(f"   {stage}/{d.name}: completed but not saved: run "
                          f"`python examples/study/save_results.py {runs} --name {stage}`")
                continue
            a = archive(stage, d.name)
            try:
                pack_run(d, a)
            except SceneError as e:  # a live run: not packed, the others still are
                print(f"   {stage}/{d.name}: not parked: {e}", file=sys.stderr)
                failed.append(f"{stage}/{d.name}")
                continue
            print(f"   {stage}/{d.name}: parked at strain {s.get('strain', 0.0):.4g} (status {s.get('status')}) "
                  f"-> {a} ({a.stat().st_size / 1e6:.2f} MB)")
    return failed


def _torque(scene_dict: dict) -> float | None:
    t = ((scene_dict.get("interactions") or {}).get("active_torque") or {}).get("torque")
    return abs(float(t)) if isinstance(t, (int, float)) else None


def measured_costs() -> list[tuple]:
    """(N, phi, |T~_A|, flow kind, s/strain) of every saved point (its summary's own clock: wall
    seconds per unit strain, the drivers running one point per core)."""
    out = []
    for f in sorted(DATA.glob("*/*/summary.json")):
        s = _read_summary(f.parent)
        sc = s.get("scene") if isinstance(s.get("scene"), dict) else {}
        t, rate = _torque(sc), s.get("seconds_per_strain")
        if s.get("status") == "completed" and t is not None and rate and s.get("n") and s.get("phi"):
            out.append((int(s["n"]), float(s["phi"]), t, (sc.get("flow") or {}).get("kind", "simple_shear"),
                        float(rate)))
    return out


def measured_rate(scene: Scene, costs: list[tuple]) -> tuple[float | None, str]:
    """Seconds per unit strain of ``scene`` from the saved points' measured costs: the median at
    the same (N, phi, |T~_A|, flow); else linear in |T~_A| between (or beyond) the two nearest
    torques measured at that N, phi and flow (at least half the nearest one's); else
    runner.estimate scaled by the measured / estimated ratio at the nearest phi (the model's
    shape, the machine's scale). (None, "") without any measurement."""
    n, phi = scene.system.n, scene.system.phi
    if scene.system.initial:
        summ = _read_summary(Path(scene.system.initial))
        n, phi = summ.get("n", n), summ.get("phi", phi)
    t = _torque(scene.to_dict())
    t = 0.0 if t is None else t
    flow = scene.flow.kind
    same = [(tt, r) for nn, ph, tt, fl, r in costs if nn == n and abs(ph - phi) < 1e-9 and fl == flow]
    exact = sorted(r for tt, r in same if abs(tt - t) < 1e-9)
    if exact:
        return exact[len(exact) // 2], "measured"
    by_t = {}
    for tt, r in same:
        by_t.setdefault(tt, []).append(r)
    ts = sorted(by_t)
    if len(ts) >= 2:
        near = sorted(ts, key=lambda x: abs(x - t))[:2]
        (t0, t1) = sorted(near)
        r0, r1 = (sorted(by_t[x])[len(by_t[x]) // 2] for x in (t0, t1))
        r = r0 + (r1 - r0) * (t - t0) / (t1 - t0)
        return max(r, 0.5 * (r0 if abs(t - t0) < abs(t - t1) else r1)), "from the measured torques"
    est = estimate(scene).get("seconds_per_strain")
    if not est:
        return None, ""
    ratios = []
    for nn, ph, tt, fl, r in costs:
        if nn != n:
            continue
        sc = scene.with_overrides([f"system.phi={ph}", f"interactions.active_torque.torque={tt}"]) \
            if scene.interactions.get("active_torque") is not None and not scene.system.initial else None
        e = estimate(sc).get("seconds_per_strain") if sc is not None else None
        if e:
            ratios.append((abs(ph - phi), r / e))
    if not ratios:
        return None, ""
    d0 = min(d for d, _ in ratios)
    near = sorted(x for d, x in ratios if d == d0)
    return est * near[len(near) // 2], "model x measured ratio"


def sources_to_rerun(base: Scene, runs_base: Path | None) -> set[tuple[str, str]]:
    """The (stage, point) sources whose final state a protocol stage still needs but which were
    saved without it (before sources kept their checkpoint) and have no finished run directory:
    the driver runs them again (their saved results are replaced by the rerun's, now with the
    checkpoint). ``runs_base`` None: from the saved results alone (the report)."""
    from activesusp.sweep import points

    out = set()
    for stage, (grid_items, fixed, *source) in STAGES.items():
        runs = runs_base / stage if runs_base is not None else None
        if not source or source_directory(runs, *source[0]) is not None:
            continue
        scene = base.with_overrides(fixed) if fixed else base
        if any(not committed(stage, n, sc) for n, sc in points(scene, parse_grid(grid_items))):
            out.add(tuple(source[0]))
    return out


def committed(stage: str, name: str, scene: Scene) -> bool:
    """The point's results are in the repository (save_results.py) at the scene's strain."""
    s = _read_summary(DATA / stage / name)
    target = scene.run.strain
    return s.get("status") == "completed" and (target is None or s.get("strain", 0.0) >= target * (1 - 1e-9))


def unpack_parked(stage, rows, runs, index=None) -> bool:
    """Unpack the parked points of ``rows`` (only the one numbered ``index``, if given) into their
    run directories, so they continue where an earlier session stopped; True if any was unpacked.
    Several drivers may start together (one per point, or the array tasks of a cluster): a point
    another driver unpacked meanwhile is left to it."""
    done = False
    for r in rows:
        a, d = archive(stage, r["name"]), runs / r["name"]
        if (index is not None and r["index"] != index) or not a.is_file() or holds_run(d):
            continue
        try:
            s = unpack_run(a, d)
        except SceneError:
            if not holds_run(d):
                raise
            print(f"   {r['name']}: unpacked by another driver meanwhile")
            done = True
            continue
        print(f"   {r['name']}: unpacked from {a} (parked at strain {s.get('strain', 0.0):.4g})")
        done = True
    return done


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--stage", choices=list(STAGES), nargs="+", default=None,
                   help="one or more stages, run in the order given (default width_fit; --park: every stage)")
    p.add_argument("--runs", default=None, help="where the run directories go: RUNS/STAGE/POINT (default runs/study)")
    p.add_argument("--workers", type=int, default=1)
    p.add_argument("--index", type=int, default=None)
    p.add_argument("--list", action="store_true", help="the plan of every stage, and exit")
    p.add_argument("--park", action="store_true",
                   help="pack the unfinished points of the stages (default: every stage) for a later session, and exit")
    args = p.parse_args(argv)
    base = Scene.load(HERE / "stripes.toml")
    runs_base = Path(args.runs or "runs/study")
    if args.park:
        failed = park(args.stage or list(STAGES), runs_base)
        if failed:
            sys.exit(f"not parked (still running: stop them with SIGTERM and park again): {', '.join(failed)}")
        return
    stages = list(STAGES) if args.list else (args.stage or ["width_fit"])
    total = 0.0
    costs = measured_costs()
    rerun = sources_to_rerun(base, runs_base)
    for stage in stages:
        grid_items, fixed, *source = STAGES[stage]
        runs = runs_base / stage
        if source:  # a protocol: starts from another stage's finished point
            src = source_directory(runs, *source[0])
            if src is None and tuple(source[0]) not in rerun:
                print(f"== {stage}: every point saved")
                continue
            if src is None:
                print(f"== {stage}: waits for {source[0][0]}/{source[0][1]} (neither its run directory "
                      f"{runs.parent / source[0][0] / source[0][1]} nor its saved results hold its final checkpoint: "
                      f"run that point first: `--stage {source[0][0]} {stage}` runs it again, then this stage)")
                continue
            fixed = fixed + [f"system.initial={src.resolve()}"]
        scene = base.with_overrides(fixed) if fixed else base
        grid = parse_grid(grid_items)
        rows = list_points(scene, grid, runs)
        if not args.list and unpack_parked(stage, rows, runs, args.index):
            rows = list_points(scene, grid, runs)
        for r in rows:
            target = r["target"] = scene.with_overrides([f"{k}={v}" for k, v in r["point"].items()])
            if r["cpu_s"]:  # the strain left (sweep's estimate) at the measured rate of similar points
                model = estimate(target).get("seconds_per_strain")
                rate, how = measured_rate(target, costs)
                if rate and model:
                    r["cpu_s"] = r["cpu_s"] / model * rate
                    r["how"] = how
            if (stage, r["name"]) in rerun and r["next"] in ("run", "rerun", "resume"):
                r.update(status="saved", next=f"{r['next']} (a protocol needs its final state)")
            elif committed(stage, r["name"], target):
                r.update(status="saved", next="skip", cpu_s=0.0)
                if archive(stage, r["name"]).is_file() and not args.list:
                    archive(stage, r["name"]).unlink()  # saved: the parked run is no longer needed
            elif archive(stage, r["name"]).is_file() and not holds_run(runs / r["name"]):
                at = parked_summary(archive(stage, r["name"])).get("strain", 0.0)
                left = max(0.0, 1.0 - at / target.run.strain) if target.run.strain else 1.0
                r.update(status=f"parked@{at:.3g}", next="unpack, resume", cpu_s=r["cpu_s"] * left)
        cost = sum(r["cpu_s"] for r in rows)
        total += cost
        print(f"== {stage}: {len(rows)} points, ~{cost / 3600:.2g} CPU hours left ({runs})")
        for r in rows:
            print(f"   {r['index']:3d} {r['name']:32s} {r['status']:11s} next: {r['next']}"
                  + (f" ~{r['cpu_s'] / 60:.3g} CPU min" + (f" ({r['how']})" if r.get("how") else " (model)")
                     if r["cpu_s"] else ""))
        if args.list:
            continue
        todo = [r["index"] for r in rows if r["next"] != "skip" and (args.index is None or r["index"] == args.index)]
        if not todo:
            print(f"   {stage}: nothing left to run")
            continue

        def saved(done, n, name, status, runs=runs, stage=stage, rows=rows):
            print(f"[{done}/{n}] {name}: {status}", flush=True)
            save_results([str(runs), "--name", stage] + [f"--keep-checkpoint={src}" for src in sources(stage)])
            for r in rows:
                if archive(stage, r["name"]).is_file() and committed(stage, r["name"], r["target"]):
                    archive(stage, r["name"]).unlink()  # saved: the parked run is no longer needed
            report_main([])  # docs/reproduction.md always matches the committed data

        sweep(scene, grid, runs, workers=args.workers, analyze=True, index=todo, progress=saved)
    if args.list:
        print(f"== every stage: ~{total / 3600:.2g} CPU hours left")


if __name__ == "__main__":
    main()
