"""Parameter studies: the grid, validation before any work, one directory per point, resumable
(skip completed, resume interrupted or killed, retry failed on request, add points), one point
by index, the manifest after every point, and the collected table."""

import csv
import json
from concurrent.futures import ThreadPoolExecutor

import pytest

from activesusp.cli import main
from activesusp.scene import demo_scene_text
from activesusp.scene import Scene, SceneError
from activesusp.sweep import collect, list_points, parse_grid, plan_point, points, sweep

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
    # the same command again: every point is skipped, nothing is rewritten
    mtime = (tmp_path / "s" / "torque=0" / "trajectory.gsd").stat().st_mtime_ns
    again = sweep(_scene(), parse_grid(["interactions.active_torque.torque=0,20"]), tmp_path / "s")
    assert {n: s["action"] for n, s in again.items()} == {"torque=0": "skip", "torque=20": "skip"}
    assert (tmp_path / "s" / "torque=0" / "trajectory.gsd").stat().st_mtime_ns == mtime


def test_a_study_grows_resumes_and_retries_failed_points_only_on_request(tmp_path):
    d = tmp_path / "s"
    grid2 = parse_grid(["interactions.active_torque.torque=0,20"])
    first = sweep(_scene(), grid2, d)
    assert {n: s["action"] for n, s in first.items()} == {"torque=0": "run", "torque=20": "run"}
    # a larger grid: the new point runs, the others are skipped
    grid3 = parse_grid(["interactions.active_torque.torque=0,20,-20"])
    seen = []
    grown = sweep(_scene(), grid3, d, progress=lambda done, total, name, st: seen.append(
        (done, total, name, json.loads((d / "sweep.json").read_text())["points"][name]["status"])))
    assert {n: s["action"] for n, s in grown.items()} == {"torque=0": "skip", "torque=20": "skip", "torque=-20": "run"}
    assert seen == [(3, 3, "torque=-20", "completed")]  # the manifest holds the point when it is reported
    # a longer target resumes the completed points from their checkpoints (one more segment)
    longer = _scene().with_overrides(["run.strain=0.08"])
    resumed = sweep(longer, grid2, d)
    assert {n: s["action"] for n, s in resumed.items()} == {"torque=0": "resume", "torque=20": "resume"}
    summ = json.loads((d / "torque=20" / "summary.json").read_text())
    assert summ["strain"] == pytest.approx(0.08) and len(summ["segments"]) == 2
    # a killed point (summary left "running", a checkpoint on disk) is resumed
    summ["status"] = "running"
    (d / "torque=0" / "summary.json").write_text(json.dumps(summ))
    assert plan_point(d / "torque=0", longer)[0] == "resume"
    # a point that fails is recorded, the others go on; it is rerun only with retry_failed
    bad = parse_grid(["run.dt_min=1e-8,0.049"])
    failing = _scene().with_overrides(["run.dt_max=0.05", "run.max_displacement=1e-4"])
    out = sweep(failing, bad, tmp_path / "f")
    assert out["dt_min=1e-08"]["status"] == "completed" and out["dt_min=0.049"]["status"] == "failed"
    assert "dt_min" in out["dt_min=0.049"]["error"]
    again = sweep(failing, bad, tmp_path / "f")
    assert again["dt_min=0.049"]["action"] == "skip" and again["dt_min=1e-08"]["action"] == "skip"
    retried = sweep(failing, bad, tmp_path / "f", retry_failed=True)
    assert retried["dt_min=0.049"]["action"] == "rerun" and retried["dt_min=1e-08"]["action"] == "skip"


def test_one_point_by_index_and_the_list(tmp_path):
    d = tmp_path / "s"
    grid = parse_grid(["interactions.active_torque.torque=0,20,40"])
    assert [r["status"] for r in list_points(_scene(), grid, d)] == ["new", "new", "new"]
    out = sweep(_scene(), grid, d, index=1)
    assert list(out) == ["torque=20"] and out["torque=20"]["status"] == "completed"
    rows = list_points(_scene(), grid, d)
    assert [(r["index"], r["name"], r["status"], r["next"]) for r in rows] == [
        (0, "torque=0", "new", "run"), (1, "torque=20", "completed", "skip"), (2, "torque=40", "new", "run")]
    sweep(_scene(), grid, d, index=0)
    manifest = json.loads((d / "sweep.json").read_text())
    assert set(manifest["points"]) == {"torque=0", "torque=20"}  # each invocation merges its point
    with pytest.raises(SceneError, match="--index 3: the study has points 0 .. 2"):
        sweep(_scene(), grid, d, index=3)


def test_a_list_of_indices_runs_exactly_those_points(tmp_path):
    d = tmp_path / "s"
    grid = parse_grid(["interactions.active_torque.torque=0,20,40"])
    out = sweep(_scene(), grid, d, index=[2, 0])
    assert list(out) == ["torque=0", "torque=40"]
    assert [r["next"] for r in list_points(_scene(), grid, d)] == ["skip", "run", "skip"]
    with pytest.raises(SceneError, match="--index -1"):
        sweep(_scene(), grid, d, index=[0, -1])


def test_collect_writes_one_row_per_point(tmp_path):
    d = tmp_path / "s"
    sweep(_scene(), parse_grid(["interactions.active_torque.torque=0,20", "system.phi=0.3,0.35"]), d, analyze=True)
    path = collect(d)
    with open(path) as f:
        rows = list(csv.DictReader(f))
    assert len(rows) == 4
    cols = rows[0].keys()
    for c in ("point", "interactions.active_torque.torque", "system.phi", "status", "n", "steps_per_strain",
              "seconds_per_strain", "eta", "eta_err", "eta_rot", "Z", "Z_err", "stripes_striped", "stripes_width"):
        assert c in cols, c
    r = next(r for r in rows if r["point"] == "torque=20_phi=0.35")
    assert r["status"] == "completed" and float(r["system.phi"]) == 0.35 and float(r["phi"]) == 0.35
    assert float(r["eta"]) > 0 and float(r["eta_err"]) >= 0
    with pytest.raises(SceneError, match="no sweep.json"):
        collect(tmp_path)


def test_cli_sweep(tmp_path, capsys):
    scene = tmp_path / "scene.toml"
    scene.write_text(_scene().to_toml())
    assert main(["sweep", str(scene), "-o", str(tmp_path / "s"), "--grid", "interactions.active_torque.torque=5,10"]) == 0
    assert "torque=10" in capsys.readouterr().out
    assert main(["sweep", str(scene), "-o", str(tmp_path / "t"), "--grid", "system.n"]) == 2


def test_cli_list_index_collect(tmp_path, capsys):
    scene = tmp_path / "scene.toml"
    scene.write_text(_scene().to_toml())
    base = ["sweep", str(scene), "-o", str(tmp_path / "s"), "--grid", "interactions.active_torque.torque=5,10"]
    assert main(base + ["--list"]) == 0
    out = capsys.readouterr().out
    assert "   0  torque=5" in out and "   1  torque=10" in out and "new" in out
    assert main(base + ["--index", "1"]) == 0
    cap = capsys.readouterr()
    assert "torque=10" in cap.out and "(ran)" in cap.out and "[1/1] torque=10: completed" in cap.err
    assert main(base) == 0
    out = capsys.readouterr().out
    assert "torque=10" in out and "(skipped)" in out and "(ran)" in out
    assert main(base + ["--index", "2"]) == 2
    assert main(["collect", str(tmp_path / "s")]) == 0
    assert (tmp_path / "s" / "table.csv").is_file()
    assert main(["collect", str(tmp_path)]) == 2


def test_a_study_on_a_dask_local_cluster(tmp_path, capsys):
    """The points run on a dask.distributed LocalCluster of 2 worker processes (the CLI's
    --scheduler local); the manifest and resuming work as with a process pool."""
    pytest.importorskip("distributed")
    scene = tmp_path / "scene.toml"
    scene.write_text(_scene().to_toml())
    base = ["sweep", str(scene), "-o", str(tmp_path / "s"), "--grid", "interactions.active_torque.torque=0,20",
            "--scheduler", "local", "--workers", "2", "--quiet"]
    assert main(base) == 0
    out = capsys.readouterr().out
    assert out.count("(ran)") == 2
    manifest = json.loads((tmp_path / "s" / "sweep.json").read_text())
    assert {n: p["status"] for n, p in manifest["points"].items()} == {"torque=0": "completed", "torque=20": "completed"}
    assert main(base) == 0
    assert capsys.readouterr().out.count("(skipped)") == 2


def test_scheduler_without_a_reachable_cluster_is_a_clear_error(tmp_path, capsys):
    pytest.importorskip("distributed")
    scene = tmp_path / "scene.toml"
    scene.write_text(_scene().to_toml())
    code = main(["sweep", str(scene), "-o", str(tmp_path / "s"), "--grid", "interactions.active_torque.torque=0",
                 "--scheduler", "tcp://127.0.0.1:9", "--scheduler-timeout", "2"])
    assert code == 2 and "cannot reach the dask scheduler" in capsys.readouterr().err


def test_a_point_another_process_writes_is_left_alone(tmp_path):
    """A point whose directory is locked by a live writer (another array task) is skipped as
    busy, and --list says so."""
    from activesusp.runner import writer_lock

    d = tmp_path / "s"
    grid = parse_grid(["interactions.active_torque.torque=0,20"])
    sweep(_scene(), grid, d, index=0)
    with writer_lock(d / "torque=0", "a test holding the lock"):
        assert plan_point(d / "torque=0", _scene())[0] == "skip"
        rows = list_points(_scene(), grid, d)
        assert rows[0]["next"] == "skip" and rows[0]["why"].startswith("busy")
        out = sweep(_scene(), grid, d)
        assert out["torque=0"]["action"] == "skip" and out["torque=20"]["action"] == "run"
    assert plan_point(d / "torque=0", _scene())[0] == "skip"  # completed, and free again


def test_the_plan_of_a_point_that_starts_from_a_finished_run(tmp_path):
    """system.initial keeps the source's clock: the cost is the estimate's s/strain (for the
    source's N and phi) times the strain from the source's end to the target."""
    from activesusp.runner import estimate

    src = tmp_path / "src"
    sweep(_scene(), parse_grid(["interactions.active_torque.torque=20"]), src)
    source = src / "torque=20"
    s0 = json.loads((source / "summary.json").read_text())["strain"]
    scene = _scene().with_overrides([f"system.initial={source}", f"run.strain={s0 + 0.5}"])
    (row,) = list_points(scene, parse_grid(["interactions.active_torque.torque=10"]), tmp_path / "p")
    sps = estimate(scene.with_overrides(["interactions.active_torque.torque=10"]))["seconds_per_strain"]
    assert sps > 0
    assert row["next"] == "run" and row["cpu_s"] == pytest.approx(sps * 0.5)
