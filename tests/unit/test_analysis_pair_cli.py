"""The pair experiment at T~_A = 0 passes like hard disks; the CLI analyses a real run
directory into summary.json and writes the figures."""

import json

import numpy as np
import pytest

from activesusp.analysis import pair_trajectory
from activesusp.analysis.commands import add_subcommands


def test_passive_pair_passes():
    p = pair_trajectory(0.0, offset=1.0, x0=5.0, lubrication=False)
    assert p.rel[0].tolist() == pytest.approx([-5.0, 1.0])
    assert p.rel[-1, 0] > 4.0  # A passed B
    assert p.final_offset >= p.initial_offset
    assert p.final_offset == pytest.approx(2.0, abs=0.05)  # leaves from the top of the contact circle
    assert p.min_distance == pytest.approx(2.0, abs=0.05)
    # affine until contact: straight line dy = offset while |r| > 2
    far = (np.hypot(*p.rel.T) > 2.05) & (p.rel[:, 0] < 0)
    assert np.allclose(p.rel[far, 1], 1.0, atol=1e-9)
    # symmetric: the midpoint follows the affine flow (equal and opposite forces)
    assert np.abs(p.mid).max() < 1e-8


def _main(argv):
    import argparse

    parser = argparse.ArgumentParser()
    add_subcommands(parser.add_subparsers(dest="command", required=True))
    args = parser.parse_args(argv)
    return args.func(args)


@pytest.fixture(scope="module")
def run_dir(tmp_path_factory):
    from activesusp.scene import demo_scene_text
    from activesusp.runner import run_scene
    from activesusp.scene import Scene

    d = tmp_path_factory.mktemp("run")
    scene = Scene.from_toml(demo_scene_text()).with_overrides(
        ["system.n=40", "system.phi=0.45", "run.strain=0.4", "output.trajectory_every=0.1",
         "interactions.frictional_contact={}"])
    run_scene(scene, d / "out", quiet=True)
    return d / "out"


def test_cli_analyze_writes_summary(run_dir, capsys):
    before = json.loads((run_dir / "summary.json").read_text())
    assert _main(["analyze", str(run_dir), "--json"]) == 0
    printed = json.loads(capsys.readouterr().out)
    summary = json.loads((run_dir / "summary.json").read_text())
    for k in ("striped", "count", "width", "width_err", "gap", "phi_in"):
        assert k in summary["stripes"]
    assert summary["stripes"] == printed["stripes"]
    assert summary["stripes"]["striped"] is False and summary["stripes"]["count"] == 0
    assert summary["Z"] >= 0 and summary["status"] == before["status"]  # merged, not replaced
    assert _main(["analyze", str(run_dir), "--start", "0"]) == 0
    assert "striped" in capsys.readouterr().out


@pytest.mark.parametrize("kind, name", [("snapshot", "snapshot.png"), ("profiles", "profiles.png"),
                                        ("rheology", "rheology.png"), ("movie", "movie.gif")])
def test_cli_plot(run_dir, kind, name):
    assert _main(["plot", kind, str(run_dir)]) == 0
    assert (run_dir / name).stat().st_size > 0


def test_cli_bad_directory(tmp_path, capsys):
    assert _main(["analyze", str(tmp_path / "nothing")]) == 2
    assert "no such run directory" in capsys.readouterr().err


#: analyzed runs of a fake study: (name, phi, T~_A, striped, width)
FAKE_RUNS = [("a", 0.4, 10.0, True, 8.0), ("b", 0.5, 20.0, True, 14.0), ("c", 0.5, 40.0, True, 25.0),
             ("d", 0.6, -20.0, False, None)]


def _fake_runs(root, scene_in_summary=False):
    """Run directories with a scene.toml and an analyzed summary.json (FAKE_RUNS); returns
    the study manifest's points."""
    import json as _json

    points = {}
    for name, phi, torque, striped, width in FAKE_RUNS:
        d = root / name
        d.mkdir()
        (d / "scene.toml").write_text(f"[interactions.active_torque]\ntorque = {torque}\n")
        st = {"striped": striped, "width": width, "width_err": 0.5 if width else None, "phi_in": 0.75 if width else None}
        summ = {"phi": phi, "stripes": st}
        if scene_in_summary:
            summ.update(status="completed", scene={"interactions": {"active_torque": {"torque": torque}}})
        (d / "summary.json").write_text(_json.dumps(summ))
        points[name] = {"status": "completed", "point": {"system.phi": phi}}
    return points


def test_plot_width_and_phase_over_a_sweep_directory(tmp_path, capsys):
    """`activesusp plot width|phase DIR` reads every analyzed run below DIR."""
    from activesusp.analysis.commands import collect_runs

    _fake_runs(tmp_path)
    rows = collect_runs(tmp_path)
    assert [r["run"] for r in rows] == ["a", "b", "c", "d"] and rows[3]["striped"] is False
    assert _main(["plot", "width", str(tmp_path)]) == 0
    assert _main(["plot", "phase", str(tmp_path)]) == 0
    for k in ("width", "phase"):
        assert (tmp_path / f"{k}.png").stat().st_size > 1000
    assert _main(["plot", "width", str(tmp_path / "a")]) == 2  # no analyzed runs below a run directory


def test_plot_width_and_phase_from_a_study_table(tmp_path):
    """`activesusp plot width|phase STUDY/table.csv` reads the collected table (activesusp
    collect) and gives the same rows as the run directories."""
    import json as _json

    from activesusp.analysis.commands import collect_runs
    from activesusp.sweep import collect

    points = _fake_runs(tmp_path, scene_in_summary=True)
    (tmp_path / "sweep.json").write_text(_json.dumps({"points": points}))
    table = collect(tmp_path)
    from_dirs = collect_runs(tmp_path)
    from_table = collect_runs(table)
    assert [(r["run"], r["phi"], r["torque"], r["striped"], r["width"]) for r in from_table] == [
        (r["run"], r["phi"], r["torque"], r["striped"], r["width"]) for r in from_dirs]
    assert _main(["plot", "width", str(table)]) == 0
    assert _main(["plot", "phase", str(table)]) == 0
    assert (tmp_path / "phase.png").stat().st_size > 1000
    bad = tmp_path / "other.csv"
    bad.write_text("x,y\n1,2\n")
    assert _main(["plot", "width", str(bad)]) == 2
