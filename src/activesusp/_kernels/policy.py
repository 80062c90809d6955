"""The step policy, once: the rules the generic step (``Simulation.step``) and every compiled
loop (``_kernels/fused.py``) follow to size, reject, shorten and end a step. Plain numba
functions of scalars with named constants, so a compiled loop calls the very same code as the
Python step (``activesusp.integrate`` re-exports them; the rationale is in its docstring).
"""

from __future__ import annotations

import math

from numba import njit

#: the adaptive step keeps lambda dt <= STIFF_DT for the fastest spring relaxation rate lambda
#: (Heun's and Euler's methods are stable for lambda dt < 2)
STIFF_DT = 1.5
#: a predicted configuration whose speed v_p needs v_p dt <= ACCEPT_FACTOR max_displacement
ACCEPT_FACTOR = 2.0
#: predictions tried per step before the step is given up (the generic step then raises)
MAX_ATTEMPTS = 16
#: a step within this relative round-off of the remaining time (or of a protocol breakpoint)
#: is kept whole / lands on it, so an interrupted run takes the same steps
LAND_RTOL = 1e-9
#: a clock within this relative round-off of its target has reached it
TARGET_RTOL = 1e-12
#: a Lees-Edwards cell whose tilt exceeds this fraction of its width is reduced (a lattice
#: change the generic step handles)
TILT_LIMIT = 0.5


@njit(cache=True)
def stiff_dt(rate):
    """``STIFF_DT / rate`` for the fastest relaxation rate (inf when no interaction reports one)."""
    return STIFF_DT / rate if rate > 0.0 else math.inf


@njit(cache=True)
def adaptive_dt(v, max_displacement, dt_max, rate):
    """The adaptive step for the relative speed ``v`` (finite): ``max_displacement / v`` (``dt_max``
    when nothing moves), at most ``dt_max`` and at most :func:`stiff_dt` of ``rate``."""
    dt = dt_max if v <= 0.0 else min(dt_max, max_displacement / v)
    return min(dt, stiff_dt(rate))


@njit(cache=True)
def prediction_accepted(v_p, dt, max_displacement):
    """Whether the predicted configuration's speed ``v_p`` is resolved by the step ``dt``."""
    return v_p * dt <= ACCEPT_FACTOR * max_displacement


@njit(cache=True)
def retry_dt(v_p, max_displacement, rate):
    """The shorter step tried after a rejected prediction."""
    return min(max_displacement / v_p, stiff_dt(rate))


@njit(cache=True)
def shortens(remaining, dt):
    """Whether the step ``dt`` overshoots the ``remaining`` time (the last step is then shortened
    to it; within ``LAND_RTOL`` it is kept whole)."""
    return remaining < dt * (1.0 - LAND_RTOL)


@njit(cache=True)
def lands_on(distance, dt):
    """Whether a step ``dt`` reaches (to round-off) or crosses a breakpoint ``distance`` ahead."""
    return distance <= dt * (1.0 + LAND_RTOL)


@njit(cache=True)
def reached(value, target):
    """Whether the clock ``value`` has reached ``target`` (to ``TARGET_RTOL``; inf: never)."""
    return value >= target - TARGET_RTOL * max(1.0, target)


@njit(cache=True)
def remaining_time(strain_target, strain, strain_speed, time_target, time):
    """Time left to the nearer target (inf for an infinite target or a strain that does not
    advance): ``(strain_target - strain) / strain_speed`` and ``time_target - time``."""
    rem = math.inf
    if math.isfinite(strain_target) and strain_speed > 0.0:
        rem = (strain_target - strain) / strain_speed
    if math.isfinite(time_target):
        rem = min(rem, time_target - time)
    return rem


@njit(cache=True)
def list_stale(d_max, cell_strain, r_list, skin):
    """Whether a Verlet list built with ``r_list = cutoff + skin`` may miss a pair: the largest
    displacement since the build counts twice (both particles of a pair) and the cell's
    deformation ``||h h0^-1 - I||`` moves a pair at ``r_list`` by ``cell_strain r_list``
    (NeighborList.update and the fused loop)."""
    return 2.0 * d_max + cell_strain * r_list > skin
