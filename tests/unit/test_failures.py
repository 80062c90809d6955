"""Failure handling (issue 6, item 6): a run that cannot go on stops with SimulationError
(CLI exit code 3) and leaves a usable run directory.

Each failure is provoked through the runner (``run_scene``) or the CLI (``activesusp run``):

* NaN: a test-only interaction writes NaN into one particle's force from a given step;
* overlap beyond the hard bound ``run.max_overlap``: a very soft fixed ``kn`` in dense shear;
* solver failure: a test-only interaction writes an indefinite (non-PSD) pair block, and
  the solver monkeypatched to raise SolverError;
* step under ``run.dt_min``: ``run.dt_min`` above what ``run.max_displacement`` allows once
  frictional contacts slip.

For each: the message names the step, the particle(s), the likely cause and the parameter to
change; ``summary.json`` has status "failed" and the message; ``checkpoint.npz`` loads and
holds the last good state; the trajectory's last frame is readable and is that same state.

Step numbering: "step k" in a message is the step that starts from the state numbered k
(``State.step == k``) and would have produced state k + 1. The last good state is therefore
state k: the checkpoint's ``step`` equals ``err.step`` and is below the failing step's
result (k + 1), and it is later than the start (k > 0) in every case below.

Three of these first ran as strict xfails against gaps they found (a NaN force reported as
a solver failure, the failing step's stretch committed to the checkpoint, a non-PSD block
accepted while the pattern held); the fixes are in benchmarks/stability/results.md.
"""

from __future__ import annotations

import json
import re
from pathlib import Path

import attrs
import gsd.hoomd
import numpy as np
import pytest

from activesusp import cli
from activesusp import runner as runner_mod
from activesusp.interactions import Interaction
from activesusp.observe.checkpoint import load_checkpoint
from activesusp.plugins import interaction_registry
from activesusp.runner import run_scene
from activesusp.scene import Scene
from activesusp.simulation import SimulationError
from activesusp.solve import DirectSolver, SolverError

ROOT = Path(__file__).resolve().parents[2]
EXAMPLES = ROOT / "examples"

SPD_CHECK_WINDOW = 16  # the pivot-check period proposed for auto_solver (qdldl)
SMALL_OUT = {"log_every": 0.01, "trajectory_every": 0.01, "checkpoint_every": 0.01, "snapshot": False}
#: the same outputs as --set overrides (Scene.load) and as command-line arguments
SMALL_OUT_SETS = [f"output.{k}={str(v).lower()}" for k, v in SMALL_OUT.items()]


def cli_failure(example, out, sets):
    """``activesusp run examples/<example> --set ...`` (small outputs) must fail with exit
    code 3; returns the error of its summary.json."""
    args = [a for kv in [*sets, *SMALL_OUT_SETS] for a in ("--set", kv)]
    assert cli.main(["run", str(EXAMPLES / example), "-o", str(out), "--quiet", *args]) == 3
    return json.loads((out / "summary.json").read_text())["error"]


# ---------------------------------------------------------------------------- test plugins
@attrs.frozen
class InjectSpec:
    at_step: int = 5
    particle: int = 7


class NaNInjector(Interaction):
    """Test only: NaN in the x force of ``particle`` from step ``at_step`` on."""

    name = "nan_injector"
    Spec = InjectSpec
    rhs = True

    def forces(self, ctx, F, T):
        if ctx.step >= self.spec.at_step:
            F[self.spec.particle, 0] = np.nan


class IndefiniteBlock(Interaction):
    """Test only: a pair interaction whose first pair block is negative definite from step
    ``at_step`` on (a broken third-party resistance law)."""

    name = "indefinite_block"
    Spec = InjectSpec
    pair_resistance = True
    pairwise = True

    def cutoff(self, radius):
        return 2.0 * float(radius.max()) + 0.5

    def resistance(self, ctx, diag, blocks, F, T):
        if ctx.step >= self.spec.at_step and blocks is not None and blocks.shape[0]:
            blocks[0] -= 50.0 * np.eye(6)


@pytest.fixture
def test_plugins(monkeypatch):
    reg = interaction_registry()
    monkeypatch.setitem(reg._items, NaNInjector.name, NaNInjector)
    monkeypatch.setitem(reg._items, IndefiniteBlock.name, IndefiniteBlock)
    return reg


def scene_of(interactions, n=60, phi=0.5, strain=1.0, run=None, **system):
    return Scene.from_dict({
        "system": {"n": n, "phi": phi, "seed": 3, **system},
        "flow": {"kind": "simple_shear", "rate": 1.0},
        "interactions": interactions,
        "run": {"strain": strain, **(run or {})},
        "output": dict(SMALL_OUT),
    })


def run_until_failure(scene, out) -> SimulationError:
    with pytest.raises(SimulationError) as info:
        run_scene(scene, out, quiet=True)
    return info.value


# ---------------------------------------------------------------------------- checks
def check_run_directory(out: Path, err: SimulationError):
    """summary.json, checkpoint.npz and trajectory.gsd after a failure."""
    summary = json.loads((out / "summary.json").read_text())
    assert summary["status"] == "failed"
    assert summary["error"] == str(err)
    state, meta = load_checkpoint(out / "checkpoint.npz")
    assert meta["status"] == "failed"
    assert err.step is not None
    # the last good state: the one the failing step started from (see the module docstring)
    assert 0 < state.step == err.step < err.step + 1
    assert summary["steps"] == state.step
    for a in (state.pos, state.vel, state.omega, state.angle, state.box.h):
        assert np.all(np.isfinite(a))
    with gsd.hoomd.open(out / "trajectory.gsd") as traj:
        assert len(traj) >= 2
        last = traj[-1]
        assert last.configuration.step == state.step
        assert last.particles.N == state.n
        assert np.all(np.isfinite(last.particles.position))
        assert np.all(np.isfinite(last.log["particles/omega_z"]))
    return state


def check_message(err, particles=(), words=()):
    msg = str(err)
    assert f"step {err.step}" in msg
    for p in particles:
        assert str(p) in msg
    for w in words:
        assert w in msg, f"{w!r} not in message: {msg}"


# ---------------------------------------------------------------------------- NaN
def test_nan_force_stops_the_run(tmp_path, test_plugins):
    scene = scene_of({"stokes_drag": {}, "nan_injector": {"at_step": 6, "particle": 7},
                      "active_torque": {"torque": 20.0}}, run={"dt": 1e-3})
    out = tmp_path / "run"
    err = run_until_failure(scene, out)
    assert err.step == 6
    # names the step, the particle and where to look (the forces written this step)
    check_message(err, particles=[7], words=["non-finite", "forces"])
    assert re.search(r"particle\D{0,6}7\b", str(err)), str(err)
    check_run_directory(out, err)


def test_nan_force_names_the_interaction(tmp_path, test_plugins):
    scene = scene_of({"stokes_drag": {}, "nan_injector": {"at_step": 6, "particle": 7},
                      "active_torque": {"torque": 20.0}}, run={"dt": 1e-3})
    err = run_until_failure(scene, tmp_path / "run")
    assert err.kind == "nan"
    assert err.particles == (7,)
    check_message(err, words=["interactions.nan_injector", "run.max_displacement"])


def test_nan_force_through_the_cli(tmp_path, test_plugins, capsys):
    scene = scene_of({"stokes_drag": {}, "nan_injector": {"at_step": 4, "particle": 2}}, run={"dt": 1e-3})
    path = tmp_path / "nan.toml"
    path.write_text(scene.to_toml())
    out = tmp_path / "run"
    rc = cli.main(["run", str(path), "-o", str(out), "--quiet"])
    assert rc == cli.EXIT_FAILED == 3
    err_text = capsys.readouterr().err
    assert "the run failed" in err_text and "checkpoint.npz" in err_text
    assert re.search(r"particle\D{0,6}2\b", err_text), err_text
    summary = json.loads((out / "summary.json").read_text())
    assert summary["status"] == "failed" and "step 4" in summary["error"]
    assert load_checkpoint(out / "checkpoint.npz")[0].step == 4


# ---------------------------------------------------------------------------- overlap
def test_overlap_beyond_hard_bound_cli(tmp_path, capsys):
    out = tmp_path / "run"
    msg = cli_failure("excluded_volume_only.toml", out, [
        "system.n=80", "system.phi=0.7", "interactions.normal_contact.stiffness=fixed",
        "interactions.normal_contact.kn=0.5", "run.strain=2"])
    assert "overlap" in msg and "run.max_overlap=0.1" in msg
    assert "interactions.normal_contact.stiffness='auto'" in msg and "kn" in msg
    assert "run.max_displacement" in msg
    assert "the run failed" in capsys.readouterr().err
    # rebuild the error's fields from the message for the directory checks
    m = re.search(r"step (\d+) .*between particles (\d+) and (\d+)", msg)
    assert m, msg
    err = SimulationError(msg, step=int(m.group(1)), particles=(int(m.group(2)), int(m.group(3))))
    state = check_run_directory(out, err)
    # the checkpoint's state is within the bound (it is the last *good* state)
    from activesusp._kernels.cells import pair_geometry

    i, j = err.particles
    _, dist = pair_geometry(state.pos, state.box.h, state.box.hinv, np.array([i]), np.array([j]))
    assert -(dist[0] - state.radius[i] - state.radius[j]) / min(state.radius[i], state.radius[j]) <= 0.1


def _soft_contact_scene(n=80):
    return Scene.load(EXAMPLES / "contact_only.toml", [
        f"system.n={n}", "system.phi=0.7", "interactions.frictional_contact.stiffness=fixed",
        "interactions.frictional_contact.kn=0.5", "run.strain=2", *SMALL_OUT_SETS])


def test_overlap_beyond_hard_bound_runner(tmp_path):
    out = tmp_path / "run"
    err = run_until_failure(_soft_contact_scene(), out)
    assert err.kind == "overlap" and len(err.particles) == 2
    check_message(err, particles=err.particles, words=["run.max_overlap", "kn", "stiffness='auto'"])
    check_run_directory(out, err)


class _Recorder:
    """Keeps a copy of the plugin arrays of the state after every successful step."""

    def __init__(self):
        self.extra = None

    def start(self, sim):
        self.observe(sim)

    def observe(self, sim):
        self.step = sim.state.step
        self.extra = {k: np.array(v, copy=True) for k, v in sim.state.extra.items()}

    def finish(self, sim, status):
        pass


def _by_key(keys, stretch):
    return {int(k): tuple(s) for k, s in zip(keys, stretch) if np.any(s != 0)}


def test_overlap_failure_checkpoint_keeps_last_good_stretch(tmp_path, monkeypatch):
    rec = _Recorder()
    orig = runner_mod._observers
    monkeypatch.setattr(runner_mod, "_observers", lambda *a, **k: orig(*a, **k) + [rec])
    out = tmp_path / "run"
    err = run_until_failure(_soft_contact_scene(), out)
    state, _ = load_checkpoint(out / "checkpoint.npz")
    assert rec.step == state.step == err.step
    good = _by_key(rec.extra["frictional_contact.keys"], rec.extra["frictional_contact.stretch"])
    saved = _by_key(state.extra["frictional_contact.keys"], state.extra["frictional_contact.stretch"])
    assert saved == good


# ---------------------------------------------------------------------------- solver
def test_indefinite_block_on_first_factorization(tmp_path, test_plugins):
    scene = scene_of({"stokes_drag": {}, "indefinite_block": {"at_step": 0},
                      "active_torque": {"torque": 20.0}})
    with pytest.raises(SimulationError) as info:
        run_scene(scene, tmp_path / "run", quiet=True)
    err = info.value
    assert err.kind == "solver" and err.step == 0
    check_message(err, words=["not symmetric positive definite", "blocks"])
    summary = json.loads((tmp_path / "run" / "summary.json").read_text())
    assert summary["status"] == "failed" and summary["error"] == str(err)
    assert load_checkpoint(tmp_path / "run" / "checkpoint.npz")[0].step == 0


def test_indefinite_block_after_pattern_is_reused(tmp_path, test_plugins):
    scene = scene_of({"stokes_drag": {}, "indefinite_block": {"at_step": 3},
                      "active_torque": {"torque": 20.0}}, run={"dt": 1e-3})
    out = tmp_path / "run"
    err = run_until_failure(scene, out)
    # detected at the step it appears, or (a periodic pivot check) within SPD_CHECK_WINDOW steps
    assert err.kind == "solver" and 3 <= err.step < 3 + SPD_CHECK_WINDOW
    check_message(err, words=["not symmetric positive definite"])
    check_run_directory(out, err)


def test_solver_error_is_a_simulation_error(tmp_path, monkeypatch):
    calls = {"n": 0}
    orig = DirectSolver.solve

    def failing(self, system, rhs, x0=None):
        calls["n"] += 1
        if calls["n"] > 12:
            raise SolverError("qdldl: relative residual 1e-3 > check_tol 1e-08 (test): try another backend")
        return orig(self, system, rhs, x0)

    monkeypatch.setattr(DirectSolver, "solve", failing)
    scene = scene_of({"stokes_drag": {}, "lubrication": {}, "frictional_contact": {},
                      "active_torque": {"torque": 20.0}}, run={"dt": 1e-3, "integrator": "euler"})
    # one solve per step (no stress; Euler: the generic step, whose solver is patched here; the
    # compiled step's failed solve is tests/kernels/test_fused.py's)
    scene = attrs.evolve(scene, output=attrs.evolve(scene.output, stress=False))
    out = tmp_path / "run"
    err = run_until_failure(scene, out)
    assert err.kind == "solver" and isinstance(err.__cause__, SolverError)
    check_message(err, words=["resistance solve failed", "residual", "try another backend"])
    check_run_directory(out, err)


# ---------------------------------------------------------------------------- dt_min
def test_step_under_dt_min(tmp_path, capsys):
    out = tmp_path / "run"
    msg = cli_failure("contact_only.toml", out, [
        "system.n=80", "run.strain=1", "run.max_displacement=1e-3", "run.dt_min=1e-4",
        # Euler: the step is bounded by the start-of-step speeds only, so the run gets going
        # before the contacts speed up; the predictor-corrector would reject at step 0
        "run.integrator='euler'"])
    for w in ("run.dt_min=0.0001", "fastest particle", "run.max_displacement", "torque", "stiffness"):
        assert w in msg, msg
    m = re.search(r"step (\d+) .*fastest particle (\d+)", msg)
    assert m, msg
    check_run_directory(out, SimulationError(msg, step=int(m.group(1)), particles=(int(m.group(2)),)))


def test_step_under_dt_min_runner_fields(tmp_path):
    scene = Scene.load(EXAMPLES / "contact_only.toml", [
        "system.n=80", "run.strain=1", "run.max_displacement=1e-3", "run.dt_min=1e-4", "run.integrator='euler'",
        *SMALL_OUT_SETS])
    out = tmp_path / "run"
    err = run_until_failure(scene, out)
    assert err.kind == "dt_min" and len(err.particles) == 1
    check_message(err, particles=err.particles, words=["run.dt_min", "run.max_displacement"])
    check_run_directory(out, err)
