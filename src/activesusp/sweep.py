"""Parameter sweeps: one scene, a grid of overrides, one run directory per point.

    activesusp sweep examples/demo.toml -o runs/sweep \\
        --grid interactions.active_torque.torque=0,10,20 --grid system.phi=0.4,0.5 --workers 2

runs the Cartesian product (here 6 runs) into ``runs/sweep/<point>/`` (the point's name is
built from the values, e.g. ``torque=20_phi=0.5``), on any :class:`concurrent.futures.Executor`
(processes by default; pass a cluster's executor from Python: dask, mpi4py.futures, ...).
Every point's scene is built and validated before any run starts, so a bad value fails at
once; ``sweep.json`` lists the points and their status; with ``analyze`` each finished run
is analyzed (``activesusp plot width|phase DIR`` then works over the sweep). A point that
fails while it runs (any exception) is recorded as "failed" with its message and the
others go on; the command then names each failed point on stderr and exits 3 (2: bad
input, nothing run; 130: interrupted, KeyboardInterrupt stops the sweep).
"""

from __future__ import annotations

import concurrent.futures as cf
import itertools
import json
from pathlib import Path

from .scene import Scene, SceneError, parse_override


def parse_grid(items) -> dict[str, list]:
    """``["a.b=1,2", "c=x,y"]`` -> ``{"a.b": [1, 2], "c": ["x", "y"]}`` (TOML values)."""
    grid = {}
    for item in items:
        if "=" not in item:
            raise SceneError(f"--grid {item!r}: expected KEY.PATH=V1,V2,..., e.g. system.phi=0.4,0.5")
        key, raw = item.split("=", 1)
        values = [parse_override(f"{key}={v}")[1] for v in raw.split(",") if v.strip()]
        if not values:
            raise SceneError(f"--grid {item!r}: no values")
        if key in grid:
            raise SceneError(f"--grid {key} given twice")
        grid[key] = values
    if not grid:
        raise SceneError("a sweep needs at least one --grid KEY=V1,V2,...")
    return grid


def _name(point: dict) -> str:
    return "_".join(f"{k.rsplit('.', 1)[-1]}={v}" for k, v in point.items()).replace("/", "-")


def points(scene: Scene, grid: dict) -> list[tuple[str, Scene]]:
    """Every grid point as (name, validated scene); raises SceneError before any work."""
    out = []
    for values in itertools.product(*grid.values()):
        point = dict(zip(grid, values))
        overrides = [(k.split("."), v) for k, v in point.items()]
        try:
            out.append((_name(point), scene.with_overrides(overrides)))
        except SceneError as e:
            raise SceneError(f"sweep point {point}: {e}") from None
    names = [n for n, _ in out]
    if len(set(names)) != len(names):
        raise SceneError("two sweep points share a name; use distinct values")
    return out


def _describe(e: BaseException) -> str:
    """The message of a point's exception; prefixed by its type unless it is one of ours
    (whose messages name the problem and the fix)."""
    from .runner import RunFailed
    from .simulation import SimulationError

    ours = (SceneError, SimulationError, ValueError, RunFailed)
    msg = str(e) or type(e).__name__
    return msg if isinstance(e, ours) else f"{type(e).__name__}: {msg}"


def _run_one(args):
    """One point: ``(name, status, error)``. Any exception of the point (a bad value, a
    failed run, a bug in a plugin) is caught and returned as status "failed" with its
    message, so the sweep goes on; KeyboardInterrupt and SIGTERM still stop it."""
    name, scene_text, directory, overwrite, analyze = args
    from .simulation import RunTerminated

    try:
        return _run_point(name, scene_text, directory, overwrite, analyze)
    except RunTerminated:
        raise
    except Exception as e:
        return name, "failed", _describe(e)


def _run_point(name, scene_text, directory, overwrite, analyze):
    from .runner import run_scene

    scene = Scene.from_toml(scene_text)
    sim = run_scene(scene, directory, overwrite=overwrite, quiet=True)
    if analyze:
        from .analysis.commands import analyze_run

        try:
            analyze_run(directory)
        except Exception as e:
            return name, "failed", f"the run {sim.status}, but analyze failed: {_describe(e)}"
    return name, sim.status, None


def sweep(scene: Scene, grid: dict, directory, executor: cf.Executor | None = None, workers: int = 1,
          overwrite: bool = False, analyze: bool = False) -> dict:
    """Run every grid point into ``directory/<name>``; returns ``{name: status}``.

    ``executor``: any concurrent.futures.Executor (default: a process pool of ``workers``,
    or in-process when ``workers == 1``). A point that fails (any exception) is recorded
    as status "failed" with its message ("error") and the other points go on;
    KeyboardInterrupt stops the sweep."""
    from .runner import holds_run

    if executor is None and (isinstance(workers, bool) or not isinstance(workers, int) or workers < 1):
        raise SceneError(f"--workers {workers}: must be a positive integer (1 runs the points one after another)")
    d = Path(directory)
    if d.exists() and not d.is_dir():
        raise SceneError(f"-o {d} is an existing file, not a directory; choose another -o for the sweep")
    pts = points(scene, grid)
    if not overwrite:
        taken = [n for n, _ in pts if (d / n).exists() and holds_run(d / n)]
        if taken:
            raise SceneError(f"{d}: points {taken} already hold runs; choose another -o or pass --overwrite")
    d.mkdir(parents=True, exist_ok=True)
    jobs = [(n, s.to_toml(), str(d / n), overwrite, analyze) for n, s in pts]
    if executor is None and workers <= 1:
        results = [_run_one(j) for j in jobs]
    else:
        own = executor is None
        ex = cf.ProcessPoolExecutor(max_workers=workers) if own else executor
        from .simulation import RunTerminated

        futures, results = [], []
        try:
            futures = [ex.submit(_run_one, j) for j in jobs]
            for j, f in zip(jobs, futures):
                try:
                    results.append(f.result())
                except RunTerminated:
                    raise
                except Exception as e:  # the worker itself died (BrokenProcessPool, pickling, ...)
                    results.append((j[0], "failed", _describe(e)))
        except BaseException:  # KeyboardInterrupt, SIGTERM: stop, do not start the queued points
            for f in futures:
                f.cancel()
            raise
        finally:
            if own:
                ex.shutdown()
    status = {n: {"status": s, "error": e, "point": dict(zip(grid, vals))}
              for (n, s, e), vals in zip(results, itertools.product(*grid.values()))}
    from .observe.common import json_safe, write_text_atomic

    write_text_atomic(d / "sweep.json", json.dumps(json_safe({"grid": grid, "points": status}), indent=2))
    return status


def add_subcommand(subparsers) -> None:
    p = subparsers.add_parser("sweep", help="run a scene over a grid of overrides, one directory per point")
    p.add_argument("scene")
    p.add_argument("-o", "--output", required=True, help="sweep directory")
    p.add_argument("--grid", action="append", required=True, metavar="KEY=V1,V2,...",
                   help="a scene field and its values (repeatable: Cartesian product)")
    p.add_argument("--set", action="append", metavar="KEY=VALUE", help="a fixed override for every point")
    p.add_argument("--workers", type=int, default=1, help="parallel runs (processes)")
    p.add_argument("--analyze", action="store_true", help="analyze each run when it finishes")
    p.add_argument("--overwrite", action="store_true")
    p.set_defaults(func=cmd_sweep)


def cmd_sweep(args) -> int:
    import sys

    try:
        scene = Scene.load(args.scene, args.set or ())
        grid = parse_grid(args.grid)
        status = sweep(scene, grid, args.output, workers=args.workers, overwrite=args.overwrite, analyze=args.analyze)
    except SceneError as e:
        print(f"activesusp: error: {e}", file=sys.stderr)
        return 2
    for name, st in status.items():
        print(f"  {name:40s} {st['status']}" + (f"  ({st['error'][:80]})" if st["error"] else ""))
    failed = [n for n, st in status.items() if st["status"] != "completed"]
    for n in failed:
        why = status[n]["error"] or f"status {status[n]['status']}"
        print(f"activesusp: error: sweep point {n} {status[n]['status']}: {why.splitlines()[0]}", file=sys.stderr)
    if failed:
        print(f"activesusp: error: {len(failed)} of {len(status)} sweep points did not complete; "
              f"see {Path(args.output) / 'sweep.json'}", file=sys.stderr)
    return 3 if failed else 0
