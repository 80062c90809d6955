"""An unfinished run packed into one archive (runner.pack_run) and unpacked elsewhere
(runner.unpack_run) continues exactly: its resumed outputs are those of an uninterrupted run.
Packing refuses a live run, unpacking refuses anything but a packed run's own files; the study
driver parks its unfinished points and keeps a protocol source's final checkpoint bit for bit."""

from __future__ import annotations

import importlib.util
import io
import json
import signal
import sys
import tarfile
from pathlib import Path

import gsd.hoomd
import numpy as np
import pytest

from activesusp.errors import RunDirectoryBusy, SceneError
from activesusp.observe.checkpoint import load_checkpoint
from activesusp.runner import pack_run, parked_summary, run_scene, unpack_run, writer_lock
from activesusp.scene import Scene
from activesusp.simulation import RunTerminated
from activesusp.testing.interrupt import SignalAt

ROOT = Path(__file__).resolve().parents[2]
STUDY = ROOT / "examples" / "study"


def _scene():
    return Scene.load(ROOT / "examples" / "demo.toml").with_overrides(
        ["system.n=60", "run.strain=0.6", "output.log_every=0.05", "output.trajectory_every=0.1",
         "output.checkpoint_every=0.3", "output.snapshot=false"])


def _interrupted(scene, d: Path, step=97):
    import activesusp.runner as R

    orig = R._observers
    R._observers = lambda *a, **k: orig(*a, **k) + [SignalAt(step, signal.SIGTERM)]
    try:
        with pytest.raises(RunTerminated):
            run_scene(scene, d, quiet=True)
    finally:
        R._observers = orig
    return json.loads((d / "summary.json").read_text())


@pytest.fixture(scope="module")
def runs(tmp_path_factory):
    base = tmp_path_factory.mktemp("parking")
    scene = _scene()
    run_scene(scene, base / "whole", quiet=True)
    cut = _interrupted(scene, base / "cut")
    assert cut["status"] == "interrupted" and 0 < cut["strain"] < 0.6
    return scene, base


def test_a_packed_run_resumed_elsewhere_equals_an_uninterrupted_run(runs, tmp_path):
    scene, base = runs
    summary = pack_run(base / "cut", tmp_path / "cut.tar.xz")
    assert summary["status"] == "interrupted"
    assert parked_summary(tmp_path / "cut.tar.xz") == summary  # read without unpacking the rest
    moved = tmp_path / "elsewhere" / "cut"
    unpack_run(tmp_path / "cut.tar.xz", moved)
    a, _ = load_checkpoint(base / "cut" / "checkpoint.npz")
    b, _ = load_checkpoint(moved / "checkpoint.npz")
    np.testing.assert_array_equal(a.pos, b.pos)
    run_scene(scene, moved, resume=True, quiet=True)
    assert (base / "whole" / "rheology.csv").read_text() == (moved / "rheology.csv").read_text()
    with gsd.hoomd.open(base / "whole" / "trajectory.gsd") as fa, gsd.hoomd.open(moved / "trajectory.gsd") as fb:
        assert len(fa) == len(fb)
        for x, y in zip(fa, fb):
            assert x.configuration.step == y.configuration.step
            np.testing.assert_array_equal(x.particles.position, y.particles.position)
    done = json.loads((moved / "summary.json").read_text())
    assert [s["status"] for s in done["segments"]] == ["interrupted", "completed"]


def test_packing_refuses_a_live_run_and_leaves_no_archive(runs, tmp_path):
    _, base = runs
    with writer_lock(base / "cut", "a test holding the lock"):
        with pytest.raises(RunDirectoryBusy, match="SIGTERM"):
            pack_run(base / "cut", tmp_path / "busy.tar.xz")
    assert not list(tmp_path.iterdir())
    with pytest.raises(SceneError, match="no run to pack"):
        pack_run(tmp_path, tmp_path / "empty.tar.xz")


def test_unpacking_takes_only_a_packed_runs_own_files(runs, tmp_path):
    _, base = runs
    evil = tmp_path / "evil.tar.xz"
    with tarfile.open(evil, "w:xz") as tar:
        tar.add(base / "cut" / "scene.toml", arcname="scene.toml")
        data = b"#!/bin/sh\n"
        info = tarfile.TarInfo("../escape.sh")
        info.size = len(data)
        tar.addfile(info, io.BytesIO(data))
    with pytest.raises(SceneError, match="not a packed run"):
        unpack_run(evil, tmp_path / "target")
    assert not (tmp_path / "target").exists() and not (tmp_path.parent / "escape.sh").exists()
    assert [p.name for p in tmp_path.iterdir()] == ["evil.tar.xz"]  # no half-unpacked directory left
    pack_run(base / "cut", tmp_path / "ok.tar.xz")
    with pytest.raises(SceneError, match="already holds a run"):
        unpack_run(tmp_path / "ok.tar.xz", base / "whole")


def _module(name):
    sys.path.insert(0, str(STUDY))
    try:
        spec = importlib.util.spec_from_file_location(f"study_{name}", STUDY / f"{name}.py")
        mod = importlib.util.module_from_spec(spec)
        sys.modules[spec.name] = mod
        spec.loader.exec_module(mod)
        return mod
    finally:
        sys.path.remove(str(STUDY))


def test_the_driver_parks_unfinished_points_only(runs, tmp_path, monkeypatch):
    _, base = runs
    driver = _module("run")
    monkeypatch.setattr(driver, "PARKED", tmp_path / "parked")
    monkeypatch.setattr(driver, "DATA", tmp_path / "data")
    stage = tmp_path / "runs" / "width_fit"
    stage.mkdir(parents=True)
    for name in ("cut", "whole"):
        pack_run(base / name, tmp_path / f"{name}.tar.xz")
        unpack_run(tmp_path / f"{name}.tar.xz", stage / name)
    driver.park(["width_fit"], tmp_path / "runs")
    assert driver.archive("width_fit", "cut").is_file()  # interrupted: parked
    assert not driver.archive("width_fit", "whole").exists()  # completed: its results are saved instead
    assert parked_summary(driver.archive("width_fit", "cut"))["status"] == "interrupted"


def test_a_protocol_source_keeps_its_final_checkpoint_bit_for_bit(runs, tmp_path, monkeypatch):
    _, base = runs
    save = _module("save_results")
    driver = _module("run")
    save._compressed_checkpoint(base / "whole" / "checkpoint.npz", tmp_path / "checkpoint.npz")
    a, ma = load_checkpoint(base / "whole" / "checkpoint.npz")
    b, mb = load_checkpoint(tmp_path / "checkpoint.npz")
    assert ma == mb and a.step == b.step and a.strain == b.strain
    for k in ("pos", "radius", "angle", "vel", "omega", "image"):
        np.testing.assert_array_equal(getattr(a, k), getattr(b, k))
    assert a.extra.keys() == b.extra.keys()
    for k in a.extra:
        np.testing.assert_array_equal(a.extra[k], b.extra[k])
    # the driver starts a protocol from the saved results when the source's run directory is gone
    monkeypatch.setattr(driver, "DATA", tmp_path / "data")
    saved = tmp_path / "data" / "phase_06" / "torque=60_phi=0.6"
    saved.mkdir(parents=True)
    (saved / "summary.json").write_text((base / "whole" / "summary.json").read_text())
    assert driver.source_directory(tmp_path / "runs" / "protocol", "phase_06", "torque=60_phi=0.6") is None
    (tmp_path / "checkpoint.npz").replace(saved / "checkpoint.npz")
    assert driver.source_directory(tmp_path / "runs" / "protocol", "phase_06", "torque=60_phi=0.6") == saved
    assert driver.sources("phase_06") == ["torque=60_phi=0.6"] and driver.sources("width_fit") == []


def test_a_source_saved_without_its_final_state_is_run_again_while_its_protocol_waits(runs, tmp_path, monkeypatch):
    _, base = runs
    driver = _module("run")
    monkeypatch.setattr(driver, "DATA", tmp_path / "data")
    study = Scene.load(STUDY / "stripes.toml")
    done = json.loads((base / "whole" / "summary.json").read_text())

    def commit(stage, name, strain, checkpoint=False):
        d = tmp_path / "data" / stage / name
        d.mkdir(parents=True, exist_ok=True)
        (d / "summary.json").write_text(json.dumps({**done, "strain": strain}))
        if checkpoint:
            (d / "checkpoint.npz").write_bytes((base / "whole" / "checkpoint.npz").read_bytes())

    commit("phase_06", "torque=60_phi=0.6", 100.0)  # saved before sources kept their final state
    commit("width_seed2", "torque=60_phi=0.5", 100.0)
    for t in (40, 20, 10):  # relax: every point saved, so its source is not needed again
        commit("relax", f"torque={t}", 130.0)
    for t in (80, 110):  # strengthen: likewise
        commit("strengthen", f"torque={t}", 400.0)
    commit("protocol", "torque=0", 130.0)  # protocol: torque=-60 still to run
    assert driver.sources_to_rerun(study, tmp_path / "runs") == {("phase_06", "torque=60_phi=0.6")}
    commit("phase_06", "torque=60_phi=0.6", 100.0, checkpoint=True)  # once it keeps it: nothing to rerun
    assert driver.sources_to_rerun(study, tmp_path / "runs") == set()


def test_an_unpack_that_loses_a_race_to_another_leaves_the_winner_whole(runs, tmp_path, monkeypatch):
    """Two drivers starting together both find the point parked and unpack it: the second to
    finish must neither clobber the first's directory nor crash on it, only say it holds a run."""
    _, base = runs
    pack_run(base / "cut", tmp_path / "cut.tar.xz")
    target = tmp_path / "stage" / "cut"
    real = tarfile.TarFile.extractall
    raced = []

    def extract_after_the_other(self, path, *a, **k):
        if not raced:  # the other process unpacks between this one's check and its rename
            raced.append(True)
            unpack_run(tmp_path / "cut.tar.xz", target)
        return real(self, path, *a, **k)

    monkeypatch.setattr(tarfile.TarFile, "extractall", extract_after_the_other)
    with pytest.raises(SceneError, match="another process unpacked"):
        unpack_run(tmp_path / "cut.tar.xz", target)
    assert raced and sorted(p.name for p in (tmp_path / "stage").iterdir()) == ["cut"]  # no temporary left
    a, _ = load_checkpoint(base / "cut" / "checkpoint.npz")
    b, _ = load_checkpoint(target / "checkpoint.npz")
    np.testing.assert_array_equal(a.pos, b.pos)


def test_the_driver_unpacks_only_the_point_it_was_given(runs, tmp_path, monkeypatch, capsys):
    _, base = runs
    driver = _module("run")
    monkeypatch.setattr(driver, "PARKED", tmp_path / "parked")
    stage = tmp_path / "runs" / "phase_07"
    rows = [{"index": i, "name": f"p{i}"} for i in range(3)]
    for r in rows[1:]:
        driver.archive("phase_07", r["name"]).parent.mkdir(parents=True, exist_ok=True)
        pack_run(base / "cut", driver.archive("phase_07", r["name"]))
    assert driver.unpack_parked("phase_07", rows, stage, index=2)
    assert sorted(p.name for p in stage.iterdir()) == ["p2"]  # p1 is left to its own driver
    assert not driver.unpack_parked("phase_07", rows, stage, index=2)  # already there: nothing to do
    real = driver.unpack_run

    def beaten(a, d):  # another driver unpacks p1 first
        real(a, d)
        return real(a, d)

    monkeypatch.setattr(driver, "unpack_run", beaten)
    assert driver.unpack_parked("phase_07", rows, stage)
    assert "p1: unpacked by another driver meanwhile" in capsys.readouterr().out
    assert sorted(p.name for p in stage.iterdir()) == ["p1", "p2"]
