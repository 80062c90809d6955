"""Two equal spheres pushed together by a constant force through the regularized squeeze
film: the gap follows the closed-form solution of the squeeze-film equation.

Equal unit spheres (eta0 = 1/(6 pi): drag 1), force F on each along the line of centres.
The leading squeeze resistance gives A_11 = X = 1/(4 (xi + delta)) and A_12 = -X (Jeffrey &
Onishi 1984 with lambda = 1), so each sphere moves at v = F / (1 + 2 X) and, with
u = xi + delta, du/dt = -2 v = -4 F u / (2 u + 1), i.e.

    2 u + ln u = 2 u0 + ln u0 - 4 F t.
"""

import math

import numpy as np
import pytest
from scipy.optimize import brentq

from activesusp import Box, IntegratorSpec, Quiescent, Simulation, State, StokesDrag
from activesusp.interactions import Lubrication
from activesusp.testing.external import ExternalLoad


def push(force):
    """Equal and opposite forces ``force`` pushing particles 0 and 1 together."""

    def load(ctx):
        r = ctx.pos[1] - ctx.pos[0]
        n = r / np.linalg.norm(r)
        F = np.zeros_like(ctx.pos)
        F[0], F[1] = force * n, -force * n
        return F, np.zeros(len(ctx.pos))

    return ExternalLoad(load)


def _exact_gap(t, xi0, delta, force):
    u0 = xi0 + delta
    c = 2 * u0 + math.log(u0) - 4 * force * t
    return brentq(lambda u: 2 * u + math.log(u) - c, 1e-300, u0) - delta


def _run(dt, integrator, xi0=0.4, delta=1e-3, force=1.0, t_end=1.2, angle=0.7):
    n = np.array([math.cos(angle), math.sin(angle)])
    c = np.array([10.0, 10.0])
    d = 2.0 + xi0
    st = State(pos=[c - 0.5 * d * n, c + 0.5 * d * n], radius=[1.0, 1.0], box=Box.square(20.0))
    sim = Simulation(st, Quiescent(), [StokesDrag(), Lubrication(delta=delta), push(force)],
                     integrator=IntegratorSpec(integrator=integrator, dt=dt))
    times, gaps = [], []
    for t in np.linspace(0.2, t_end, 6):
        sim.run(time=t)
        r = sim.state.box.min_image(sim.state.pos[1] - sim.state.pos[0])
        times.append(sim.state.time)
        gaps.append(np.linalg.norm(r) - 2.0)
    return np.array(times), np.array(gaps)


@pytest.mark.parametrize("integrator, order", [("euler", 1), ("pc", 2)])
def test_gap_follows_squeeze_film_solution(integrator, order):
    dt = 4e-3 if integrator == "pc" else 1e-3
    errs = []
    for h in (dt, dt / 2):
        t, gap = _run(h, integrator)
        exact = np.array([_exact_gap(tt, 0.4, 1e-3, 1.0) for tt in t])
        assert np.all(exact > 0.005)  # the film never closes in this window
        errs.append(np.max(np.abs(gap - exact) / exact))
    assert errs[0] < 0.02  # a few percent at this step, relative
    ratio = errs[0] / errs[1]
    assert 2**order * 0.8 < ratio < 2**order * 1.25  # the integrator's order


def _overlapping_pair(kn, dt=None, h0=-1e-3, delta=1e-3, max_displacement=1e-2):
    from activesusp.interactions import NormalContact

    n = np.array([math.cos(0.3), math.sin(0.3)])
    c = np.array([10.0, 10.0])
    d = 2.0 + h0
    st = State(pos=[c - 0.5 * d * n, c + 0.5 * d * n], radius=[1.0, 1.0], box=Box.square(20.0))
    contact = NormalContact(kn=kn, stiffness="fixed")
    sim = Simulation(st, Quiescent(), [StokesDrag(), Lubrication(delta=delta), contact],
                     integrator=IntegratorSpec(integrator="pc", dt=dt, max_displacement=max_displacement))
    return sim, contact


def _overlap(sim):
    r = sim.state.box.min_image(sim.state.pos[1] - sim.state.pos[0])
    return np.linalg.norm(r) - 2.0


def test_an_overlap_relaxes_at_the_rate_the_step_bound_uses():
    """In contact the lubrication is held at its contact value, X = 1/(4 delta) (damping =
    "lubrication"), so an overlap relaxes as h(t) = h0 exp(-lambda t) with lambda = k_n / (X + 1/2)
    (the spring against the squeeze film and the two drags in series). That is the rate
    NormalContact.max_relaxation_rate reports for the step's stability bound (dashpot_rate with
    t_n = 1/(4 k_n delta)); the run, at lambda dt = 8e-4, follows the exponential."""
    kn, delta = 1e4, 1e-3
    lam = kn / (1.0 / (4.0 * delta) + 0.5)
    sim, contact = _overlapping_pair(kn, dt=2e-5, delta=delta)
    assert contact.max_relaxation_rate(sim.context()) == pytest.approx(lam, rel=1e-12)
    h0 = _overlap(sim)
    for t in (0.01, 0.03, 0.05):
        sim.run(time=t)
        assert _overlap(sim) / h0 == pytest.approx(math.exp(-lam * sim.state.time), rel=1e-6)


def test_the_adaptive_step_keeps_stiff_normal_springs_stable_under_lubrication():
    """With stiff springs the overlap's relaxation rate, not the particles' motion, bounds the
    adaptive step: lambda dt <= STIFF_DT (1.5) on every step, and the overlap decays without the
    oscillation of Heun's method beyond lambda dt = 2 (the automatic k_n grew into that at long
    steps before this bound: benchmarks/work_precision/implicit_springs.md)."""
    from activesusp.integrate import STIFF_DT

    kn, delta = 1e7, 1e-3
    lam = kn / (1.0 / (4.0 * delta) + 0.5)
    sim, contact = _overlapping_pair(kn, delta=delta, max_displacement=1e-2)
    dts, hs = [], [_overlap(sim)]
    for _ in range(40):
        sim.run(steps=1)
        dts.append(sim.ctx.dt)
        hs.append(_overlap(sim))
    dts = np.array(dts)
    assert np.all(lam * dts <= STIFF_DT * (1 + 1e-12))
    assert np.any(lam * dts >= STIFF_DT * (1 - 1e-9))  # the bound binds
    assert np.all(np.diff(np.abs(hs)) <= 0.0) and abs(hs[-1]) < 1e-3 * abs(hs[0])
