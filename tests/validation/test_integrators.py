r"""Verification of the time integrators (MODEL.md section 5; issue 6, item 1).

Simulation units (docs/internals.md): the drag of a sphere of radius a is ``a`` and its
rotational drag ``(4/3) a^3``; every pair below has a = 1, so for a pair (0, 1) with the
unit vector n from 0 to 1, ``t = (-n_y, n_x)``, overlap ``h = d - 2`` (< 0 in contact) and
contact forces on 0 ``k_n h n + k_t s t`` (stretch xi = s t), drag-only resistance gives::

    Delta_1 - Delta_0 = -2 (k_n h n + k_t s t),      Delta_w,0 = Delta_w,1 = (3/4) k_t s

so the separation and the stretch obey the closed ODE (simple shear at rate gd, L r, and
Omega_inf = -gd/2)::

    dr/dt = L r - 2 k_n h n - 2 k_t s t
    ds/dt = t . L r + gd - (2 + 2 (3/4)) k_t s                (u_t, the slip of the contact)

Quiescent and frictionless it reduces to ``dh/dt = -2 k_n h``: ``h = h0 exp(-2 k_n t)``, and
the two schemes are exactly the maps ``h -> (1 - z) h`` (Euler) and
``h -> (1 - z + z^2/2) h`` (Heun), ``z = 2 k_n dt``. The references of the sheared cases are
``scipy.integrate.solve_ivp`` (DOP853, rtol 1e-12) on the ODE above, independent of the
code's discretisation. Observed orders are ``log2(err(2 dt) / err(dt))``.

The sheared frictional pair under "pc" first showed the contact stretch advancing at first
order only; the Heun corrector for the stretch (Interaction.advance_corrected) fixed it.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from activesusp import (ActiveTorque, Box, IntegratorSpec, Quiescent, SimpleShear, Simulation, SimulationError,
                        State, StokesDrag)
from activesusp.interactions import FrictionalContact, NormalContact



def pair_state(h0, angle, box=20.0):
    n = np.array([math.cos(angle), math.sin(angle)])
    d = 2.0 + h0
    c = np.array([0.5 * box, 0.5 * box])
    return State(pos=np.stack([c - 0.5 * d * n, c + 0.5 * d * n]), radius=[1.0, 1.0], box=Box.square(box))


def pair_geometry(sim):
    ctx = sim.context(refresh_pairs=False)
    dr = ctx.pos[1] - ctx.pos[0]
    s = ctx.hinv @ dr
    s -= np.round(s)
    r = ctx.h @ s
    d = float(np.hypot(*r))
    return ctx, r, np.array([-r[1], r[0]]) / d


def orders(errors):
    e = np.asarray(errors, dtype=float)
    return np.log2(e[:-1] / e[1:])


# -------------------------------------------------------------------------------------------
# 1. Quiescent relaxing pair: exact exponential, exact discrete maps
# -------------------------------------------------------------------------------------------
@pytest.mark.parametrize("integrator, order", [("euler", 1), ("pc", 2)])
def test_relaxing_pair_is_the_exact_discrete_map_and_converges_at_the_order(integrator, order):
    """Two overlapping spheres (h0 = -0.05), normal spring k_n = 10, no flow: the overlap is
    exactly ``h0 (1 - z)^m`` (Euler) or ``h0 (1 - z + z^2/2)^m`` (Heun) after m steps
    (``z = 2 k_n dt``), and its error against ``h0 exp(-2 k_n t)`` at t = 0.1 falls with the
    order of the scheme when dt is halved."""
    kn, h0, T = 10.0, -0.05, 0.1
    errs = []
    for m in (25, 50, 100, 200):
        dt = T / m
        sim = Simulation(pair_state(h0, 0.4), Quiescent(), [StokesDrag(), NormalContact(kn=kn, stiffness="fixed")],
                         integrator=IntegratorSpec(integrator=integrator, dt=dt))
        sim.run(steps=m)
        _, r, _ = pair_geometry(sim)
        h = float(np.hypot(*r)) - 2.0
        z = 2.0 * kn * dt
        amp = (1.0 - z) if integrator == "euler" else (1.0 - z + 0.5 * z * z)
        assert h == pytest.approx(h0 * amp**m, rel=1e-10, abs=1e-15)
        errs.append(abs(h - h0 * math.exp(-2.0 * kn * T)))
    obs = orders(errs)
    assert np.all(np.abs(obs - order) < 0.1), obs


# -------------------------------------------------------------------------------------------
# 2. Tracers and rotors in shear: the affine motion is exact for any step
# -------------------------------------------------------------------------------------------
@pytest.mark.parametrize("integrator", ["euler", "pc"])
def test_tracers_and_rotors_in_shear_are_exact_for_any_step(integrator):
    """Isolated spheres with an active torque T~ = 3 (drag only, no pairs): Delta = 0 for the
    translation, so ``x = x0 + (gd y0 t, 0)`` exactly (the affine part is exact in the
    deforming cell), and the spin ``Omega = -gd/2 + T/(4/3)`` is constant, so the angle is
    exact too, whatever the step (here 0.37, through several Lees-Edwards reductions)."""
    rng = np.random.default_rng(3)
    box = 30.0
    pos = rng.random((12, 2)) * box
    st = State(pos=pos, radius=np.ones(12), box=Box.square(box))
    x0 = st.unwrapped().copy()
    sim = Simulation(st, SimpleShear(rate=1.0), [StokesDrag(), ActiveTorque(torque=3.0)],
                     integrator=IntegratorSpec(integrator=integrator, dt=0.37))
    sim.run(strain=3.3)
    t = sim.state.time
    assert t == pytest.approx(3.3, rel=1e-12)
    expect = x0 + np.stack([x0[:, 1] * t, np.zeros(12)], axis=1)
    np.testing.assert_allclose(sim.state.unwrapped(), expect, atol=1e-9)
    np.testing.assert_allclose(sim.state.angle, (-0.5 + 3.0 / (4.0 / 3.0)) * t, rtol=1e-12)


# -------------------------------------------------------------------------------------------
# 3. Sheared pairs: orders against a solve_ivp reference of the pair ODE
# -------------------------------------------------------------------------------------------
KN, KT, GD, H0, ANGLE, T_END = 20.0, 10.0, 1.0, -0.025, -math.pi / 4, 0.6
DTS = (4e-3, 2e-3, 1e-3)


def pair_ode_reference(frictional, gamma_n=0.0):
    """(r(T), s(T)) of the sheared pair, from the ODE of the module docstring. Starting on the
    compressional axis at the equilibrium overlap, the pair turns by ~15 degrees and stays in
    contact (the normal compression n.L n < 0 throughout): the right-hand side is smooth. A
    normal dashpot ``gamma_n`` (force gamma_n n n . (U_j - U_i) on i) divides the normal
    relative speed by 1 + 2 gamma_n and leaves the tangential motion as it is."""
    kt = KT if frictional else 0.0
    L = np.array([[0.0, GD], [0.0, 0.0]])

    def rhs(_, y):
        r, s = y[:2], y[2]
        d = math.hypot(*r)
        n = r / d
        t = np.array([-n[1], n[0]])
        h = d - 2.0
        dr = L @ r - 2.0 * KN * h * n - 2.0 * kt * s * t
        dr = dr - n * (n @ dr) * (2.0 * gamma_n / (1.0 + 2.0 * gamma_n))
        ds = (t @ (L @ r) + GD - 3.5 * kt * s) if frictional else 0.0
        return [dr[0], dr[1], ds]

    n0 = np.array([math.cos(ANGLE), math.sin(ANGLE)])
    sol = solve_ivp(rhs, (0.0, T_END), [*((2.0 + H0) * n0), 0.0], method="DOP853", rtol=1e-12, atol=1e-14)
    y = sol.y[:, -1]
    d = math.hypot(*y[:2])
    assert d - 2.0 < -0.005  # still in contact at the end
    return y[:2], y[2]


def sheared_pair(integrator, dt, frictional, **contact_params):
    contact = (FrictionalContact(kn=KN, kt=KT, stiffness="fixed", **contact_params) if frictional
               else NormalContact(kn=KN, stiffness="fixed", **contact_params))
    sim = Simulation(pair_state(H0, ANGLE), SimpleShear(rate=GD), [StokesDrag(), contact],
                     integrator=IntegratorSpec(integrator=integrator, dt=dt))
    sim.run(steps=int(round(T_END / dt)))
    ctx, r, t = pair_geometry(sim)
    s = float(t @ contact.stretch(ctx)[0]) if frictional else 0.0
    return r, s


def sheared_errors(integrator, frictional, **contact_params):
    r_ref, s_ref = pair_ode_reference(frictional, contact_params.get("gamma_n", 0.0))
    er, es = [], []
    for dt in DTS:
        r, s = sheared_pair(integrator, dt, frictional, **contact_params)
        er.append(float(np.hypot(*(r - r_ref))))
        es.append(abs(s - s_ref))
    return er, es


@pytest.mark.parametrize("frictional", [False, True])
def test_euler_is_first_order_for_a_sheared_pair(frictional):
    """Explicit Euler on the squeezed pair (frictionless, and frictional with the stretch):
    the separation error and the stretch error at strain 0.6 halve with dt."""
    er, es = sheared_errors("euler", frictional)
    assert np.all(np.abs(orders(er) - 1.0) < 0.1), orders(er)
    assert er[-1] < 1e-3
    if frictional:
        assert np.all(np.abs(orders(es) - 1.0) < 0.15), orders(es)


def test_pc_is_second_order_for_a_squeezed_frictionless_pair():
    """Heun on the squeezed pair with a fixed-stiffness normal contact, in simple shear: the
    separation error falls as dt^2. (Before the mid-step-cell displacement of
    Stepper._advance_positions this was order 1.00 with an error larger than Euler's,
    2.8e-4 at dt = 1e-3: positions advance in fractional coordinates of the deforming cell,
    where the rate is h(t)^-1 Delta(t), and taking it in the start cell is an
    O(L Delta dt^2) error per step.)"""
    er, _ = sheared_errors("pc", frictional=False)
    assert np.all(np.abs(orders(er) - 2.0) < 0.15), orders(er)


def test_pc_advances_the_contact_stretch_at_second_order():
    """Heun on the sheared frictional pair (k_t = 10, mu = inf, in contact throughout): the
    stretch must be advanced with the same corrector, so its error (and the separation's,
    which it drives) is second order against the ODE reference. Unpatched the stretch slip
    is evaluated at the start geometry with the mean velocities: orders 1.00 (separation)
    and 1.08, 1.04 (stretch) at dt = 4e-3, 2e-3, 1e-3. With the corrector patch: 2.06, 2.03
    and 2.00, 2.00 (errors 1.4e-7 a and 4e-9 a at dt = 1e-3, against 9.8e-5 and 5.2e-6)."""
    er, es = sheared_errors("pc", frictional=True)
    assert np.all(np.abs(orders(er) - 2.0) < 0.15), orders(er)
    assert np.all(np.abs(orders(es) - 2.0) < 0.15), orders(es)


def test_implicit_tangential_springs_converge_to_the_exact_pair_at_first_order():
    """The implicit tangential springs (tangential_springs = "implicit": backward Euler, a
    dashpot k_t dt on the slip, with the previous step's dt) perturb the spring force by
    O(k_t dt u_t), so with Heun they converge to the exact trajectory at first order: the
    separation and stretch errors halve with dt. (A normal dashpot gamma_n = 0.5 gives the
    scene the pair resistance the implicit springs need; the ODE reference carries it.) With
    the same dashpot the explicit springs stay second order, so the reference holds it right."""
    er, es = sheared_errors("pc", True, gamma_n=0.5, tangential_springs="implicit")
    assert np.all(np.abs(orders(er) - 1.0) < 0.15), orders(er)
    assert np.all(np.abs(orders(es) - 1.0) < 0.15), orders(es)
    assert er[-1] < 1e-3
    er2, es2 = sheared_errors("pc", True, gamma_n=0.5)
    assert np.all(np.abs(orders(er2) - 2.0) < 0.15), orders(er2)
    assert np.all(np.abs(orders(es2) - 2.0) < 0.15), orders(es2)


# -------------------------------------------------------------------------------------------
# 4. Adaptive step
# -------------------------------------------------------------------------------------------
def dense_rotors(integrator, bound, dt_max=0.05, dt_min=1e-8, mu=1.0, seed=2):
    st = State.random(60, 0.55, seed=seed)
    return Simulation(st, SimpleShear(rate=1.0),
                      [StokesDrag(), FrictionalContact(mu=mu), ActiveTorque(torque=20.0)],
                      integrator=IntegratorSpec(integrator=integrator, max_displacement=bound, dt_max=dt_max,
                                                dt_min=dt_min))


def stretch_magnitudes(sim):
    ex = sim.state.extra
    keys = ex.get("frictional_contact.keys", np.zeros(0, dtype=np.int64))
    xi = ex.get("frictional_contact.stretch", np.zeros((0, 2)))
    return dict(zip(keys.tolist(), np.hypot(xi[:, 0], xi[:, 1]).tolist()))


@pytest.mark.parametrize("integrator", ["euler", "pc"])
def test_adaptive_step_bounds_the_displacement_per_step(integrator):
    """Dense sheared rotors with frictional contact (N = 60, phi = 0.55, T~ = 20, mu = inf).

    Every step is exactly ``dt = min(max_displacement / v_max, 1.5 / lambda)`` with ``v_max =
    max(|Delta_U|, contact slip speed) + ||L|| a_max`` of the start of the step (re-solved
    here) and ``lambda = max(2 k_n, 3.5 k_t) / a`` the springs' relaxation rate under drag. From
    consecutive states the non-affine displacement of every particle,
    ``Delta dt = (I - L dt) x_new - x_old`` (unwrapped; exact for simple shear, whose cell
    map over dt is I + L dt), and the change of every stretch magnitude never exceed the
    bound: exactly for Euler (it moves with the velocities the step was chosen from). pc moves
    with the mean of the start and predicted velocities; a step whose predicted end moves
    more than 2x faster than the bound allows is rejected and shortened, so the mean moves at
    most 1.5x the bound -- also on the first step from the contact-free start, where without
    the rejection contacts forming in the predictor gave 3.9x."""
    from activesusp.integrate import translation_speed

    bound = 4e-3
    sim = dense_rotors(integrator, bound, mu=math.inf)
    contact = sim.interactions[1]
    L = np.array([[0.0, 1.0], [0.0, 0.0]])
    worst, worst_xi, reached = [], [], 0.0
    for _ in range(120):
        ctx0 = sim.context()
        d0 = sim.solve_velocities(ctx0, sim.delta)
        v = max(translation_speed(d0), contact.max_slip_speed(ctx0, d0)) + 1.0
        # drag alone resists the contacts: the springs' stability bound 1.5 / rate also applies
        stiff = 1.5 / max(2.0 * contact.kn, 3.5 * contact.kt)
        x0, t0, xi0 = sim.state.unwrapped().copy(), sim.state.time, stretch_magnitudes(sim)
        sim.step()
        dt = sim.state.time - t0
        if integrator == "euler":
            assert dt == pytest.approx(min(0.05, bound / v, stiff), rel=1e-9)
        else:  # pc may reject and shorten a step whose predicted end moves too fast
            assert dt <= min(0.05, bound / v, stiff) * (1 + 1e-9)
        disp = sim.state.unwrapped() @ (np.eye(2) - L * dt).T - x0
        worst.append(float(np.max(np.hypot(disp[:, 0], disp[:, 1]))) / bound)
        xi1 = stretch_magnitudes(sim)
        dxi = [abs(xi1[k] - xi0[k]) for k in xi1 if k in xi0 and xi0[k] > 0 and xi1[k] > 0]
        worst_xi.append(max(dxi, default=0.0) / bound)
        reached = max(reached, (v - 1.0) * dt / bound)
    if integrator == "euler":
        assert max(worst) <= 1.0 + 1e-9, max(worst)
        assert max(worst_xi) <= 1.0 + 1e-9, max(worst_xi)
    else:  # the rejection bounds the predicted speed by 2x: the mean velocity moves <= 1.5x
        assert max(worst) <= 1.5, max(worst)
        assert max(worst_xi[1:]) <= 2.0, max(worst_xi[1:])
    assert reached > 0.9  # the disturbance/slip term, not only the affine one, set the step
    assert max(worst_xi) > 0.1  # stretches did change: the check is not vacuous


def test_adaptive_step_respects_dt_max_and_dt_min_in_a_dense_run():
    """In the dense sheared run every step lies in [dt_min, dt_max] and a tight dt_max is
    the step whenever the motion is slow (dt_max under the springs' stability bound
    1.5 / (2 k_n) = 3.75e-4 at k_n = 2000)."""
    sim = dense_rotors("euler", 5e-2, dt_max=2e-4, dt_min=1e-5)
    t = [0.0]
    for _ in range(60):
        sim.step()
        t.append(sim.state.time)
    dts = np.diff(t)
    assert np.all(dts <= 2e-4 * (1 + 1e-12))
    assert np.all(dts >= 1e-5)
    assert np.any(np.isclose(dts, 2e-4, rtol=1e-12))


def test_adaptive_step_is_dt_max_without_relative_motion():
    """Isolated rotors (no pairs, Delta_U = 0): the adaptive step is dt_max, and the last
    step is shortened to land on the target strain."""
    st = State.random(20, 0.05, seed=1)
    sim = Simulation(st, SimpleShear(rate=1.0), [StokesDrag(), ActiveTorque(torque=20.0)],
                     integrator=IntegratorSpec(max_displacement=1e-3, dt_max=0.03))
    times = [0.0]
    while sim.state.strain < 1.0 - 1e-12:
        sim.step(remaining=1.0 - sim.state.strain)
        times.append(sim.state.time)
    dts = np.diff(times)
    np.testing.assert_allclose(dts[:-1], 0.03, rtol=1e-12)
    assert 0.0 < dts[-1] <= 0.03 * (1 + 1e-12)
    assert sim.state.strain == pytest.approx(1.0, abs=1e-12)


def test_step_below_dt_min_stops_the_run_with_a_diagnostic():
    """A step that would fall below dt_min stops the run (kind 'dt_min', naming the step,
    the fastest particle and the parameters to change), before any state is advanced."""
    st = pair_state(-0.05, 0.2)
    sim = Simulation(st, Quiescent(), [StokesDrag(), NormalContact(kn=1e4, stiffness="fixed")],
                     integrator=IntegratorSpec(max_displacement=1e-6, dt_min=1e-6))
    x0 = sim.state.pos.copy()
    with pytest.raises(SimulationError) as e:
        sim.run(time=1.0)
    assert e.value.kind == "dt_min"
    assert "run.dt_min" in str(e.value) and "max_displacement" in str(e.value)
    assert e.value.particles and e.value.particles[0] in (0, 1)
    np.testing.assert_array_equal(sim.state.pos, x0)
