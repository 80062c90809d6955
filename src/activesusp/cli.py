"""Command line: ``activesusp run|resume|demo|plugins|analyze|plot|pair|oddeven|bench|sweep``.

Exit codes: 0 success, 2 bad input (nothing was run or written), 3 the run failed (the
directory holds the diagnostic, the last good frame and a checkpoint), 130 interrupted by
SIGINT, 143 by SIGTERM (the state at the stop is saved; ``activesusp resume DIR`` continues).
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

EXIT_OK, EXIT_BAD_INPUT, EXIT_FAILED, EXIT_INTERRUPTED, EXIT_TERMINATED = 0, 2, 3, 130, 143


def _err(msg: str) -> None:
    print(f"activesusp: error: {msg}", file=sys.stderr)


def _run(scene, out, args) -> int:
    from .runner import RunFailed, run_scene
    from .scene import SceneError
    from .simulation import RunTerminated, SimulationError
    from .state import ConfigurationError

    resume = getattr(args, "resume", False)
    try:
        sim = run_scene(scene, out, overwrite=getattr(args, "overwrite", False), quiet=args.quiet,
                        resume=resume, command=f"activesusp {args.command}")
    except (SceneError, ConfigurationError) as e:
        _err(str(e))
        return EXIT_BAD_INPUT
    except SimulationError as e:
        _err(f"the run failed: {e}\n  the last good state is in {out}/checkpoint.npz; see {out}/summary.json")
        return EXIT_FAILED
    except RunFailed as e:
        _err(f"the run failed: {e}\n  see {out}/summary.json (status, cause and traceback)")
        return EXIT_FAILED
    except (KeyboardInterrupt, RunTerminated) as e:
        name = "SIGINT" if isinstance(e, KeyboardInterrupt) else "SIGTERM"
        print(f"activesusp: interrupted ({name}); the state at the stop is saved: continue with "
              f"'activesusp resume {out}'", file=sys.stderr)
        return EXIT_INTERRUPTED if isinstance(e, KeyboardInterrupt) else EXIT_TERMINATED
    if not args.quiet:
        if sim.steps_run == 0:
            clock = "strain" if scene.run.strain is not None else "time"
            print(f"nothing to do: {out} is already at {clock} {getattr(sim.state, clock):.6g}, the target; "
                  "give a larger --strain (or run.time) to continue")
        else:
            sps = sim.wall_time / sim.last_run_strain if sim.last_run_strain > 0 else float("nan")
            print(f"{sim.status}: {sim.steps_run} steps, strain {sim.state.strain:.4g}, "
                  f"wall {sim.wall_time:.2f} s ({sps:.3g} s per unit strain) -> {out}")
    return EXIT_OK


def cmd_run(args) -> int:
    from .scene import Scene, SceneError

    try:
        scene = Scene.load(args.scene, args.set or ())
    except SceneError as e:
        _err(str(e))
        return EXIT_BAD_INPUT
    return _run(scene, args.output, args)


def cmd_resume(args) -> int:
    from .scene import Scene, SceneError

    d = Path(args.directory)
    try:
        scene = Scene.load(d / "scene.toml", list(args.set or ()) + ([f"run.strain={args.strain}"] if args.strain else []))
    except SceneError as e:
        _err(str(e))
        return EXIT_BAD_INPUT
    args.resume = True
    return _run(scene, d, args)


def cmd_demo(args) -> int:
    from .scene import Scene, SceneError, demo_scene_text

    overrides = list(args.set or ())
    if args.ci:
        overrides += ["system.n=150", "run.strain=1.0", "output.trajectory_every=0.25"]
    try:
        scene = Scene.from_toml(demo_scene_text()).with_overrides(overrides)
    except SceneError as e:
        _err(str(e))
        return EXIT_BAD_INPUT
    args.overwrite = True if args.output == "demo_out" else args.overwrite
    return _run(scene, args.output, args)


def cmd_plugins(args) -> int:
    from .plugins import flow_registry, interaction_registry

    print("interactions:", ", ".join(interaction_registry().names()))
    print("flows:       ", ", ".join(flow_registry().names()))
    return EXIT_OK


def build_parser() -> argparse.ArgumentParser:
    from ._version import __version__

    p = argparse.ArgumentParser(prog="activesusp", description=__doc__.splitlines()[0])
    p.add_argument("--version", action="version", version=f"activesusp {__version__}")
    sub = p.add_subparsers(dest="command", required=True)

    def common(sp):
        sp.add_argument("--quiet", action="store_true", help="no progress bar or summary line")
        sp.add_argument("--set", action="append", metavar="KEY=VALUE",
                        help="override a scene field by its dotted path, e.g. run.strain=5 (repeatable)")

    r = sub.add_parser("run", help="run a scene file into a directory")
    r.add_argument("scene")
    r.add_argument("-o", "--output", required=True, help="run directory")
    r.add_argument("--overwrite", action="store_true", help="replace a run already in the directory")
    common(r)
    r.set_defaults(func=cmd_run)

    rs = sub.add_parser("resume", help="continue a run directory from its checkpoint")
    rs.add_argument("directory")
    rs.add_argument("--strain", type=float, help="new total strain to reach")
    common(rs)
    rs.set_defaults(func=cmd_resume)

    d = sub.add_parser("demo", help="run the built-in demo scene (N=500, phi=0.5, T~_A=+20)")
    d.add_argument("-o", "--output", default="demo_out")
    d.add_argument("--ci", action="store_true", help="a CI-sized demo (small N, short strain)")
    d.add_argument("--overwrite", action="store_true")
    common(d)
    d.set_defaults(func=cmd_demo)

    pl = sub.add_parser("plugins", help="list the registered interactions and flows")
    pl.set_defaults(func=cmd_plugins)

    from .analysis.commands import add_subcommands as add_analysis_subcommands

    add_analysis_subcommands(sub)  # analyze, plot, pair
    from .analysis.oddeven import add_subcommand as add_oddeven_subcommand

    add_oddeven_subcommand(sub)  # oddeven PLUS MINUS
    from .bench import add_subcommand as add_bench_subcommand

    add_bench_subcommand(sub)  # bench [--full]
    from .sweep import add_subcommand as add_sweep_subcommand

    add_sweep_subcommand(sub)  # sweep SCENE -o DIR --grid KEY=V1,V2
    return p


def main(argv=None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        return args.func(args)
    except KeyboardInterrupt:
        return EXIT_INTERRUPTED


if __name__ == "__main__":
    sys.exit(main())
