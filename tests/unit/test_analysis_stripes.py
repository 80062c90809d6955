"""Stripe detection: known bands are found with their number, width and area fraction;
random configurations are not striped; the verdict is blind to the Lees-Edwards tilt and
to x-translations; profile alignment recovers a known shift."""

import numpy as np
import pytest

from activesusp import Box, State
from activesusp.analysis import Frame, Profiles, Stripes, block_average, dominant_phase_shift
from activesusp.analysis.stripes import area_fraction_profile, wrapping_clusters


def hex_bands(k, rows, lx=20.0, ly=40.0, xy=0.0, shift=(0.0, 0.0), jitter=0.0, seed=0):
    """k bands of ``rows`` close-packed rows of unit disks (x spacing 2, row spacing sqrt 3),
    band b starting at y = b Ly / k. Band extent (k rows) = (rows - 1) sqrt 3 + 2."""
    pos = []
    for b in range(k):
        for r in range(rows):
            pos += [(x, b * ly / k + 1.0 + r * np.sqrt(3)) for x in np.arange(0, lx, 2.0) + (r % 2)]
    pos = np.array(pos) + shift
    pos += jitter * np.random.default_rng(seed).standard_normal(pos.shape)
    return State(pos=pos, radius=np.ones(len(pos)), box=Box.rectangle(lx, ly, xy))


@pytest.mark.parametrize("k, rows", [(1, 6), (2, 4), (3, 3), (4, 2)])
def test_known_bands(k, rows):
    st = hex_bands(k, rows, jitter=0.05)
    s = Stripes().compute(st)
    extent = (rows - 1) * np.sqrt(3) + 2.0
    assert s.striped
    assert s.n_stripes == k and s.mode == k
    assert abs(s.width - extent) < 2.0  # within one particle diameter
    assert abs(s.gap - (40.0 / k - extent)) < 2.0
    exact_phi_in = rows * np.pi / (2.0 * extent)  # disk area per unit length / band extent
    assert abs(s.phi_in - exact_phi_in) < 0.04
    assert s.n_clusters == k
    assert s.in_band.all()


def test_profile_integrates_to_area_fraction():
    st = State.random(150, 0.4, radii=(1.0, 1.4), seed=3)
    y, phi = area_fraction_profile(Frame.from_state(st), 400)
    assert phi.mean() == pytest.approx(st.area_fraction, rel=1e-3)


@pytest.mark.parametrize("seed", range(4))
def test_random_is_not_striped(seed):
    s = Stripes().compute(State.random(400, 0.5, seed=seed))
    assert not s.striped
    assert s.s_y < s.s_threshold and s.n_stripes == 0
    assert len(s.runs) >= 1  # the naive run count alone would report bands


@pytest.mark.parametrize("xy, dx", [(0.0, 7.3), (0.31, 0.0), (-0.45, 3.1), (0.5, 11.0)])
def test_verdict_invariant_under_tilt_and_translation(xy, dx):
    ref = Stripes().compute(hex_bands(2, 4, jitter=0.05))
    s = Stripes().compute(hex_bands(2, 4, xy=xy, shift=(dx, 0.0), jitter=0.05))
    assert s.striped == ref.striped
    assert s.n_stripes == ref.n_stripes and s.n_clusters == ref.n_clusters
    assert s.width == pytest.approx(ref.width) and s.s_y == pytest.approx(ref.s_y)
    for seed in range(2):
        st = State.random(300, 0.5, seed=seed)
        tilted = State(pos=st.pos + [dx, 0.0], radius=st.radius, box=Box.rectangle(st.box.lx, st.box.ly, xy))
        a, b = Stripes().compute(st), Stripes().compute(tilted)
        assert a.striped == b.striped is False
        assert b.s_y == pytest.approx(a.s_y)


def test_cluster_wrapping_uses_tilted_image():
    """A chain of touching disks along a2 = (xy Ly, Ly) wraps along a2, not along a1."""
    ly, xy = 20.0, 0.4
    box = Box.rectangle(30.0, ly, xy)
    t = np.linspace(0, 1, 10, endpoint=False)[:, None]
    st = State(pos=t * box.h[:, 1], radius=np.full(10, 0.5 * np.hypot(*box.h[:, 1]) / 10 + 1e-3), box=box)
    _, wraps = wrapping_clusters(Frame.from_state(st), 0.01)
    assert wraps.tolist() == [[False, True]]


def test_alignment_recovers_shift():
    st = hex_bands(2, 4)
    f = Frame.from_state(st)
    s0 = dominant_phase_shift(f.y, 40.0, 2)
    for shift in (3.7, 12.2):
        moved = Frame.from_state(hex_bands(2, 4, shift=(0.0, shift)))
        s1 = dominant_phase_shift(moved.y, 40.0, 2)
        d = (s1 - s0 - shift) % 20.0  # modulo the period Ly / m
        assert min(d, 20.0 - d) < 1e-8
    # averaging shifted copies keeps the band contrast only with alignment
    frames = [Frame.from_state(hex_bands(2, 4, shift=(0.0, s))) for s in (0.0, 3.0, 6.5, 9.0)]
    aligned, lab = Profiles(nbins=200).compute(frames), Profiles(nbins=200, align=False).compute(frames)
    single = Profiles(nbins=200).compute(frames[:1])
    assert np.allclose(aligned.phi, single.phi, atol=1e-9)
    assert lab.phi.max() < 0.8 * aligned.phi.max()


def test_profiles_velocity_and_spin():
    st = hex_bands(2, 4)
    st.vel = np.stack([1.0 * st.pos[:, 1] + 0.3, np.zeros(st.n)], 1)  # affine + uniform 0.3
    st.omega = np.full(st.n, 2.0)
    p = Profiles(nbins=80).compute(Frame.from_state(st, rate=1.0, omega0=4.0))
    ok = np.isfinite(p.disturbance)
    assert np.allclose(p.disturbance[ok], 0.3) and np.allclose(p.omega_rel[ok], 0.5)
    assert np.allclose(p.ux[ok], p.y[ok] + 0.3)
    assert p.number_density.sum() * 20.0 * 40.0 / 80 == pytest.approx(st.n)


def test_one_block_average_for_rheology_and_microstructure():
    """analysis.block_average is the rheology's blocking estimate (issue 15: one function)."""
    from activesusp.analysis import averaging

    assert block_average is averaging.block_average
    rng = np.random.default_rng(0)
    v = rng.normal(2.0, 1.0, 10000)
    m, e, _ = block_average(v)
    assert abs(m - 2.0) < 4 * e and 0.9 / 100 < e < 1.1 / 100  # white noise: 1/sqrt(n)
    assert np.isnan(block_average([1.0]).err)


def test_long_wave_peak_sees_bands_in_any_cell_and_not_in_random_states():
    """Bands give S_max ~ N with k normal to them, also when the cell is a rotated
    (Kraynik-Reinelt-like) lattice; random states stay at a few units."""
    from activesusp import Box, State
    from activesusp.analysis.frames import Frame
    from activesusp.analysis.stripes import long_wave_peak

    for seed in range(3):
        st = State.random(400, 0.5, seed=seed)
        s, _ = long_wave_peak(Frame(box=st.box, pos=st.pos, radius=st.radius))
        assert s < 12.0
    # two bands along x in a square box of side 40: particles only in |y - 10|, |y - 30| < 4
    rng = np.random.default_rng(1)
    L = 40.0
    y = np.concatenate([rng.uniform(6, 14, 300), rng.uniform(26, 34, 300)])
    pos = np.stack([rng.uniform(0, L, 600), y], axis=1)
    for theta in (0.0, 0.55):
        R = np.array([[np.cos(theta), -np.sin(theta)], [np.sin(theta), np.cos(theta)]])
        box = Box(R @ np.array([[L, 0.0], [0.0, L]]))
        f = Frame(box=box, pos=pos @ R.T, radius=np.full(600, 0.3))
        s, k = long_wave_peak(f)
        assert s > 100.0
        normal = R @ np.array([0.0, 1.0])
        assert abs(abs(k @ normal) / np.hypot(*k) - 1.0) < 1e-9  # k normal to the bands


def _series(strain, s_y, striped):
    n = len(strain)
    z = np.zeros(n)
    return {"strain": np.asarray(strain, float), "s_y": np.asarray(s_y, float),
            "striped": np.asarray(striped, float), "count": z, "width": z, "gap": z, "phi_in": z,
            "s_x": z + 1.0, "contrast": z, "n_clusters": z}


def test_stripe_onset_recovers_an_exact_exponential_growth():
    from activesusp.analysis.stripes import stripe_onset

    g = np.arange(0.0, 60.0, 0.5)
    sigma = 0.12
    s_y = np.where(g < 10.0, 1.0, np.exp(sigma * (g - 10.0)))  # noise level 1, then e^{sigma (g - 10)}
    out = stripe_onset(_series(g, s_y, s_y >= 10.0))
    assert out["growth_rate"] == pytest.approx(sigma, rel=1e-3)  # the one noise frame at the start of the window
    assert out["growth_window"][1] == pytest.approx(g[np.argmax(s_y >= 10.0)])
    onset = g[np.argmax(s_y >= 10.0)]
    assert out["onset_reached"] and out["onset"] == onset == out["first_striped"]
    # a pure exponential from the first frame: the fit is exact
    s2 = 0.5 * np.exp(sigma * g)
    assert stripe_onset(_series(g, s2, s2 >= 10))["growth_rate"] == pytest.approx(sigma, rel=1e-12)


def test_stripe_onset_needs_the_verdict_to_persist():
    from activesusp.analysis.stripes import stripe_onset

    g = np.arange(0.0, 20.0, 0.5)
    striped = (g >= 5.0) & (g != 6.0)  # flickers out once at 6, then holds
    out = stripe_onset(_series(g, np.ones_like(g), striped), persist=2.0)
    assert out["first_striped"] == 5.0
    assert out["onset"] == 6.5
    # never long enough before the end of the run: not reached, with the lower bound
    out = stripe_onset(_series(g, np.ones_like(g), g >= 18.5), persist=2.0)
    assert not out["onset_reached"] and np.isnan(out["onset"]) and out["onset_lower_bound"] == 19.5
    assert np.isnan(out["growth_rate"])  # S never reached the threshold


def test_over_seeds_is_the_mean_and_its_standard_error():
    from activesusp.analysis.stripes import over_seeds

    m, e, n = over_seeds([1.0, 3.0, float("nan")])
    assert (m, n) == (2.0, 2) and e == pytest.approx(np.std([1.0, 3.0], ddof=1) / np.sqrt(2))
    assert np.isnan(over_seeds([4.0])[1]) and over_seeds([])[2] == 0


@pytest.mark.parametrize("k, rows, wide", [(2, 8, True), (4, 2, False)])
def test_the_mean_level_width_moves_with_the_filling_fraction(k, rows, wide):
    """Two definitions of the band width on known bands: the half level gives the extent; the
    mean level crosses inside bands wider than half the period (narrower width) and outside
    narrower ones (wider width), as the module docstring derives; the count of both agrees
    with the dominant mode of S(k_y)."""
    st = hex_bands(k, rows, jitter=0.05)
    s = Stripes().compute(st)
    extent = (rows - 1) * np.sqrt(3) + 2.0
    period = 40.0 / k
    assert (extent > period / 2) == wide
    assert s.striped and s.count_matches_mode and s.n_stripes_mean == k
    assert abs(s.width - extent) < 2.0
    if wide:
        assert s.width_mean < s.width
    else:
        assert s.width_mean > s.width
    summ = s.summary()
    assert summ["width_mean"] == s.width_mean and summ["count_mean"] == k and summ["count_matches_mode"]


@pytest.mark.parametrize("k, rows", [(1, 6), (2, 4), (3, 3), (4, 2), (2, 8), (1, 12)])
def test_the_mode_widths_recover_known_bands_in_empty_gaps(k, rows):
    """N_s = m* definitions on bands of known extent L in empty gaps, filling f = k L / Ly of
    the box. The smoothed profile (Gaussian, sigma = 1 a) of a sharp band crosses its mean level
    (f phi_in) at sigma Phi^-1(1 - f) outside each edge, so the length above the mean per band
    is L - 2 sigma Phi^-1(f) (wider for f < 1/2, narrower for f > 1/2); the disks' round edges
    add a few tenths of a. The conservation width phi Ly / (phi_in_mode m*) is the band's mass
    per length over the density above the mean: equal to it where the region above the mean holds
    the whole band (f < 1/2), larger where it lies inside the band."""
    from scipy.stats import norm

    st = hex_bands(k, rows, jitter=0.05)
    s = Stripes().compute(st)
    extent = (rows - 1) * np.sqrt(3) + 2.0
    fill = k * extent / 40.0
    predicted = extent - 2.0 * s.smoothing * norm.ppf(fill)
    assert s.striped and s.mode == k
    assert abs(s.width_mode - predicted) < 0.3
    # conservation holds by construction: phi Ly = phi_in N_s L_s
    assert s.phi_in_mode * s.mode * s.width_conservation == pytest.approx(s.profile.mean() * 40.0)
    if fill < 0.5:
        assert s.width_conservation == pytest.approx(s.width_mode, rel=0.02)
    else:
        assert s.width_mode < s.width_conservation <= extent + 0.3


def test_the_mode_widths_follow_the_mode_when_the_runs_miscount():
    """A band split by a thin dip (two runs at the half level) is still one band of the mode."""
    st = hex_bands(2, 6, jitter=0.02)
    pos = st.pos.copy()
    keep = ~((np.abs(pos[:, 1] - (1.0 + 2.5 * np.sqrt(3))) < 0.5) & (np.arange(len(pos)) % 2 == 0))
    st = State(pos=pos[keep], radius=np.ones(keep.sum()), box=st.box)
    s = Stripes().compute(st)
    assert s.mode == 2
    extent = 5 * np.sqrt(3) + 2.0
    assert abs(s.width_mode - extent) < 1.5


def _kr_frames(banded: bool, n=600, frames=6, seed=0):
    """Frames in a Kraynik-Reinelt cell (rotated: the lab y axis is not a lattice direction):
    uniform positions, or four bands parallel to the lattice vector a1 (the second fractional
    coordinate confined to four slabs), i.e. a density wave along the reciprocal vector 4 b2."""
    from activesusp.flows.planar_extension import kr_cell

    h = kr_cell(40.0, 0.3)
    rng = np.random.default_rng(seed)
    out = []
    for t in range(frames):
        s = rng.random((n, 2))
        if banded:
            s[:, 1] = (np.floor(s[:, 1] * 4) + 0.4 * rng.random(n)) / 4
        out.append(Frame(box=Box(h), pos=s @ h.T, radius=np.full(n, 0.5), strain=float(t)))
    return out


@pytest.mark.parametrize("banded", [False, True])
def test_the_verdict_in_a_kraynik_reinelt_cell_is_the_long_wave_peak(banded):
    """In a cell whose y axis is not a lattice direction (planar extension) the y-profile measures
    do not apply: the verdict is the strongest long-wave mode in any direction, which bands along
    a lattice vector make O(N) and a uniform state leaves O(1)."""
    from activesusp.analysis.commands import microstructure

    st = microstructure(_kr_frames(banded), start=0.0)["stripes"]
    assert st["shear_cell"] is False
    assert st["striped"] is banded
    assert (st["long_wave_s"] > 100) if banded else (st["long_wave_s"] < 10)
