"""Scenes: TOML -> objects -> TOML round trip, overrides, and strict errors naming the field."""

import pytest

from activesusp.scene import demo_scene_text
from activesusp.protocol import Protocol
from activesusp.scene import Scene, SceneError, parse_override


def test_round_trip_is_exact():
    scene = Scene.from_toml(demo_scene_text())
    text = scene.to_toml()
    again = Scene.from_toml(text)
    assert again == scene
    assert again.to_toml() == text


def test_resolved_scene_fills_every_default():
    d = Scene.from_toml(demo_scene_text()).to_dict()
    assert d["run"]["max_displacement"] == 1e-2 and d["run"]["integrator"] == "pc"
    assert d["output"]["checkpoint_every"] == 1.0  # the demo sets it; stress defaults to on
    assert d["output"]["stress"] is True
    assert list(d["interactions"]) == ["stokes_drag", "lubrication", "frictional_contact", "active_torque"]


def test_protocol_round_trip():
    text = demo_scene_text().replace("torque = 20.0", 'torque = {of = "strain", kind = "steps", at = [0, 40], values = [140, 25.12]}')
    scene = Scene.from_toml(text)
    p = scene.interactions["active_torque"].torque
    assert isinstance(p, Protocol) and p(39.9, 0) == 140 and p(40.0, 0) == 25.12
    assert Scene.from_toml(scene.to_toml()) == scene


def test_overrides_by_dotted_path():
    scene = Scene.from_toml(demo_scene_text()).with_overrides(["interactions.active_torque.torque=40", "run.strain=5", "flow.rate=-1"])
    assert scene.interactions["active_torque"].torque(0, 0) == 40.0
    assert scene.run.strain == 5.0
    assert scene.flow.params.rate(0, 0) == -1.0
    assert parse_override("flow.kind=quiescent") == (["flow", "kind"], "quiescent")


@pytest.mark.parametrize(
    "override, match",
    [
        ("interactions.nonexistent={}", r"interactions.nonexistent: unknown interaction 'nonexistent'"),
        ("interactions.active_torque.torqe=3", r"unknown key interactions.active_torque.torqe; allowed keys: torque, torque_abs"),
        ("system.n='many'", r"system.n must be an integer"),
        ("system.n=-4", r"system\.n=-4 must be a positive integer"),
        ("system.radii=[1.0, -1.0]", r"system\.radii=\[1.0, -1.0\] must be positive"),
        ("run.strain=-1", r"run\.strain=-1.0 must be a positive number"),
        ("run.integrator='rk9'", r"run\.integrator='rk9' must be one of 'euler', 'pc'"),
        ("flow.kind='vortex'", r"flow.kind: unknown flow 'vortex'"),
        ("output.log_every=-1", r"output\.log_every=-1.0 must be a non-negative"),
        ("run.solver='magic'", r"run\.solver='magic' must be one of"),
        ("interactions.active_torque.torque=true", r"interactions.active_torque.torque must be a number or a protocol table"),
        ("interactions.frictional_contact.tangential_springs='implict'",
         r"interactions\.frictional_contact\.tangential_springs='implict' must be one of 'explicit', 'implicit'"),
    ],
)
def test_bad_input_names_the_field(override, match):
    with pytest.raises(SceneError, match=match):
        Scene.from_toml(demo_scene_text()).with_overrides([override])


def test_unknown_table():
    with pytest.raises(SceneError, match=r"unknown table \[sytem\]"):
        Scene.from_toml("[sytem]\nn = 3\n")


def test_invalid_toml():
    with pytest.raises(SceneError, match="not valid TOML"):
        Scene.from_toml("[system\nn=")


def test_implicit_tangential_springs_need_pair_resistance():
    """The implicit springs are a dashpot in the pair blocks: a contact-only scene is refused
    when the simulation is built (before any step), naming the field and the fixes."""
    sc = Scene.from_dict({"system": {"n": 40, "phi": 0.5}, "flow": {"kind": "simple_shear", "rate": 1.0},
                          "interactions": {"stokes_drag": {}, "frictional_contact": {"mu": 1.0, "tangential_springs": "implicit"}},
                          "run": {"strain": 0.1}})
    with pytest.raises(SceneError, match=r"tangential_springs='implicit' needs pair resistance.*lubrication"):
        sc.build_simulation()
