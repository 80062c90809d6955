"""Parameter studies: one scene, a grid of overrides, one run directory per point, resumable.

    activesusp sweep examples/demo.toml -o runs/sweep \\
        --grid interactions.active_torque.torque=0,10,20 --grid system.phi=0.4,0.5 --workers 2

runs the Cartesian product (here 6 runs) into ``runs/sweep/<point>/`` (the point's name is
built from the values, e.g. ``torque=20_phi=0.5``), on any :class:`concurrent.futures.Executor`
(processes by default; pass a cluster's executor from Python: dask's
``Client.get_executor()``, mpi4py.futures, ...). Every point's scene is built and validated
before any run starts, so a bad value fails at once.

A study is resumable: rerunning the same command skips the completed points, resumes the
interrupted or killed ones from their checkpoints (and a completed one whose ``run.strain``
was raised), and reruns the failed ones only with ``--retry-failed``; a larger grid adds its
new points. ``sweep.json`` (the manifest: every point's parameters, status, error, and what
this invocation did with it) is rewritten atomically, under a lock, after every point, so
concurrent invocations can share a study. ``--list`` prints the points with their index and
status; ``--index I`` runs exactly point I (``sbatch --array=0-M`` with one point per task:
``examples/cluster/slurm_array.sh``, docs/studies.md). A point that fails while it runs (any
exception) is recorded as "failed" with its message and the others go on; the command then
names each failed point on stderr and exits 3 (2: bad input, nothing run; 130: interrupted,
KeyboardInterrupt stops the sweep). ``activesusp collect DIR`` writes one table of every
point (:func:`collect`).
"""

from __future__ import annotations

import concurrent.futures as cf
import contextlib
import csv
import itertools
import json
import math
from collections.abc import Sequence
from pathlib import Path

import numpy as np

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
    message, so the sweep goes on; a directory another live process writes is "busy";
    KeyboardInterrupt and SIGTERM still stop it."""
    name, scene_text, directory, overwrite, analyze, resume = args
    from .errors import RunDirectoryBusy
    from .simulation import RunTerminated

    try:
        return _run_point(name, scene_text, directory, overwrite, analyze, resume)
    except RunTerminated:
        raise
    except RunDirectoryBusy as e:
        return name, "busy", str(e)
    except Exception as e:
        return name, "failed", _describe(e)


def _run_point(name, scene_text, directory, overwrite, analyze, resume=False):
    from .runner import run_scene

    scene = Scene.from_toml(scene_text)
    sim = run_scene(scene, directory, overwrite=overwrite, quiet=True, resume=resume, command="activesusp sweep")
    if analyze:
        from .analysis.commands import analyze_run

        try:
            analyze_run(directory, warn=lambda msg: None)
        except Exception as e:
            return name, "failed", f"the run {sim.status}, but analyze failed: {_describe(e)}"
    return name, sim.status, None


def plan_point(d: Path, scene: Scene, overwrite: bool = False, retry_failed: bool = False) -> tuple[str, str]:
    """What a study does with the point whose run directory is ``d``: ``(action, why)`` with
    action "run" (a fresh run), "rerun" (a fresh run over what is there), "resume" (from the
    checkpoint) or "skip". Raises SceneError when the directory holds a run that the point's
    scene cannot resume (another system, flow kind or set of interactions)."""
    from .runner import _read_summary, holds_run, is_being_written, resume_changes

    if not d.exists() or not holds_run(d):
        return "run", "new point"
    if is_being_written(d):
        return "skip", "busy: another live process writes it"
    if overwrite:
        return "rerun", "--overwrite"
    summary = _read_summary(d)
    status = summary.get("status")
    has_ckpt = (d / "checkpoint.npz").is_file()
    if status == "failed":
        return ("rerun", "failed before (--retry-failed)") if retry_failed else (
            "skip", "failed before: pass --retry-failed to run it again")
    if not has_ckpt:
        return "rerun", f"no checkpoint to resume from (status {status})"
    if (d / "scene.toml").is_file():
        try:
            resume_changes(Scene.load(d / "scene.toml"), scene)
        except SceneError as e:
            raise SceneError(f"{d} holds a run of another scene: {e}") from None
    if status == "completed":
        target, now = scene.run.strain, summary.get("strain")
        if scene.run.strain is None:
            target, now = scene.run.time, summary.get("time")
        if target is not None and now is not None and now < target * (1 - 1e-9):
            return "resume", f"completed at {now:g}, the target is now {target:g}"
        return "skip", "completed"
    return "resume", f"status {status or 'unknown'} (interrupted or killed)"


@contextlib.contextmanager
def _manifest_lock(d: Path):
    """An exclusive lock on the study's manifest (several invocations may share a study)."""
    import fcntl

    fd = open(d / ".sweep.lock", "a+")
    try:
        fcntl.flock(fd, fcntl.LOCK_EX)
        yield
    finally:
        fcntl.flock(fd, fcntl.LOCK_UN)
        fd.close()


def update_manifest(d: Path, grid: dict, entries: dict) -> dict:
    """Merge ``entries`` ({name: {...}}) into ``d/sweep.json`` under the lock, atomically;
    points already listed and not in ``entries`` are kept. Returns the manifest."""
    import datetime as _dt

    from .observe.common import json_safe, write_text_atomic

    with _manifest_lock(d):
        p = d / "sweep.json"
        try:
            data = json.loads(p.read_text()) if p.is_file() else {}
        except ValueError:
            data = {}
        pts = data.get("points", {}) if isinstance(data.get("points"), dict) else {}
        now = _dt.datetime.now().isoformat(timespec="seconds")
        for name, e in entries.items():
            pts[name] = {**pts.get(name, {}), **e, "updated": now}
        grids = data.get("grids", [])
        if grid not in grids:
            grids.append(grid)
        data = {"grid": grid, "grids": grids, "points": pts}
        write_text_atomic(p, json.dumps(json_safe(data), indent=2))
    return data


def sweep(scene: Scene, grid: dict, directory, executor: cf.Executor | None = None, workers: int = 1,
          overwrite: bool = False, analyze: bool = False, retry_failed: bool = False,
          index: int | Sequence[int] | None = None,
          progress=None) -> dict:
    """Run the study's points into ``directory/<name>``; returns ``{name: {status, error, point,
    action}}`` for the points of this invocation (every point, or point ``index`` alone, or the
    points of a sequence of indices, in index order).

    ``executor``: any concurrent.futures.Executor (default: a process pool of ``workers``,
    or in-process when ``workers == 1``). Each point is planned by :func:`plan_point` (run,
    resume, skip), so rerunning a study continues it. A point that fails (any exception) is
    recorded as status "failed" with its message ("error") and the other points go on;
    KeyboardInterrupt stops the sweep. ``progress(done, total, name, status)`` is called as
    each point ends."""
    if executor is None and (isinstance(workers, bool) or not isinstance(workers, int) or workers < 1):
        raise SceneError(f"--workers {workers}: must be a positive integer (1 runs the points one after another)")
    d = Path(directory)
    if d.exists() and not d.is_dir():
        raise SceneError(f"-o {d} is an existing file, not a directory; choose another -o for the sweep")
    pts = points(scene, grid)
    values = {n: dict(zip(grid, v)) for (n, _), v in zip(pts, itertools.product(*grid.values()))}
    if index is not None:
        wanted = [index] if isinstance(index, (int, bool)) else list(index)
        for i in wanted:
            if isinstance(i, bool) or not isinstance(i, (int, np.integer)) or not 0 <= i < len(pts):
                raise SceneError(f"--index {i}: the study has points 0 .. {len(pts) - 1} (see --list)")
        pts = [pts[i] for i in sorted(set(int(i) for i in wanted))]
    plans = {n: plan_point(d / n, sc, overwrite, retry_failed) for n, sc in pts}  # SceneError before any run
    d.mkdir(parents=True, exist_ok=True)
    result = {}
    skipped = {}
    for n, _ in pts:
        action, why = plans[n]
        if action == "skip":
            from .runner import _read_summary

            st = _read_summary(d / n)
            result[n] = {"status": st.get("status", "unknown"), "error": st.get("error"), "point": values[n],
                         "action": "skip", "why": why}
            skipped[n] = result[n]
    if skipped:
        update_manifest(d, grid, skipped)
    jobs = [(n, sc.to_toml(), str(d / n), plans[n][0] == "rerun", analyze, plans[n][0] == "resume")
            for n, sc in pts if plans[n][0] != "skip"]
    total, done = len(pts), len(skipped)

    def finished(res):
        nonlocal done
        n, status, error = res
        done += 1
        entry = {"status": status, "error": error, "point": values[n], "action": plans[n][0], "why": plans[n][1]}
        result[n] = entry
        update_manifest(d, grid, {n: entry})
        if progress is not None:
            progress(done, total, n, status)

    if jobs and executor is None and workers <= 1:
        for j in jobs:
            finished(_run_one(j))
    elif jobs:
        own = executor is None
        ex = cf.ProcessPoolExecutor(max_workers=workers) if own else executor
        from .simulation import RunTerminated

        futures = {}
        try:
            futures = {ex.submit(_run_one, j): j for j in jobs}
            for f in cf.as_completed(futures):
                j = futures[f]
                try:
                    res = f.result()
                except RunTerminated:
                    raise
                except Exception as e:  # the worker itself died (BrokenProcessPool, pickling, ...)
                    res = (j[0], "failed", _describe(e))
                finished(res)
        except BaseException:  # KeyboardInterrupt, SIGTERM: stop, do not start the queued points
            for f in futures:
                f.cancel()
            raise
        finally:
            if own:
                ex.shutdown()
    return {n: result[n] for n, _ in pts}


def list_points(scene: Scene, grid: dict, directory) -> list[dict]:
    """Every point of the study in ``--index`` order: index, name, parameters, and the status
    of its run directory ("new" where nothing ran) with what a rerun would do."""
    from .runner import _read_summary, holds_run

    d = Path(directory)
    out = []
    for k, ((n, sc), v) in enumerate(zip(points(scene, grid), itertools.product(*grid.values()))):
        p = d / n
        status = _read_summary(p).get("status", "unknown") if p.exists() and holds_run(p) else "new"
        try:
            action, why = plan_point(p, sc)
        except SceneError as e:
            action, why = "refused", str(e)
        out.append({"index": k, "name": n, "point": dict(zip(grid, v)), "status": status, "next": action, "why": why,
                    "cpu_s": _cost(p, sc) if action in ("run", "rerun", "resume") else 0.0})
    return out


def _cost(d: Path, scene: Scene) -> float:
    """Estimated CPU seconds to finish the point (runner.estimate times the strain left)."""
    from .runner import _read_summary, estimate

    sps = estimate(scene).get("seconds_per_strain") or 0.0
    target = scene.run.strain if scene.run.strain is not None else scene.run.time
    clock = "strain" if scene.run.strain is not None else "time"
    # a fresh point starts at its initial state's clock (system.initial keeps the run's clock)
    start = (_read_summary(Path(scene.system.initial)).get(clock) or 0.0) if scene.system.initial else 0.0
    done = (_read_summary(d).get(clock) or start) if d.exists() else start
    return float(sps * max((target or 0.0) - float(done), 0.0))


#: the per-point columns of :func:`collect` taken from summary.json (run metadata)
RUN_COLUMNS = ("status", "n", "phi", "seed", "strain", "steps", "steps_per_strain", "seconds_per_strain")
#: stripe measures reported by ``activesusp analyze`` (value and, where it has one, its error)
STRIPE_COLUMNS = ("striped", "count", "width", "gap", "phi_in", "s_y", "contrast", "onset", "growth_rate", "mode",
                  "count_mean", "width_mean", "width_mode", "phi_in_mode", "width_conservation", "striped_fraction")


def collect(directory, out=None) -> Path:
    """One tidy table of a study (``DIR/table.csv`` unless ``out``): a row per point of the
    manifest, with its parameters (the grid keys as columns), status and cost, and, for the
    points analyzed (``--analyze``, or ``activesusp analyze`` on the point), the steady-state
    rheology (mean and error of every measure), the stripe measures with errors, Z and its
    error; ``torque`` is T~_A where it is one number. ``pandas.read_csv(path)`` reads it in one
    line; ``activesusp plot width|phase TABLE.csv`` plot from it."""
    from .runner import _read_summary

    d = Path(directory)
    p = d / "sweep.json"
    if not p.is_file():
        raise SceneError(f"{d}: no sweep.json (not a study directory: run activesusp sweep ... -o {d} first)")
    try:
        manifest = json.loads(p.read_text())
    except ValueError as e:
        raise SceneError(f"{p}: not valid JSON ({e}); rerun the sweep command to rewrite it") from None
    rows = []
    keys: list[str] = []
    for name, entry in manifest.get("points", {}).items():
        summ = _read_summary(d / name)
        row = {"point": name}
        for k, v in entry.get("point", {}).items():
            row[k] = v
            if k not in keys:
                keys.append(k)
        for k in RUN_COLUMNS:
            row[k] = summ.get(k, entry.get(k) if k == "status" else None)
        torque = ((summ.get("scene") or {}).get("interactions") or {}).get("active_torque", {}).get("torque")
        row["torque"] = torque if isinstance(torque, (int, float)) and not isinstance(torque, bool) else None
        for m, v in (summ.get("rheology") or {}).items():
            if isinstance(v, dict) and "mean" in v:
                row[m], row[f"{m}_err"] = v.get("mean"), v.get("err")
        st = summ.get("stripes") or {}
        for k in STRIPE_COLUMNS:
            if k in st:
                row[f"stripes_{k}"] = st[k]
                if f"{k}_err" in st:
                    row[f"stripes_{k}_err"] = st[f"{k}_err"]
        for k in ("Z", "Z_err"):
            if k in summ:
                row[k] = summ[k]
        row["error"] = (entry.get("error") or "").splitlines()[0] if entry.get("error") else ""
        rows.append(row)
    columns = ["point"] + keys + list(RUN_COLUMNS) + ["torque"]
    for r in rows:
        columns += [k for k in r if k not in columns]
    target = Path(out) if out is not None else d / "table.csv"
    from .observe.common import atomic_path

    with atomic_path(target) as tmp, open(tmp, "w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=columns)
        w.writeheader()
        for r in rows:
            w.writerow({k: ("" if v is None or (isinstance(v, float) and not math.isfinite(v)) else v)
                        for k, v in r.items()})
    return target


def add_subcommand(subparsers) -> None:
    p = subparsers.add_parser("sweep", help="run a scene over a grid of overrides, one directory per point (resumable)")
    p.add_argument("scene")
    p.add_argument("-o", "--output", required=True, help="study directory")
    p.add_argument("--grid", action="append", required=True, metavar="KEY=V1,V2,...",
                   help="a scene field and its values (repeatable: Cartesian product)")
    p.add_argument("--set", action="append", metavar="KEY=VALUE", help="a fixed override for every point")
    p.add_argument("--workers", type=int, default=1, help="parallel runs (processes)")
    p.add_argument("--analyze", action="store_true", help="analyze each run when it finishes")
    p.add_argument("--overwrite", action="store_true", help="rerun every point from scratch")
    p.add_argument("--retry-failed", action="store_true", help="run the points that failed before again")
    p.add_argument("--index", type=int, default=None, metavar="I",
                   help="run point I only (0-based, see --list): one point per cluster array task")
    p.add_argument("--list", action="store_true", help="print the points, their index and status, and exit")
    p.add_argument("--quiet", action="store_true", help="no progress line per point")
    p.add_argument("--scheduler", default=None, metavar="ADDRESS",
                   help="run the points on a dask.distributed cluster (tcp://host:8786), or 'local' for a "
                        "LocalCluster of --workers processes (pip install 'activesusp[dask]')")
    p.add_argument("--scheduler-timeout", type=float, default=30.0, metavar="S",
                   help="seconds to wait for the dask scheduler (default 30)")
    p.set_defaults(func=cmd_sweep)
    c = subparsers.add_parser("collect", help="one table (CSV) of a study: parameters, status, rheology, stripes, Z")
    c.add_argument("directory", help="the study directory (holds sweep.json)")
    c.add_argument("-o", "--output", default=None, help="the CSV to write (default DIR/table.csv)")
    c.set_defaults(func=cmd_collect)


def cmd_sweep(args) -> int:
    import sys

    try:
        scene = Scene.load(args.scene, args.set or ())
        grid = parse_grid(args.grid)
        rows = list_points(scene, grid, args.output)
        if args.list:
            for r in rows:
                print(f"{r['index']:4d}  {r['name']:40s} {r['status']:12s} next: {r['next']}"
                      + (f" (~{r['cpu_s'] / 60:.3g} CPU min)" if r["cpu_s"] else "")
                      + (f" ({r['why']})" if r["next"] in ("refused",) or r["why"].startswith("busy") else ""))
            print(f"to run: ~{sum(r['cpu_s'] for r in rows) / 3600:.3g} CPU hours (runner.estimate, "
                  "the benchmark machine)")
            return 0
        if not args.quiet:
            todo = [r for r in rows if r["cpu_s"] and (args.index is None or r["index"] == args.index)]
            for r in todo:
                print(f"plan: {r['name']}: {r['next']}, ~{r['cpu_s'] / 60:.3g} CPU min", file=sys.stderr)
            if todo:
                print(f"plan: {len(todo)} point(s), ~{sum(r['cpu_s'] for r in todo) / 3600:.3g} CPU hours",
                      file=sys.stderr, flush=True)

        def progress(done, total, name, status):
            if not args.quiet:
                print(f"[{done}/{total}] {name}: {status}", file=sys.stderr, flush=True)

        with _dask_executor(args.scheduler, args.workers, args.scheduler_timeout) as ex:
            status = sweep(scene, grid, args.output, executor=ex, workers=args.workers, overwrite=args.overwrite,
                           analyze=args.analyze, retry_failed=args.retry_failed, index=args.index, progress=progress)
    except SceneError as e:
        print(f"activesusp: error: {e}", file=sys.stderr)
        return 2
    for name, st in status.items():
        did = {"skip": "skipped", "run": "ran", "rerun": "reran", "resume": "resumed"}[st["action"]]
        print(f"  {name:40s} {st['status']:10s} ({did})" + (f"  {st['error'][:80]}" if st["error"] else ""))
    failed = [n for n, st in status.items() if st["status"] != "completed"]
    for n in failed:
        why = status[n]["error"] or f"status {status[n]['status']}"
        print(f"activesusp: error: sweep point {n} {status[n]['status']}: {why.splitlines()[0]}", file=sys.stderr)
    if failed:
        print(f"activesusp: error: {len(failed)} of {len(status)} sweep points did not complete; "
              f"see {Path(args.output) / 'sweep.json'}", file=sys.stderr)
    return 3 if failed else 0


@contextlib.contextmanager
def _dask_executor(address, workers, timeout=30.0):
    """The executor of a dask.distributed client at ``address`` ('local': a LocalCluster of
    ``workers`` single-threaded processes), or None without an address."""
    if address is None:
        yield None
        return
    try:
        from distributed import Client, LocalCluster
    except ImportError:
        raise SceneError("--scheduler needs dask.distributed: pip install 'activesusp[dask]'") from None
    with contextlib.ExitStack() as stack:
        if address == "local":
            cluster = stack.enter_context(LocalCluster(n_workers=max(1, workers), threads_per_worker=1,
                                                       processes=True, dashboard_address=None))
            client = stack.enter_context(Client(cluster))
        else:
            try:
                client = stack.enter_context(Client(address, timeout=timeout))
            except (OSError, TimeoutError) as e:
                raise SceneError(f"--scheduler {address}: cannot reach the dask scheduler ({e})") from None
        yield client.get_executor()


def cmd_collect(args) -> int:
    import sys

    try:
        path = collect(args.directory, args.output)
    except SceneError as e:
        print(f"activesusp: error: {e}", file=sys.stderr)
        return 2
    print(path)
    return 0
