"""The command line: bad input fails before any work with a message naming the field and
exit code 2, and writes nothing; a finished run has every output; restarts are exact."""

import json
import shutil
import subprocess
from pathlib import Path

import gsd.hoomd
import numpy as np
import pytest

from activesusp.cli import EXIT_BAD_INPUT, EXIT_OK, main
from activesusp.scene import demo_scene_text

SMALL = ["--set", "system.n=40", "--set", "system.phi=0.3", "--set", "run.strain=0.2", "--quiet"]


@pytest.fixture
def scene_file(tmp_path):
    p = tmp_path / "scene.toml"
    p.write_text(demo_scene_text())
    return p


def _files(d):
    return sorted(p.name for p in Path(d).iterdir()) if Path(d).exists() else []


@pytest.mark.parametrize(
    "extra, message",
    [
        (["--set", "interactions.bogus={}"], "unknown interaction 'bogus'"),
        (["--set", "system.phi=0.9"], "system.phi=0.9 is not below random close packing"),
        (["--set", "system.n=abc"], "system.n must be an integer"),
        (["--set", "flow.rate='fast'"], "flow.rate must be a number"),
        (["--set", "run.strain=0"], "strain=0.0 must be a positive number"),
    ],
)
def test_bad_input_writes_nothing(tmp_path, scene_file, capsys, extra, message):
    out = tmp_path / "out"
    code = main(["run", str(scene_file), "-o", str(out)] + SMALL + extra)
    assert code == EXIT_BAD_INPUT
    assert message in capsys.readouterr().err
    assert not out.exists()


def test_refuses_directory_with_another_run(tmp_path, scene_file, capsys):
    out = tmp_path / "out"
    assert main(["run", str(scene_file), "-o", str(out)] + SMALL) == EXIT_OK
    before = {p.name: p.stat().st_mtime_ns for p in out.iterdir()}
    assert main(["run", str(scene_file), "-o", str(out)] + SMALL) == EXIT_BAD_INPUT
    assert "holds another run" in capsys.readouterr().err
    assert {p.name: p.stat().st_mtime_ns for p in out.iterdir()} == before
    assert main(["run", str(scene_file), "-o", str(out), "--overwrite"] + SMALL) == EXIT_OK


def test_run_directory_contents(tmp_path, scene_file):
    out = tmp_path / "out"
    assert main(["run", str(scene_file), "-o", str(out)] + SMALL) == EXIT_OK
    assert {"scene.toml", "trajectory.gsd", "rheology.csv", "summary.json", "checkpoint.npz", "snapshot.png"} <= set(_files(out))
    text = (out / "summary.json").read_text()
    summary = json.loads(text)
    assert summary["status"] == "completed"
    assert summary["strain"] == pytest.approx(0.2)
    assert summary["seconds_per_strain"] > 0
    # what the run was: the measured area fraction without its round-off, the seed, the
    # resolved scene's parameters (defaults filled in), the version and the source's commit
    assert summary["phi"] == 0.3 and '"phi": 0.3,' in text
    assert summary["n"] == 40 and summary["seed"] == 1
    sc = summary["scene"]
    assert sc["system"]["phi"] == 0.3 and sc["flow"] == {"kind": "simple_shear", "rate": 1.0}
    assert sc["interactions"]["active_torque"]["torque"] == 20.0
    assert sc["interactions"]["lubrication"]["delta"] == 1e-3 and "xi_max" in sc["interactions"]["lubrication"]
    assert sc["run"]["max_displacement"] == 1e-2
    assert summary["activesusp_version"] and summary["python"]
    commit = summary["git_commit"]
    assert commit is None or (len(commit.split("+")[0]) == 40 and all(
        c in "0123456789abcdef" for c in commit.split("+")[0]))
    with gsd.hoomd.open(out / "trajectory.gsd") as traj:
        assert len(traj) >= 2
        assert traj[-1].log["simulation/strain"][0] == pytest.approx(0.2)
    data = np.genfromtxt(out / "rheology.csv", delimiter=",", names=True)
    assert data["strain"][-1] == pytest.approx(0.2)


@pytest.mark.parametrize("extra", [[], ["--set", "system.phi=0.55", "--set",
                                          "interactions.frictional_contact.tangential_springs='implicit'"]],
                         ids=["explicit", "implicit springs"])
def test_resume_reproduces_uninterrupted_run(tmp_path, scene_file, extra):
    """(The implicit springs' lagged Coulomb set and dashpot step are checkpointed with the stretch.)"""
    a, b = tmp_path / "a", tmp_path / "b"
    # a fixed step that divides the first leg, so both runs take the very same steps
    common = ["--set", "system.n=40", "--set", "system.phi=0.3", "--set", "run.dt=0.0005", "--quiet"] + extra
    assert main(["run", str(scene_file), "-o", str(a), "--set", "run.strain=0.4"] + common) == EXIT_OK
    assert main(["run", str(scene_file), "-o", str(b), "--set", "run.strain=0.2"] + common) == EXIT_OK
    assert main(["resume", str(b), "--strain", "0.4", "--quiet"]) == EXIT_OK
    from activesusp.observe.checkpoint import load_checkpoint

    sa, _ = load_checkpoint(a / "checkpoint.npz")
    sb, _ = load_checkpoint(b / "checkpoint.npz")
    assert sa.step == sb.step
    np.testing.assert_allclose(sb.unwrapped(), sa.unwrapped(), rtol=0, atol=1e-12)
    np.testing.assert_allclose(sb.angle, sa.angle, rtol=0, atol=1e-12)


def test_entry_point_script_exit_codes(tmp_path):
    exe = shutil.which("activesusp")
    if exe is None:
        pytest.skip("console script not installed (pip install -e .)")
    r = subprocess.run([exe, "run", str(tmp_path / "missing.toml"), "-o", str(tmp_path / "o")], capture_output=True, text=True)
    assert r.returncode == EXIT_BAD_INPUT
    assert "does not exist" in r.stderr
