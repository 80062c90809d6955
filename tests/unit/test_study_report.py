"""The study's report builds from the committed data alone (issue 16: CI checks that the report
builds, not that the science holds), and the pieces it computes are right on exact inputs:
the seed combination, the odd/even split, the theory's alpha from the resistance functions."""

from __future__ import annotations

import importlib.util
import json
import math
import sys
from pathlib import Path

import numpy as np
import pytest

ROOT = Path(__file__).resolve().parents[2]
STUDY = ROOT / "examples" / "study"


def _module(name):
    sys.path.insert(0, str(STUDY))
    try:
        spec = importlib.util.spec_from_file_location(f"study_{name}", STUDY / f"{name}.py")
        mod = importlib.util.module_from_spec(spec)
        sys.modules[spec.name] = mod  # dataclasses look their module up
        spec.loader.exec_module(mod)
        return mod
    finally:
        sys.path.remove(str(STUDY))


@pytest.fixture(scope="module")
def report():
    return _module("report")


def test_the_report_builds_from_the_committed_data(report, tmp_path):
    before = {p: p.stat().st_mtime_ns for p in report.DATA.rglob("*") if p.is_file()}
    target = report.build(report.DATA, tmp_path)
    text = target.read_text()
    # a verdict for every claim of MODEL.md section 8, each one of the three words
    rows = [ln for ln in text.splitlines() if ln.startswith("| ") and "**" in ln]
    assert len(rows) >= 8
    for ln in rows:
        assert any(f"**{v}**" in ln for v in (report.CONFIRMED, report.REFUTED, report.UNDECIDED))
    # every image the page links exists
    for ln in text.splitlines():
        if ln.startswith("!["):
            assert (tmp_path / ln[ln.rindex("(") + 1:-1]).is_file(), ln
    assert "## Not yet run" in text
    # it ran nothing and wrote nothing into the data: every committed file is as it was
    assert {p: p.stat().st_mtime_ns for p in report.DATA.rglob("*") if p.is_file()} == before


def test_the_committed_page_is_the_one_the_report_builds(report, tmp_path):
    """docs/reproduction.md is generated; a hand edit or a stale page fails here."""
    built = report.build(report.DATA, tmp_path).read_text()
    assert (ROOT / "docs" / "reproduction.md").read_text() == built


def _point(report, tmp_path, seed, width, err, striped=True, trend=0.0, psi1=1.0, rate=1.0, torque=20.0):
    summ = {"status": "completed", "phi": 0.5, "seed": seed, "n": 3000, "strain": 100.0,
            "scene": {"flow": {"kind": "simple_shear", "rate": rate},
                      "interactions": {"active_torque": {"torque": torque}}},
            "stripes": {"striped": striped, "width": width, "width_err": err, "s_y_trend": trend},
            "rheology": {"Psi1": {"mean": psi1, "err": 0.1}}}
    d = tmp_path / f"s{seed}_{rate}"
    d.mkdir()
    (d / "summary.json").write_text(json.dumps(summ))
    return report.Point("x", d.name, d, summ, torque, 0.5, seed, 3000, 100.0, "simple_shear", rate)


def test_seeds_combine_to_the_mean_with_the_larger_of_the_two_errors(report, tmp_path):
    a, b = _point(report, tmp_path, 1, 10.0, 0.1), _point(report, tmp_path, 2, 12.0, 0.1)
    (c,) = report.combine([a, b])
    m, e, n = c.stripe("width")
    assert (m, n) == (11.0, 2)
    assert e == pytest.approx(np.std([10.0, 12.0], ddof=1) / math.sqrt(2))  # 1.0 > 0.1 / sqrt 2
    a2, b2 = _point(report, tmp_path, 3, 10.0, 3.0), _point(report, tmp_path, 4, 10.5, 3.0)
    (c2,) = report.combine([a2, b2])
    assert c2.stripe("width")[1] == pytest.approx(3.0 / math.sqrt(2))  # the in-run errors dominate


def test_a_point_whose_width_still_changes_is_not_developed(report, tmp_path):
    """The width's relative change across the stripe window (second half over first) selects the
    fitted points; S(k*_y) growing at a fixed width does not."""
    def with_series(seed, widths):
        p = _point(report, tmp_path, seed, 10.0, 0.1, trend=2.0)  # S grows threefold: not the criterion
        p.summary["stripes"]["window_start"] = 50.0
        strain = np.arange(50.0, 50.0 + len(widths))
        rows = ["strain,striped,s_y,width_conservation"] + [f"{t},1,{100 + 10 * i},{w}" for i, (t, w) in
                                                            enumerate(zip(strain, widths))]
        (p.path / "series.csv").write_text("\n".join(rows) + "\n")
        return p

    steady = with_series(1, [10.0, 10.2, 9.9, 10.1, 10.0, 10.1, 9.9, 10.2])
    assert steady.width_trend("width_conservation") == pytest.approx(40.2 / 40.2 - 1, abs=0.01)
    (c,) = report.combine([steady])
    assert c.developed("width_conservation")
    growing = with_series(2, [10.0, 10.5, 11.0, 11.5, 12.0, 12.5, 13.0, 13.5])
    assert growing.width_trend("width_conservation") == pytest.approx(51.0 / 43.0 - 1)
    (c,) = report.combine([growing])
    assert not c.developed("width_conservation")
    assert c.developed("width")  # no series of that width: unknown counts as developed


def test_odd_and_even_parts_of_psi1(report, tmp_path):
    """MODEL.md section 6: lambda_odd = (Psi1(+) - Psi1(-))/4, lambda_even = (Psi1(+) + Psi1(-))/4
    with the same T_A at both rates; the scene's torque is relative to the rate, so the same T_A
    at -gammadot is the relative torque -T~_A there, and without that run its mirror image
    (+gammadot, -T~_A) stands for it."""
    plus = _point(report, tmp_path, 1, 10.0, 0.1, psi1=-3.0, rate=1.0, torque=20.0)
    minus = _point(report, tmp_path, 1, 10.0, 0.1, psi1=1.0, rate=-1.0, torque=-20.0)
    decoy = _point(report, tmp_path, 2, 10.0, 0.1, psi1=-3.1, rate=-1.0, torque=20.0)  # the mirror of `plus`
    rows = report.odd_even_rows(report.combine([plus, minus, decoy]))
    assert len(rows) == 1
    phi, t, gamma, lo, lo_err, le, le_err, how = rows[0]
    assert (lo, le, gamma, how) == (-1.0, -0.5, 1 / 20.0, "run at -gammadot")
    assert lo_err == pytest.approx(0.25 * math.hypot(0.1, 0.1))
    mirror = _point(report, tmp_path, 3, 10.0, 0.1, psi1=1.0, rate=1.0, torque=-20.0)
    rows = report.odd_even_rows(report.combine([plus, mirror]))
    assert [r[3:6:2] + (r[7],) for r in rows if r[1] == 20.0] == [(-1.0, -0.5, "mirror of +gammadot, -T~_A")]
    checks = report.mirror_rows(report.combine([plus, decoy]))
    assert ("Psi1", -3.0, -3.1) in [(r[2], r[3], r[5]) for r in checks]


def test_alpha_from_the_leading_resistance_terms(report):
    """Equal spheres at contact, log factor L = ln(1/delta): R^FOmega = (1/6) L (6 pi eta0 a^2),
    R^TOmega = (4/15) L (6 pi eta0 a^3) (Jeffrey & Onishi's Y^B_11, Y^C_11 leading terms),
    8 pi eta0 a^3 = 4/3 in these units."""
    delta = 1e-3
    L = math.log(1 / delta)
    al = report.theory_alpha(delta)
    assert al["R_FO"] == pytest.approx(L / 6)
    assert al["R_TO"] == pytest.approx(4 * L / 15)
    assert al["alpha"] == pytest.approx(2 * (L / 6) / (4 * L / 15 - 4 / 3))
    assert al["alpha_plus"] == pytest.approx(2 * (L / 6) / (4 * L / 15 + 4 / 3))
    assert report.theory_width(al["alpha"], 0.0) == pytest.approx(2 * (1 - al["alpha"] / 3))


def test_every_steady_stage_of_the_driver_is_read_by_the_report(report):
    """A stage the driver runs from a random start must be one the report reads as a steady
    state; the protocol stages (relax, protocol: from another point's final state) have their
    own readers, and the points run with another integrator (IMPLICIT_STAGES) a section of their own.
    A stage missing here would be computed and committed, then silently ignored."""
    run = _module("run")
    steady = {name for name, (_, _, *source) in run.STAGES.items() if not source}
    read = set(report.STEADY_STAGES) | set(report.IMPLICIT_STAGES)
    assert set(report.STEADY_STAGES) & set(report.IMPLICIT_STAGES) == set()
    assert steady - read == set()
    assert read - set(run.STAGES) == set()


def test_the_quantization_error_is_the_spread_of_a_whole_band_count(report):
    """A natural period lambda in a box of height L_y shows as L_y / m, m = L_y / lambda rounded:
    over natural periods that round to the same m, the spread of the measured width about the
    natural one is the quantization error (to first order in 1/m)."""
    rng = np.random.default_rng(4)
    L_y = 120.0
    for m in (4, 8):
        x = rng.uniform(m - 0.5, m + 0.5, 200_000)  # L_y / lambda
        err = L_y / m - L_y / x
        assert report.quantization_error(L_y / m, m) == pytest.approx(err.std(), rel=2.0 / m ** 2 + 0.01)


def test_the_plan_costs_a_point_from_the_measured_points_nearest_it():
    """The driver's cost per unit strain: the measured one at the same point, linear in the torque
    between measured torques at the same phi, else the model scaled by the measured / modelled
    ratio at the nearest phi (a machine twice as slow as the model doubles every estimate)."""
    from activesusp.runner import estimate
    from activesusp.scene import Scene

    run = _module("run")
    base = Scene.load(STUDY / "stripes.toml")
    at = lambda phi, t: base.with_overrides([f"system.phi={phi}", f"interactions.active_torque.torque={t}"])  # noqa: E731
    costs = [(3000, 0.5, 20.0, "simple_shear", 10.0), (3000, 0.5, 20.0, "simple_shear", 12.0),
             (3000, 0.5, 20.0, "simple_shear", 11.0), (3000, 0.5, 60.0, "simple_shear", 20.0),
             (3000, 0.6, 60.0, "simple_shear", 2.0 * estimate(at(0.6, 60.0))["seconds_per_strain"])]
    assert run.measured_rate(at(0.5, 20.0), costs) == (11.0, "measured")  # the median of three
    r, how = run.measured_rate(at(0.5, 40.0), costs)
    assert (r, how) == (pytest.approx(15.5), "from the measured torques")  # halfway, medians 11 and 20
    r, _ = run.measured_rate(at(0.5, 100.0), costs)
    assert r == pytest.approx(11.0 + 9.0 * 80.0 / 40.0)  # extrapolated along the same line
    r, how = run.measured_rate(at(0.7, 20.0), costs)
    assert how == "model x measured ratio"
    assert r == pytest.approx(2.0 * estimate(at(0.7, 20.0))["seconds_per_strain"])  # phi 0.6 is nearest
    assert run.measured_rate(at(0.5, 20.0), []) == (None, "")


def test_a_point_whose_seeds_disagree_names_each_seed_and_its_strain(report, tmp_path):
    """The threshold verdict cites an unstriped point; where its seeds ran to different strains
    and disagree, the evidence says which seed was striped at which strain."""
    a = _point(report, tmp_path, 1, 10.0, 0.1, striped=True)
    b = _point(report, tmp_path, 2, 10.0, 0.1, striped=False)
    a = report.Point(a.stage, a.name, a.path, a.summary, a.torque, a.phi, a.seed, a.n, 200.0, a.flow, a.rate)
    (c,) = report.combine([a, b])
    assert report._seed_verdicts(c) == "seeds disagree: seed 1 striped at strain 200, seed 2 not at strain 100"
    (same,) = report.combine([_point(report, tmp_path, 3, 10.0, 0.1, striped=False)])
    assert report._seed_verdicts(same) == "strain 100"


def test_the_threshold_verdict_gives_the_earliest_onset_of_each_striped_torque(report, tmp_path):
    """Where a stronger torque is unstriped, the verdict quotes when the weaker torques' bands
    formed: per (phi, T~_A) the earliest recorded onset over its seeds, in torque order; a run
    whose bands never formed (onset not reached) gives none."""
    pts = []
    for seed, torque, onset, reached in ((1, 40.0, 118.2, True), (2, 40.0, 90.6, True), (3, 20.0, 65.0, True),
                                         (4, 60.0, 300.0, False)):
        p = _point(report, tmp_path, seed, 10.0, 0.1, torque=torque)
        p.summary["stripes"].update(onset=onset, onset_reached=reached)
        pts.append(p)
    combs = report.combine(pts)
    assert report._onsets(combs) == "65 (T~_A 20), 91 (T~_A 40)"
    assert report._onsets([]) == ""


def test_the_torque_where_stripes_appear_is_bracketed_per_phi(report, tmp_path):
    """thresholds(): the strongest unstriped torque below the weakest striped one, and that one;
    a phi striped at its weakest torque has only an upper bound, one never striped a lower one."""
    pts = [_point(report, tmp_path, s, 10.0, 0.1, striped=st, torque=t)
           for s, t, st in ((1, 10.0, False), (2, 20.0, True), (3, 40.0, True), (4, 80.0, False))]
    assert report.thresholds(report.combine(pts)) == ["phi 0.5: between 10 and 20"]
    assert report.thresholds(report.combine(pts[1:])) == ["phi 0.5: at or below 20 (the weakest torque run)"]
    assert report.thresholds(report.combine([pts[0], pts[3]])) == ["phi 0.5: above 80 (no run striped)"]
    pts[0].summary["stripes"].update(onset=84.0, onset_reached=True)  # bands late in the unstriped run
    assert report.thresholds(report.combine(pts)) == [
        "phi 0.5: between 10 and 20 (at 10 the bands formed only by strain 84, late in its run)"]


@pytest.mark.parametrize("raised, verdict", [(None, "UNDECIDED"), (True, "CONFIRMED"), (False, "REFUTED")])
def test_a_striped_state_raised_to_an_unstriped_torque_decides_the_threshold_claim(report, tmp_path, raised,
                                                                                  verdict):
    """A random start unstriped at a torque above a striped one leaves the threshold claim open
    until a striped state is raised to that torque (stage strengthen): bands that survive there
    mean a late onset (confirmed), bands that dissolve mean the striped range ends (refuted)."""
    pts = [_point(report, tmp_path, s, 10.0, 0.1, striped=st, torque=t)
           for s, t, st in ((1, 0.0, False), (2, 20.0, True), (3, 80.0, False))]
    data = tmp_path / "data"
    data.mkdir()
    if raised is not None:
        d = data / "strengthen" / "torque=80"
        d.mkdir(parents=True)
        (d / "summary.json").write_text(json.dumps({
            "status": "completed", "phi": 0.5, "strain": 400.0, "stripes": {"striped": raised},
            "scene": {"interactions": {"active_torque": {"torque": 80.0}}}}))
        (d / "series.csv").write_text("strain,striped,s_y\n300,1,120\n350,1,90\n400,1,80\n")
    claims = report.verdicts(report.combine(pts), {}, report.theory_alpha(), data)
    claim, v, why = claims[0]
    assert "threshold" in claim
    assert v == getattr(report, verdict)
    assert "phi 0.5: at or below 20" in why
    if raised is not None:
        assert f"to 80 {'still striped' if raised else 'not striped'} after 100 units of strain" in why
        assert "S(k*_y) 120 -> 80" in why


def test_the_band_count_history_names_a_run_whose_count_fell_and_the_smallest_gap(report, tmp_path):
    """A merge lowers m* for good: the first and last tenth of the striped frames (medians) are
    compared per run; unstriped frames (before the bands formed) do not count."""
    def with_modes(seed, modes, gaps):
        p = _point(report, tmp_path, seed, 10.0, 0.1)
        rows = ["strain,striped,mode,gap"] + [f"{i},0,3,nan" for i in range(5)] + [
            f"{5 + i},1,{m},{g}" for i, (m, g) in enumerate(zip(modes, gaps))]
        (p.path / "series.csv").write_text("\n".join(rows) + "\n")
        return p

    kept = with_modes(1, [6] * 20, [8.0] * 20)
    merged = with_modes(2, [6] * 10 + [5] * 10, [8.0] * 19 + [1.5])
    out = report.band_count_history(report.combine([kept]) + report.combine([merged]))
    assert "in 1 of 2 striped runs" in out
    assert "seed 2: 6 -> 5" in out and "seed 1:" not in out
    assert "smallest gap in any striped frame is 1.5 a" in out and "seed 2" in out.split("smallest gap")[1]
    assert report.band_count_history(report.combine([with_modes(3, [6] * 5, [8.0] * 5)])) == ""  # too few frames


def test_the_negative_torque_verdict_splits_by_measure_and_phi(report, tmp_path):
    """eta and eta_rot at T~_A < 0 against -T~_A, beyond 2 combined sigma: lower in every pair for
    both measures confirms; a measure lower at one phi and higher at another names both phi and
    leaves the claim undecided; higher everywhere for both refutes."""
    def pt(seed, phi, torque, eta, eta_rot):
        summ = {"status": "completed", "phi": phi, "seed": seed, "n": 3000, "strain": 100.0,
                "scene": {"flow": {"kind": "simple_shear", "rate": 1.0},
                          "interactions": {"active_torque": {"torque": torque}}},
                "stripes": {"striped": False},
                "rheology": {"eta": {"mean": eta, "err": 0.01}, "eta_rot": {"mean": eta_rot, "err": 0.01}}}
        d = tmp_path / f"n{seed}"
        d.mkdir()
        (d / "summary.json").write_text(json.dumps(summ))
        return report.Point("x", d.name, d, summ, torque, phi, seed, 3000, 100.0, "simple_shear", 1.0)

    def pairs(points):
        comb = report.combine(points)
        return [(c, d) for c in comb for d in comb if c.phi == d.phi and c.torque < 0 and d.torque == -c.torque]

    split = pairs([pt(1, 0.3, -60.0, 1.0, 0.2), pt(2, 0.3, 60.0, 0.9, 0.3),
                   pt(3, 0.5, -60.0, 1.2, 1.0), pt(4, 0.5, 60.0, 2.3, 1.7)])
    v, why = report.negative_torque_verdict(split)
    assert v == report.UNDECIDED
    assert "eta lower at the negative torque beyond 2 sigma in 1 of 2 pairs, higher in 1" in why
    assert "it holds at phi 0.5 and reverses at phi 0.3" in why
    assert "eta_rot lower at the negative torque beyond 2 sigma in 2 of 2 pairs" in why
    both = pairs([pt(5, 0.5, -20.0, 1.0, 1.0), pt(6, 0.5, 20.0, 2.0, 2.0)])
    assert report.negative_torque_verdict(both)[0] == report.CONFIRMED
    within = pairs([pt(7, 0.5, -20.0, 1.0, 1.0), pt(8, 0.5, 20.0, 1.02, 2.0)])  # eta differs by < 2 sigma
    assert report.negative_torque_verdict(within)[0] == report.UNDECIDED
    higher = pairs([pt(9, 0.5, -20.0, 2.0, 2.0), pt(10, 0.5, 20.0, 1.0, 1.0)])
    assert report.negative_torque_verdict(higher)[0] == report.REFUTED


def test_the_phi_term_of_the_width_fit_recovers_a_known_dependence(report, tmp_path):
    """The nested fit L = p0 T + p1 + c (phi - 0.4): on widths built exactly from that law it
    returns (p0, p1, c) to round-off, and c = 0 on widths that do not depend on phi."""
    def pt(seed, phi, torque, width):
        summ = {"status": "completed", "phi": phi, "seed": seed, "n": 3000, "strain": 100.0,
                "scene": {"flow": {"kind": "simple_shear", "rate": 1.0},
                          "interactions": {"active_torque": {"torque": torque}}},
                "stripes": {"striped": True, "width_mode": width, "width_mode_err": 0.1}}
        d = tmp_path / f"w{seed}"
        d.mkdir()
        (d / "summary.json").write_text(json.dumps(summ))
        return report.Point("x", d.name, d, summ, torque, phi, seed, 3000, 100.0, "simple_shear", 1.0)

    grid = [(phi, t) for phi in (0.3, 0.4, 0.5) for t in (20.0, 40.0, 60.0)]
    dep = report.combine([pt(i, phi, t, 0.25 * t + 3.0 + 8.0 * (phi - 0.4)) for i, (phi, t) in enumerate(grid)])
    g = report.fit_width_phi(dep, "width_mode")
    assert g["n"] == 9
    np.testing.assert_allclose(g["p"], [0.25, 3.0, 8.0], rtol=1e-9, atol=1e-9)
    assert g["chi2"] < 1e-12
    flat = report.combine([pt(100 + i, phi, t, 0.25 * t + 3.0) for i, (phi, t) in enumerate(grid)])
    h = report.fit_width_phi(flat, "width_mode")
    assert abs(h["p"][2]) < 1e-9
    one_phi = [c for c in flat if c.phi == 0.5]
    assert report.fit_width_phi(one_phi, "width_mode") is None
