"""``[system] initial = "RUN_DIR"``: a new run starts from another run's final checkpoint.

The state is taken whole (positions, images, box, strain/time clock, step counter and the
plugin state in ``State.extra``: contact stretches, the adapted contact stiffness, the
neighbour list), so continuing a run A (strain s1) in a new directory B up to s1 + s2 gives
the same final state as one uninterrupted run to s1 + s2. The reference here is the
uninterrupted run itself: the claim is an identity of two computations, not a number.
"""

from __future__ import annotations

import json

import numpy as np
import pytest

from activesusp.runner import run_scene
from activesusp.scene import Scene, SceneError

S1, S2 = 0.25, 0.25
DT = 1.0 / 64.0  # divides S1 exactly in binary: A, B and the reference take identical steps


def _scene(strain: float, initial: str = "") -> Scene:
    text = f"""
[system]
n = 40
phi = 0.62
seed = 3
initial = "{initial}"
[flow]
kind = "simple_shear"
rate = 1.0
[interactions.stokes_drag]
[interactions.lubrication]
[interactions.frictional_contact]
mu = 1.0
target_overlap = 0.02  # the fixed dt below resolves springs this soft (the default target is 0.1%)
target_stretch = 0.02
[interactions.active_torque]
torque = 20.0
[run]
strain = {strain}
dt = {DT}
integrator = "pc"
[output]
log_every = 0.05
trajectory_every = 0
checkpoint_every = 0.1
snapshot = false
stress = false
"""
    return Scene.from_toml(text)


@pytest.fixture(scope="module")
def runs(tmp_path_factory):
    root = tmp_path_factory.mktemp("restart")
    a, b, c = root / "A", root / "B", root / "C"
    sim_a = run_scene(_scene(S1), a, quiet=True)
    state_a = {k: np.array(v, copy=True) for k, v in sim_a.state.extra.items()}
    sim_b = run_scene(_scene(S1 + S2, initial=str(a)), b, quiet=True)
    sim_c = run_scene(_scene(S1 + S2), c, quiet=True)
    return dict(a=a, b=b, c=c, sim_a=sim_a, sim_b=sim_b, sim_c=sim_c, extra_a=state_a)


def test_a_has_contact_histories_to_carry(runs):
    """The test means something only if A ends with live tangential stretches."""
    extra = runs["extra_a"]
    stretch = [v for k, v in extra.items() if k.startswith("frictional_contact.") and k != "frictional_contact.k"]
    assert stretch, f"no contact history in State.extra: {sorted(extra)}"
    assert any(np.any(np.abs(np.asarray(v, dtype=float)) > 0) for v in stretch if np.asarray(v).dtype.kind == "f")


def test_restart_equals_the_uninterrupted_run(runs):
    b, c = runs["sim_b"].state, runs["sim_c"].state
    assert b.step == c.step == round((S1 + S2) / DT)
    np.testing.assert_allclose(b.unwrapped(), c.unwrapped(), rtol=0, atol=1e-12)
    np.testing.assert_allclose(b.pos, c.pos, rtol=0, atol=1e-12)
    np.testing.assert_allclose(b.omega, c.omega, rtol=0, atol=1e-10)
    np.testing.assert_allclose(b.angle, c.angle, rtol=0, atol=1e-10)
    np.testing.assert_allclose(b.box.h, c.box.h, rtol=0, atol=1e-13)
    assert set(b.extra) == set(c.extra)
    for k in ("frictional_contact.k",):
        np.testing.assert_allclose(b.extra[k], c.extra[k], rtol=1e-13)


def test_restart_without_histories_differs(runs):
    """Control: dropping the contact stretches changes the continuation, so the equality
    above does test that they are carried."""
    from activesusp.observe.checkpoint import load_checkpoint

    state, _ = load_checkpoint(runs["a"] / "checkpoint.npz")
    for k in [k for k in state.extra if k.startswith("frictional_contact.") and k != "frictional_contact.k"]:
        del state.extra[k]
    sim = _scene(S1 + S2).build_simulation(state=state)
    sim.run(strain=S1 + S2)
    dev = np.max(np.abs(sim.state.unwrapped() - runs["sim_c"].state.unwrapped()))
    assert dev > 1e-8


def test_clock_continues_from_the_initial_run(runs):
    a, b = runs["sim_a"], runs["sim_b"]
    assert a.state.strain == pytest.approx(S1, abs=1e-12)
    assert b.steps_run == round(S2 / DT)
    assert b.state.strain == pytest.approx(S1 + S2, abs=1e-12)
    assert b.state.time == pytest.approx(S1 + S2, abs=1e-12)
    import csv

    rows = list(csv.DictReader(open(runs["b"] / "rheology.csv")))
    assert rows and float(rows[0]["strain"]) >= S1 - 1e-12
    summary = json.loads((runs["b"] / "summary.json").read_text())
    assert summary["status"] == "completed"
    assert summary["steps"] == round((S1 + S2) / DT) and summary["steps_this_run"] == round(S2 / DT)
    # the resolved scene of B records where it came from
    assert Scene.load(runs["b"] / "scene.toml").system.initial == str(runs["a"])


def test_initial_run_is_left_untouched(runs):
    from activesusp.observe.checkpoint import load_checkpoint

    state, _ = load_checkpoint(runs["a"] / "checkpoint.npz")
    assert state.strain == pytest.approx(S1, abs=1e-12)
    np.testing.assert_array_equal(state.pos, runs["sim_a"].state.pos)


def test_bad_initial_path_names_the_field(tmp_path):
    missing = tmp_path / "no_such_run"
    out = tmp_path / "B"
    with pytest.raises(SceneError, match=r"system\.initial"):
        run_scene(_scene(0.1, initial=str(missing)), out, quiet=True)
    assert not out.exists()  # checked before the run directory is touched
    empty = tmp_path / "empty"
    empty.mkdir()
    with pytest.raises(SceneError, match=r"system\.initial.*checkpoint\.npz"):
        run_scene(_scene(0.1, initial=str(empty)), out, quiet=True)
