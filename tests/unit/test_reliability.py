"""Reliability (issue 12): no run that never ends, one writer per run directory, a resume that
records what it changes, a status that tells the truth, an estimate before a huge run, and clear
errors for bad input. Each test is one probe of docs/reliability.md."""

from __future__ import annotations

import json
import math
import re
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

import activesusp
from activesusp import ActiveTorque, SimpleShear, Simulation, SimulationError, State, StokesDrag
from activesusp.cli import main
from activesusp.scene import Scene

ROOT = Path(__file__).resolve().parents[2]
from activesusp.testing.scenes import SCENE_B  # noqa: E402


@pytest.fixture
def scene_b(tmp_path):
    p = tmp_path / "B.toml"
    p.write_text(SCENE_B)
    return p


def cli(capsys, *argv):
    rc = main([str(a) for a in argv])
    out, err = capsys.readouterr()
    assert "Traceback" not in out + err
    return rc, out, err


def _sub(*argv, **kw):
    return subprocess.Popen([sys.executable, "-m", "activesusp.cli", *map(str, argv)], stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True, **kw)


def _wait_running(d, rows=3, timeout=120):
    deadline = time.time() + timeout
    while time.time() < deadline:
        try:
            if json.loads((d / "summary.json").read_text())["status"] == "running" and \
                    len((d / "rheology.csv").read_text().splitlines()) >= rows:
                return
        except (OSError, ValueError, KeyError):
            pass
        time.sleep(0.1)
    raise AssertionError(f"{d} never started")


# --- 1. a run that never ends -------------------------------------------------------------------
def test_zero_rate_with_a_strain_target_is_refused_before_any_step(tmp_path, capsys):
    p = tmp_path / "Z.toml"
    p.write_text(SCENE_B.replace("rate = 1.0", "rate = 0.0").replace("torque = 20.0", "torque_abs = 20.0")
                 .replace("strain = 0.5", "strain = 1.0"))
    t = time.time()
    rc, _, err = cli(capsys, "run", p, "-o", tmp_path / "z")
    assert rc == 2 and time.time() - t < 30
    assert "run.strain=1" in err and "never advances" in err and "run.time" in err
    assert not (tmp_path / "z").exists()


def test_relative_torque_with_zero_rate_names_the_key(tmp_path, capsys, scene_b):
    rc, _, err = cli(capsys, "run", scene_b, "-o", tmp_path / "z", "--set", "flow.rate=0")
    assert rc == 2 and "interactions.active_torque.torque_abs" in err
    assert not (tmp_path / "z").exists()


@pytest.mark.parametrize("kw, match", [
    (dict(strain=math.nan), "run.strain=nan must be a finite number"),
    (dict(strain=math.inf), "must be a finite number"),
    (dict(strain=-1.0), "behind the simulation"),
    (dict(strain=1.0, time=1.0), "exactly one"),
    (dict(), "exactly one"),
    (dict(steps=1.5), "non-negative integer"),
    (dict(steps=-3), "non-negative integer"),
    (dict(time="1"), "finite number"),
])
def test_unreachable_targets_of_the_python_api(kw, match):
    sim = Simulation(State.random(30, 0.3, seed=1), SimpleShear(rate=1.0), [StokesDrag(), ActiveTorque(torque=2.0)])
    with pytest.raises(ValueError, match=match):
        sim.run(**kw)
    assert sim.state.step == 0


def test_a_clock_that_stops_advancing_stops_the_run(monkeypatch):
    """A rate protocol of time that drops to 0 for good: the strain target can never be reached;
    the run stops with a "stalled" diagnostic instead of stepping forever."""
    import activesusp.simulation as S

    monkeypatch.setattr(S, "STALL_STEPS", 200)
    flow = SimpleShear(rate={"of": "time", "kind": "steps", "at": [0.0, 0.05], "values": [1.0, 0.0]})
    sim = Simulation(State.random(30, 0.3, seed=1), flow, [StokesDrag(), ActiveTorque(torque_abs=2.0)])
    with pytest.raises(SimulationError, match="has not advanced for 200 steps") as e:
        sim.run(strain=1.0)
    assert e.value.kind == "stalled" and sim.status == "failed"


def test_resume_of_a_zero_rate_run_is_refused(tmp_path, capsys, scene_b):
    d = tmp_path / "r"
    assert cli(capsys, "run", scene_b, "-o", d, "--quiet")[0] == 0
    rc, _, err = cli(capsys, "resume", d, "--strain", 2, "--set", "flow.rate=0")
    assert rc == 2 and "torque_abs" in err
    assert json.loads((d / "summary.json").read_text())["status"] == "completed"


# --- 2. one writer per run directory --------------------------------------------------------------
def test_a_second_writer_is_refused_and_kill9_is_detected(tmp_path, capsys, scene_b):
    d = tmp_path / "c"
    proc = _sub("run", scene_b, "-o", d, "--quiet", "--set", "run.strain=1e6", "--set", "output.checkpoint_every=0.05")
    try:
        _wait_running(d)
        for argv in (["run", scene_b, "-o", d, "--overwrite", "--set", "system.seed=7"],
                     ["resume", d, "--strain", "5"]):
            rc, _, err = cli(capsys, *argv)
            assert rc == 2 and f"being written by process {proc.pid}" in err, err
        rc, _, err = cli(capsys, "run", scene_b, "-o", d)
        assert rc == 2 and "holds another run" in err
        assert "seed = 1" in (d / "scene.toml").read_text()
        time.sleep(1.0)  # a few checkpoints
        proc.send_signal(signal.SIGKILL)
        proc.wait(timeout=60)
    finally:
        if proc.poll() is None:
            proc.kill()
    killed = json.loads((d / "summary.json").read_text())
    assert killed["status"] == "running" and killed["strain"] > 0 and killed["steps"] > 0  # how far it got
    rc, _, _ = cli(capsys, "resume", d, "--strain", killed["strain"] + 0.2, "--quiet")
    assert rc == 0
    s = json.loads((d / "summary.json").read_text())
    assert s["status"] == "completed"
    assert s["segments"][0]["status"].startswith(f"killed (process {proc.pid}")
    assert s["segments"][-1]["status"] == "completed"


# --- 3. resume --set ------------------------------------------------------------------------------
def test_resume_records_the_changes_it_makes(tmp_path, capsys, scene_b):
    d = tmp_path / "rc"
    assert cli(capsys, "run", scene_b, "-o", d, "--quiet")[0] == 0
    rc, _, _ = cli(capsys, "resume", d, "--strain", 0.7, "--quiet", "--set", "interactions.active_torque.torque=-20")
    assert rc == 0
    scene = Scene.load(d / "scene.toml")
    assert scene.interactions["active_torque"].torque(0.0, 0.0) == -20.0 and scene.run.strain == 0.7
    seg = json.loads((d / "summary.json").read_text())["segments"]
    assert [s["status"] for s in seg] == ["completed", "completed"]
    assert seg[1]["changes"]["interactions.active_torque.torque"] == [20.0, -20.0]
    assert seg[1]["changes"]["run.strain"] == [0.5, 0.7]
    assert seg[1]["from_strain"] == pytest.approx(0.5) and seg[1]["to_strain"] == pytest.approx(0.7)
    # the next resume keeps -20 (scene.toml is the truth)
    assert cli(capsys, "resume", d, "--strain", 0.8, "--quiet")[0] == 0
    last = json.loads((d / "summary.json").read_text())["segments"][-1]
    assert "interactions.active_torque.torque" not in last["changes"]


@pytest.mark.parametrize("override, match", [
    ("system.n=200", "system.n: the particles come from the checkpoint"),
    ("system.seed=7", "system.seed"),
    ("flow.kind=planar_extension", "cannot change the flow's kind"),
    ("interactions.lubrication.delta=0.001", "adds interactions.lubrication"),
])
def test_resume_refuses_what_it_cannot_change(tmp_path, capsys, scene_b, override, match):
    d = tmp_path / "rc"
    assert cli(capsys, "run", scene_b, "-o", d, "--quiet")[0] == 0
    before = {f: (d / f).read_bytes() for f in ("scene.toml", "summary.json", "checkpoint.npz", "rheology.csv")}
    rc, _, err = cli(capsys, "resume", d, "--strain", 1, "--set", override)
    assert rc == 2 and match in err and "system.initial" in err
    assert before == {f: (d / f).read_bytes() for f in before}  # nothing touched


def test_resume_with_nothing_to_do_says_so(tmp_path, capsys, scene_b):
    d = tmp_path / "rc"
    assert cli(capsys, "run", scene_b, "-o", d, "--quiet")[0] == 0
    rc, out, _ = cli(capsys, "resume", d)
    assert rc == 0 and "nothing to do" in out and "nan" not in out


# --- 4. a status that tells the truth -------------------------------------------------------------
def test_output_under_a_file_is_a_clear_error(tmp_path, capsys, scene_b):
    f = tmp_path / "afile"
    f.write_text("x")
    rc, _, err = cli(capsys, "run", scene_b, "-o", f / "sub")
    assert rc == 2 and "is a file, not a directory" in err


def test_a_full_disk_fails_with_the_cause(tmp_path, capsys, scene_b, monkeypatch):
    """An OSError while writing (disk full) ends the run as failed, with the cause in
    summary.json and one line on stderr (exit 3), not chained tracebacks."""
    import errno

    from activesusp.observe.trajectory import GSDTrajectory

    orig, calls = GSDTrajectory.write, []

    def full(self, sim):
        calls.append(1)
        if len(calls) > 2:
            raise OSError(errno.ENOSPC, "No space left on device")
        return orig(self, sim)

    monkeypatch.setattr(GSDTrajectory, "write", full)
    d = tmp_path / "full"
    rc, _, err = cli(capsys, "run", scene_b, "-o", d, "--set", "output.trajectory_every=0.05")
    assert rc == 3 and "No space left on device" in err and err.count("\n") <= 3
    s = json.loads((d / "summary.json").read_text())
    assert s["status"] == "failed" and "No space left on device" in s["error"] and s["segments"][-1]["status"] == "failed"


def test_a_refused_resume_leaves_a_completed_summary_alone(tmp_path, capsys, scene_b):
    d = tmp_path / "rc"
    assert cli(capsys, "run", scene_b, "-o", d, "--quiet")[0] == 0
    assert cli(capsys, "resume", d, "--strain", "-1")[0] == 2
    assert json.loads((d / "summary.json").read_text())["status"] == "completed"


def test_analyze_warns_when_the_run_is_not_completed(tmp_path, capsys, scene_b):
    d = tmp_path / "rc"
    assert cli(capsys, "run", scene_b, "-o", d, "--quiet")[0] == 0
    s = json.loads((d / "summary.json").read_text())
    s["status"] = "interrupted"
    (d / "summary.json").write_text(json.dumps(s))
    rc, out, err = cli(capsys, "analyze", d, "--json")
    assert rc == 0 and "not completed" in err and "interrupted" in err
    assert json.loads(out)["run_status"] == "interrupted"


# --- 6. an estimate before a huge run ------------------------------------------------------------
def test_a_run_that_cannot_fit_is_refused_before_the_state_is_built(tmp_path, capsys, scene_b, monkeypatch):
    import activesusp.runner as R

    monkeypatch.setattr(R, "available_memory", lambda: 2.0 * 2**30)
    t = time.time()
    rc, _, err = cli(capsys, "run", scene_b, "-o", tmp_path / "huge", "--set", "system.n=10000000")
    assert rc == 2 and time.time() - t < 10
    assert "system.n=10000000" in err and "GiB" in err and "lower system.n" in err
    assert not (tmp_path / "huge").exists()


def test_the_estimate_is_printed_for_a_large_run(scene_b):
    from activesusp.runner import check_resources, estimate

    sc = Scene.load(scene_b).with_overrides(["system.n=50000"])
    est = estimate(sc)
    assert est["kind"] == "one_body" and est["bytes"] > 0
    full = estimate(Scene.load(ROOT / "examples" / "demo.toml").with_overrides(["system.n=3000"]))
    assert full["kind"] == "pair_resistance"
    assert full["seconds_per_strain"] == pytest.approx(6.67, rel=0.1)  # benchmarks/scaling: 6.67 s at n = 3000
    t110 = estimate(Scene.load(ROOT / "examples" / "demo.toml").with_overrides(
        ["system.n=3000", "interactions.active_torque.torque=110"]))
    assert t110["seconds_per_strain"] == pytest.approx(17.9, rel=0.15)  # measured 17.9
    check_resources(sc, quiet=False)


# --- messages -------------------------------------------------------------------------------------
@pytest.mark.parametrize("override, match", [
    ("system.radii=[nan]", "system.radii"),
    ("system.radii=[inf]", "system.radii"),
    ("system.seed=-1", "system.seed=-1 must be a non-negative integer"),
    ("run.integrator=rk4", "run.integrator='rk4' must be one of"),
    ("interactions.active_torque.torque=nan", "interactions.active_torque.torque"),
    ("run.time=1", "give one target"),
])
def test_bad_scene_values_name_the_key(tmp_path, capsys, scene_b, override, match):
    rc, _, err = cli(capsys, "run", scene_b, "-o", tmp_path / "x", "--set", override)
    assert rc == 2 and match in err, err
    assert "(<" not in err and "Attribute(" not in err  # no raw attrs objects
    assert not re.search(r"([\w.]+): \1[:.]", err)  # no doubled prefix


def test_a_directory_as_scene_says_so(tmp_path, capsys):
    rc, _, err = cli(capsys, "run", tmp_path, "-o", tmp_path / "x")
    assert rc == 2 and "is a directory" in err


@pytest.mark.parametrize("n", [100.5, "100", True])
def test_state_random_refuses_a_non_integer_n(n):
    with pytest.raises(activesusp.state.ConfigurationError, match="system.n"):
        State.random(n, 0.5)


def test_version(capsys):
    with pytest.raises(SystemExit) as e:
        main(["--version"])
    assert e.value.code == 0 and activesusp.__version__ in capsys.readouterr().out
