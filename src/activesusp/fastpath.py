"""Skip what a scene does not need: the compiled step (issues 6 and 13).

:class:`FusedContactSteps` runs the common predictor-corrector step of a scene made of
``stokes_drag``, ``active_torque``, one ``normal_contact`` or ``frictional_contact`` (either
contact model: springs with lubrication damping, or the study's dashpot with
``damping = "relaxation_time"``) and optionally ``lubrication``, in simple shear or planar
extension (Kraynik-Reinelt cells), or without flow, at a constant rate and torque or under
piecewise-constant protocols of them (``kind = "steps"``: each segment between two breakpoints
is run with its values, and the step that lands on a breakpoint is the generic step's), as the
compiled loop :func:`activesusp._kernels.fused.pc_steps`:

* without pair resistance (the paper's contact-only ablation, excluded volume only) the
  solve is the diagonal one of the drag;
* with pair resistance (the study's full model: lubrication, the study's contact dashpot)
  the solve is the block LDL^T of :mod:`activesusp._kernels.blockldl` on the listed pairs,
  with the ordering and elimination tree computed once per neighbour-list build, and
  DirectSolver's checks (positive-definite pivots, x^T b >= 0, the residual) in the loop.

The arithmetic is that of the generic step (``activesusp.stepper``: the same kernels, in the
same order, the same step policy of :mod:`activesusp._kernels.policy`; rejected predictions
are retried in the loop as the generic step does). A neighbour-list rebuild ends a compiled
call and the next call rebuilds the list by the generic step's rule (no generic step is
needed); every other exceptional step (a Lees-Edwards or Kraynik-Reinelt reduction, the shortened last step, the
landing on a protocol breakpoint, a predictor rejected 16 times, a failure, a failed solve) is left to the generic
step, which
handles and diagnoses it; so the trajectory agrees with the generic path to round-off
(``tests/kernels/test_fused.py``) and every error message is the same.

It is used automatically when :func:`ineligible` finds nothing against it
(``Simulation(..., fast_path=False)`` turns it off). Observers keep their schedules: the loop
stops after the step at which the first one is due (an observer's ``next_due(sim)``, the
output clock at which it fires; one without it is treated as due every step).
"""

from __future__ import annotations

import copy
import math

import numpy as np

from ._kernels import fused as K
from ._kernels.assembly import diagonal_solve
from ._kernels.lubrication import N_FACTORS, pair_radius_factors
from .box import Box


def _flows():
    from .flows.planar_extension import PlanarExtension
    from .flows.quiescent import Quiescent
    from .flows.simple_shear import SimpleShear

    return SimpleShear, Quiescent, PlanarExtension


def _roles(sim) -> list:
    """Each interaction's answer to ``fused_kernel()``: which part of the compiled loop it is."""
    return [i.fused_kernel() for i in sim.interactions]


def ineligible(sim) -> str | None:
    """Why ``sim`` cannot take the fused step (None: it can)."""
    from .solve import DiagonalSolver, DirectSolver

    flows = _flows()
    if sim.integrator.integrator != "pc":
        return "the fused step is the predictor-corrector's (run.integrator = 'pc')"
    if type(sim.flow) not in flows:
        return f"flow '{sim.flow.name}' (simple shear, planar extension or no flow only)"
    ramps = [name for name, p in sim.protocols if p.kind != "steps"]
    if ramps:
        return f"a ramp protocol changes {', '.join(ramps)} at every step (piecewise-constant steps only)"
    if not isinstance(sim.solver, (DiagonalSolver, DirectSolver)):
        return "the solve is iterative (CGSolver)"
    if sim.neighbors is None:
        return "no pair interaction"
    roles = _roles(sim)
    cont = [i for i, r in zip(sim.interactions, roles) if r == "contact"]
    if len(cont) != 1:
        return "not exactly one contact interaction"
    if any(r not in ("drag", "torque", "contact", "lubrication") for r in roles):
        return ("an interaction other than stokes_drag, lubrication, active_torque and one contact "
                "(no compiled kernel)")
    if roles.count("lubrication") > 1:
        return "more than one lubrication interaction"
    c = cont[0]
    if c.spec.damping == "lubrication" and (c.spec.gamma_n != 0.0 or getattr(c.spec, "gamma_t", 0.0) != 0.0):
        return "contact dashpots"
    if c.scaled and not np.all(sim.state.radius == 1.0):
        return "springs scaled by the mean radius of unequal spheres"
    return None


class FusedContactSteps:
    """The fused loop bound to one simulation (see the module docstring)."""

    #: steps per call at most: ~2e6 / N (10 to 2000), so that the run loop, which checks
    #: for SIGINT/SIGTERM and updates the progress bar between calls, comes back within
    #: about a second at any N
    chunk = 2000

    def __init__(self, sim):
        self.sim = sim
        self.contact = next(i for i, r in zip(sim.interactions, _roles(sim)) if r == "contact")
        self.frictional = bool(self.contact.frictional)
        self.quiescent = sim.flow.strain_increment(1.0, 1.0) == 0.0
        self.extension = type(sim.flow) is _flows()[2]  # planar extension (Kraynik-Reinelt cells)
        self.chunk = int(min(2000, max(10, 2_000_000 // max(sim.state.n, 1))))
        #: fused steps taken, and how often the loop handed a step to the generic path, by reason
        self.steps = 0
        #: predictions rejected and retried shorter inside the fused loop
        self.retries = 0
        self.handed_over: dict[str, int] = {}
        #: neighbour-list rebuilds done between two compiled calls (no generic step needed)
        self.rebuilds = 0
        #: the largest overlap / a at the end of any step of the last call (0 if none)
        self.chunk_max_overlap = 0.0
        self._parts = None
        #: the sparse solve (pair resistance in the scene) and its factorization per pattern
        self.pairs = bool(sim.uses_pair_resistance)
        self.lubrication = next((i for i, r in zip(sim.interactions, _roles(sim)) if r == "lubrication"), None)
        self._factor = None

    def _hand_over(self, reason: str):
        self.handed_over[reason] = self.handed_over.get(reason, 0) + 1

    def _constant_parts(self, ctx):
        """One-body resistance (N, 3) and right-hand side (F0, T0) of the non-contact
        interactions (constant between protocol breakpoints); None if a block is not diagonal."""
        sim = self.sim
        n = ctx.n
        diag = np.zeros((n, 3, 3))
        F0, T0 = np.zeros((n, 2)), np.zeros(n)
        for inter in sim.interactions:
            if inter is self.contact:
                continue
            if inter.one_body_resistance:
                inter.resistance(ctx, diag, None, F0, T0)
            if inter.rhs:
                inter.forces(ctx, F0, T0)
        if not self.pairs and diagonal_solve(diag, np.zeros(3 * n), np.empty(3 * n)) >= 0:  # DiagonalSolver's check
            return None
        if not (np.all(np.isfinite(F0)) and np.all(np.isfinite(T0)) and np.all(np.isfinite(diag))):
            return None
        drag = np.ascontiguousarray(np.diagonal(diag, axis1=1, axis2=2))
        return drag, F0, T0, diag

    def _law_and_factor(self, ctx):
        """The :class:`~activesusp._kernels.fused.PairLaw` and :class:`~activesusp._kernels.fused.Factor`
        of this step's pairs (the block analysis is redone when the list was rebuilt)."""
        from .solve import BlockSymbolic

        n = ctx.n
        diag = self._parts[1][3]
        if not self.pairs:
            e3, ei = np.zeros((0, 3, 3)), np.zeros(0, dtype=np.int64)
            law = K.PairLaw(False, False, 0.0, 0.0, False, False, 0.0, 0.0, 0.0, 0.0, False, diag, 0.0, 0, 0.0, False)
            fac = K.Factor(ei, ei, ei, ei, ei, ei, ei, ei, ei, ei, ei, e3, e3, e3, e3, e3, np.zeros((0, 3)),
                           np.zeros((0, 3)), np.zeros(0), np.zeros(0), np.zeros((0, N_FACTORS)))
            return law, fac
        key = (n, ctx.pairs_version, id(ctx.radius))
        if self._factor is None or self._factor[0] != key or self._factor[2] is not ctx.radius:
            sym = BlockSymbolic(n, ctx.pi, ctx.pj)
            factors = (pair_radius_factors(ctx.pi, ctx.pj, np.ascontiguousarray(ctx.radius, dtype=np.float64))
                       if self.lubrication is not None else np.zeros((0, N_FACTORS)))
            fac = K.Factor(sym.perm, sym.pinv, sym.Ap, sym.Ai, sym.pslot, sym.pflip, sym.Rp, sym.Rc, sym.Rs, sym.Lp,
                           sym.Li, sym.Lx, sym.Dinv, sym.Adiag, sym.Ax, sym.y, sym.z, sym.w,
                           np.empty(3 * n), np.empty(3 * n), factors)
            self._factor = (key, fac, ctx.radius, sym)
        c = self.contact
        lub = self.lubrication
        jo = c.spec.damping == "relaxation_time" and c.has_pair_resistance()
        cn0, ct0 = c.dashpot_factors() if jo else (0.0, 0.0)
        law = K.PairLaw(True, lub is not None, float(lub.spec.delta) if lub else 0.0,
                        float(lub.spec.xi_max) if lub else 0.0, bool(lub.skip_contact) if lub else False, jo,
                        float(c.spec.relaxation_time) if jo else 0.0,
                        float(c.spec.relaxation_time_tan) if jo else 0.0, float(cn0), float(ct0), bool(c.scaled),
                        diag, float(self.sim.solver.check_tol), self._reuse_limit(self._factor[3]),
                        float(getattr(self.sim.solver, "REUSE_RTOL", 0.0)), bool(getattr(c, "implicit", False)))
        return law, self._factor[1]

    def _next_breakpoints(self, st) -> tuple[float, float]:
        """The nearest breakpoint ahead of the protocols of strain and of time (inf: none:
        :meth:`Protocol.next_breakpoint`, as Stepper._next_breakpoint takes them)."""
        bp = {"strain": math.inf, "time": math.inf}
        for _, p in self.sim.protocols:
            b = p.next_breakpoint(st.strain, st.time)
            if b is not None:
                bp[p.of] = min(bp[p.of], b)
        return bp["strain"], bp["time"]

    def _reuse_limit(self, sym) -> int:
        """The predictor's CG iterations with the start's factor on this pattern, as the generic
        step's solver would allow them (DirectSolver.reuse_limit); 0: factor."""
        solver = self.sim.solver
        if not getattr(solver, "reuses_factor", False):
            return 0
        return int(sym.reuse_iterations if solver.reuse == "auto" else solver.reuse)

    def advance(self, strain_target, time_target, max_steps, clock_due):
        """Fused steps from the current state; returns (steps done, stop code of
        :mod:`activesusp._kernels.fused`)."""
        sim = self.sim
        nl = sim.neighbors
        if max_steps <= 0:
            self._hand_over("step budget")
            return 0, K.STOP_GENERIC
        # the geometry at the start, refreshing the pair list by the rule the generic step's
        # start applies (a call that stopped for a rebuild rebuilds here, without a generic step)
        ctx = sim.context()
        if nl.reference_positions is None:
            self._hand_over("neighbour list rebuild")
            return 0, K.STOP_GENERIC
        st = sim.state
        # the protocols' values from this clock on (piecewise constant up to the next breakpoint)
        values = tuple(float(p(st.strain, st.time)) for _, p in sim.protocols)
        if sim.protocols and ctx.rate == 0.0 and not self.quiescent:
            self._hand_over("zero rate in a protocol")
            return 0, K.STOP_GENERIC
        if self._parts is None or self._parts[0] is not st.radius or self._parts[2] != values:
            # constant between protocol breakpoints (and for fixed radii): computed once per segment
            self._parts = (st.radius, self._constant_parts(ctx), values)
        parts = self._parts[1]
        if parts is None:
            self._hand_over("one-body part not diagonal or not finite")
            return 0, K.STOP_GENERIC
        drag, F0, T0, _ = parts
        law, fac = self._law_and_factor(ctx)
        c = self.contact
        ex = st.extra
        k = ex[f"{c.name}.k"]
        if self.frictional:
            stretch = np.array(c.stretch(ctx), dtype=np.float64, copy=True)
            mu = float(c.spec.mu)
            target_stretch = float(c.target_stretch)
        else:
            stretch = np.zeros((ctx.pi.shape[0], 2))
            mu, target_stretch = math.inf, 1.0
        implicit = bool(getattr(c, "implicit", False))
        # the implicit springs' lagged Coulomb set and dashpot step (FrictionalContact.sliding, implicit_dt)
        sliding = np.array(c.sliding(ctx), dtype=np.int8, copy=True) if implicit else np.zeros(0, dtype=np.int8)
        dt_last = np.array([c.implicit_dt() if implicit else 0.0])
        new = copy.copy(st)  # the kernel writes these in place: never the arrays of st
        new.pos = np.array(st.pos, dtype=np.float64, copy=True)
        new.image = np.array(st.image, dtype=np.int64, copy=True)
        new.angle = np.array(st.angle, dtype=np.float64, copy=True)
        new.vel = np.array(st.vel, dtype=np.float64, copy=True)
        new.omega = np.array(st.omega, dtype=np.float64, copy=True)
        h = np.array(st.box.h, dtype=np.float64, copy=True)
        delta = np.array(sim.delta, dtype=np.float64, copy=True)
        clock = np.array([st.time, st.strain, 0.0])
        step = np.array([st.step], dtype=np.int64)
        prev_pos, prev_h, prev_clock = np.empty_like(new.pos), np.empty((2, 2)), np.zeros(3)
        out = np.zeros(3, dtype=np.int64)
        out_f = np.zeros(4)
        integ = sim.integrator
        K.pc_steps(
            K.Particles(new.pos, new.image, new.angle, new.vel, new.omega, delta, h),
            K.OneBody(st.radius, F0, T0, drag, float(ctx.rate), self.extension),
            K.Contact(ctx.pi, ctx.pj, stretch, k, self.frictional, mu, c.spec.stiffness == "auto",
                      float(c.target_overlap), target_stretch, float(c.kn_floor(ctx)), sliding, dt_last),
            K.ListReference(nl.reference_positions, nl.reference_cell_inverse, float(nl.cutoff + nl.skin),
                            float(nl.skin)),
            K.StepControl(float(integ.dt or 0.0), float(integ.max_displacement), float(integ.dt_min),
                          float(integ.dt_max), float(sim.max_overlap), bool(integ.slip_bound)),
            K.Clock(clock, step, float(strain_target), float(time_target), float(clock_due), self.quiescent,
                    int(max_steps), *self._next_breakpoints(st)),
            K.Report(prev_pos, prev_h, prev_clock, out, out_f), law, fac)
        done, stop = int(out[0]), int(out[1])
        self.chunk_max_overlap = float(out_f[0]) if done else 0.0
        self.retries += int(out_f[1])
        if out_f[2] or out_f[3]:  # the solver's own count of reused factors, as the generic step keeps it
            self.sim.solver.reused += int(out_f[2])
            self.sim.solver.reuse_fallbacks += int(out_f[3])
        if stop == K.STOP_GENERIC and int(out[2]) == K.REASON_REBUILD and done > 0:
            self.rebuilds += 1  # the next call rebuilds the list (above) and goes on compiled
            stop = K.STOP_BUDGET
        elif stop == K.STOP_GENERIC:
            self._hand_over(K.GENERIC_REASONS[int(out[2])])
        self.steps += done
        if done == 0:
            return 0, stop
        new.box = Box(h)
        new.time, new.strain, new.step = float(clock[0]), float(clock[1]), int(step[0])
        c.commit_history(ctx, stretch, float(dt_last[0]))  # a new array (histories are replaced, never written)
        if implicit:
            ex[f"{c.name}.sliding"] = sliding
        sim.state = new
        sim.delta = delta
        sim.steps_run += done
        # the observers' context: the geometry at the start of the last step, as after a generic step
        prev = copy.copy(st)
        prev.pos, prev.box = prev_pos, Box(prev_h)
        prev.time, prev.strain, prev.step = float(prev_clock[0]), float(prev_clock[1]), int(prev_clock[2])
        sim.ctx = sim.context(prev, refresh_pairs=False)
        sim.ctx.dt = float(clock[2])
        return done, stop


def next_due(observers, sim) -> float:
    """The output clock at which the first observer fires (-inf: one without ``next_due``)."""
    due = math.inf
    for obs in observers:
        f = getattr(obs, "next_due", None)
        if f is None:
            return -math.inf
        due = min(due, float(f(sim)))
    return due
