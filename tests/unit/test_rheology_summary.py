"""Steady-state rheology of run directories (analysis.rheology) and odd/even Psi1
(analysis.oddeven)."""

import json
import math

import numpy as np
import pytest

from activesusp.analysis.oddeven import OddEvenError, odd_even, pair_scenes, run_pair
from activesusp.analysis.rheology import format_table, summarize, write_summary
from activesusp.cli import main


@pytest.fixture(scope="module")
def active_run(tmp_path_factory):
    d = tmp_path_factory.mktemp("rheo") / "active"
    assert main(["demo", "--ci", "-o", str(d), "--quiet"]) == 0
    return d


@pytest.fixture(scope="module")
def passive_run(tmp_path_factory):
    d = tmp_path_factory.mktemp("rheo") / "passive"
    assert main(["demo", "--ci", "-o", str(d), "--quiet", "--set", "interactions.active_torque.torque=0"]) == 0
    return d


def test_summarize_a_real_run(active_run):
    data = summarize(active_run)
    w, rh = data["window"], data["rheology"]
    table = np.genfromtxt(active_run / "rheology.csv", delimiter=",", names=True, deletechars="")
    assert 0.0 <= w["start"] and 2 * w["rows"] >= table.shape[0]  # MSER discards at most half the rows
    assert w["end"] == pytest.approx(table["strain"][-1])
    assert w["rows"] == int(np.sum(table["strain"] >= w["start"] - 1e-9))
    assert set(w["columns"]) == {"eta", "N1", "eta_rot"} and w["start"] == max(w["starts"].values())
    for k in ("eta", "N1", "Psi1", "eta_rot", "omega_mean"):
        assert math.isfinite(rh[k]["mean"]) and rh[k]["err"] > 0 and rh[k]["tau"] > 0, k
        assert "reason" not in rh[k]
    sel = table["strain"] >= w["start"] - 1e-9
    assert rh["eta"]["mean"] == pytest.approx(np.mean(table["eta"][sel]))
    assert rh["Psi1"]["mean"] == pytest.approx(rh["N1"]["mean"])  # Psi1 = N1 / |rate|, rate = 1
    sig = [c for c in table.dtype.names if c.startswith("sigma.")]
    assert sig and all(c in rh for c in sig)
    assert rh["sigma.solvent.xy"]["mean"] == pytest.approx(1.0) and rh["sigma.solvent.xy"]["err"] == 0.0
    assert "frictional_contact.Z" in rh and rh["frictional_contact.Z"]["mean"] > 0
    ov = rh["frictional_contact.max_overlap"]
    assert ov["max"] >= ov["mean"] > 0
    c = data["control"]
    assert c["flow"] == "simple_shear" and c["rate"] == 1.0 and c["T_A_rel"] == 20.0 and c["T_A"] == 20.0
    text = format_table(data)
    assert "eta_rot" in text and "steady window" in text


def test_summarize_given_start_and_bad_input(active_run, tmp_path):
    data = summarize(active_run, start=0.5)
    assert data["window"]["method"] == "given" and data["window"]["start"] >= 0.5 - 1e-9
    with pytest.raises(ValueError, match="after the last row"):
        summarize(active_run, start=100.0)
    with pytest.raises(FileNotFoundError, match="rheology.csv"):
        summarize(tmp_path)


def test_torque_free_run_has_no_rotational_viscosity(passive_run):
    data = summarize(passive_run)
    rh = data["rheology"]
    assert math.isnan(rh["eta_rot"]["mean"]) and "no active torque" in rh["eta_rot"]["reason"]
    assert math.isfinite(rh["eta"]["mean"]) and rh["eta"]["err"] > 0
    assert "eta_rot" not in data["window"]["columns"]
    assert "no active torque" in format_table(data)


def test_write_summary_merges_atomically(passive_run):
    before = json.loads((passive_run / "summary.json").read_text())
    data = summarize(passive_run)
    write_summary(passive_run, data)
    (passive_run / "summary.json").write_text(json.dumps({**json.loads((passive_run / "summary.json").read_text()),
                                                           "other": {"keep": 1}}))
    merged = write_summary(passive_run, data)  # a second write keeps foreign keys
    on_disk = json.loads((passive_run / "summary.json").read_text())  # strict JSON (NaN -> null)
    assert on_disk == merged
    for k, v in before.items():
        assert on_disk[k] == v
    assert on_disk["other"] == {"keep": 1}
    assert on_disk["rheology"]["eta_rot"]["mean"] is None and on_disk["rheology"]["eta_rot"]["reason"]
    assert on_disk["rheology"]["eta"]["mean"] == pytest.approx(data["rheology"]["eta"]["mean"])
    assert not [p for p in passive_run.iterdir() if p.name.endswith(".tmp")]


# --------------------------------------------------------------------------------------------
def synthetic(rate, t_rel, psi, err):
    return {"window": {}, "rheology": {"Psi1": {"mean": psi, "err": err, "tau": 1.0}},
            "control": {"flow": "simple_shear", "rate": rate, "T_A_rel": t_rel, "T_A": t_rel * rate,
                        "constant": True}}


def test_odd_even_exact_values():
    r = odd_even(synthetic(1.0, 20.0, 3.0, 0.3), synthetic(-1.0, -20.0, -1.0, 0.4))
    assert r["lambda_odd"]["mean"] == pytest.approx(1.0)    # (3 - (-1)) / 4
    assert r["lambda_even"]["mean"] == pytest.approx(0.5)   # (3 + (-1)) / 4
    assert r["lambda_odd"]["err"] == pytest.approx(0.125)   # sqrt(0.09 + 0.16) / 4
    assert r["lambda_even"]["err"] == pytest.approx(0.125)
    assert r["Gamma"] == pytest.approx(1 / 20.0) and r["T_A"] == 20.0
    assert r["T_A_rel"] == {"plus": 20.0, "minus": -20.0} and "T_A" in r["held_fixed"]
    # |rate| = 2: Gamma~ = |gammadot| 6 pi eta0 a^3 / |T_A| = 1/|T~_A| still
    r2 = odd_even(synthetic(2.0, -5.0, 1.0, 0.0), synthetic(-2.0, 5.0, 1.0, 0.0))
    assert r2["Gamma"] == pytest.approx(0.2) and r2["lambda_odd"]["mean"] == 0.0
    assert r2["lambda_even"]["mean"] == 0.5
    # passive pair: Gamma~ infinite
    assert odd_even(synthetic(1.0, 0.0, 2.0, 0.1), synthetic(-1.0, 0.0, 2.0, 0.1))["Gamma"] == math.inf


def test_odd_even_rejects_mismatched_pairs():
    plus = synthetic(1.0, 20.0, 3.0, 0.3)
    with pytest.raises(OddEvenError, match="opposite signs"):
        odd_even(synthetic(-1.0, -20.0, 1.0, 0.1), plus)  # swapped
    with pytest.raises(OddEvenError, match="opposite signs"):
        odd_even(plus, synthetic(1.0, 20.0, 1.0, 0.1))
    with pytest.raises(OddEvenError, match=r"\|T~_A\|"):
        odd_even(plus, synthetic(-1.0, -10.0, 1.0, 0.1))
    with pytest.raises(OddEvenError, match=r"\|rate\|"):
        odd_even(plus, synthetic(-2.0, -20.0, 1.0, 0.1))
    same_rel = synthetic(-1.0, 20.0, 1.0, 0.1)  # same T~_A: the mirror image, not a +/- pair
    with pytest.raises(OddEvenError, match="mirror"):
        odd_even(plus, same_rel)
    r = odd_even(plus, same_rel, require_same_torque=False)
    assert "mirror" in r["held_fixed"]
    bad = synthetic(-1.0, -20.0, math.nan, math.nan)
    bad["rheology"]["Psi1"]["reason"] = "no stress"
    with pytest.raises(OddEvenError, match="undefined"):
        odd_even(plus, bad)


def test_pair_scenes_hold_the_physical_torque():
    from activesusp.scene import demo_scene_text
    from activesusp.scene import Scene

    sc = Scene.from_toml(demo_scene_text()).with_overrides(["flow.rate=-0.5"])  # T~_A = 20 at rate -0.5
    plus, minus = pair_scenes(sc)
    assert plus.flow.params.rate(0, 0) == 0.5 and minus.flow.params.rate(0, 0) == -0.5
    assert plus.interactions["active_torque"].torque(0, 0) == -20.0
    assert minus.interactions["active_torque"].torque(0, 0) == 20.0  # the scene itself


def test_run_pair_end_to_end(tmp_path):
    from activesusp.scene import Scene

    sc = Scene.from_dict({
        "system": {"n": 16, "phi": 0.3, "seed": 3},
        "flow": {"kind": "simple_shear", "rate": 1.0},
        "interactions": {"stokes_drag": {}, "normal_contact": {}, "active_torque": {"torque": 5.0}},
        "run": {"strain": 0.5},
        "output": {"log_every": 0.02, "trajectory_every": 0, "snapshot": False},
    })
    res = run_pair(sc, tmp_path)
    assert res["T_A_rel"] == {"plus": 5.0, "minus": -5.0} and res["Gamma"] == pytest.approx(0.2)
    assert math.isfinite(res["lambda_odd"]["mean"]) and math.isfinite(res["lambda_even"]["mean"])
    again = odd_even(tmp_path / "plus", tmp_path / "minus")  # from the directories
    assert again["lambda_odd"]["mean"] == pytest.approx(res["lambda_odd"]["mean"])
    assert json.loads((tmp_path / "oddeven.json").read_text())["Gamma"] == pytest.approx(0.2)
    assert "rheology" in json.loads((tmp_path / "minus" / "summary.json").read_text())
