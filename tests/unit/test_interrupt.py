"""SIGTERM/SIGINT end a run after the current step with a valid trajectory and checkpoint; the
CLI exits 130 / 143, the Python API raises KeyboardInterrupt / RunTerminated after saving, and a
resumed run's outputs are those of an uninterrupted run."""

import json
import signal
import subprocess
import sys
import time

import gsd.hoomd
import pytest

from activesusp.observe.checkpoint import load_checkpoint
from activesusp.testing.interrupt import SignalAt


@pytest.mark.parametrize("sig", [signal.SIGTERM, signal.SIGINT])
def test_signal_leaves_valid_outputs(tmp_path, sig):
    out = tmp_path / "run"
    cmd = [sys.executable, "-m", "activesusp.cli", "demo", "-o", str(out), "--quiet",
           "--set", "system.n=60", "--set", "system.phi=0.3", "--set", "run.strain=1000"]
    proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    deadline = time.time() + 120
    while time.time() < deadline:  # wait until the run is stepping (summary says running)
        s = out / "summary.json"
        rows = out / "rheology.csv"
        if s.exists() and json.loads(s.read_text())["status"] == "running" and rows.exists() \
                and len(rows.read_text().splitlines()) >= 3:  # header, start row, a stepped row
            break
        time.sleep(0.2)
    proc.send_signal(sig)
    _, err = proc.communicate(timeout=120)
    assert proc.returncode == (130 if sig == signal.SIGINT else 143), err
    assert "Traceback" not in err and "activesusp resume" in err
    summary = json.loads((out / "summary.json").read_text())
    assert summary["status"] == "interrupted"
    state, meta = load_checkpoint(out / "checkpoint.npz")
    assert state.step == summary["steps"] > 0
    with gsd.hoomd.open(out / "trajectory.gsd") as traj:  # frames on the schedule only
        assert traj[-1].configuration.step <= state.step


@pytest.mark.parametrize("sig, exc", [(signal.SIGTERM, "RunTerminated"), (signal.SIGINT, "KeyboardInterrupt")])
def test_python_api_raises_after_saving(tmp_path, sig, exc):
    """A signal during sim.run() in a script stops the script (it does not return normally):
    KeyboardInterrupt for SIGINT, RunTerminated for SIGTERM, after the observers saved the state."""
    import activesusp
    from activesusp.observe import Checkpointer

    sim = activesusp.Simulation(activesusp.State.random(60, 0.4, seed=2), activesusp.SimpleShear(rate=1.0),
                                [activesusp.StokesDrag(), activesusp.ActiveTorque(torque=20.0)])
    sim.observers = [Checkpointer(tmp_path / "c.npz", 1.0), SignalAt(5, sig)]
    error = activesusp.RunTerminated if exc == "RunTerminated" else KeyboardInterrupt
    with pytest.raises(error):
        sim.run(strain=50.0)
    assert sim.status == "interrupted"
    state, meta = load_checkpoint(tmp_path / "c.npz")
    assert state.step == sim.state.step >= 5 and meta["status"] == "interrupted"


def test_resumed_outputs_equal_an_uninterrupted_run(tmp_path):
    """Interrupted at an off-grid strain and resumed: rheology.csv and trajectory.gsd are those of
    the uninterrupted run (the same rows and frames; the state is the same bit for bit)."""
    import numpy as np

    from activesusp.runner import run_scene
    from activesusp.scene import Scene
    from activesusp.simulation import RunTerminated

    scene = Scene.load(__import__("pathlib").Path(__file__).parents[2] / "examples" / "demo.toml").with_overrides(
        ["system.n=60", "run.strain=0.6", "output.log_every=0.05", "output.trajectory_every=0.1",
         "output.checkpoint_every=0.3", "output.snapshot=false"])
    run_scene(scene, tmp_path / "whole", quiet=True)

    import activesusp.runner as R

    orig = R._observers

    def with_signal(*a, **k):
        obs = orig(*a, **k)
        return obs + [SignalAt(97, signal.SIGTERM)]

    R._observers = with_signal
    try:
        with pytest.raises(RunTerminated):
            run_scene(scene, tmp_path / "cut", quiet=True)
    finally:
        R._observers = orig
    cut = json.loads((tmp_path / "cut" / "summary.json").read_text())
    assert cut["status"] == "interrupted" and 0 < cut["strain"] < 0.6
    run_scene(scene, tmp_path / "cut", resume=True, quiet=True)
    a = (tmp_path / "whole" / "rheology.csv").read_text().splitlines()
    b = (tmp_path / "cut" / "rheology.csv").read_text().splitlines()
    assert a == b
    with gsd.hoomd.open(tmp_path / "whole" / "trajectory.gsd") as fa, gsd.hoomd.open(tmp_path / "cut" / "trajectory.gsd") as fb:
        assert len(fa) == len(fb)
        for x, y in zip(fa, fb):
            assert x.configuration.step == y.configuration.step
            np.testing.assert_array_equal(x.particles.position, y.particles.position)
    done = json.loads((tmp_path / "cut" / "summary.json").read_text())
    assert done["status"] == "completed"
    assert [s["status"] for s in done["segments"]] == ["interrupted", "completed"]
