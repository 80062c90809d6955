"""Issue 12, "Messages instead of tracebacks": bad input to analyze, plot, pair and sweep is
a one-line ``activesusp: error: ...`` naming the argument or file and the fix, exit code 2
(nothing written); what can be worked around (a corrupt summary.json, a cut last CSV row, a
cell that is not a number) is a warning; a failing sweep point is reported and the others go on."""

import json
import shutil

import pytest

from activesusp.cli import main
from activesusp.scene import demo_scene_text

SMALL = ["--set", "system.n=60", "--set", "run.strain=0.3", "--set", "output.trajectory_every=0.1"]


@pytest.fixture(scope="module")
def run_dir(tmp_path_factory):
    d = tmp_path_factory.mktemp("msg") / "run"
    assert main(["demo", "-o", str(d), "--quiet", *SMALL]) == 0
    assert (d / "rheology.csv").is_file() and (d / "trajectory.gsd").is_file()
    return d


@pytest.fixture
def copy(run_dir, tmp_path):
    """A fresh copy of the module's run directory, to break."""
    def make(name="run"):
        return shutil.copytree(run_dir, tmp_path / name)
    return make


def _cli(capsys, *argv):
    code = main([str(a) for a in argv])
    out, err = capsys.readouterr()
    assert "Traceback" not in err
    return code, out, err


def _error(capsys, *argv) -> str:
    """Run the CLI, expect exit 2 and exactly one ``activesusp: error:`` line; return it."""
    code, _, err = _cli(capsys, *argv)
    lines = [ln for ln in err.splitlines() if ln.startswith("activesusp: error:")]
    assert code == 2, err
    assert len(lines) == 1, err
    return lines[0]


# 1 ---------------------------------------------------------------------------------------
def test_empty_rheology_csv(copy, capsys):
    d = copy()
    (d / "rheology.csv").write_text("")
    summary = (d / "summary.json").read_text()
    msg = _error(capsys, "analyze", d)
    assert "rheology.csv is empty (0 bytes)" in msg and "rerun" in msg
    assert (d / "summary.json").read_text() == summary  # nothing written


def test_header_only_rheology_csv(copy, capsys):
    d = copy()
    p = d / "rheology.csv"
    p.write_text(p.read_text().splitlines()[0] + "\n")
    msg = _error(capsys, "analyze", d)
    assert f"{p} holds a header but no data row" in msg and "remove rheology.csv" in msg
    assert f"{d}: {d}" not in msg  # the path once


# 2 ---------------------------------------------------------------------------------------
def test_corrupt_summary_json_is_a_warning(copy, capsys):
    d = copy()
    (d / "summary.json").write_text('{"status": "compl')
    code, out, err = _cli(capsys, "analyze", d)
    assert code == 0, err
    assert "activesusp: warning:" in err and "summary.json is unreadable (not JSON" in err
    assert "steady window" in out and "stripes N_s" in out  # analyzed all the same
    assert (d / "summary.json").read_text() == '{"status": "compl'  # left as it was


# 3 ---------------------------------------------------------------------------------------
@pytest.mark.parametrize("argv", [["analyze"], ["plot", "profiles"], ["plot", "snapshot"], ["plot", "movie"]])
def test_truncated_trajectory(copy, capsys, argv):
    d = copy()
    with open(d / "trajectory.gsd", "r+b") as f:
        f.truncate(3000)
    summary = (d / "summary.json").read_text()
    msg = _error(capsys, *argv, d)
    assert "trajectory.gsd: cannot read the trajectory" in msg and "truncated or corrupt" in msg
    assert (d / "summary.json").read_text() == summary
    assert not (d / "profiles.png").exists() and not (d / "movie.gif").exists()


# 4 ---------------------------------------------------------------------------------------
@pytest.mark.parametrize("fps", ["0", "-1"])
def test_movie_fps_must_be_positive(run_dir, capsys, fps):
    msg = _error(capsys, "plot", "movie", run_dir, "--fps", fps)
    assert f"--fps {fps}" in msg and "positive integer" in msg
    assert not (run_dir / "movie.gif").exists()


# 5 ---------------------------------------------------------------------------------------
@pytest.mark.parametrize("args, expect", [
    (["--torques", "nan"], "--torques nan: must be a finite number"),
    (["--torques", "0", "--offset", "-100"], "--offset -100: the initial y offset of A above B must be in (0, 15)"),
    (["--torques", "0", "--x0", "0"], "--x0 0: the initial upstream distance of A from B must be in (0, 15)"),
    (["--torques", "0", "--x0", "1"], "the rotors would overlap at the start"),
])
def test_pair_refuses_meaningless_geometry(tmp_path, capsys, args, expect):
    msg = _error(capsys, "pair", *args, "-o", tmp_path / "p")
    assert expect in msg
    assert not (tmp_path / "p").exists()


def test_pair_output_is_an_existing_file(tmp_path, capsys):
    f = tmp_path / "afile"
    f.write_text("keep")
    msg = _error(capsys, "pair", "--torques", "0", "-o", f)
    assert f"-o {f} is an existing file, not a directory" in msg
    assert f.read_text() == "keep"


# 6 ---------------------------------------------------------------------------------------
@pytest.mark.parametrize("command", [["analyze"], ["plot", "profiles"]])
def test_start_must_be_a_finite_non_negative_strain(run_dir, capsys, command):
    assert "--start must be a finite strain" in _error(capsys, *command, run_dir, "--start", "nan")
    msg = _error(capsys, *command, run_dir, "--start", "-1")
    assert "--start -1" in msg and "negative" in msg


# 7 ---------------------------------------------------------------------------------------
def test_non_numeric_cell_is_a_warning_naming_row_and_column(copy, capsys):
    d = copy()
    p = d / "rheology.csv"
    lines = p.read_text().splitlines()
    header = lines[0].split(",")
    j = header.index("sigma.solvent.xy")
    cells = lines[5].split(",")
    cells[j] = "abc"
    lines[5] = ",".join(cells)
    p.write_text("\n".join(lines) + "\n")
    code, out, err = _cli(capsys, "analyze", d)
    assert code == 0, err
    assert f"activesusp: warning: {p} line 6, column sigma.solvent.xy: 'abc' is not a number" in err
    assert "steady window" in out


def test_partial_last_row_is_dropped_with_a_warning(copy, capsys):
    d = copy()
    p = d / "rheology.csv"
    text = p.read_text()
    n = len(text.splitlines())
    p.write_text(text[: len(text) - len(text.splitlines()[-1]) // 2 - 1])  # a killed run: last line cut
    code, out, err = _cli(capsys, "analyze", d, "--json")
    assert code == 0, err
    assert f"{p} line {n}: the last row is cut short" in err and "dropped" in err
    assert json.loads(out)["window"]["end"] < 0.3  # the last complete row is the end


def test_read_table_drops_bad_rows_and_keeps_nan_cells(tmp_path):
    from activesusp.analysis.rheology import TableWarning, read_table

    (tmp_path / "rheology.csv").write_text(
        "step,time,strain,eta\n0,0,0,1\n1,0.1,0.1,x\n2,0.2\n3,zz,0.3,1\n4,0.4,0.4,2\n5,0.5")
    with pytest.warns(TableWarning) as rec:
        t = read_table(tmp_path)
    assert t["step"].tolist() == [0, 1, 4] and t["eta"][1] != t["eta"][1]
    text = "\n".join(str(w.message) for w in rec)
    assert "line 3, column eta: 'x' is not a number: read as NaN" in text
    assert "line 4: a malformed row: 2 fields, the header has 4: dropped" in text
    assert "line 5, column time: 'zz' is not a number: row dropped" in text
    assert "line 7: the last row is cut short" in text


# 8 ---------------------------------------------------------------------------------------
@pytest.fixture
def sweep_scene(tmp_path):
    from activesusp.scene import Scene

    scene = Scene.from_toml(demo_scene_text()).with_overrides(
        ["system.n=30", "system.phi=0.3", "run.strain=0.05", "output.trajectory_every=0.025", "output.snapshot=false"])
    p = tmp_path / "scene.toml"
    p.write_text(scene.to_toml())
    return p


def test_sweep_workers_must_be_positive(sweep_scene, tmp_path, capsys):
    msg = _error(capsys, "sweep", sweep_scene, "-o", tmp_path / "s", "--grid", "interactions.active_torque.torque=0",
                 "--workers", "0")
    assert "--workers 0: must be a positive integer" in msg
    assert not (tmp_path / "s").exists()


def test_sweep_reports_a_point_blocked_by_a_file_and_goes_on(sweep_scene, tmp_path, capsys):
    s = tmp_path / "s"
    s.mkdir()
    (s / "torque=5").write_text("in the way")
    code, out, err = _cli(capsys, "sweep", sweep_scene, "-o", s, "--grid", "interactions.active_torque.torque=0,5")
    assert code == 3, err
    assert "activesusp: error: sweep point torque=5 failed: output" in err and "is not a directory" in err
    assert "1 of 2 sweep points did not complete" in err
    points = json.loads((s / "sweep.json").read_text())["points"]
    assert points["torque=0"]["status"] == "completed" and points["torque=5"]["status"] == "failed"


def test_sweep_reports_any_exception_of_a_point_and_goes_on(sweep_scene, tmp_path, capsys, monkeypatch):
    import activesusp.runner as runner

    real = runner.run_scene

    def run_scene(scene, directory, **kw):
        if str(directory).endswith("torque=0"):
            raise RuntimeError("boom: a plugin failed")
        return real(scene, directory, **kw)

    monkeypatch.setattr(runner, "run_scene", run_scene)
    s = tmp_path / "s"
    code, out, err = _cli(capsys, "sweep", sweep_scene, "-o", s, "--grid", "interactions.active_torque.torque=0,5")
    assert code == 3, err
    assert "sweep point torque=0 failed: RuntimeError: boom: a plugin failed" in err
    points = json.loads((s / "sweep.json").read_text())["points"]
    assert points["torque=5"]["status"] == "completed"
    entry = {k: points["torque=0"][k] for k in ("status", "error", "point", "action")}
    assert entry == {"status": "failed", "error": "RuntimeError: boom: a plugin failed",
                     "point": {"interactions.active_torque.torque": 0}, "action": "run"}


def test_keyboard_interrupt_still_stops_the_sweep(sweep_scene, tmp_path, monkeypatch):
    # a guard for the per-point catch above (passes before the fix too)
    import activesusp.runner as runner

    ran = []

    def run_scene(scene, directory, **kw):
        ran.append(directory)
        raise KeyboardInterrupt

    monkeypatch.setattr(runner, "run_scene", run_scene)
    assert main(["sweep", str(sweep_scene), "-o", str(tmp_path / "s"), "--grid",
                 "interactions.active_torque.torque=0,5"]) == 130
    assert len(ran) == 1
