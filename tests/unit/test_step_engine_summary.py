"""summary.json says which step engine ran (the compiled one, with its hand-overs, or the generic
one and why), and a run the compiled step does not take says so before it starts."""

from __future__ import annotations

import json

from activesusp.runner import run_scene
from activesusp.scene import Scene


def _scene(torque) -> Scene:
    return Scene.from_dict({
        "system": {"n": 60, "phi": 0.5, "seed": 2}, "flow": {"kind": "simple_shear", "rate": 1.0},
        "interactions": {"stokes_drag": {}, "lubrication": {}, "frictional_contact": {"mu": 1.0},
                         "active_torque": {"torque": torque}},
        "run": {"strain": 0.1}})


def test_a_compiled_run_counts_its_steps_and_every_hand_over(tmp_path, capsys):
    run_scene(_scene(20.0), tmp_path / "a", quiet=False)
    s = json.loads((tmp_path / "a" / "summary.json").read_text())
    eng = s["step_engine"]
    assert eng["compiled"] is True
    # every step of the run is either compiled or one handed to the generic step
    assert eng["compiled_steps"] + sum(eng["handed_over"].values()) == s["steps_this_run"]
    assert eng["compiled_steps"] > 0.9 * s["steps_this_run"]
    assert "generic step" not in capsys.readouterr().err


def test_a_scene_the_compiled_step_cannot_take_names_why_in_the_summary_and_before_it_runs(tmp_path, capsys):
    protocol = {"of": "strain", "kind": "ramp", "at": [0, 0.05], "values": [20, 10]}
    run_scene(_scene(protocol), tmp_path / "b", quiet=False)
    eng = json.loads((tmp_path / "b" / "summary.json").read_text())["step_engine"]
    assert eng["compiled"] is False and "ramp protocol" in eng["why_not"]
    err = capsys.readouterr().err
    assert "runs on the generic step" in err and eng["why_not"] in err
