r"""Force and torque balance after the solve (MODEL.md sections 1, 4, 5; issue 3).

For random small configurations (N = 2..30, mono- or bidisperse, overlaps up to 3% of the
smaller radius, a random Lees-Edwards tilt so pairs interact through shifted images), random
contact parameters (normal or frictional, with and without dashpots), random stored
stretches (written into ``state.extra`` as the frictional contact keeps them: sorted keys
``i N + j`` and their (P, 2) stretches, perpendicular to n), random shear rate of either
sign and random active torque, the velocities ``delta = sim.solve_velocities(ctx)`` must make
every particle force- and torque-free:

    F_S,k + sum_pairs F_C = 0,   T_S,k + sum_pairs T_C + T_A = 0,

with the drag computed here from delta and the radii (``F_S = -a Delta_U``,
``T_S = -(4/3) a^3 Delta_Omega`` in simulation units, eta0 = 1/(6 pi)), the pair forces from
``interaction.pair_forces(ctx, delta)`` and the pair torques from
``_kernels.contact.contact_pair_forces``, and ``T_A = T~_A gammadot`` (a = 1). The residual is
``b - A delta`` of the solved system, so it vanishes to the solver tolerance (relative
residual 1e-8 is what the solvers guarantee; the direct and diagonal solves reach ~1e-14,
we allow 1e-9 of the force scale). The interparticle forces sum to zero (Newton's third
law), hence so do the drag forces.
"""

from __future__ import annotations

import numpy as np
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from activesusp import ActiveTorque, Box, SimpleShear, Simulation, State, StokesDrag
from activesusp._kernels import contact as K
from activesusp.interactions import FrictionalContact, NormalContact

MAX_OVERLAP = 0.03


def _min_image(box, dr):
    return box.min_image(dr)


def build_configuration(rng, n, radii, tilt):
    """Place up to n disks, most of them touching an earlier one with an overlap in [0, 3%]
    of the smaller radius, none overlapping any other by more than 3% (rejection sampling)."""
    a = rng.choice(radii, size=n)
    L = max(8.0, float(np.sqrt(np.pi * np.sum(a**2) / 0.55)))
    box = Box.rectangle(L, L, tilt)
    pos = [rng.random(2) * L]
    rad = [a[0]]
    for k in range(1, n):
        ak = a[k]
        for _ in range(200):
            if rng.random() < 0.85:
                j = rng.integers(len(pos))
                th = rng.random() * 2 * np.pi
                delta = rng.random() * MAX_OVERLAP * min(ak, rad[j])
                x = pos[j] + (rad[j] + ak - delta) * np.array([np.cos(th), np.sin(th)])
            else:
                x = rng.random(2) * L
            P = np.array(pos)
            R = np.array(rad)
            dr = _min_image(box, P - x)
            d = np.hypot(dr[:, 0], dr[:, 1])
            if np.all(d >= R + ak - MAX_OVERLAP * np.minimum(R, ak)):
                pos.append(x)
                rad.append(ak)
                break
    return np.array(pos), np.array(rad), box


@st.composite
def cases(draw):
    n = draw(st.integers(2, 30))
    seed = draw(st.integers(0, 2**32 - 1))
    radii = draw(st.sampled_from([(1.0,), (1.0, 1.4)]))
    tilt = draw(st.floats(-0.5, 0.5))
    frictional = draw(st.booleans())
    dashpots = draw(st.booleans())
    kn = draw(st.floats(10.0, 1e4))
    kt = draw(st.floats(0.0, 1.0)) * kn
    gn = draw(st.floats(0.0, 10.0)) if dashpots else 0.0
    gt = draw(st.floats(0.0, 10.0)) if (dashpots and frictional) else 0.0
    rate = draw(st.sampled_from([1.0, -1.0])) * draw(st.floats(0.1, 3.0))
    torque = draw(st.floats(-150.0, 150.0))
    stretch_scale = draw(st.floats(0.0, 0.03))
    return dict(n=n, seed=seed, radii=radii, tilt=tilt, frictional=frictional, kn=kn, kt=kt, gn=gn, gt=gt,
                rate=rate, torque=torque, stretch_scale=stretch_scale)


def make_simulation(c):
    rng = np.random.default_rng(c["seed"])
    pos, rad, box = build_configuration(rng, c["n"], c["radii"], c["tilt"])
    state = State(pos=pos, radius=rad, box=box)
    if c["frictional"]:
        contact = FrictionalContact(kn=c["kn"], kt=c["kt"], gamma_n=c["gn"], gamma_t=c["gt"], stiffness="fixed")
        # random stored stretches of the overlapping pairs, perpendicular to n
        N = state.n
        keys, xis = [], []
        for i in range(N):
            for j in range(i + 1, N):
                r = box.min_image(state.pos[j] - state.pos[i])
                d = float(np.hypot(*r))
                if d < rad[i] + rad[j]:
                    t = np.array([-r[1], r[0]]) / d
                    keys.append(i * N + j)
                    xis.append(rng.uniform(-1, 1) * c["stretch_scale"] * min(rad[i], rad[j]) * t)
        state.extra["frictional_contact.keys"] = np.array(keys, dtype=np.int64)
        state.extra["frictional_contact.stretch"] = np.array(xis, dtype=np.float64).reshape(-1, 2)
    else:
        contact = NormalContact(kn=c["kn"], gamma_n=c["gn"], stiffness="fixed")
    sim = Simulation(state, SimpleShear(rate=c["rate"]), [StokesDrag(), contact, ActiveTorque(torque=c["torque"])])
    return sim, contact


def drag_forces(ctx, delta):
    """The drag F_S = -a Delta_U, T_S = -(4/3) a^3 Delta_Omega, from delta and the radii."""
    D = delta.reshape(ctx.n, 3)
    a = ctx.radius
    return -a[:, None] * D[:, :2], -(4.0 / 3.0) * a**3 * D[:, 2]


def pair_sums(ctx, f, tij):
    """Per particle the sums of the pair forces f (on i; -f on j) and torques (T_i, T_j)."""
    F_C, T_C = np.zeros((ctx.n, 2)), np.zeros(ctx.n)
    np.add.at(F_C, ctx.pi, f)
    np.add.at(F_C, ctx.pj, -f)
    np.add.at(T_C, ctx.pi, tij[:, 0])
    np.add.at(T_C, ctx.pj, tij[:, 1])
    return F_C, T_C


def balance_scale(T_A, f, tij, F_S, T_S):
    return max(1.0, abs(T_A), float(np.abs(f).max(initial=0.0)), float(np.abs(tij).max(initial=0.0)),
               float(np.abs(F_S).max()), float(np.abs(T_S).max()))


@settings(max_examples=80, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(cases())
def test_every_particle_is_force_and_torque_free_after_the_solve(c):
    sim, contact = make_simulation(c)
    ctx = sim.context()
    delta = sim.solve_velocities(ctx)
    n = ctx.n
    a = ctx.radius
    F_S, T_S = drag_forces(ctx, delta)  # drag, from delta and the radii

    # contact pair forces and torques
    f = contact.pair_forces(ctx, delta)
    gn, gt = c["gn"], c["gt"]
    xi = contact.stretch(ctx)
    f2, tij = K.contact_pair_forces(ctx.pi, ctx.pj, ctx.rij, ctx.dist, ctx.radius, xi, contact.kn, contact.kt,
                                    gn, gt, ctx.L, delta)
    np.testing.assert_array_equal(f, f2)
    F_C, T_C = pair_sums(ctx, f, tij)

    # active torque T_A = T~_A * 6 pi eta0 a^3 gammadot = T~_A gammadot (a = 1)
    T_A = c["torque"] * c["rate"]

    h = ctx.dist - a[ctx.pi] - a[ctx.pj]
    in_contact = h < 0
    assert np.all(-h[in_contact] / np.minimum(a[ctx.pi], a[ctx.pj])[in_contact] <= MAX_OVERLAP * (1 + 1e-9))

    scale = balance_scale(T_A, f, tij, F_S, T_S)
    tol = 1e-9 * scale
    np.testing.assert_allclose(F_S + F_C, 0.0, rtol=0, atol=tol)
    np.testing.assert_allclose(T_S + T_C + T_A, 0.0, rtol=0, atol=tol)
    # Newton's third law: interparticle forces sum to zero, hence so do the drag forces
    np.testing.assert_allclose(F_C.sum(axis=0), 0.0, rtol=0, atol=1e-12 * scale * max(1, in_contact.sum()))
    np.testing.assert_allclose(F_S.sum(axis=0), 0.0, rtol=0, atol=tol * n)


@settings(max_examples=20, deadline=None)
@given(cases())
def test_an_isolated_particle_spins_at_the_single_rotor_value(c):
    """Control: particles without contacts get Delta_U = 0 and Delta_Omega = T_A / ((4/3) a^3)
    (MODEL.md section 2), whatever their neighbours do."""
    sim, contact = make_simulation(c)
    ctx = sim.context()
    delta = sim.solve_velocities(ctx).reshape(-1, 3)
    a = ctx.radius
    h = ctx.dist - a[ctx.pi] - a[ctx.pj]
    touching = np.zeros(ctx.n, dtype=bool)
    touching[ctx.pi[h < 0]] = True
    touching[ctx.pj[h < 0]] = True
    free = ~touching
    T_A = c["torque"] * c["rate"]
    np.testing.assert_allclose(delta[free, :2], 0.0, atol=1e-12 * max(1.0, abs(T_A)))
    np.testing.assert_allclose(delta[free, 2], T_A / (4.0 / 3.0 * a[free] ** 3), rtol=1e-12, atol=1e-12)


@settings(max_examples=40, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(cases(), st.floats(1e-5, 1e-2), st.floats(0.05, 2.0), st.floats(0.0, 1.0))
def test_the_implicit_tangential_springs_balance_every_particle(c, dt, mu, frac_sliding):
    """The same balance with tangential_springs = "implicit": the sticking contacts' dashpot
    k_t dt and the sliding contacts' Coulomb force (a random lagged set, random dt) are pair
    forces of the contact (``pair_forces_and_torques``), and with the drag and the active torque
    they leave every particle force- and torque-free."""
    c = dict(c, frictional=True, gn=max(c["gn"], 0.5))  # pair resistance: the normal dashpot
    sim0, _ = make_simulation(c)
    contact = FrictionalContact(kn=c["kn"], kt=c["kt"], gamma_n=c["gn"], gamma_t=c["gt"], stiffness="fixed", mu=mu,
                                tangential_springs="implicit")
    state = sim0.state
    rng = np.random.default_rng(c["seed"] + 1)
    state.extra["frictional_contact.dt"] = np.array([dt])
    sim = Simulation(state, SimpleShear(rate=c["rate"]), [StokesDrag(), contact, ActiveTorque(torque=c["torque"])])
    ctx = sim.context()
    contact.sliding(ctx)[:] = rng.random(ctx.pi.shape[0]) < frac_sliding
    delta = sim.solve_velocities(ctx)
    F_S, T_S = drag_forces(ctx, delta)
    f, tij = contact.pair_forces_and_torques(ctx, delta)
    F_C, T_C = pair_sums(ctx, f, tij)
    T_A = c["torque"] * c["rate"]
    tol = 1e-9 * balance_scale(T_A, f, tij, F_S, T_S)
    np.testing.assert_allclose(F_S + F_C, 0.0, rtol=0, atol=tol)
    np.testing.assert_allclose(T_S + T_C + T_A, 0.0, rtol=0, atol=tol)
