"""The generic time step (MODEL.md section 5; the rules in :mod:`activesusp.integrate`): one
object, :class:`Stepper`, owned by the :class:`~activesusp.simulation.Simulation` it advances.

A step, in order: the geometry (``Simulation.context``, refreshing the neighbour pairs), the
solve (``Simulation.solve_velocities``), the step size (the fastest relative speed, the springs'
relaxation rate, the shortened last step, the landing on a protocol breakpoint), for the
predictor-corrector the prediction with its rejection rule, the advance of positions in the
fractional coordinates of the deforming cell, the interactions' histories (Heun for "pc"). The
compiled loop of ``activesusp.fastpath`` runs the same step for diagonal contact scenes with the
same policy functions.
"""

from __future__ import annotations

import copy
import math

import numpy as np

from . import integrate as policy
from ._kernels.cells import norm2 as _norm2
from .errors import SimulationError
from .integrate import translation_speed
from .state import State


class Stepper:
    """Advances a simulation by one step (:meth:`step`); the simulation keeps orchestration (the
    run loop, observers, signals, the fast path). State lives in the simulation: the stepper has
    none of its own."""

    def __init__(self, sim):
        self.sim = sim

    def _speed(self, ctx, delta) -> float:
        """The relative speed the step must resolve (see integrate.py)."""
        v = translation_speed(delta)
        if self.sim.integrator.slip_bound:
            for inter in self.sim.interactions:
                v = max(v, inter.max_slip_speed(ctx, delta))
        if self.sim.pairwise:
            v += _norm2(ctx.L) * float(ctx.radius.max())
        return v

    def _choose_dt(self, ctx, delta, remaining):
        """``(dt, landing)``: the step, and ``("strain" | "time", value)`` when it ends on a
        protocol breakpoint (the clock is then set to it exactly), else None."""
        v = self._speed(ctx, delta)
        dt = self.sim.integrator.choose_dt(v, self._relaxation_rate(ctx))
        if not math.isfinite(dt):
            raise SimulationError(f"step {ctx.step}: non-finite velocities", step=ctx.step, kind="nan")
        self._check_dt_min(ctx, delta, dt, v)
        if remaining is not None and policy.shortens(remaining, dt):
            # shorten the last step to land on the target (a step within round-off of the
            # remainder is kept whole, so an interrupted run takes the same steps)
            dt = remaining
        # land on the next protocol breakpoint (a step change of the rate or the torque):
        # a step that would reach it (to round-off) or cross it ends exactly on it, and the
        # clock is set to the breakpoint, so the next step starts on the new value
        bp = self._next_breakpoint(ctx)
        if bp is not None and policy.lands_on(bp[0], dt):
            return bp[0], bp[1:]
        return dt, None

    def _relaxation_rate(self, ctx) -> float:
        """The fastest relaxation rate of the explicit forces, the largest any interaction
        reports (``max_relaxation_rate``; 0 = none): the step keeps lambda dt <= STIFF_DT."""
        lam = 0.0
        for inter in self.sim.interactions:
            lam = max(lam, inter.max_relaxation_rate(ctx))
        return lam

    def _check_dt_min(self, ctx, delta, dt, v):
        if self.sim.integrator.dt is None and dt < self.sim.integrator.dt_min:
            k = int(np.argmax(np.abs(delta.reshape(-1, 3)).sum(axis=1)))
            raise SimulationError(
                f"step {ctx.step} (strain {ctx.strain:.6g}): the adaptive step {dt:.3g} fell below "
                f"run.dt_min={self.sim.integrator.dt_min:g} (fastest particle {k}, speed {v:.3g}); the "
                "motion is too fast to resolve: lower the contact stiffness or the torque, or "
                "raise run.max_displacement / lower run.dt_min",
                step=ctx.step, particles=[k], kind="dt_min",
            )

    def _next_breakpoint(self, ctx):
        """``(dt, clock, value)`` of the nearest protocol breakpoint ahead, or None."""
        best = None
        speed = abs(ctx.rate)
        for _, p in self.sim._protocols:
            b = p.next_breakpoint(ctx.strain, ctx.time)
            if b is None:
                continue
            if p.of == "strain":
                if speed == 0.0:
                    continue
                dt = (b - ctx.strain) / speed
            else:
                dt = b - ctx.time
            if best is None or dt < best[0]:
                best = (dt, p.of, b)
        return best

    def _advance_positions(self, st: State, delta: np.ndarray, dt: float, rate: float, landing=None) -> State:
        """New state after a step of ``dt`` with disturbance velocities ``delta`` (not in place);
        with a ``landing`` (clock, value) the clock is set exactly on the breakpoint."""
        d = delta.reshape(-1, 3)
        box = st.box
        # pc: the disturbance displacement is taken in the cell at mid-step, x_new =
        # expm(L dt) x + expm(L dt/2) Delta dt, second order (taking it in the start cell,
        # expm(L dt) (x + Delta dt), leaves an error L Delta dt^2 / 2 per step: a first-order
        # scheme whenever the flow has a gradient). Euler keeps the start cell.
        mid = self.sim.flow.deform(box, rate, 0.5 * dt) if self.sim.integrator.integrator == "pc" else box
        s = box.fractional(st.pos) + mid.fractional(d[:, :2]) * dt
        deformed = self.sim.flow.deform(box, rate, dt)
        x = deformed.cartesian(s)
        new_box, M = self.sim.flow.reduce(deformed)
        image = st.image
        if M is not None:
            # h_new = h_def @ M: images transform as n -> M^-1 n (M unimodular integer)
            Minv = np.rint(np.linalg.inv(M)).astype(np.int64)
            image = image @ Minv.T
        wrapped, shift = new_box.wrap(x)
        L = self.sim.flow.gradient(rate)
        omega_inf = 0.5 * (L[1, 0] - L[0, 1])
        new = copy.copy(st)  # shallow: radius, typeid and extra are shared (no re-validation)
        new.pos, new.box, new.image = wrapped, new_box, image + shift
        new.angle = st.angle + (omega_inf + d[:, 2]) * dt
        new.vel = st.pos @ L.T + d[:, :2]
        new.omega = omega_inf + d[:, 2]
        new.time = st.time + dt
        new.strain = st.strain + self.sim.flow.strain_increment(rate, dt)
        new.step = st.step + 1
        if M is not None and self.sim.neighbors is not None:
            self.sim.neighbors.invalidate()
        if landing is not None:
            setattr(new, landing[0], landing[1])  # exactly on the breakpoint
        return new

    def step(self, remaining: float | None = None) -> None:
        """One time step (see :meth:`run` for the order)."""
        st = self.sim.state
        ctx = self.sim.context()
        delta = self.sim.solve_velocities(ctx, self.sim.delta)
        self._after_solve(ctx, delta)
        dt, landing = self._choose_dt(ctx, delta, remaining)
        ctx.dt = dt
        if self.sim.integrator.integrator == "pc":
            dt, landing, ctx_p, delta_p = self._predict_accepted(st, ctx, delta, dt, landing)
            ctx.dt = dt
            delta0, delta = delta, 0.5 * (delta + delta_p)
        new = self._advance_positions(st, delta, dt, ctx.rate, landing)
        ctx_new = self.sim.context(new, refresh_pairs=False)
        for inter in self.sim.interactions:
            if inter.stateful:
                if self.sim.integrator.integrator == "pc":  # Heun for the histories too (second order)
                    inter.advance_corrected(ctx, ctx_p, ctx_new, delta0, delta_p, dt)
                else:
                    inter.advance(ctx, ctx_new, delta, dt)
        self.sim.state = new
        self.sim.ctx = ctx
        self.sim.delta = delta
        self.sim.steps_run += 1

    def _after_solve(self, ctx, delta):
        """The interactions' ``after_solve`` (state the next solve takes from this one)."""
        for inter in self.sim.interactions:
            inter.after_solve(ctx, delta)

    def _predict(self, st, ctx, delta, dt, landing):
        """The predictor: Euler to the end of the step and a solve there (state restored)."""
        saved = [inter.save_state() if inter.stateful else None for inter in self.sim.interactions]
        try:
            pred = self._advance_positions(st, delta, dt, ctx.rate, landing)
            # the corrector belongs to this step: protocols at their limit from below
            ctx_p = self.sim.context(pred, refresh_pairs=False, side="left")
            ctx_p.step = ctx.step  # part of the step in progress (diagnostics name this step)
            for inter in self.sim.interactions:
                if inter.stateful:
                    inter.advance(ctx, ctx_p, delta, dt)
            delta_p = self.sim.solve_velocities(ctx_p, delta, reuse=True)
            self._after_solve(ctx_p, delta_p)
        finally:
            for inter, sv in zip(self.sim.interactions, saved):
                if inter.stateful:
                    inter.restore_state(sv)
        return ctx_p, delta_p

    def _predict_accepted(self, st, ctx, delta, dt, landing):
        """Predictor with step rejection (adaptive steps only): the step is bounded by the
        speeds at its start, but contacts forming during the step can make the motion at
        its end much faster (an explicit scheme across a stiff spring). If the predicted
        state moves faster than the bound allows for this dt (by more than 2x), or its
        overlap exceeds the hard bound, the step is retried shorter (and no longer lands on a
        breakpoint). Returns ``(dt, landing, ctx_p, delta_p)``."""
        adaptive = self.sim.integrator.dt is None
        for attempt in range(policy.MAX_ATTEMPTS):
            try:
                ctx_p, delta_p = self._predict(st, ctx, delta, dt, landing)
            except SimulationError as err:
                if not adaptive or err.kind != "overlap" or attempt == policy.MAX_ATTEMPTS - 1:
                    raise
                dt, landing = 0.5 * dt, None
                continue
            if not adaptive:
                return dt, landing, ctx_p, delta_p
            v_p = self._speed(ctx_p, delta_p)
            if policy.prediction_accepted(v_p, dt, self.sim.integrator.max_displacement):
                return dt, landing, ctx_p, delta_p
            dt, landing = policy.retry_dt(v_p, self.sim.integrator.max_displacement, self._relaxation_rate(ctx)), None
            self._check_dt_min(ctx, delta_p, dt, v_p)
        return dt, landing, ctx_p, delta_p
