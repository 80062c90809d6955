"""Stability envelope (issue 6, item 5): no NaN, largest overlap under 5% of a, every solve
converged, across area fraction, active torque, shear direction and composition.

The default run holds a CI-sized subset (N = 100, strain 0.05-0.1, a few seconds in total).
The full envelope (N = 500, phi in {0.3, 0.5, 0.7}, T~_A in {-140, -20, 0, +20, +140},
gammadot = +/-1, full model and the contact-only / lubrication-only ablations, 20 strain
units) is opt-in: ``pytest -m slow tests/validation/test_stability.py``. It costs 4.6 hours of
one core of the 2-core Xeon (measured: benchmarks/stability/results.md, where all 90 cases
pass with a largest overlap of 2.76% of a); benchmarks/stability/run.py runs the same cases on
several workers, with a time budget, and writes the table.

"Converged": the solver checks the relative residual of every solve (check_tol 1e-8) and
raises SolverError, which the simulation turns into SimulationError; a run that completes had
every solve converge. The overlap is monitored at every step, not only at the end.
"""

from __future__ import annotations

import itertools

import numpy as np
import pytest

from activesusp.simulation import SimulationError
from activesusp.testing.envelope import COMPOSITIONS, OVERLAP_LIMIT, GapMonitor, envelope_scene


def run_case(comp, phi, torque, rate, n, strain, seed=1):
    scene = envelope_scene(comp, phi, torque, rate, n=n, strain=strain, seed=seed)
    mon = GapMonitor()
    sim = scene.build_simulation(observers=[mon])
    try:
        sim.run(strain=strain)
    except SimulationError as e:  # NaN, overlap beyond the hard bound, failed solve, dt_min
        pytest.fail(f"{comp} phi={phi} T~_A={torque:+g} gammadot={rate:+g}: {e.kind}: {e}")
    st = sim.state
    assert sim.status == "completed"
    assert st.strain == pytest.approx(strain, rel=1e-9)
    for name in ("pos", "vel", "omega", "angle"):
        assert np.all(np.isfinite(getattr(st, name))), f"non-finite {name}"
    assert np.all(np.isfinite(sim.delta))
    assert mon.max_overlap < OVERLAP_LIMIT, f"largest overlap {mon.max_overlap:.4f} a >= 5% of a"
    if hasattr(sim.solver.info, "residual") and sim.solver.info.backend != "diagonal":
        assert sim.solver.info.residual <= sim.solver.check_tol
    return sim, mon


# CI subset: every composition, the dense and the extreme-torque corners, both shear signs.
CI_CASES = [
    ("full", 0.5, 20.0, 1.0, 0.05),
    ("full", 0.7, -140.0, -1.0, 0.05),
    ("full", 0.3, 140.0, 1.0, 0.05),
    ("contact_only", 0.7, 140.0, 1.0, 0.03),
    ("contact_only", 0.5, -20.0, -1.0, 0.1),
    ("lubrication_only", 0.7, 0.0, -1.0, 0.1),
    ("lubrication_only", 0.5, 140.0, 1.0, 0.05),
]


@pytest.mark.parametrize("comp,phi,torque,rate,strain", CI_CASES,
                         ids=[f"{c}-phi{p}-T{t:+g}-gd{r:+g}" for c, p, t, r, _ in CI_CASES])
def test_stability_ci_subset(comp, phi, torque, rate, strain):
    run_case(comp, phi, torque, rate, n=100, strain=strain)


FULL_ENVELOPE = list(itertools.product(COMPOSITIONS, (0.3, 0.5, 0.7), (-140.0, -20.0, 0.0, 20.0, 140.0), (1.0, -1.0)))


@pytest.mark.slow
@pytest.mark.parametrize("comp,phi,torque,rate", FULL_ENVELOPE,
                         ids=[f"{c}-phi{p}-T{t:+g}-gd{r:+g}" for c, p, t, r in FULL_ENVELOPE])
def test_stability_full_envelope(comp, phi, torque, rate):
    run_case(comp, phi, torque, rate, n=500, strain=20.0)
