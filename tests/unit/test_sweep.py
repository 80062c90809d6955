"""Parameter sweeps: the grid, validation before any work, one directory per point."""

import json
from concurrent.futures import ThreadPoolExecutor

import pytest

from activesusp.cli import main
from activesusp.scene import demo_scene_text
from activesusp.scene import Scene, SceneError
from activesusp.sweep import parse_grid, points, sweep

SMALL = ["system.n=30", "system.phi=0.3", "run.strain=0.05", "output.trajectory_every=0.025", "output.snapshot=false"]


def _scene():
    return Scene.from_toml(demo_scene_text()).with_overrides(SMALL)


def test_grid_is_a_cartesian_product_of_toml_values():
    grid = parse_grid(["interactions.active_torque.torque=0,20", "flow.rate=1.0,-1.0"])
    assert grid == {"interactions.active_torque.torque": [0, 20], "flow.rate": [1.0, -1.0]}
    pts = points(_scene(), grid)
    assert [n for n, _ in pts] == ["torque=0_rate=1.0", "torque=0_rate=-1.0", "torque=20_rate=1.0", "torque=20_rate=-1.0"]
    assert pts[3][1].flow.params.rate(0, 0) == -1.0 and pts[3][1].interactions["active_torque"].torque(0, 0) == 20


def test_a_bad_point_fails_before_any_run(tmp_path):
    with pytest.raises(SceneError, match="sweep point .*phi=0.95 is not below random close packing"):
        sweep(_scene(), parse_grid(["system.phi=0.3,0.95"]), tmp_path / "s")
    assert not (tmp_path / "s").exists() or not any((tmp_path / "s").iterdir())


def test_sweep_runs_every_point_on_an_executor(tmp_path):
    with ThreadPoolExecutor(max_workers=2) as ex:
        status = sweep(_scene(), parse_grid(["interactions.active_torque.torque=0,20"]), tmp_path / "s",
                       executor=ex, analyze=True)
    assert {n: s["status"] for n, s in status.items()} == {"torque=0": "completed", "torque=20": "completed"}
    for name in status:
        summary = json.loads((tmp_path / "s" / name / "summary.json").read_text())
        assert summary["status"] == "completed" and "stripes" in summary and "rheology" in summary
    assert json.loads((tmp_path / "s" / "sweep.json").read_text())["points"]["torque=20"]["status"] == "completed"
    with pytest.raises(SceneError, match="already hold runs"):
        sweep(_scene(), parse_grid(["interactions.active_torque.torque=0,20"]), tmp_path / "s")


def test_cli_sweep(tmp_path, capsys):
    scene = tmp_path / "scene.toml"
    scene.write_text(_scene().to_toml())
    assert main(["sweep", str(scene), "-o", str(tmp_path / "s"), "--grid", "interactions.active_torque.torque=5,10"]) == 0
    assert "torque=10" in capsys.readouterr().out
    assert main(["sweep", str(scene), "-o", str(tmp_path / "t"), "--grid", "system.n"]) == 2
