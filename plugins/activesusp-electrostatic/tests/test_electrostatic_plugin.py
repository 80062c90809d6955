"""Registration through the entry point, the spec's validators, and the Interaction methods."""

from __future__ import annotations

import importlib.metadata as md

import attrs
import numpy as np
import pytest

from activesusp.interactions import Interaction
from activesusp_electrostatic import Electrostatic, ElectrostaticSpec
from activesusp_electrostatic import reference as R

_installed = any(ep.name == "electrostatic" for ep in md.entry_points(group="activesusp"))
needs_entry_point = pytest.mark.skipif(
    not _installed,
    reason="the 'electrostatic' entry point of group 'activesusp' is not installed: "
    "pip install -e plugins/activesusp-electrostatic",
)


@needs_entry_point
def test_loads_through_entry_point():
    from activesusp import plugins

    pm = plugins.make_plugin_manager()
    assert "electrostatic" in [name for name, _ in pm.list_name_plugin()]
    assert plugins.interaction_registry()["electrostatic"] is Electrostatic


@needs_entry_point
def test_scene_table_structures_the_spec():
    scene = pytest.importorskip("activesusp.scene")
    s = scene.Scene.from_dict({
        "flow": {"kind": "quiescent"},
        "interactions": {"stokes_drag": {}, "electrostatic": {"amplitude": 2, "debye_length": 0.05}},
        "run": {"time": 1.0},
    })
    assert s.interactions["electrostatic"] == ElectrostaticSpec(2.0, 0.05, 5.0)


def test_spec_fields_and_validators():
    assert [f.name for f in attrs.fields(ElectrostaticSpec)] == ["amplitude", "debye_length", "cutoff_lengths"]
    spec = ElectrostaticSpec(amplitude=1, debye_length=0.02)
    assert spec.cutoff_lengths == 5.0 and spec.cutoff_gap == pytest.approx(0.1)
    with pytest.raises(attrs.exceptions.FrozenInstanceError):
        spec.amplitude = 2.0
    ElectrostaticSpec(amplitude=0.0, debye_length=0.1)  # F_R = 0 is allowed (switched off)
    for bad in [dict(amplitude=-1.0, debye_length=0.1), dict(amplitude=1.0, debye_length=0.0),
                dict(amplitude=1.0, debye_length=0.1, cutoff_lengths=0.0),
                dict(amplitude=float("nan"), debye_length=0.1), dict(amplitude=1.0, debye_length=float("inf"))]:
        with pytest.raises(ValueError):
            ElectrostaticSpec(**bad)


def test_interaction_methods():
    assert issubclass(Electrostatic, Interaction)
    assert Electrostatic.name == "electrostatic" and Electrostatic.pairwise and Electrostatic.rhs
    assert not (Electrostatic.pair_resistance or Electrostatic.one_body_resistance or Electrostatic.stateful)
    es = Electrostatic(amplitude=1.5, debye_length=0.04, cutoff_lengths=4.0)
    radius = np.array([1.0, 1.4, 1.0])
    assert es.cutoff(radius) == pytest.approx(2.8 + 0.16)

    class Ctx:  # the StepContext fields the interaction reads
        pi = np.array([0, 0, 1], dtype=np.int64)
        pj = np.array([1, 2, 2], dtype=np.int64)
        rij = np.array([[2.45, 0.0], [0.0, 2.05], [-2.45, 2.05]])

    ctx = Ctx()
    ctx.radius = radius
    ctx.dist = np.hypot(*ctx.rij.T)  # gaps 0.05, 0.05 and 0.795 (beyond the cutoff 0.16)
    F, T = np.zeros((3, 2)), np.zeros(3)
    es.forces(ctx, F, T)
    args = (ctx.pi, ctx.pj, ctx.rij, ctx.dist, radius, 1.5, 0.04, 0.16)
    Fr = np.zeros((3, 2))
    R.electrostatic_forces(*args, Fr)
    np.testing.assert_allclose(F, Fr, rtol=1e-13)
    assert np.all(T == 0.0)
    fp = es.pair_forces(ctx, np.zeros(9))
    np.testing.assert_allclose(fp, R.electrostatic_pair_forces(*args), rtol=1e-13)
    assert fp[0, 0] < 0 and fp[1, 1] < 0 and np.all(fp[2] == 0)
    log = es.log(ctx)
    assert log["pairs"] == 2
    assert log["energy"] == pytest.approx(R.electrostatic_energy(ctx.pi, ctx.pj, ctx.dist, radius, 1.5, 0.04, 0.16)[0])
    assert es.potential_energy(ctx) == log["energy"] > 0


def test_scene_uses_the_plugin_by_name(tmp_path):
    """After `pip install ./plugins/activesusp-electrostatic`, a scene names it and runs."""
    from pathlib import Path

    import pytest as _pytest

    from activesusp.plugins import interaction_registry
    from activesusp.scene import Scene

    if "electrostatic" not in interaction_registry():
        _pytest.skip("entry point not installed: pip install ./plugins/activesusp-electrostatic")
    example = Path(__file__).resolve().parents[1] / "examples" / "electrostatic.toml"
    scene = Scene.load(example, ["system.n=60", "run.strain=0.02"])
    assert list(scene.interactions)[3] == "electrostatic"
    sim = scene.build_simulation()
    sim.run(strain=0.02)
    row = sim.interactions[3].log(sim.context())
    assert row["pairs"] >= 0 and row["energy"] >= 0


def test_check_interaction():
    """The properties every interaction must have (activesusp.testing.check_interaction): forces
    equal to the scatter of the pair forces, frame indifference, the declared cutoff, an energy
    consistent with the forces."""
    from activesusp.testing import check_interaction

    from activesusp_electrostatic import Electrostatic

    check_interaction(Electrostatic(amplitude=5.0, debye_length=0.1), max_examples=8)
