r"""Contact validation against exact results (MODEL.md section 4; issue 3).

Simulation units (docs/internals.md): eta0 = 1/(6 pi), so a sphere of radius a has the
translational drag ``a`` and the rotational drag ``(4/3) a^3``. The pair is (i, j) = (0, 1),
``n`` the unit vector from 0 to 1, ``t = e_z x n = (-n_y, n_x)``, overlap ``h = d - a_0 - a_1``
(< 0 in contact). Contact law on 0 (force by 1): ``k_n h n + gamma_n n n.(U_1 - U_0) + k_t xi``,
torques ``T_0 = a_0 n x F_t``, ``T_1 = a_1 n x F_t``; the force on 1 is the opposite.

External loads are applied by :class:`activesusp.testing.external.ExternalLoad`, a test-only plugin
(``rhs = True``; ``forces(ctx, F, T)`` adds them), which also exercises the plugin interface.

Every expected value below is derived in the test's docstring from force and torque balance;
none is a number the code produced.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from activesusp import (ActiveTorque, Box, IntegratorSpec, Quiescent, SimpleShear, Simulation,
                        SimulationError, State, StokesDrag)
from activesusp.interactions import FrictionalContact, NormalContact
from activesusp.testing.external import ExternalLoad


def separation(ctx, i=0, j=1):
    """Minimum-image x_j - x_i of the context's geometry (independent of the pair list)."""
    dr = ctx.pos[j] - ctx.pos[i]
    s = ctx.hinv @ dr
    s -= np.round(s)
    return ctx.h @ s


def frame(ctx, i=0, j=1):
    r = separation(ctx, i, j)
    d = float(np.hypot(*r))
    n = r / d
    return r, d, n, np.array([-n[1], n[0]])


def stretch_of(sim, i=0, j=1):
    """Stored stretch of the pair (i, j), i < j (zero when the pair has no history)."""
    ex = sim.state.extra
    keys = ex.get("frictional_contact.keys", np.zeros(0, dtype=np.int64))
    q = i * sim.state.n + j
    hit = np.nonzero(keys == q)[0]
    if hit.size == 0:
        return np.zeros(2)
    return ex["frictional_contact.stretch"][hit[0]].copy()


def stretched_contacts(sim):
    """(keys, stretches) of the pairs with a non-zero stored stretch, sorted by key
    (key = i N + j), whatever else the history arrays hold (e.g. zero rows of listed pairs)."""
    ex = sim.state.extra
    keys = ex.get("frictional_contact.keys", np.zeros(0, dtype=np.int64))
    xi = ex.get("frictional_contact.stretch", np.zeros((0, 2)))
    m = np.hypot(xi[:, 0], xi[:, 1]) > 0
    order = np.argsort(keys[m], kind="stable")
    return keys[m][order], xi[m][order]


def pair_load(fn_mag=0.0, ft_mag=0.0, torque=0.0):
    """Load of a pair along its current line of centres: on 0, ``fn_mag n + ft_mag t``, on 1 the
    opposite; the torque ``torque`` on both (so the load turns with the pair)."""

    def load(ctx):
        _, _, n, t = frame(ctx)
        f = np.zeros((ctx.n, 2))
        f[0] = fn_mag * n + ft_mag * t
        f[1] = -f[0]
        tq = np.zeros(ctx.n)
        tq[:2] = torque
        return f, tq

    return load


def two_spheres(radii, d, angle, box=10.0, centre=(5.0, 5.0)):
    n = np.array([math.cos(angle), math.sin(angle)])
    c = np.asarray(centre, dtype=float)
    pos = np.stack([c - 0.5 * d * n, c + 0.5 * d * n])
    return State(pos=pos, radius=list(radii), box=Box.square(box))


# -------------------------------------------------------------------------------------------
# 1. Steady overlap under a constant push: h* = -F / k_n
# -------------------------------------------------------------------------------------------
@pytest.mark.parametrize("contact", [NormalContact, FrictionalContact])
@pytest.mark.parametrize("angle", [0.0, 0.9, 2.5])
@pytest.mark.parametrize("radii", [(1.0, 1.0), (1.0, 1.4)])
def test_pushed_pair_steady_overlap_is_F_over_kn(contact, angle, radii):
    r"""Two spheres pushed together by F n on 0 and -F n on 1 (quiescent, no dashpot).

    Along n: ``a_0 U_0 = F + k_n h``, ``a_1 U_1 = -(F + k_n h)``, so
    ``dh/dt = n.(U_1 - U_0) = -(1/a_0 + 1/a_1)(F + k_n h)``: h relaxes exponentially to the
    exact steady value ``h* = -F/k_n`` whatever the radii. h* is also the fixed point of the
    explicit Euler map ``h -> h* + q (h - h*)``, ``q = 1 - k_n dt (1/a_0 + 1/a_1)`` (here
    |q| <= 0.83), so there is no O(dt) error: after m steps in contact
    ``|h - h*| <= |q|^m |h_contact - h*| < 1e-40`` and only round-off (~1e-15 a) remains.
    The tangential problem is trivially zero, so the frictional stretch stays zero.
    """
    F, kn, dt = 1.0, 100.0, 1e-3
    a0, a1 = radii
    n = np.array([math.cos(angle), math.sin(angle)])
    st = two_spheres(radii, a0 + a1 + 0.01, angle)

    def push(ctx):
        f = np.zeros((ctx.n, 2))
        f[0], f[1] = F * n, -F * n
        return f, np.zeros(ctx.n)

    inter = contact(kn=kn, stiffness="fixed")
    sim = Simulation(st, Quiescent(), [StokesDrag(), inter, ExternalLoad(push)], integrator=IntegratorSpec(integrator="euler", dt=dt))
    sim.run(steps=600)
    _, d, n_now, _ = frame(sim.context())
    h = d - a0 - a1
    assert abs(h - (-F / kn)) <= 1e-12
    np.testing.assert_allclose(n_now, n, atol=1e-12)
    np.testing.assert_allclose(sim.state.vel, 0.0, atol=1e-10)
    np.testing.assert_allclose(sim.state.omega, 0.0, atol=1e-10)
    np.testing.assert_allclose(stretch_of(sim), 0.0, atol=1e-14)
    assert inter.log(sim.context())["max_overlap"] == pytest.approx(F / kn / min(a0, a1), rel=1e-9)


# -------------------------------------------------------------------------------------------
# 2. Normal dashpot: exponential relaxation, first-order Euler error
# -------------------------------------------------------------------------------------------
def _relax(a, kn, gn, h0, dt, steps, integrator):
    st = two_spheres((a, a), 2 * a + h0, 0.6)
    sim = Simulation(st, Quiescent(), [StokesDrag(), NormalContact(kn=kn, gamma_n=gn, stiffness="fixed")],
                     integrator=IntegratorSpec(dt=dt, integrator=integrator))
    sim.run(steps=steps)
    _, d, _, _ = frame(sim.context())
    return d - 2 * a, sim.state.time


@pytest.mark.parametrize("a, kn, gn", [(1.0, 10.0, 2.0), (1.4, 20.0, 0.5), (1.0, 10.0, 0.0)])
def test_normal_dashpot_relaxation_rate_and_euler_order(a, kn, gn):
    r"""An initial overlap h0 relaxes as ``h0 exp(-lambda t)``, ``lambda = 2 k_n / (a + 2 gamma_n)``.

    Derivation (equal spheres, drag a, no external force): with ``u = n.(U_1 - U_0) = dh/dt``
    the force on 0 is ``k_n h n + gamma_n u n``; balance ``a U_0 = (k_n h + gamma_n u) n`` and
    ``a U_1 = -(k_n h + gamma_n u) n`` give ``u = -2 (k_n h + gamma_n u) / a``, i.e.
    ``u (a + 2 gamma_n) = -2 k_n h``.

    Explicit Euler gives ``h_m = h0 (1 - x)^m`` with ``x = lambda dt``, i.e.
    ``h_num = h_exact (1 - lambda t x / 2 + O(x^2))``: the error is first order,
    ``err = -h_exact lambda t (lambda dt) / 2 (1 + O(x))`` and halves with dt. Heun's
    predictor-corrector has ``g = 1 - x + x^2/2 = exp(-x + x^3/6 + ...)``, hence
    ``err = h_exact lambda t (lambda dt)^2 / 6 (1 + O(x))``: a quarter when dt halves.
    Here lambda t = 2 and x <= 0.005, so the O(x) corrections are below 2%.
    """
    lam = 2 * kn / (a + 2 * gn)
    h0 = -0.02 * a
    t_end = 2.0 / lam
    exact = h0 * math.exp(-lam * t_end)
    errs = {}
    for integ, m in [("euler", 400), ("pc", 100)]:
        for k in (1, 2):
            steps = m * k
            dt = t_end / steps
            h, t = _relax(a, kn, gn, h0, dt, steps, integ)
            assert t == pytest.approx(t_end, rel=1e-12)
            errs[integ, k] = (h - exact, dt)
    for k in (1, 2):
        err, dt = errs["euler", k]
        lead = -exact * lam * t_end * (lam * dt) / 2
        assert err == pytest.approx(lead, rel=0.02)
        err, dt = errs["pc", k]
        lead = exact * lam * t_end * (lam * dt) ** 2 / 6
        assert err == pytest.approx(lead, rel=0.05)
    assert errs["euler", 1][0] / errs["euler", 2][0] == pytest.approx(2.0, rel=0.02)
    assert errs["pc", 1][0] / errs["pc", 2][0] == pytest.approx(4.0, rel=0.05)


# -------------------------------------------------------------------------------------------
# 3. Frictional pair under a tangential load: stick below mu F_n, slide above
# -------------------------------------------------------------------------------------------
def _loaded_pair(Fn, Ft, mu, kn, kt, dt, a=1.0, angle=0.4):
    st = two_spheres((a, a), 2 * a - Fn / kn, angle)
    fc = FrictionalContact(kn=kn, kt=kt, mu=mu, stiffness="fixed")
    load = ExternalLoad(pair_load(fn_mag=Fn, ft_mag=Ft, torque=a * Ft))
    sim = Simulation(st, Quiescent(), [StokesDrag(), fc, load], integrator=IntegratorSpec(integrator="euler", dt=dt))
    return sim, fc


def _slip(sim, a=1.0):
    """u_t = t.(U_1 - U_0) - a (Omega_0 + Omega_1) of the last step, at its start geometry."""
    _, _, _, t = frame(sim.ctx)
    v, w = sim.state.vel, sim.state.omega
    return float(t @ (v[1] - v[0]) - a * (w[0] + w[1]))


@pytest.mark.parametrize("Ft", [0.3, -0.3, 0.45])
def test_frictional_pair_sticks_below_coulomb(Ft):
    r"""Geometry (exact): two equal spheres (a = 1) held at overlap ``h* = -F_n/k_n`` by a normal
    load (``F_n n`` on 0, ``-F_n n`` on 1); the tangential load ``F_t t`` on 0 and ``-F_t t``
    on 1 is applied *at the contact points*, i.e. at the centres plus the torque
    ``a n x (F_t t) = a F_t`` on each sphere (the load rotates with n, see pair_load).

    With f = t . (contact force on 0) = t . k_t xi, force and torque balance give
    ``a U_0t = f + F_t = -a U_1t`` and ``(4/3) a^3 Omega = a f + a F_t`` (both spheres), so the
    slip is ``u_t = -2 (f + F_t)/a - 2 a Omega = -(7/2)(f + F_t)/a`` and
    ``df/dt = k_t u_t``: f -> -F_t exponentially (Euler factor 1 - 3.5 k_t dt / a = 0.825 per
    step, 800 steps). The steady state is static: ``xi = -(F_t / k_t) t``, ``U = Omega = 0``,
    the relative tangential motion stops, and ``|k_t xi| = |F_t| < mu F_n`` (no sliding).
    The fixed point is exact for Euler too (no O(dt) error), so the bound is round-off.
    """
    Fn, mu, kn, kt = 1.0, 0.5, 100.0, 50.0
    sim, fc = _loaded_pair(Fn, Ft, mu, kn, kt, dt=1e-3)
    sim.run(steps=800)
    ctx = sim.context()
    _, d, n, t = frame(ctx)
    xi = stretch_of(sim)
    np.testing.assert_allclose(xi, -(Ft / kt) * t, rtol=0, atol=1e-12)
    assert d - 2.0 == pytest.approx(-Fn / kn, abs=1e-12)
    np.testing.assert_allclose(sim.state.vel, 0.0, atol=1e-10)
    np.testing.assert_allclose(sim.state.omega, 0.0, atol=1e-10)
    assert abs(_slip(sim)) <= 1e-10
    assert kt * np.hypot(*xi) < mu * Fn


@pytest.mark.parametrize("Ft", [0.8, -0.8, 1.5])
def test_frictional_pair_slides_above_coulomb(Ft):
    r"""Same geometry as the stick test with ``|F_t| > mu F_n``: the spring saturates at the
    Coulomb bound, ``f = -sign(F_t) mu k_n |h|`` with ``k_n |h| = F_n`` (the normal balance is
    unaffected by the tangential problem), and the balances of the stick test give the
    steady slip velocity ``u_t = -(7/2)(F_t + f)/a = -(7/2) sign(F_t)(|F_t| - mu F_n)/a``.

    While sliding the spheres translate in opposite directions, so the pair (and its load)
    rotates at ``2 (|F_t| - mu F_n)/(a d)``; the problem is rotation covariant, so in the
    co-rotating frame this is a steady state. The explicit step moves the spheres along the
    tangent, which opens the gap by O((u dt)^2) per step and is relaxed by the normal spring
    at rate 2 k_n / a: a relative error ~ u^2 dt / (4 k_n |h|) ~ 1e-4 on |h|, hence the
    tolerance 1e-3. The Coulomb clamp itself, ``k_t |xi| = mu k_n |h|``, is exact.
    """
    Fn, mu, kn, kt, a = 1.0, 0.5, 100.0, 50.0, 1.0
    sim, fc = _loaded_pair(Fn, Ft, mu, kn, kt, dt=1e-3)
    for _ in range(1500):
        sim.step()
        ctx = sim.context(refresh_pairs=False)
        _, d, n, t = frame(ctx)
        xi = stretch_of(sim)
        assert kt * np.hypot(*xi) <= mu * kn * abs(d - 2 * a) * (1 + 1e-12)
        assert abs(xi @ n) <= 1e-12 * max(np.hypot(*xi), 1e-300)
    _, d, n, t = frame(sim.context())
    xi = stretch_of(sim)
    ft_contact = kt * (xi @ t)
    assert kt * np.hypot(*xi) == pytest.approx(mu * kn * abs(d - 2 * a), rel=1e-12)
    assert ft_contact == pytest.approx(-math.copysign(mu * Fn, Ft), rel=1e-3)
    expected_slip = -3.5 * math.copysign(abs(Ft) - mu * Fn, Ft) / a
    assert _slip(sim) == pytest.approx(expected_slip, rel=1e-3)
    # the spins: (4/3) a^3 Omega = a (f + F_t)
    np.testing.assert_allclose(sim.state.omega, 0.75 * (Ft - math.copysign(mu * Fn, Ft)) / a**2, rtol=1e-3)


# -------------------------------------------------------------------------------------------
# 4. Rotating contacts: the stretch turns with n; Lees-Edwards images
# -------------------------------------------------------------------------------------------
def _rotor_pair(flow, torque, centre=(5.0, 5.0), Fa=2.0, kn=400.0, kt=300.0, dt=1e-3, angle=0.3, box=10.0):
    st = two_spheres((1.0, 1.0), 2.0 - Fa / kn, angle, box=box, centre=centre)
    fc = FrictionalContact(kn=kn, kt=kt, stiffness="fixed")
    tq = ActiveTorque(torque_abs=torque) if isinstance(flow, Quiescent) else ActiveTorque(torque=torque)
    sim = Simulation(st, flow, [StokesDrag(), fc, tq, ExternalLoad(pair_load(fn_mag=Fa))],
                     integrator=IntegratorSpec(integrator="euler", dt=dt))
    return sim, fc


def test_quiescent_rotor_pair_rotates_rigidly_with_exact_stretch():
    r"""Two touching rotors (a = 1, torque tau each) held together by an attraction F_a n on 0,
    -F_a n on 1, no flow, mu = inf. Equal spheres: by symmetry Omega_0 = Omega_1 = Omega and
    U_1t = -U_0t. With f = t . k_t xi: ``a U_0t = f``, ``(4/3) a^3 Omega = a f + tau``, and
    stick (u_t = t.(U_1 - U_0) - 2 a Omega = 0) gives

        f = -3 tau / (7 a),  Omega = 3 tau / (7 a^3),  |xi| = 3 tau / (7 a k_t),
        d theta/dt = t.(U_1 - U_0)/d = 6 tau / (7 a^2 d)

    for any contact distance d (so independent of the Euler offset of the overlap): a rigid
    rotation. It is also a fixed point of the discrete scheme (|xi| is kept while the stretch
    is rotated; u_t = 0), reached exponentially, so the check is to round-off. Along a full
    turn of n the stretch stays perpendicular to n (|xi . n| <= 1e-12 |xi|).
    """
    tau, kt = 20.0, 300.0
    sim, fc = _rotor_pair(Quiescent(), tau, kt=kt)
    angles = []
    for k in range(900):
        sim.step()
        ctx = sim.context(refresh_pairs=False)
        r, d, n, t = frame(ctx)
        angles.append(math.atan2(r[1], r[0]))
        xi = stretch_of(sim)
        assert abs(xi @ n) <= 1e-12 * np.hypot(*xi)
        if k >= 200:
            np.testing.assert_allclose(xi, -(3 * tau / (7 * kt)) * t, rtol=0, atol=1e-11)
            np.testing.assert_allclose(sim.state.omega, 3 * tau / 7, rtol=1e-11)
            _, d0, _, t0 = frame(sim.ctx)
            rot = t0 @ (sim.state.vel[1] - sim.state.vel[0]) / d0
            assert rot == pytest.approx(6 * tau / (7 * d0), rel=1e-11)
    turned = np.unwrap(angles)
    assert turned[-1] - turned[0] > 2 * math.pi


@pytest.mark.parametrize("integrator", ["pc", "euler"])
def test_stiff_tangential_spring_with_the_adaptive_step_is_stable(integrator):
    r"""The rotor pair above with a stiff k_t = 1e5 and the *adaptive* step. Once the pair
    sticks it rotates rigidly and the displacement bound alone would allow dt ~ 1e-3, where
    the stretch relaxes at lambda = 3.5 k_t (drag a, 4/3 a^3: the contact points of both
    spheres, translation and rotation): lambda dt ~ 400, far outside the explicit schemes'
    stability (lambda dt < 2); the stretch oscillated and grew (the 20-strain envelope saw
    the automatic k_t chase it to 2e5 at T~_A = 140). The step keeps lambda dt <= 1.5: the
    run is stable and reaches the exact stick state |xi| = 3 tau / (7 a k_t)."""
    tau, kn, kt = 20.0, 4e4, 1e5
    st = two_spheres((1.0, 1.0), 2.0 - 2.0 / kn, 0.3)
    fc = FrictionalContact(kn=kn, kt=kt, stiffness="fixed")
    sim = Simulation(st, Quiescent(), [StokesDrag(), fc, ActiveTorque(torque_abs=tau), ExternalLoad(pair_load(fn_mag=2.0))],
                     integrator=IntegratorSpec(integrator=integrator))
    lam = max(2 * kn, 3.5 * kt)
    t_prev = 0.0
    for _ in range(400):
        sim.step()
        assert sim.state.time - t_prev <= 1.5 / lam * (1 + 1e-12)
        t_prev = sim.state.time
    ctx = sim.context(refresh_pairs=False)
    _, _, n, t = frame(ctx)
    np.testing.assert_allclose(stretch_of(sim), -(3 * tau / (7 * kt)) * t, rtol=0, atol=1e-10)
    np.testing.assert_allclose(sim.state.omega, 3 * tau / 7, rtol=1e-8)


def _sheared_pair_history(centre, rate, t_rel, steps, invalidate_every=0):
    sim, fc = _rotor_pair(SimpleShear(rate=rate), t_rel, centre=centre)
    rec = {"rij": [], "xi": [], "delta": [], "omega": [], "time": [], "xy": [], "y": []}
    for k in range(steps):
        if invalidate_every and k % invalidate_every == 0:
            sim.neighbors.invalidate()
        sim.step()
        ctx = sim.context(refresh_pairs=False)
        r, d, n, t = frame(ctx)
        xi = stretch_of(sim)
        assert abs(xi @ n) <= 1e-12 * np.hypot(*xi)
        rec["rij"].append(r)
        rec["xi"].append(xi)
        rec["delta"].append(sim.delta.copy())
        rec["omega"].append(sim.state.omega.copy())
        rec["time"].append(sim.state.time)
        rec["xy"].append(sim.state.box.xy)
        rec["y"].append(sim.state.pos[:, 1].copy())
    return {k: np.array(v) for k, v in rec.items()}, sim


@pytest.mark.parametrize("rate", [1.0, -1.0])
def test_sheared_rotor_pair_period_and_perpendicular_stretch(rate):
    r"""A stuck (mu = inf) pair of equal rotors, T~_A = 20, held in contact by an attraction,
    in simple shear ``L = [[0, g], [0, 0]]``. By point symmetry Omega_0 = Omega_1, and the stick
    condition then makes the pair a rigid body (Omega = d theta/dt). Torque balance of the
    rigid pair about its centre (spheres at +-a n, rigid-body rotational resistance
    ``2 (4/3) a^3 + 2 a^3``, imposed ``n x L n = -g sin^2 theta``, ``Omega_inf = -g/2``,
    ``tau = T~_A g a^3``) gives

        d theta/dt = g (3 T~_A - 2 - 3 sin^2 theta) / 7,

    whose period is ``T = 14 pi / (|g| sqrt(A (A - 3)))`` with A = 3 T~_A - 2 (from
    ``int_0^{2 pi} d theta / (A - B sin^2 theta) = 2 pi / sqrt(A (A - B))``). The rigid-pair
    formula assumes d = 2a and a rigid stretch: the overlap (|h| = F_a/k_n = 0.5% of a) and the
    stretch variation (u_t = (df/dt)/k_t) correct it by O(|h|/a) and O(g a / k_t): tolerance 1%.
    The stretch stays perpendicular to n through the whole turn (checked every step).
    """
    t_rel = 20.0
    rec, sim = _sheared_pair_history((5.0, 5.0), rate, t_rel, steps=1000)
    theta = np.unwrap(np.arctan2(rec["rij"][:, 1], rec["rij"][:, 0]))
    A, B = 3 * t_rel - 2, 3.0
    period = 14 * math.pi / (abs(rate) * math.sqrt(A * (A - B)))
    k0 = 100  # after the transient of the stretch
    turn = np.sign(rate) * (theta - theta[k0])
    k1 = int(np.argmax(turn >= 2 * math.pi))
    assert k1 > k0, "the pair did not complete a turn"
    # linear interpolation of the crossing time
    t_cross = rec["time"][k1 - 1] + (2 * math.pi - turn[k1 - 1]) / (turn[k1] - turn[k1 - 1]) * (
        rec["time"][k1] - rec["time"][k1 - 1])
    assert t_cross - rec["time"][k0] == pytest.approx(period, rel=0.01)
    # rotation sense: counter-rotating torque (T~_A g > 0 spin) turns the pair with sign(g)
    assert np.all(np.diff(turn[k0:]) > 0)


@pytest.mark.parametrize("centre", [(5.0, 0.0), (0.0, 0.0)])
def test_lees_edwards_straddling_pair_equals_interior_pair(centre):
    r"""Translation invariance with Lees-Edwards boundaries: the sheared rotor pair straddling the
    y boundary (the two spheres on opposite sides of y = 0, i.e. interacting through the image
    shifted by the LE offset xy L_y) has the same relative trajectory, stretch and disturbance
    velocities as the same pair in the interior (centre (5, 5)), to round-off. A pair centred
    on y = 0 stays there (U_inf = g y = 0), so it straddles throughout; the run covers two turns
    and the lattice reductions at strain 0.5 and 1.5 (the stretch is carried across them).
    """
    steps = 1700  # strain 1.7
    ref, _ = _sheared_pair_history((5.0, 5.0), 1.0, 20.0, steps)
    rec, sim = _sheared_pair_history(centre, 1.0, 20.0, steps)
    L = 10.0
    assert np.mean(np.abs(rec["y"][:, 0] - rec["y"][:, 1]) > L / 2) > 0.9  # straddling
    assert np.any(np.diff(rec["xy"]) < -0.5)  # at least one lattice reduction happened
    for key in ("rij", "xi", "delta", "omega"):
        np.testing.assert_allclose(rec[key], ref[key], rtol=0, atol=1e-9, err_msg=key)


# -------------------------------------------------------------------------------------------
# 5. Stretch reset on separation; carried across neighbour-list rebuilds
# -------------------------------------------------------------------------------------------
def test_stretch_is_reset_when_the_pair_separates():
    r"""A rotating stuck rotor pair (as above) builds the stretch 3 tau / (7 a k_t); the load is
    then reversed (repulsion) so the pair separates (but stays in the neighbour list), and
    attracted again. The history of the pair must be gone while it is apart, the stretch must
    be exactly zero at the step where the contact re-forms, and the whole re-contact
    trajectory must equal that of a fresh simulation started from the separated state with
    no history at all.
    """
    tau, kt, Fa = 20.0, 300.0, 2.0
    sim, fc = _rotor_pair(Quiescent(), tau, kt=kt, Fa=Fa)
    load = sim.interactions[-1]
    sim.run(steps=300)
    assert np.hypot(*stretch_of(sim)) == pytest.approx(3 * tau / (7 * kt), rel=1e-9)
    load.load = pair_load(fn_mag=-Fa)  # push apart
    sim.run(steps=30)
    ctx = sim.context()
    _, d, _, _ = frame(ctx)
    assert d - 2.0 > 0.02 and d < sim.cutoff + sim.skin
    assert ((ctx.pi == 0) & (ctx.pj == 1)).any()  # still a listed pair
    np.testing.assert_array_equal(stretch_of(sim), 0.0)  # its history is gone
    np.testing.assert_array_equal(fc.stretch(ctx), 0.0)

    fresh_state = sim.state.copy()
    del fresh_state.extra["frictional_contact.keys"], fresh_state.extra["frictional_contact.stretch"]
    sim2 = Simulation(fresh_state, Quiescent(), [StokesDrag(), FrictionalContact(kn=400.0, kt=kt, stiffness="fixed"),
                                                 ActiveTorque(torque_abs=tau), ExternalLoad(pair_load(fn_mag=Fa))],
                      integrator=IntegratorSpec(integrator="euler", dt=1e-3))
    load.load = pair_load(fn_mag=Fa)  # attract again
    formed = False
    for _ in range(200):
        h_old = frame(sim.context())[1] - 2.0
        sim.step()
        sim2.step()
        h_new = frame(sim.context(refresh_pairs=False))[1] - 2.0
        if h_old >= 0.0 > h_new:
            formed = True
            np.testing.assert_array_equal(stretch_of(sim), 0.0)
        np.testing.assert_allclose(sim.state.pos, sim2.state.pos, rtol=0, atol=1e-13)
        np.testing.assert_allclose(stretch_of(sim), stretch_of(sim2), rtol=0, atol=1e-13)
    assert formed
    assert np.hypot(*stretch_of(sim)) > 0.5 * 3 * tau / (7 * kt)


def test_stretch_is_carried_across_neighbor_rebuilds():
    r"""A dense sheared contact-only suspension (N = 60, phi = 0.6, T~_A = 20, frictional contacts
    with fixed stiffness): forcing a neighbour-list rebuild every 3 steps (which re-orders and
    re-selects the listed pairs) must not change the trajectory: the stretch is keyed by the
    pair, not by its index in the list. Same solve, same arithmetic per pair: equal to
    round-off (1e-10 over 300 steps; the dynamics is not chaotic on this time scale).
    """

    def run(invalidate_every):
        st = State.random(60, 0.6, seed=2)
        fc = FrictionalContact(kn=500.0, kt=250.0, stiffness="fixed")
        sim = Simulation(st, SimpleShear(rate=1.0), [StokesDrag(), fc, ActiveTorque(torque=20.0)],
                         integrator=IntegratorSpec(integrator="euler", dt=2e-4))
        stretched = 0
        for k in range(300):
            if invalidate_every and k % invalidate_every == 0:
                sim.neighbors.invalidate()
                stretched += int(stretched_contacts(sim)[0].size)
            sim.step()
        return sim, stretched

    a, _ = run(0)
    b, stretched = run(3)
    assert b.neighbors.n_builds > a.neighbors.n_builds + 50
    assert stretched > 100  # rebuilds did happen mid-contact, with stretched contacts
    ka, xa = stretched_contacts(a)
    kb, xb = stretched_contacts(b)
    assert ka.size > 5
    np.testing.assert_array_equal(ka, kb)
    np.testing.assert_allclose(xb, xa, rtol=0, atol=1e-10)
    np.testing.assert_allclose(b.state.unwrapped(), a.state.unwrapped(), rtol=0, atol=1e-10)


# -------------------------------------------------------------------------------------------
# 6. Hard overlap bound
# -------------------------------------------------------------------------------------------
@pytest.mark.parametrize("contact", [NormalContact, FrictionalContact])
def test_hard_overlap_bound_stops_the_run_with_a_diagnostic(contact):
    """Steady overlap F/k_n = 5 a would exceed run.max_overlap = 0.1: the run must stop with a
    SimulationError that names both particles (1 and 2; particle 0 is a bystander) and the
    parameters to change (kn / stiffness / max_overlap)."""
    F = 5.0
    st = State(pos=[[2.0, 2.0], [5.0, 5.0], [7.05, 5.0]], radius=[1.0, 1.0, 1.0], box=Box.square(12.0))

    def push(ctx):
        f = np.zeros((ctx.n, 2))
        f[1], f[2] = (F, 0.0), (-F, 0.0)
        return f, np.zeros(ctx.n)

    sim = Simulation(st, Quiescent(), [StokesDrag(), contact(kn=1.0, stiffness="fixed"), ExternalLoad(push)])
    with pytest.raises(SimulationError) as info:
        sim.run(time=5.0)
    err = info.value
    msg = str(err)
    assert err.kind == "overlap"
    assert err.particles == (1, 2)
    assert "particles 1 and 2" in msg
    assert "kn" in msg and "stiffness" in msg and "max_overlap" in msg
    assert sim.status == "failed"


# -------------------------------------------------------------------------------------------
# 7. Automatic stiffness
# -------------------------------------------------------------------------------------------
def _auto_stiffness_max_overlap(n, strain_transient, strain_end, seed):
    st = State.random(n, 0.6, seed=seed)
    fc = FrictionalContact(stiffness="auto")
    sim = Simulation(st, SimpleShear(rate=1.0), [StokesDrag(), fc, ActiveTorque(torque=20.0)])
    worst = 0.0
    while sim.state.strain < strain_end - 1e-12:
        sim.step(strain_end - sim.state.strain)  # rate 1: time left = strain left
        if sim.state.strain > strain_transient:
            log = fc.log(sim.context(refresh_pairs=False))
            worst = max(worst, log["max_overlap"])
    return worst


@pytest.mark.slow
@pytest.mark.parametrize("seed", [1, 3])
def test_auto_stiffness_keeps_overlap_under_two_percent(seed):
    """MODEL.md section 4: the automatic stiffness must keep the largest overlap under 2% of a.
    Dense sheared contact-only scene (N = 200, phi = 0.6, T~_A = 20, stiffness = "auto"): after a
    transient of strain 2 every step's max_overlap (from interaction.log) stays below 0.02."""
    assert _auto_stiffness_max_overlap(200, 2.0, 3.0, seed) < 0.02


def _study_pair(h0, integrator):
    from activesusp.interactions import Lubrication

    kn, t_n, F = 1e4, 1e-3, 20.0
    st = two_spheres((1.0, 1.0), 2.0 + h0, 0.4)
    nc = NormalContact(kn=kn, stiffness="fixed", damping="relaxation_time", relaxation_time=t_n,
                       stiffness_scaling="mean_radius")
    sim = Simulation(st, Quiescent(), [StokesDrag(), Lubrication(), nc, ExternalLoad(pair_load(fn_mag=F))],
                     integrator=integrator)
    return sim, nc, kn, t_n, F


def test_study_dashpot_relaxes_an_overlap_at_its_rate():
    r"""Two unit spheres pressed together by F along their line of centres, with the study's
    normal dashpot (X^A_11 = k_n t_n for equal spheres; lubrication off in contact) and the drags
    in series: dh/dt = -2 (k_n h + F) / (1 + 2 k_n t_n), an exponential approach to h = -F/k_n at
    lambda = k_n / (k_n t_n + 1/2) (~ 1/t_n), which is ``NormalContact.dashpot_rate``."""
    sim, nc, kn, t_n, F = _study_pair(-2.0 * 20.0 / 1e4, IntegratorSpec(integrator="euler", dt=1e-6))
    lam = kn / (kn * t_n + 0.5)
    assert nc.dashpot_rate(sim.state.radius) == pytest.approx(lam, rel=1e-14)
    h0 = -2.0 * F / kn
    for k in range(1, 1001):
        sim.step()
        if k % 250 == 0:
            _, d, _, _ = frame(sim.context(refresh_pairs=False))
            exact = -F / kn + (h0 + F / kn) * math.exp(-lam * sim.state.time)
            # Euler's per-step decay error is (lambda dt)^2 / 2: 1e-3 relative at t = 1e-3
            assert d - 2.0 - exact == pytest.approx(0.0, abs=2e-3 * abs(h0 + F / kn))


@pytest.mark.parametrize("integrator", ["pc", "euler"])
def test_study_dashpot_step_bound_keeps_the_adaptive_step_stable(integrator):
    """The same pair with the adaptive step: as the overlap settles the displacement bound alone
    would let dt grow to dt_max = 0.05, where lambda dt ~ 50 and the explicit step diverges. The
    step keeps lambda dt <= 1.5 and the pair reaches h = -F/k_n exactly."""
    sim, nc, kn, t_n, F = _study_pair(-1e-3, IntegratorSpec(integrator=integrator))
    lam = nc.dashpot_rate(sim.state.radius)
    t_prev = 0.0
    for _ in range(400):
        sim.step()
        assert sim.state.time - t_prev <= 1.5 / lam * (1 + 1e-12)
        t_prev = sim.state.time
    _, d, _, _ = frame(sim.context(refresh_pairs=False))
    assert d - 2.0 == pytest.approx(-F / kn, rel=1e-9)
