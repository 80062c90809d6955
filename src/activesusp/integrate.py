"""Time integrators and step control (MODEL.md section 5).

The equations of motion are first order (overdamped): ``dx/dt = U_inf(x) + Delta_U(x)``,
``dtheta/dt = Omega_inf + Delta_Omega``. Positions are advanced in fractional coordinates of
the deforming cell, ``s += h^-1 Delta_U dt`` with ``h`` advanced by the flow, so the affine
part of the motion is exact for any step and only the disturbance velocity is discretised.

- ``euler``: explicit Euler, first order.
- ``pc``: Heun's predictor-corrector (explicit trapezoid), second order: predict with the
  velocities at the start, re-solve at the predicted configuration, advance with the mean.
  Contact stretches are advanced with the same averaged velocities.

Step size: fixed ``dt``, or adaptive: ``dt = max_displacement / v_max`` where ``v_max`` is the
largest relative speed that changes the geometry the forces depend on: the disturbance
speed of the particles ``|Delta_U|``, the largest contact slip speed the interactions
report (the rate of change of tangential stretches; a freely spinning rotor needs no
small step; left out with ``slip_bound = False``), and, when pair interactions are present,
the affine speed ``||L|| a_max`` across a pair,
clipped to ``[dt_min, dt_max]``. The step also keeps ``lambda dt <= 1.5`` for the fastest
spring relaxation rate ``lambda`` the interactions report (``max_relaxation_rate``): both schemes
are stable for ``lambda dt < 2``, and a stiff spring stepped past it oscillates
(``Stepper._relaxation_rate``). Where drag alone resists the relative motion of contacts (no pair
resistance) that is the contact springs' ``max(2 k_n, 3.5 k_t) / a_min``; with pair resistance the
normal springs' against it (the dashpot's, or the squeeze resistance at contact for lubrication:
``k_n / (1/(4 delta) + 1/2)`` for unit spheres).

The rules are defined once, in ``_kernels/policy.py``, and re-exported here: the generic step
(``Simulation.step``) and the compiled loop (``_kernels/fused.py``) call the same functions
(step size, prediction rejection and retry, the shortened last step, landing on a breakpoint,
the target reached) with the same named constants.
"""

from __future__ import annotations

import math

import attrs
import numpy as np

from ._validators import positive_or_none as _positive_or_none

# the step policy (sizes, rejection, landing, targets): defined once, as plain numba functions
# that the compiled loops call; the generic (Python) step calls the same functions' Python
# bodies (``py_func``: the same source and IEEE arithmetic, without a dispatch per call)
from ._kernels import policy as _policy  # noqa: E402
from ._kernels.policy import ACCEPT_FACTOR, LAND_RTOL, MAX_ATTEMPTS, STIFF_DT, TARGET_RTOL, TILT_LIMIT  # noqa: F401,E402


def _python(f):
    return getattr(f, "py_func", f)


stiff_dt = _python(_policy.stiff_dt)
adaptive_dt = _python(_policy.adaptive_dt)
prediction_accepted = _python(_policy.prediction_accepted)
retry_dt = _python(_policy.retry_dt)
shortens = _python(_policy.shortens)
lands_on = _python(_policy.lands_on)
reached = _python(_policy.reached)
remaining_time = _python(_policy.remaining_time)


@attrs.frozen
class IntegratorSpec:
    """Step control. The defaults (pc, max_displacement = 1e-2) come from the work-precision
    study (benchmarks/work_precision/results.md): on the demo scene they are 39x more
    accurate (trajectory error at strain 1) and 2.4x cheaper than Euler at 2e-3.

    integrator : "euler" | "pc" (Heun predictor-corrector)
    dt : fixed step in units of 1/|rate| (overrides the adaptive control), or None
    max_displacement : largest relative displacement per step for the adaptive step, in a
    dt_min, dt_max : bounds on the adaptive step; a step that would fall below ``dt_min`` stops
        the run (the motion is too fast to resolve: see the message)
    slip_bound : whether the adaptive step also resolves the contacts' slip speed (the rate of
        change of the tangential stretches) with ``max_displacement``; False bounds only the
        particles' own motion and, through ``max_relaxation_rate``, the springs' stability
        (benchmarks/work_precision/slip_bound.md measures both)
    """

    integrator: str = attrs.field(default="pc", validator=attrs.validators.in_(("euler", "pc")))
    dt: float | None = attrs.field(default=None, validator=_positive_or_none)
    max_displacement: float = attrs.field(default=1e-2, validator=_positive_or_none)
    dt_min: float = attrs.field(default=1e-8, validator=_positive_or_none)
    dt_max: float = attrs.field(default=0.05, validator=_positive_or_none)
    slip_bound: bool = attrs.field(default=True, validator=attrs.validators.instance_of(bool))

    def __attrs_post_init__(self):
        if self.dt_min > self.dt_max:
            raise ValueError(f"run.dt_min={self.dt_min} exceeds run.dt_max={self.dt_max}")

    def choose_dt(self, v_max: float, relaxation_rate: float = 0.0) -> float:
        """The step: the fixed ``dt``, or :func:`adaptive_dt` of the speed ``v_max`` and the
        fastest relaxation rate (NaN for a non-finite speed)."""
        if self.dt is not None:
            return self.dt
        if not math.isfinite(v_max):
            return math.nan
        return adaptive_dt(v_max, self.max_displacement, self.dt_max, relaxation_rate)


def translation_speed(delta: np.ndarray) -> float:
    """max_k |Delta_U,k|: the fastest particle relative to the imposed flow."""
    d = delta.reshape(-1, 3)
    if d.shape[0] == 0:
        return 0.0
    return float(np.sqrt(np.max(d[:, 0] ** 2 + d[:, 1] ** 2)))
