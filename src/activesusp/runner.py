"""Running a scene into a run directory.

A run directory holds::

    scene.toml        the resolved scene (every default filled in)
    trajectory.gsd    frames (HOOMD schema, 2D; readable by gsd, OVITO, freud)
    rheology.csv      one row per logged step
    checkpoint.npz    the full state; ``activesusp resume DIR`` continues from it exactly
    summary.json      run metadata (version, git commit, machine, N, phi, seed, the resolved
                      scene's parameters, cost); "status" is "running" until the run ends, then
                      "completed", "interrupted" or "failed" (with the diagnostic)
    snapshot.png      the final configuration coloured by Omega_z / Omega_0

Every check of the input happens before the directory is touched.
"""

from __future__ import annotations

import contextlib
import datetime as _dt
import json
import math
import os
import platform
import sys
import traceback
from pathlib import Path

from ._version import __version__
from .observe.common import json_safe
from .errors import RunDirectoryBusy, RunFailed, SceneError, SimulationError  # noqa: F401 (re-exported)
from .scene import Scene, load_final_state  # noqa: F401 (re-exported)

RUN_FILES = ("scene.toml", "trajectory.gsd", "rheology.csv", "checkpoint.npz", "summary.json", "snapshot.png")


def write_atomic(path: Path, text: str) -> None:
    from .observe.common import write_text_atomic

    write_text_atomic(path, text)


def holds_run(directory: Path) -> bool:
    return any((Path(directory) / f).exists() for f in RUN_FILES)


def prepare_directory(directory, overwrite: bool) -> Path:
    d = Path(directory)
    if d.exists() and not d.is_dir():
        raise SceneError(f"output '{d}' exists and is not a directory; choose another -o")
    parent = next((p for p in d.absolute().parents if p.exists()), None)
    if not d.exists() and parent is not None:
        if not parent.is_dir():
            raise SceneError(f"output '{d}': '{parent}' is a file, not a directory; choose another -o")
        if not os.access(parent, os.W_OK | os.X_OK):
            raise SceneError(f"output '{d}': cannot create it, '{parent}' is not writable; choose another -o")
    if d.is_dir() and not os.access(d, os.W_OK | os.X_OK):
        raise SceneError(f"output '{d}' is not writable; choose another -o")
    if d.exists() and holds_run(d):
        if not overwrite:
            raise SceneError(f"output directory '{d}' holds another run; choose another -o or pass --overwrite")
    return d


def run_directory_observers(sim, directory, log_every: float = 0.05, trajectory_every: float = 0.25,
                            checkpoint_every: float = 1.0, stress: bool = True, snapshot: bool = True,
                            append: bool = False, on_checkpoint=None) -> list:
    """The observers that write a run directory as ``activesusp run`` does, for a simulation
    composed in Python: ``rheology.csv`` every ``log_every`` (with the stress and the power
    balance when ``stress``), ``trajectory.gsd`` every ``trajectory_every``, ``checkpoint.npz``
    every ``checkpoint_every`` and at the end, ``snapshot.png`` at the end; an interval of 0
    writes no such file (the checkpoint is always written). ``append``: continue the files of
    an earlier segment. Give them to ``Simulation(..., observers=...)`` (or extend
    ``sim.observers``); the directory is then what ``activesusp analyze`` reads.

    Example
    -------
    >>> sim.observers += run_directory_observers(sim, "runs/ablation")  # doctest: +SKIP
    >>> sim.run(strain=20)  # doctest: +SKIP
    """
    from .observe import Checkpointer, GSDTrajectory, RheologyTable, SnapshotAtEnd

    d = Path(directory)
    d.mkdir(parents=True, exist_ok=True)
    obs = []
    if log_every > 0:
        table = RheologyTable(d / "rheology.csv", log_every, mode="a" if append else "w")
        if stress:
            table.add_source(lambda: stress_row(sim))
        obs.append(table)
    if trajectory_every > 0:
        obs.append(GSDTrajectory(d / "trajectory.gsd", trajectory_every, mode="a" if append else "w"))
    obs.append(Checkpointer(d / "checkpoint.npz", checkpoint_every, after_write=on_checkpoint))
    if snapshot:
        obs.append(SnapshotAtEnd(d / "snapshot.png"))
    return obs


def write_run_metadata(sim, directory, seed: int = 0, status: str | None = None) -> None:
    """The run directory's ``scene.toml`` (:meth:`Scene.of_simulation`) and ``summary.json``
    (what ``activesusp run`` writes: status, version, commit, machine, N, phi, the scene's
    parameters, cost) for a simulation composed in Python; call it after ``sim.run`` (status:
    the simulation's). Atomic writes. With :func:`run_directory_observers` the directory is
    what ``activesusp analyze`` (and ``plot``) read."""
    d = Path(directory)
    d.mkdir(parents=True, exist_ok=True)
    scene = Scene.of_simulation(sim, seed=seed)
    write_atomic(d / "scene.toml", scene.to_toml())
    out = summary_dict(sim, scene, status or getattr(sim, "status", None) or "completed")
    write_atomic(d / "summary.json", json.dumps(json_safe(out), indent=2))


def _observers(scene: Scene, d: Path, append: bool, sim, on_checkpoint=None):
    out = scene.output
    return run_directory_observers(sim, d, out.log_every, out.trajectory_every, out.checkpoint_every,
                                   stress=out.stress, snapshot=out.snapshot, append=append,
                                   on_checkpoint=on_checkpoint)


def stress_row(sim) -> dict:
    """The stress measures and the power balance of the simulation's current state: the
    columns ``rheology.csv`` gets beyond the clock when ``output.stress`` is on."""
    from .energy import KEYS, power_balance
    from .stress import measures, stress_contributions

    ctx, delta = sim.instantaneous()
    sig = stress_contributions(sim, ctx, delta)
    row = measures(sim, ctx, delta, sig)
    pb = power_balance(sim, ctx, delta, sig)
    row.update({f"power.{k}": pb[k] for k in KEYS})
    return row


_stress_row = stress_row  # the name it had


def git_commit() -> str | None:
    """The git commit of the activesusp source that runs (an editable install in a git
    checkout), with ``+dirty`` when it has uncommitted changes; None otherwise."""
    if not hasattr(git_commit, "_value"):
        import subprocess

        src = Path(__file__).resolve().parent
        value = None
        try:
            head = subprocess.run(["git", "rev-parse", "HEAD"], cwd=src, capture_output=True, text=True, timeout=5)
            if head.returncode == 0 and head.stdout.strip():
                value = head.stdout.strip()
                dirty = subprocess.run(["git", "status", "--porcelain", "--untracked-files=no", "."], cwd=src,
                                       capture_output=True, text=True, timeout=5)
                if dirty.returncode == 0 and dirty.stdout.strip():
                    value += "+dirty"
        except (OSError, subprocess.SubprocessError):
            value = None
        git_commit._value = value
    return git_commit._value


def _short(x: float) -> float:
    """A measured float written with 12 significant digits (0.4999999999999999 -> 0.5): the
    shortest decimal that carries its precision, not the round-off of its computation."""
    return float(f"{x:.12g}")


def scene_parameters(scene: Scene) -> dict:
    """The resolved scene's key parameters (summary.json ``scene``): system, flow and every
    interaction with all its parameters (defaults filled in), and the step control."""
    d = scene.to_dict()
    return {"system": d["system"], "flow": d["flow"], "interactions": d["interactions"],
            "run": {k: d["run"][k] for k in ("strain", "time", "integrator", "dt", "max_displacement", "solver")
                    if k in d["run"]}}


def summary_dict(sim, scene: Scene, status: str, error: str | None = None, started: str = "") -> dict:
    run_strain = getattr(sim, "last_run_strain", sim.state.strain)
    wall = float(sim.elapsed_wall_time)
    return {
        "status": status,
        "error": error,
        "activesusp_version": __version__,
        "git_commit": git_commit(),
        "machine": platform.platform(),
        "python": platform.python_version(),
        "started": started,
        "finished": None if status == "running" else _now(),
        "updated": _now(),
        "n": sim.state.n,
        "phi": _short(sim.state.area_fraction),
        "seed": scene.system.seed,
        "scene": scene_parameters(scene),
        "steps": int(sim.state.step),
        "steps_this_run": int(sim.steps_run),
        "strain": float(sim.state.strain),
        "time": float(sim.state.time),
        "wall_time": wall,
        "seconds_per_strain": float(sim.wall_time / run_strain) if run_strain > 0 else None,
        "steps_per_strain": float(sim.steps_run / run_strain) if run_strain > 0 else None,
        "solver": type(sim.solver).__name__,
        "step_engine": step_engine(sim),
    }


def step_engine(sim) -> dict:
    """Which step engine this process ran: the compiled one (:mod:`activesusp.fastpath`), with its
    steps and the steps it handed to the generic step by reason, or the generic step with the
    reason the compiled one does not take the scene (:func:`activesusp.fastpath.ineligible`)."""
    fp = getattr(sim, "fast_path", None)
    if fp is None:
        return {"compiled": False, "why_not": getattr(sim, "fast_path_skipped", None)}
    return {"compiled": True, "compiled_steps": int(fp.steps),
            "handed_over": {str(k): int(v) for k, v in sorted(fp.handed_over.items())}}


def _now() -> str:
    return _dt.datetime.now().isoformat(timespec="seconds")


# --- one writer per run directory ----------------------------------------------------------
LOCK_FILE = ".lock"


def _lock_info(fd) -> dict:
    os.lseek(fd, 0, os.SEEK_SET)
    raw = os.read(fd, 4096)
    try:
        return json.loads(raw.decode()) if raw.strip() else {}
    except ValueError:
        return {}


def is_being_written(directory: Path) -> bool:
    """Whether a live process holds the run directory's writer lock (:func:`writer_lock`)."""
    import fcntl

    p = Path(directory) / LOCK_FILE
    if not p.is_file():
        return False
    fd = os.open(p, os.O_RDONLY)
    try:
        fcntl.flock(fd, fcntl.LOCK_SH | fcntl.LOCK_NB)
    except BlockingIOError:
        return True
    finally:
        os.close(fd)  # releases a lock taken here
    return False


@contextlib.contextmanager
def writer_lock(directory: Path, command: str):
    """Hold an exclusive OS lock (``flock``) on ``DIR/.lock`` for the life of a run; the kernel
    releases it on any exit, kill -9 included. A second writer gets :class:`RunDirectoryBusy`
    naming the live process. Yields what the previous holder recorded (pid, command, started)
    if it never released cleanly (a killed run: the file still holds its record), else {}."""
    import fcntl

    directory.mkdir(parents=True, exist_ok=True)
    fd = os.open(directory / LOCK_FILE, os.O_RDWR | os.O_CREAT, 0o644)
    try:
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            info = _lock_info(fd)
            raise RunDirectoryBusy(
                f"run directory '{directory}' is being written by process {info.get('pid', '?')} "
                f"({info.get('command', 'another activesusp run')}, since {info.get('started', '?')}); wait for it "
                "to finish or stop it, or choose another directory; nothing was changed") from None
        stale = _lock_info(fd)
        os.ftruncate(fd, 0)
        os.lseek(fd, 0, os.SEEK_SET)
        os.write(fd, json.dumps({"pid": os.getpid(), "command": command, "started": _now()}).encode())
        os.fsync(fd)
        try:
            yield stale
        finally:
            os.ftruncate(fd, 0)  # a clean release leaves no record
    finally:
        os.close(fd)  # releases the lock


# --- moving an unfinished run: one archive --------------------------------------------------
#: what continues a run elsewhere (the snapshot is redrawn at the end)
PACK_FILES = ("scene.toml", "trajectory.gsd", "rheology.csv", "checkpoint.npz", "summary.json")


def pack_run(directory, archive) -> dict:
    """Pack a run directory into one ``.tar.xz`` archive, to continue it on another machine or
    in a later session (:func:`unpack_run`, then ``activesusp resume`` or the sweep's resume).

    Packs the files that continue the run (:data:`PACK_FILES`: the checkpoint, the trajectory and
    log it appends to, the scene and the summary); refuses a directory a live process writes (stop
    it first: SIGTERM checkpoints it) or one without a checkpoint. The archive appears whole or
    not at all (written beside, then renamed). Returns the run's summary."""
    import tarfile

    d, archive = Path(directory), Path(archive)
    if is_being_written(d):
        info = {}
        with contextlib.suppress(OSError):
            fd = os.open(d / LOCK_FILE, os.O_RDONLY)
            info = _lock_info(fd)
            os.close(fd)
        raise RunDirectoryBusy(f"'{d}' is being written by process {info.get('pid', '?')}: stop it first (SIGTERM "
                               "ends it after the current step with a checkpoint), then pack it; nothing was written")
    if not (d / "checkpoint.npz").is_file() or not (d / "scene.toml").is_file():
        raise SceneError(f"'{d}' holds no run to pack (it needs scene.toml and checkpoint.npz)")
    archive.parent.mkdir(parents=True, exist_ok=True)
    tmp = archive.with_name(archive.name + ".tmp")
    try:
        with tarfile.open(tmp, "w:xz") as tar:
            for f in ("summary.json",) + tuple(f for f in PACK_FILES if f != "summary.json"):
                if (d / f).is_file():  # the summary first: parked_summary reads it alone
                    tar.add(d / f, arcname=f)
        os.replace(tmp, archive)
    finally:
        with contextlib.suppress(FileNotFoundError):
            tmp.unlink()
    return _read_summary(d)


def parked_summary(archive) -> dict:
    """The summary of a run packed by :func:`pack_run`, read without unpacking the rest."""
    import tarfile

    with tarfile.open(archive, "r:*") as tar:
        m = tar.next()
        if m is None or m.name != "summary.json":
            return {}
        try:
            data = json.loads(tar.extractfile(m).read().decode())
        except ValueError:
            return {}
    return data if isinstance(data, dict) else {}


def unpack_run(archive, directory) -> dict:
    """Unpack an archive of :func:`pack_run` into ``directory`` (which must not hold a run), ready
    to resume; returns the run's summary. Only the run's own files are taken from the archive (no
    paths, no links); the directory appears with all of them or not at all."""
    import shutil
    import tarfile
    import tempfile

    archive, d = Path(archive), Path(directory)
    if d.exists() and holds_run(d):
        raise SceneError(f"'{d}' already holds a run: resume it, or remove it before unpacking '{archive}'")
    d.parent.mkdir(parents=True, exist_ok=True)
    tmp = Path(tempfile.mkdtemp(prefix=f".{d.name}.", dir=d.parent))
    try:
        with tarfile.open(archive, "r:*") as tar:
            members = tar.getmembers()
            bad = [m.name for m in members if m.name not in PACK_FILES or not m.isfile()]
            if bad:
                raise SceneError(f"'{archive}' is not a packed run: it holds {bad} (a packed run holds only "
                                 f"{', '.join(PACK_FILES)})")
            names = {m.name for m in members}
            if not {"scene.toml", "checkpoint.npz"} <= names:
                raise SceneError(f"'{archive}' is not a packed run: it lacks scene.toml or checkpoint.npz")
            tar.extractall(tmp, filter="data")
        if d.exists():  # an empty directory (or one with a stale lock): rename takes its place
            for f in d.iterdir():
                if f.name == LOCK_FILE and not is_being_written(d):
                    f.unlink(missing_ok=True)
        try:
            os.replace(tmp, d)
        except OSError:
            if holds_run(d):  # another process (a second driver, an array task) unpacked it meanwhile
                raise SceneError(f"'{d}' already holds a run: another process unpacked '{archive}' "
                                 f"into it meanwhile; resume that one") from None
            raise
    finally:
        if tmp.exists():
            shutil.rmtree(tmp, ignore_errors=True)
    return _read_summary(d)


# --- what a resume may change --------------------------------------------------------------
def _flatten(d, prefix=""):
    out = {}
    for k, v in d.items():
        key = f"{prefix}{k}"
        if isinstance(v, dict) and v:
            out.update(_flatten(v, key + "."))
        else:
            out[key] = v
    return out


def resume_changes(old: Scene, new: Scene) -> dict:
    """``{key: [old, new]}`` of every field a resume changes; SceneError (naming the key and
    what to do) for a change a resume cannot make. A resume may change the step control and
    outputs (``run.*``, ``output.*``), the parameters (numbers or protocols, evaluated on the
    run's own clock) of the flow and of the interactions the run already has. It may not change
    the particles (``system.*``: they come from the checkpoint), the flow's kind, or which
    interactions there are: those are a new run from this one's final state
    (``system.initial = DIR``)."""
    a, b = _flatten(old.to_dict()), _flatten(new.to_dict())
    changes = {k: [a.get(k), b.get(k)] for k in sorted(set(a) | set(b)) if a.get(k) != b.get(k)}
    fresh = "start a new run from this one's final state instead (system.initial = '<this directory>')"
    added = set(new.interactions) - set(old.interactions)
    removed = set(old.interactions) - set(new.interactions)
    if added or removed:
        which = ", ".join([f"adds interactions.{n}" for n in sorted(added)] + [f"removes interactions.{n}" for n in sorted(removed)])
        raise SceneError(f"resume --set: this {which}; a resume keeps the run's interactions: {fresh}")
    for k in changes:
        if k.startswith(("run.", "output.")) or (k.startswith(("interactions.", "flow.")) and k != "flow.kind"):
            continue
        if k == "flow.kind":
            raise SceneError(f"resume --set flow.kind: the run is in flow '{old.flow.kind}'; a resume cannot change "
                             f"the flow's kind: {fresh}")
        raise SceneError(f"resume --set {k}: the particles come from the checkpoint, so system.* cannot change on "
                         f"resume: {fresh}")
    return changes


def _read_summary(d: Path) -> dict:
    try:
        data = json.loads((d / "summary.json").read_text())
        return data if isinstance(data, dict) else {}
    except (OSError, ValueError):
        return {}


def run_scene(scene: Scene, directory, overwrite: bool = False, progress: bool | None = None,
              resume: bool = False, quiet: bool = False, command: str = "activesusp run"):
    """Run ``scene`` into ``directory``; returns the finished Simulation.

    Raises SceneError (bad input, nothing written; :class:`RunDirectoryBusy` when another
    process writes the directory) before any step, SimulationError (the run failed: the
    directory holds the last good checkpoint and frame and a summary with the diagnostic),
    KeyboardInterrupt / :class:`RunTerminated` (SIGINT / SIGTERM: the state at the stop is
    saved, status "interrupted"), or :class:`RunFailed` for any other error during the run
    (an unwritable or full disk, a plugin's exception), with the cause in summary.json. Every
    exit leaves summary.json with the truth: completed, interrupted or failed; while the run
    goes it is refreshed at every checkpoint (strain, steps, wall time), so a killed run shows
    how far it got.

    On ``resume`` the scene may differ from the directory's scene.toml only where
    :func:`resume_changes` allows; the changes are written into scene.toml and recorded with
    the run's segments in summary.json (``segments``: start and end strain, changes, status).
    """
    from .observe.checkpoint import load_checkpoint

    d = Path(directory)
    previous = _read_summary(d) if resume else {}
    changes = {}
    if resume:
        if not (d / "checkpoint.npz").is_file():
            raise SceneError(f"'{d}' holds no checkpoint.npz to resume from")
        if (d / "scene.toml").is_file():
            changes = resume_changes(Scene.load(d / "scene.toml"), scene)
    else:
        prepare_directory(d, overwrite)
    check_resources(scene, quiet)
    with contextlib.ExitStack() as held:
        # an existing directory is locked before the (possibly slow) build; a new one only after
        # it: nobody could write it before it existed
        stale = held.enter_context(writer_lock(d, command)) if d.is_dir() else None
        state = load_checkpoint(d / "checkpoint.npz")[0] if resume else None
        sim = scene.build_simulation(state=state)  # validates everything (state, plugins, solver) first
        why = getattr(sim, "fast_path_skipped", None)
        if not quiet and sim.fast_path is None and sim.neighbors is not None and why != "fast_path=False":
            print(f"activesusp: this scene runs on the generic step, not the compiled one ({why}): the same "
                  "trajectory to round-off, several times slower per step (docs/performance.md)",
                  file=sys.stderr, flush=True)
        if stale is None:
            stale = held.enter_context(writer_lock(d, command))
        return _run_locked(scene, d, sim, overwrite, resume, progress, quiet, previous, changes, stale)


def _run_locked(scene, d, sim, overwrite, resume, progress, quiet, previous, changes, stale):
    from .observe import ProgressBar
    from .simulation import RunTerminated

    if not resume:
        if overwrite:
            for f in RUN_FILES:
                if (d / f).exists():
                    (d / f).unlink()
        write_atomic(d / "scene.toml", scene.to_toml())
    elif changes:
        write_atomic(d / "scene.toml", scene.to_toml())
    segments = list(previous.get("segments", [])) if resume else []
    if resume and not segments and previous:  # a run from before segments were recorded
        segments.append({"from_strain": 0.0, "to_strain": previous.get("strain"), "status": previous.get("status"),
                         "changes": {}, "started": previous.get("started"), "finished": previous.get("finished")})
    if stale and segments and segments[-1].get("status") == "running":
        segments[-1]["status"] = f"killed (process {stale.get('pid')} ended without a final status)"
    started = _now()
    segment = {"from_strain": float(sim.state.strain), "to_strain": None, "status": "running",
               "changes": dict(changes), "started": started, "finished": None}
    segments.append(segment)

    def summary(status, error=None, **extra):
        segment.update(to_strain=float(sim.state.strain), status=status, finished=None if status == "running" else _now())
        out = summary_dict(sim, scene, status, error, started)
        out["segments"] = segments
        out.update(extra)
        write_atomic(d / "summary.json", json.dumps(json_safe(out), indent=2))

    sim.observers = _observers(scene, d, append=resume, sim=sim, on_checkpoint=lambda s: summary("running"))
    r = scene.run
    total = r.strain if r.strain is not None else r.time
    bar = ProgressBar(total - (sim.state.strain if r.strain is not None else sim.state.time),
                      enabled=(False if quiet else progress))
    try:
        summary("running")
        sim.run(strain=r.strain, time=r.time if r.strain is None else None, progress=bar)
    except SimulationError as err:
        bar.close()
        summary("failed", str(err))
        raise
    except (KeyboardInterrupt, RunTerminated) as err:
        bar.close()
        summary("interrupted", "SIGINT" if isinstance(err, KeyboardInterrupt) else "SIGTERM")
        raise
    except Exception as err:  # noqa: BLE001 -- every other exit must also leave the truth
        bar.close()
        cause = f"{type(err).__name__}: {err}"
        try:
            summary("failed", cause, traceback=traceback.format_exc())
        except Exception as e2:  # noqa: BLE001 -- e.g. the disk is full: say so on the way out
            cause += f" (and summary.json could not be updated: {type(e2).__name__}: {e2})"
        raise RunFailed(cause) from err
    bar.close()
    summary(sim.status)
    return sim


# --- resources -----------------------------------------------------------------------------
#: measured on the benchmark machine (docs/reliability.md, 2026-12-15; maxrss growth of building
#: the state and taking 3 steps at n = 1e5, less the interpreter and compiled kernels, ~300 MB):
#: bytes per particle, and CPU seconds per particle per unit strain (benchmarks/scaling: full
#: model 1.76 s/strain at n = 500, 10.7 at 3000; contact-only 1.88 at 3000), by the kind of scene
BASE_BYTES = 3e8
BYTES_PER_PARTICLE = {"pair_resistance": 6.0e3, "pairwise": 1.9e3, "one_body": 0.6e3}
#: CPU seconds per particle and unit strain at phi 0.5, T~_A = 20 on the benchmark machine
#: (benchmarks/scaling/results.md, 2026-12-15: the full model 6.67 s/strain at N = 3000 on the
#: compiled step; contact-only 1.21; drag and torque 0.02 at N = 3000)
SECONDS_PER_PARTICLE_STRAIN = {"pair_resistance": 2.2e-3, "pairwise": 4.0e-4, "one_body": 1e-5}
#: and its growth with N (s/strain ~ N^1.26 for the full model, N = 500 ... 30000)
COST_EXPONENT = {"pair_resistance": 1.26, "pairwise": 1.1, "one_body": 1.0}


def estimate(scene: Scene) -> dict:
    """Memory (bytes) and cost (CPU seconds per unit strain on the benchmark machine) of a scene,
    from n and the interactions it composes, before anything is built."""
    from .plugins import interaction_registry

    n, phi = scene.system.n, scene.system.phi
    if scene.system.initial:  # the state of a finished run: its N and phi from its summary
        summ = _read_summary(Path(scene.system.initial))
        n, phi = summ.get("n"), summ.get("phi", phi)
    if not n:
        return {"bytes": None, "seconds_per_strain": None}
    reg = interaction_registry()
    classes = [reg[k] for k in scene.interactions]
    kind = ("pair_resistance" if any(c.pair_resistance and c.name == "lubrication" for c in classes)
            else "pairwise" if any(c.pairwise for c in classes) else "one_body")
    spp = SECONDS_PER_PARTICLE_STRAIN[kind] * n * (n / 3000.0) ** (COST_EXPONENT[kind] - 1.0)
    if kind == "pair_resistance":
        # the measured dependence on the torque and the area fraction (results.md: the steps per
        # strain grow ~(1 + |T~_A|/40), the factorization's fill ~e^(12 (phi - 0.5)): x2.7 at
        # T~_A = 110, x12 at phi 0.7)
        spec = scene.interactions.get("active_torque")
        t = 20.0
        for field in ("torque", "torque_abs"):  # its value at the start (a protocol: its first)
            f = getattr(spec, field, None) if spec is not None else None
            if callable(f):
                t = abs(float(f(0.0, 0.0)))
                break
        spp *= (1.0 + t / 40.0) / 1.5 * math.exp(12.4 * (phi - 0.5))
    return {"bytes": BASE_BYTES + BYTES_PER_PARTICLE[kind] * n, "seconds_per_strain": spp, "kind": kind}


def available_memory() -> float | None:
    """Bytes of memory this process can still use (MemAvailable, or the cgroup limit), None if
    unknown."""
    avail = None
    try:
        for line in Path("/proc/meminfo").read_text().splitlines():
            if line.startswith("MemAvailable:"):
                avail = float(line.split()[1]) * 1024
    except OSError:
        pass
    for p in ("/sys/fs/cgroup/memory.max", "/sys/fs/cgroup/memory/memory.limit_in_bytes"):
        try:
            v = Path(p).read_text().strip()
            if v != "max" and float(v) < 1e17:
                avail = min(avail, float(v)) if avail is not None else float(v)
        except (OSError, ValueError):
            pass
    return avail


def check_resources(scene: Scene, quiet: bool = True) -> dict:
    """Print the estimate (unless quiet, and only for runs large enough to matter) and refuse,
    before the state is built, a run that cannot fit in this machine's memory."""
    est = estimate(scene)
    b = est["bytes"]
    if b is None:
        return est
    avail = available_memory()
    if avail is not None and b > avail:
        raise SceneError(
            f"system.n={scene.system.n}: this run needs about {b / 2**30:.1f} GiB of memory and this machine has "
            f"{avail / 2**30:.1f} GiB available; lower system.n (at most "
            f"~{int(max(avail - BASE_BYTES, 0) / BYTES_PER_PARTICLE[est['kind']]):,} for this scene)")
    if not quiet and scene.system.n >= 20_000:
        print(f"activesusp: estimate for n = {scene.system.n:,}: ~{b / 2**20:.0f} MiB of memory, "
              f"~{est['seconds_per_strain']:.3g} CPU s per unit strain ({est['kind']} scene, benchmark machine)",
              file=sys.stderr, flush=True)
    return est
