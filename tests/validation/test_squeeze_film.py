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
