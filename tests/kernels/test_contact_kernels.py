"""Contact kernels against the plain-NumPy reference, plus a few exact-physics checks.

Runs with and without numba (CI repeats tests/kernels with NUMBA_DISABLE_JIT=1).
"""

from __future__ import annotations

import numpy as np
import pytest

from activesusp._kernels import contact as K
from activesusp.testing import reference_contact as R

RTOL = 1e-12


def random_system(seed, N=25, P=60, frac_contact=0.7, polydisperse=True):
    """N particles, P distinct pairs (i < j); most overlap by up to 5% of the smaller radius."""
    rng = np.random.default_rng(seed)
    radius = rng.uniform(0.5, 1.5, N) if polydisperse else np.ones(N)
    iu, ju = np.triu_indices(N, 1)
    sel = rng.choice(iu.size, P, replace=False)
    pi, pj = iu[sel].astype(np.int64), ju[sel].astype(np.int64)
    amin = np.minimum(radius[pi], radius[pj])
    contact = rng.random(P) < frac_contact
    h = np.where(contact, -rng.uniform(0.0, 0.05, P) * amin, rng.uniform(0.0, 0.2, P))
    dist = radius[pi] + radius[pj] + h
    theta = rng.uniform(0, 2 * np.pi, P)
    n = np.stack([np.cos(theta), np.sin(theta)], axis=1)
    rij = dist[:, None] * n
    t = np.stack([-n[:, 1], n[:, 0]], axis=1)
    stretch = rng.uniform(-0.03, 0.03, P)[:, None] * t
    L = rng.uniform(-1, 1, (2, 2))
    delta = rng.uniform(-1, 1, 3 * N)
    return dict(pi=pi, pj=pj, rij=rij, dist=dist, radius=radius, stretch=stretch, L=L,
                delta=delta, rng=rng)


@pytest.fixture(params=[0, 1, 2])
def system(request):
    return random_system(request.param)


def test_springs_match_reference(system):
    s = system
    N, P = s["radius"].size, s["pi"].size
    for kt in (0.0, 700.0):
        F = np.zeros((N, 2))
        T = np.zeros(N)
        fn = np.full(P, np.nan)
        ft = np.full((P, 2), np.nan)
        K.contact_springs(s["pi"], s["pj"], s["rij"], s["dist"], s["radius"], s["stretch"],
                          1000.0, kt, F, T, fn, ft)
        Fr, Tr, fnr, ftr = R.contact_springs(s["pi"], s["pj"], s["rij"], s["dist"], s["radius"],
                                             s["stretch"], 1000.0, kt)
        np.testing.assert_allclose(F, Fr, rtol=RTOL, atol=1e-12)
        np.testing.assert_allclose(T, Tr, rtol=RTOL, atol=1e-12)
        np.testing.assert_allclose(fn, fnr, rtol=RTOL, atol=0)
        np.testing.assert_allclose(ft, ftr, rtol=RTOL, atol=0)
        assert np.all(fn <= 0.0)


def test_springs_accumulate(system):
    """The kernel adds into F and T (it does not overwrite them)."""
    s = system
    N, P = s["radius"].size, s["pi"].size
    F0 = s["rng"].normal(size=(N, 2))
    T0 = s["rng"].normal(size=N)
    F, T = F0.copy(), T0.copy()
    K.contact_springs(s["pi"], s["pj"], s["rij"], s["dist"], s["radius"], s["stretch"],
                      100.0, 50.0, F, T, np.zeros(P), np.zeros((P, 2)))
    Fr, Tr, _, _ = R.contact_springs(s["pi"], s["pj"], s["rij"], s["dist"], s["radius"],
                                     s["stretch"], 100.0, 50.0)
    np.testing.assert_allclose(F - F0, Fr, rtol=1e-10, atol=1e-12)
    np.testing.assert_allclose(T - T0, Tr, rtol=1e-10, atol=1e-12)


@pytest.mark.parametrize("gamma_t", [0.0, 2.5])
def test_dashpot_blocks_match_reference(system, gamma_t):
    s = system
    N, P = s["radius"].size, s["pi"].size
    blocks = np.zeros((P, 6, 6))
    F = np.zeros((N, 2))
    T = np.zeros(N)
    K.contact_dashpot_blocks(s["pi"], s["pj"], s["rij"], s["dist"], s["radius"], 3.0, gamma_t,
                             s["L"], blocks, F, T)
    Br, Fr, Tr = R.contact_dashpot_blocks(s["pi"], s["pj"], s["rij"], s["dist"], s["radius"], 3.0,
                                          gamma_t, s["L"])
    np.testing.assert_allclose(blocks, Br, rtol=1e-12, atol=1e-13)
    np.testing.assert_allclose(F, Fr, rtol=1e-12, atol=1e-13)
    np.testing.assert_allclose(T, Tr, rtol=1e-12, atol=1e-13)


@pytest.mark.parametrize("mu", [np.inf, 1.0, 0.0])
def test_advance_stretch_matches_reference(system, mu):
    s = system
    rng = s["rng"]
    P = s["pi"].size
    # new geometry: small rotation and change of the centre distance during the step
    dphi = rng.uniform(-0.05, 0.05, P)
    c, sn = np.cos(dphi), np.sin(dphi)
    rot = np.stack([c * s["rij"][:, 0] - sn * s["rij"][:, 1], sn * s["rij"][:, 0] + c * s["rij"][:, 1]], 1)
    scale = 1.0 + rng.uniform(-0.01, 0.01, P)
    rij_new = rot * scale[:, None]
    dist_new = s["dist"] * scale
    out = np.full((P, 2), np.nan)
    args = (s["pi"], s["pj"], s["rij"], s["dist"], rij_new, dist_new, s["radius"], s["stretch"],
            s["delta"], s["L"], 0.01, 1000.0, 700.0, mu)
    K.advance_stretch(*args, out)
    ref = R.advance_stretch(*args)
    np.testing.assert_allclose(out, ref, rtol=1e-10, atol=1e-14)
    # in place (stretch_out is stretch) gives the same result
    xi = s["stretch"].copy()
    K.advance_stretch(*args[:7], xi, *args[8:], xi)
    np.testing.assert_allclose(xi, out, rtol=0, atol=0)


def _moved(s, rng, turn, stretch_by):
    P = s["pi"].size
    dphi = rng.uniform(-turn, turn, P)
    c, sn = np.cos(dphi), np.sin(dphi)
    rot = np.stack([c * s["rij"][:, 0] - sn * s["rij"][:, 1], sn * s["rij"][:, 0] + c * s["rij"][:, 1]], 1)
    return rot * stretch_by[:, None], s["dist"] * stretch_by


def _heun_case(s, mu):
    """heun_stretch's arguments for a step of the system, with pairs that open at the predicted
    geometry only (the mean-velocity branch)."""
    rng = s["rng"]
    P = s["pi"].size
    lo = s["radius"][s["pi"]] + s["radius"][s["pj"]]
    rij_p, dist_p = _moved(s, rng, 0.05, 1.0 + rng.uniform(-0.01, 0.01, P))
    opening = (s["dist"] < lo) & (rng.uniform(size=P) < 0.3)
    f = np.where(opening, (lo + 0.01) / s["dist"], 1.0)
    rij_p, dist_p = rij_p * f[:, None], dist_p * f
    rij_n, dist_n = _moved(s, rng, 0.05, 1.0 + rng.uniform(-0.01, 0.01, P))
    assert np.any(opening & (dist_n < lo))
    delta_p = s["delta"] + rng.normal(scale=0.3, size=s["delta"].shape)
    xi_p = R.advance_stretch(s["pi"], s["pj"], s["rij"], s["dist"], rij_p, dist_p, s["radius"], s["stretch"],
                             s["delta"], s["L"], 0.01, 1000.0, 700.0, mu)
    L_p = s["L"] * 1.1
    return (s["pi"], s["pj"], s["rij"], s["dist"], rij_p, dist_p, rij_n, dist_n, s["radius"], s["stretch"], xi_p,
            s["delta"], delta_p, s["L"], L_p, 0.01, 1000.0, 700.0, mu)


@pytest.mark.parametrize("mu", [np.inf, 0.5])
def test_heun_stretch_matches_reference(system, mu):
    """Including pairs that open at the predicted geometry only (the mean-velocity branch)."""
    args = _heun_case(system, mu)
    np.testing.assert_allclose(K.heun_stretch(*args), R.heun_stretch(*args), rtol=1e-10, atol=1e-14)


@pytest.mark.parametrize("mu", [np.inf, 0.5])
def test_heun_stretch_is_its_advance_stretch_passes_exactly(system, mu):
    """The one-pass kernel is, to the last bit, the four passes of advance_stretch it stands
    for: the start stretch rotated to the new geometry, the Euler step from the prediction,
    their mean, the mean-velocity update for a pair open at the prediction only, and (finite
    mu) the Coulomb cap at the new geometry (so trajectories do not depend on the fusion)."""
    (pi, pj, rij, dist, rij_p, dist_p, rij_n, dist_n, radius, xi0, xi_p, delta, delta_p, L, L_p, dt, kn, kt,
     mu) = _heun_case(system, mu)
    P = pi.size

    def adv(r0, d0, r1, d1, xi, dl, LL, step, m):
        out = np.empty((P, 2))
        K.advance_stretch(pi, pj, r0, d0, r1, d1, radius, xi, dl, LL, step, kn, kt, m, out)
        return out

    new = 0.5 * (adv(rij, dist, rij_n, dist_n, xi0, delta, L, 0.0, np.inf)
                 + adv(rij_p, dist_p, rij_n, dist_n, xi_p, delta_p, L_p, dt, mu))
    lo = radius[pi] + radius[pj]
    odd = (dist - lo < 0.0) & (dist_p - lo >= 0.0) & (dist_n - lo < 0.0)
    assert odd.any()
    new[odd] = adv(rij, dist, rij_n, dist_n, xi0, 0.5 * (delta + delta_p), L, dt, mu)[odd]
    if np.isfinite(mu):
        new = adv(rij_n, dist_n, rij_n, dist_n, new.copy(), delta, L, 0.0, mu)
    got = K.heun_stretch(pi, pj, rij, dist, rij_p, dist_p, rij_n, dist_n, radius, xi0, xi_p, delta, delta_p, L,
                         L_p, dt, kn, kt, mu)
    np.testing.assert_array_equal(got, new)


def test_energy_stats_match_reference(system):
    s = system
    a = (s["pi"], s["pj"], s["dist"], s["radius"], s["stretch"])
    assert K.contact_energy(*a, 1000.0, 300.0) == pytest.approx(R.contact_energy(*a, 1000.0, 300.0), rel=RTOL)
    got = K.contact_stats(*a)
    ref = R.contact_stats(*a)
    assert got[0] == pytest.approx(ref[0], rel=RTOL)
    assert got[1] == pytest.approx(ref[1], rel=RTOL)
    assert got[2] == ref[2]


def test_dissipation_and_pair_forces_match_reference(system):
    s = system
    g = (s["pi"], s["pj"], s["rij"], s["dist"], s["radius"])
    w = K.dissipation(*g, 3.0, 1.5, s["L"], s["delta"])
    assert w == pytest.approx(R.dissipation(*g, 3.0, 1.5, s["L"], s["delta"]), rel=RTOL)
    assert w > 0.0
    f, t = K.contact_pair_forces(*g, s["stretch"], 1000.0, 700.0, 3.0, 1.5, s["L"], s["delta"])
    fr, tr = R.contact_pair_forces(*g, s["stretch"], 1000.0, 700.0, 3.0, 1.5, s["L"], s["delta"])
    np.testing.assert_allclose(f, fr, rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(t, tr, rtol=1e-12, atol=1e-12)


def test_pair_forces_are_the_solve_force_law(system):
    """Summed pair forces == springs + (-blocks @ V + affine rhs), i.e. what the solve uses."""
    s = system
    N, P = s["radius"].size, s["pi"].size
    g = (s["pi"], s["pj"], s["rij"], s["dist"], s["radius"])
    F = np.zeros((N, 2))
    T = np.zeros(N)
    K.contact_springs(*g, s["stretch"], 1000.0, 700.0, F, T, np.zeros(P), np.zeros((P, 2)))
    blocks = np.zeros((P, 6, 6))
    K.contact_dashpot_blocks(*g, 3.0, 1.5, s["L"], blocks, F, T)
    D = s["delta"].reshape(N, 3)
    V = np.concatenate([D[s["pi"]], D[s["pj"]]], axis=1)
    law = -np.einsum("pab,pb->pa", blocks, V)
    np.add.at(F, s["pi"], law[:, 0:2])
    np.add.at(T, s["pi"], law[:, 2])
    np.add.at(F, s["pj"], law[:, 3:5])
    np.add.at(T, s["pj"], law[:, 5])
    f, t = K.contact_pair_forces(*g, s["stretch"], 1000.0, 700.0, 3.0, 1.5, s["L"], s["delta"])
    Fp = np.zeros((N, 2))
    Tp = np.zeros(N)
    np.add.at(Fp, s["pi"], f)
    np.add.at(Fp, s["pj"], -f)
    np.add.at(Tp, s["pi"], t[:, 0])
    np.add.at(Tp, s["pj"], t[:, 1])
    np.testing.assert_allclose(F, Fp, rtol=1e-11, atol=1e-10)
    np.testing.assert_allclose(T, Tp, rtol=1e-11, atol=1e-10)


def test_no_contact_no_force():
    s = random_system(7, frac_contact=0.0)
    N, P = s["radius"].size, s["pi"].size
    g = (s["pi"], s["pj"], s["rij"], s["dist"], s["radius"])
    F = np.zeros((N, 2))
    T = np.zeros(N)
    blocks = np.zeros((P, 6, 6))
    K.contact_springs(*g, s["stretch"], 1e3, 1e3, F, T, np.ones(P), np.ones((P, 2)))
    K.contact_dashpot_blocks(*g, 1.0, 1.0, s["L"], blocks, F, T)
    assert not F.any() and not T.any() and not blocks.any()
    assert K.contact_energy(s["pi"], s["pj"], s["dist"], s["radius"], s["stretch"], 1e3, 1e3) == 0.0
    assert K.contact_stats(s["pi"], s["pj"], s["dist"], s["radius"], s["stretch"]) == (0.0, 0.0, 0)
    assert K.dissipation(*g, 1.0, 1.0, s["L"], s["delta"]) == 0.0


def test_stats_use_smaller_radius():
    """Two pairs with known overlaps: -h = 3% and 1% of the smaller radius."""
    radius = np.array([0.5, 1.5, 1.0, 1.0])
    pi = np.array([0, 2])
    pj = np.array([1, 3])
    dist = np.array([2.0 - 0.03 * 0.5, 2.0 - 0.01])
    stretch = np.array([[0.0, 0.01], [0.004, 0.003]])  # |xi| = 0.01 and 0.005
    mh, mx, n = K.contact_stats(pi, pj, dist, radius, stretch)
    assert n == 2
    assert mh == pytest.approx(0.03, rel=1e-12)
    assert mx == pytest.approx(0.02, rel=1e-12)


def test_spring_is_minus_energy_gradient():
    """Normal spring force on i == -dE/dx_i (E = k_n h^2 / 2), by central differences in r."""
    radius = np.array([0.7, 1.3])
    pi, pj = np.array([0]), np.array([1])
    r = np.array([[1.2, 1.5]])
    r *= (2.0 - 0.03) / np.linalg.norm(r)
    kn, eps = 500.0, 1e-6
    F = np.zeros((2, 2))
    K.contact_springs(pi, pj, r, np.linalg.norm(r, axis=1), radius, np.zeros((1, 2)), kn, 0.0,
                      F, np.zeros(2), np.zeros(1), np.zeros((1, 2)))
    grad = np.zeros(2)
    for a in range(2):
        e = np.zeros((1, 2))
        e[0, a] = eps
        ep = K.contact_energy(pi, pj, np.linalg.norm(r + e, axis=1), radius, np.zeros((1, 2)), kn, 0.0)
        em = K.contact_energy(pi, pj, np.linalg.norm(r - e, axis=1), radius, np.zeros((1, 2)), kn, 0.0)
        grad[a] = (ep - em) / (2 * eps)  # dE/dr; r = x_j - x_i so dE/dx_i = -dE/dr
    np.testing.assert_allclose(F[0], grad, rtol=1e-6)


def test_affine_slip_formula():
    """With Delta = 0 the slip is (I - n n)[E r + h Omega_inf x n] (derivation in the docstring)."""
    s = random_system(3, frac_contact=1.0)
    g = (s["pi"], s["pj"], s["rij"], s["dist"], s["radius"])
    P = s["pi"].size
    L = s["L"]
    E = 0.5 * (L + L.T)
    om = 0.5 * (L[1, 0] - L[0, 1])
    n = s["rij"] / s["dist"][:, None]
    t = np.stack([-n[:, 1], n[:, 0]], axis=1)
    h = s["dist"] - s["radius"][s["pi"]] - s["radius"][s["pj"]]
    expected = np.sum(t * (s["rij"] @ E.T), axis=1) + h * om  # U^(t) . t
    f, _ = K.contact_pair_forces(*g, s["stretch"], 0.0, 0.0, 0.0, 1.0, L, np.zeros_like(s["delta"]))
    np.testing.assert_allclose(np.sum(f * t, axis=1), expected, rtol=1e-12, atol=1e-14)
    np.testing.assert_allclose(np.sum(f * n, axis=1), 0.0, atol=1e-14)
    assert P > 0


def test_max_slip_speed_and_align_stretch_match_reference(system):
    s = system
    got = K.max_slip_speed(s["pi"], s["pj"], s["rij"], s["dist"], s["radius"], s["delta"], s["L"])
    ref = R.max_slip_speed(s["pi"], s["pj"], s["rij"], s["dist"], s["radius"], s["delta"], s["L"])
    assert got == pytest.approx(ref, rel=1e-12)
    n = s["radius"].size
    rng = np.random.default_rng(5)
    keep = rng.random(s["pi"].size) < 0.6  # a history holding some of the pairs, sorted by key
    keys = s["pi"][keep] * n + s["pj"][keep]
    order = np.argsort(keys)
    keys, hist = keys[order], s["stretch"][keep][order]
    out = np.full((s["pi"].size, 2), np.nan)
    K.align_stretch(keys, hist, s["pi"], s["pj"], n, out)
    np.testing.assert_array_equal(out, R.align_stretch(keys, hist, s["pi"], s["pj"], n))


def test_adapt_factor_piecewise():
    """The automatic-stiffness factor (per ADAPT_DT): grow with the overlap above half the
    target (capped at 5%), relax slowly under a quarter of it, else hold."""
    from activesusp._kernels.contact import adapt_factor

    target = 0.02
    for value, expected in [(0.0, 0.9995), (0.0049, 0.9995), (0.005, 1.0), (0.0099, 1.0), (0.01, 1.0),
                            (0.0104, 1.04), (0.0106, 1.05), (0.5, 1.05)]:
        assert adapt_factor(value, target) == pytest.approx(expected, rel=1e-12), value


# --- the study's contact model: spring scaling and the contact dashpot (LF_DEM) ----------------

def test_scaled_springs_energy_and_pair_forces_match_reference(system):
    s = system
    N, P = s["radius"].size, s["pi"].size
    g = (s["pi"], s["pj"], s["rij"], s["dist"], s["radius"])
    F, T = np.zeros((N, 2)), np.zeros(N)
    fn, ft = np.zeros(P), np.zeros((P, 2))
    K.contact_springs(*g, s["stretch"], 1000.0, 700.0, F, T, fn, ft, True)
    Fr, Tr, fnr, ftr = R.contact_springs(*g, s["stretch"], 1000.0, 700.0, scaled=True)
    np.testing.assert_allclose(F, Fr, rtol=RTOL, atol=1e-12)
    np.testing.assert_allclose(T, Tr, rtol=RTOL, atol=1e-12)
    np.testing.assert_allclose(fn, fnr, rtol=RTOL, atol=0)
    np.testing.assert_allclose(ft, ftr, rtol=RTOL, atol=0)
    e = K.contact_energy(s["pi"], s["pj"], s["dist"], s["radius"], s["stretch"], 1000.0, 300.0, True)
    assert e == pytest.approx(R.contact_energy(s["pi"], s["pj"], s["dist"], s["radius"], s["stretch"], 1000.0,
                                               300.0, scaled=True), rel=RTOL)
    f, t = K.contact_pair_forces(*g, s["stretch"], 1000.0, 700.0, 3.0, 1.5, s["L"], s["delta"], True)
    fr, tr = R.contact_pair_forces(*g, s["stretch"], 1000.0, 700.0, 3.0, 1.5, s["L"], s["delta"], scaled=True)
    np.testing.assert_allclose(f, fr, rtol=1e-11, atol=1e-11)
    np.testing.assert_allclose(t, tr, rtol=1e-11, atol=1e-11)


def test_scaling_is_exactly_by_the_mean_radius(system):
    """Scaled springs of a pair equal the unscaled ones times (a_i + a_j)/2, bit for bit for unit radii."""
    s = random_system(7, polydisperse=False)
    N, P = s["radius"].size, s["pi"].size
    out = []
    for scaled in (False, True):
        F, T = np.zeros((N, 2)), np.zeros(N)
        K.contact_springs(s["pi"], s["pj"], s["rij"], s["dist"], s["radius"], s["stretch"], 1000.0, 700.0,
                          F, T, np.zeros(P), np.zeros((P, 2)), scaled)
        out.append((F, T))
    assert np.array_equal(out[0][0], out[1][0]) and np.array_equal(out[0][1], out[1][1])


@pytest.mark.parametrize("cn,ct", [(40.0, 6.9), (1000.0, 0.0), (0.0, 3.0)])
def test_jo_dashpot_blocks_match_reference(system, cn, ct):
    s = system
    N, P = s["radius"].size, s["pi"].size
    g = (s["pi"], s["pj"], s["rij"], s["dist"], s["radius"])
    blocks, F, T = np.zeros((P, 6, 6)), np.zeros((N, 2)), np.zeros(N)
    K.jo_dashpot_blocks(*g, cn, ct, s["L"], blocks, F, T)
    Br, Fr, Tr = R.jo_dashpot_blocks(*g, cn, ct, s["L"])
    scale = max(cn, ct)
    np.testing.assert_allclose(blocks, Br, rtol=1e-12, atol=1e-13 * scale)
    np.testing.assert_allclose(F, Fr, rtol=1e-12, atol=1e-13 * scale)
    np.testing.assert_allclose(T, Tr, rtol=1e-12, atol=1e-13 * scale)
    # symmetric, positive semi-definite, and nothing for pairs with a gap
    np.testing.assert_allclose(blocks, np.transpose(blocks, (0, 2, 1)), atol=1e-12 * scale)
    assert min(np.linalg.eigvalsh(b).min() for b in blocks) >= -1e-10 * scale
    gap = s["dist"] - s["radius"][s["pi"]] - s["radius"][s["pj"]] >= 0
    assert np.all(blocks[gap] == 0.0)
    f, t = K.jo_dashpot_pair_forces(*g, cn, ct, s["L"], s["delta"])
    law = R.jo_dashpot_law(*g, cn, ct, s["L"], s["delta"])
    np.testing.assert_allclose(f, law[:, 0:2], rtol=1e-11, atol=1e-12 * scale)
    np.testing.assert_allclose(t, law[:, [2, 5]], rtol=1e-11, atol=1e-12 * scale)


def test_jo_dashpot_equals_lubrication_at_contact_for_equal_spheres():
    """With c_n = 1/delta and c_t = ln(1/delta) the study's dashpot is the lubrication block at
    contact, and for equal spheres its affine term (at the actual separation, torques a n x F)
    tends to lubrication's R'_L : E (lever a_i + a_j, Y^G/Y^H) as the overlap -> 0: the two
    models differ by O(|xi|) there (reference README, convention (i))."""
    from activesusp._kernels.lubrication import lubrication_blocks

    delta = 1e-3
    L = np.array([[0.3, 1.0], [-0.2, -0.3]])
    radius = np.ones(2)
    pi, pj = np.array([0]), np.array([1])
    for theta in np.linspace(0.0, np.pi, 7):
        n = np.array([[np.cos(theta), np.sin(theta)]])
        res = []
        for h, kern in ((0.0, "lub"), (-1e-9, "jo")):
            d = np.array([2.0 + h])
            b, F, T = np.zeros((1, 6, 6)), np.zeros((2, 2)), np.zeros(2)
            if kern == "lub":
                lubrication_blocks(pi, pj, d[:, None] * n, d, radius, delta, 0.5, L, b, F, T)
            else:
                K.jo_dashpot_blocks(pi, pj, d[:, None] * n, d, radius, 1.0 / delta, np.log(1.0 / delta), L, b, F, T)
            res.append((b, F, T))
        np.testing.assert_allclose(res[1][0], res[0][0], rtol=1e-12, atol=1e-12)
        np.testing.assert_allclose(res[1][1], res[0][1], rtol=0, atol=1e-6)
        np.testing.assert_allclose(res[1][2], res[0][2], rtol=0, atol=1e-6)


# --- implicit tangential springs (tangential_springs = "implicit") -----------------------------


@pytest.mark.parametrize("mu, scaled", [(1.0, False), (0.4, True), (np.inf, True)])
def test_implicit_tangential_kernels_match_reference(system, mu, scaled):
    s = system
    N, P = s["radius"].size, s["pi"].size
    g = (s["pi"], s["pj"], s["rij"], s["dist"], s["radius"], s["stretch"])
    sliding = (s["rng"].random(P) < (0.4 if np.isfinite(mu) else 0.0)).astype(np.int8)
    kn, kt, dt = 900.0, 450.0, 2e-3
    blocks, F, T = np.zeros((P, 6, 6)), np.zeros((N, 2)), np.zeros(N)
    K.implicit_tangential_blocks(*g, sliding, kn, kt, mu, dt, scaled, s["L"], blocks, F, T)
    Br, Fr, Tr = R.implicit_tangential_blocks(*g, sliding, kn, kt, mu, dt, s["L"], scaled)
    np.testing.assert_allclose(blocks, Br, rtol=1e-12, atol=1e-13)
    np.testing.assert_allclose(F, Fr, rtol=1e-12, atol=1e-11)
    np.testing.assert_allclose(T, Tr, rtol=1e-12, atol=1e-11)
    # the block is the dashpot c b_t b_t^T of the sticking contacts: symmetric, rank one, PSD
    on = s["dist"] - s["radius"][s["pi"]] - s["radius"][s["pj"]] < 0
    for p in range(P):
        if not on[p] or sliding[p]:
            assert np.all(blocks[p] == 0.0)
            continue
        ev = np.linalg.eigvalsh(blocks[p])
        assert ev.min() >= -1e-12 * ev.max() and np.sum(ev > 1e-9 * ev.max()) == 1
    f, t = K.implicit_tangential_pair_forces(*g, sliding, kn, kt, mu, dt, scaled, s["L"], s["delta"])
    law = R.implicit_tangential_law(*g, sliding, kn, kt, mu, dt, s["L"], s["delta"], scaled)
    np.testing.assert_allclose(f, law[:, 0:2], rtol=1e-11, atol=1e-11)
    np.testing.assert_allclose(t, law[:, [2, 5]], rtol=1e-11, atol=1e-11)
    got = sliding.copy()
    K.update_sliding(s["pi"], s["pj"], s["rij"], s["dist"], s["radius"], s["stretch"], got, s["delta"], s["L"], dt,
                     kn, kt, mu)
    want = R.update_sliding(s["pi"], s["pj"], s["rij"], s["dist"], s["radius"], s["stretch"], sliding, s["delta"],
                            s["L"], dt, kn, kt, mu)
    np.testing.assert_array_equal(got != 0, want)
    if not np.isfinite(mu):
        assert not got.any()


def test_implicit_force_is_the_spring_force_of_the_advanced_stretch(system):
    """Backward Euler, exactly: at a fixed geometry the implicit term of a sticking contact below
    the Coulomb bound is k_t times the stretch increment the step integrates from the same slip,
    k_t (advance_stretch(xi, Delta, dt) - xi); and the force on a sliding one brings its spring to
    mu k_n |h| along its stretch."""
    s = system
    P = s["pi"].size
    g = (s["pi"], s["pj"], s["rij"], s["dist"], s["radius"], s["stretch"])
    kn, kt, dt = 900.0, 450.0, 1e-4
    stick = np.zeros(P, dtype=np.int8)
    f, t = K.implicit_tangential_pair_forces(*g, stick, kn, kt, np.inf, dt, False, s["L"], s["delta"])
    new = np.empty((P, 2))
    K.advance_stretch(s["pi"], s["pj"], s["rij"], s["dist"], s["rij"], s["dist"], s["radius"], s["stretch"],
                      s["delta"], s["L"], dt, kn, kt, np.inf, new)
    on = s["dist"] - s["radius"][s["pi"]] - s["radius"][s["pj"]] < 0
    np.testing.assert_allclose(f[on], kt * (new - s["stretch"])[on], rtol=1e-9, atol=1e-12)
    # torques a_i n x F and a_j n x F
    n = s["rij"] / s["dist"][:, None]
    tq = n[:, 0] * f[:, 1] - n[:, 1] * f[:, 0]
    np.testing.assert_allclose(t, np.stack([s["radius"][s["pi"]] * tq, s["radius"][s["pj"]] * tq], 1), atol=1e-12)
    slide = np.ones(P, dtype=np.int8)
    mu = 0.3
    f, _ = K.implicit_tangential_pair_forces(*g, slide, kn, kt, mu, dt, False, s["L"], s["delta"])
    h = s["dist"] - s["radius"][s["pi"]] - s["radius"][s["pj"]]
    total = f + kt * s["stretch"]
    np.testing.assert_allclose(np.hypot(total[on, 0], total[on, 1]), mu * kn * (-h[on]), rtol=1e-12)
    assert np.all(np.einsum("pa,pa->p", total, s["stretch"])[on] >= 0.0)


def test_update_sliding_is_a_no_op_without_a_step(system):
    s = system
    sl = (s["rng"].random(s["pi"].size) < 0.5).astype(np.int8)
    got = sl.copy()
    K.update_sliding(s["pi"], s["pj"], s["rij"], s["dist"], s["radius"], s["stretch"], got, s["delta"], s["L"], 0.0,
                     900.0, 450.0, 0.3)
    np.testing.assert_array_equal(got, sl)
