"""The simulation: a state, a flow, a list of interactions, an integrator, observers."""

from __future__ import annotations

import copy
import math
import signal
import time as _time
from typing import Sequence

import attrs
import numpy as np

from .errors import RunTerminated, SimulationError  # noqa: F401 (re-exported)
from .flows import Flow
from . import integrate as policy
from .integrate import IntegratorSpec
from .interactions import Interaction
from .protocol import Protocol
from .state import State


#: a run whose target clock (strain or time) has not moved for this many consecutive steps
#: stops with a diagnostic (kind "stalled") instead of looping forever
STALL_STEPS = 10_000
#: the default neighbour-list skin (units of a): 0.3, and 0.2 where pairs resist (lubrication,
#: dashpots), measured on the full model: 4% / 8.5% / 14% faster per step than 0.3 at
#: N = 500 / 3000 / 3000 with phi 0.7 (the listed pairs fill the factorization's pattern)
SKIN_DEFAULT = 0.3
SKIN_PAIR_RESISTANCE = 0.2


def default_skin(pair_resistance: bool, n: int, phi: float) -> float:
    """The neighbour-list skin a scene gets when it names none (units of a).

    Without pair resistance 0.3. Where pairs resist, every listed pair enters the block
    factorization's pattern, and the best skin trades the list builds (their fill-reducing
    ordering) against that pattern: 0.2 below phi 0.55, where the particles move far between
    builds; 0.1 from phi 0.55; 0.05 from phi 0.65 at N >= 2000, where the dense factorization
    dominates and the particles barely move. Measured (benchmarks/scaling/skin.py, CPU ms/step,
    2026-12-22, AMD EPYC, the full model unless noted, skins 0.2 / 0.1 / 0.05): N = 500 phi 0.5
    0.72 / 0.83 / - (0.15: 0.79); N = 3000 phi 0.5 4.69 / 4.57 / 5.00; N = 500 phi 0.7 2.25 /
    2.12 / 2.16; N = 3000 phi 0.6 (the study's scene, T~_A 60) 13.3 / 11.5 / 11.7; N = 3000
    phi 0.7 (the study's scene) 33.4 / 31.9 / 29.3. The dynamics do not depend on the skin."""
    if not pair_resistance:
        return SKIN_DEFAULT
    if phi < 0.55:
        return SKIN_PAIR_RESISTANCE
    if phi < 0.65 or n < 2000:
        return 0.1
    return 0.05


@attrs.define(eq=False)
class StepContext:
    """Geometry and flow at one instant, shared by every interaction in a step.

    pos (N,2), radius (N,), h/hinv (2,2), L (2,2) velocity gradient, E = sym(L),
    omega_inf (float), rate, strain, time, pair arrays pi/pj (P,), rij (P,2) = x_j - x_i
    (minimum image), dist (P,), pairs_version (changes when the pair list is rebuilt),
    side: "right" (protocols at their value from this clock on) or "left" (their limit
    from below: the end of a step that lands on a protocol breakpoint).
    """

    pos: np.ndarray
    radius: np.ndarray
    h: np.ndarray
    hinv: np.ndarray
    L: np.ndarray
    rate: float
    strain: float
    time: float
    step: int
    pi: np.ndarray
    pj: np.ndarray
    rij: np.ndarray
    dist: np.ndarray
    pairs_version: int = 0
    dt: float = 0.0
    side: str = "right"

    @property
    def n(self) -> int:
        return self.radius.shape[0]

    @property
    def E(self) -> np.ndarray:
        return 0.5 * (self.L + self.L.T)

    @property
    def omega_inf(self) -> float:
        return 0.5 * (self.L[1, 0] - self.L[0, 1])


_EMPTY_I = np.zeros(0, dtype=np.int64)


def _protocols_of(plugins):
    """``[(dotted name, Protocol)]``: the non-constant protocols among the plugins' spec fields."""
    found = []
    for plugin in plugins:
        spec = getattr(plugin, "spec", None)
        if spec is None or not attrs.has(type(spec)):
            continue
        for f in attrs.fields(type(spec)):
            v = getattr(spec, f.name)
            if isinstance(v, Protocol) and not v.is_constant:
                where = "flow" if isinstance(plugin, Flow) else f"interactions.{plugin.name}"
                found.append((f"{where}.{f.name}", v))
    return found


class Simulation:
    """Overdamped dynamics of a suspension under an imposed flow.

    Parameters
    ----------
    state : State
    flow : Flow
    interactions : sequence of Interaction, applied in this order
    integrator : IntegratorSpec (default: adaptive predictor-corrector, max_displacement 1e-2)
    solver : "auto" | "diagonal" | "direct" | "cg" | a solver object
    observers : sequence of observers (``start(sim)``, ``observe(sim)``, ``finish(sim, status)``;
        optionally ``next_due(sim)``, the output clock (strain, or time without flow) from
        which ``observe`` next records: the fused steps then run up to it; an observer without
        it is called after every step)
    skin : neighbour-list skin in units of a (default None: :func:`default_skin`, 0.3 without
        pair resistance, where pairs resist (lubrication, dashpots) 0.2 below phi 0.55, 0.1
        above, 0.05 from phi 0.65 at N >= 2000; a performance knob only)
    max_overlap : hard bound on any overlap relative to the smaller radius; beyond it the
        run stops with a diagnostic (default 0.1)
    fast_path : take the fused compiled step where the scene allows it (drag, active torque,
        one contact law, lubrication, simple shear, planar extension or no flow, no ramp protocol: see
        :mod:`activesusp.fastpath`; the same trajectory to round-off). ``fast_path_skipped``
        says why a scene does not take it.

    Example
    -------
    >>> from activesusp import State, Simulation, SimpleShear, StokesDrag, ActiveTorque
    >>> sim = Simulation(State.random(50, 0.3, seed=1), SimpleShear(rate=1.0),
    ...                  [StokesDrag(), ActiveTorque(torque=20.0)])
    >>> sim.run(strain=0.1).state.strain
    0.1
    """

    def __init__(
        self,
        state: State,
        flow: Flow,
        interactions: Sequence[Interaction],
        integrator: IntegratorSpec | None = None,
        solver="auto",
        observers: Sequence = (),
        skin: float | None = None,
        max_overlap: float = 0.1,
        fast_path: bool = True,
    ):
        # a copy: the run never changes the caller's State (histories, stiffnesses, neighbour
        # lists live in state.extra), so one State can start several simulations
        self.state = state.copy()
        self.flow = flow
        self.interactions = list(interactions)
        self.integrator = integrator if integrator is not None else IntegratorSpec()
        self.observers = list(observers)
        self._skin_arg = skin
        self.max_overlap = float(max_overlap)
        for inter in self.interactions:
            problems = inter.declaration_errors()
            if problems:
                raise TypeError("; ".join(problems))
        names = [i.name for i in self.interactions]
        if len(set(names)) != len(names):
            raise ValueError(f"interactions {names} list one plugin twice")
        if not any(i.one_body_resistance for i in self.interactions):
            raise ValueError(
                "no interaction resists motion (the resistance matrix would be singular): "
                "add 'stokes_drag' to interactions"
            )
        self._protocols = _protocols_of([flow] + self.interactions)
        if flow.strain_increment(1.0, 1.0) == 0.0:
            bad = [name for name, p in self._protocols if p.of == "strain"]
            if bad:
                raise ValueError(
                    f"{', '.join(bad)}: a protocol of strain never advances in flow '{flow.name}' (the "
                    "strain stays 0): give it as a protocol of time, of = \"time\""
                )
        box0 = self.state.box
        box1 = flow.prepare_box(box0)
        if box1 is not box0:
            # the flow's cell (e.g. the Kraynik-Reinelt square, rotated by its magic angle):
            # keep fractional coordinates and images, a rigid rotation when only the
            # orientation changes, so the configuration stays periodic and overlap-free
            self.state.pos = box1.cartesian(box0.fractional(self.state.pos))
            self.state.box = box1
        for inter in self.interactions:
            inter.attach(self)
        self.pairwise = [i for i in self.interactions if i.pairwise]
        self.cutoff = max([i.cutoff(state.radius) for i in self.pairwise], default=0.0)
        self.uses_pair_resistance = any(i.has_pair_resistance() for i in self.interactions)
        # the skin only trades list rebuilds against listed pairs (the dynamics do not depend
        # on it): where pairs resist, every listed pair enters the factorization's pattern
        # and fills it (default_skin)
        self.skin = float(skin) if skin is not None else default_skin(
            self.uses_pair_resistance, state.n, state.area_fraction)
        self.neighbors = None
        if self.pairwise:
            from .neighbors import NeighborList

            self.neighbors = NeighborList(self.cutoff, self.skin)
            self.neighbors.restore(state.extra)
        # the neighbour list lives in self.neighbors (saved_state() puts it back for checkpoints)
        for k in [k for k in self.state.extra if k.startswith("neighbors.")]:
            del self.state.extra[k]
        self.solver = self._make_solver(solver)
        from .stepper import Stepper

        self.stepper = Stepper(self)
        self.ctx: StepContext | None = None
        self.delta: np.ndarray = np.zeros(3 * state.n)
        self.wall_time = 0.0
        self.steps_run = 0
        self._stop_requested = None
        self._pairs_version = 0
        self.fast_path = None  # the fused step of diagonal contact scenes (activesusp.fastpath)
        if fast_path:
            from .fastpath import FusedContactSteps, ineligible

            self.fast_path_skipped = ineligible(self)
            if self.fast_path_skipped is None:
                self.fast_path = FusedContactSteps(self)
        else:
            self.fast_path_skipped = "fast_path=False"

    # ----------------------------------------------------------------------------------------
    def _make_solver(self, solver):
        from . import solve

        if not isinstance(solver, str):
            return solver
        if solver == "auto":
            return solve.auto_solver(self.uses_pair_resistance, self.state.n)
        if solver == "diagonal":
            if self.uses_pair_resistance:
                raise ValueError(
                    "run.solver='diagonal' is only valid when no interaction adds pair "
                    "resistance (lubrication, dashpots); use 'auto', 'direct' or 'cg'"
                )
            return solve.DiagonalSolver()
        if solver == "direct":
            return solve.DirectSolver()
        if solver == "cg":
            return solve.CGSolver()
        raise ValueError(f"run.solver='{solver}' is not one of auto, diagonal, direct, cg")

    def saved_state(self) -> State:
        """The current state as a checkpoint stores it: the State with the neighbour list's
        pairs and reference added to its ``extra`` (a new dict; the State itself is not
        changed), so that a restart rebuilds nothing and continues bit for bit."""
        st = self.state
        if self.neighbors is None or self.neighbors.reference_positions is None:
            return st
        out = copy.copy(st)
        out.extra = {**st.extra, **self.neighbors.export()}
        return out

    @property
    def protocols(self) -> list:
        """``[(dotted name, Protocol)]``: the parameters of the flow and interactions that change
        with the clock (the steps land on their breakpoints)."""
        return self._protocols

    @property
    def rate(self) -> float:
        return self.flow.rate(self.state.strain, self.state.time)

    def context(self, state: State | None = None, refresh_pairs: bool = True, side: str = "right") -> StepContext:
        """Geometry of ``state`` (default: the current state) at its current box and rate.

        ``side="left"``: protocols (rate, torque) at their limit from below, for the end of a
        step that lands on a breakpoint (the predictor-corrector's corrector)."""
        st = self.state if state is None else state
        rate = self.flow.rate(st.strain, st.time, side) if side != "right" else self.flow.rate(st.strain, st.time)
        L = self.flow.gradient(rate)
        box = st.box
        h, hinv = box.h, box.hinv
        if self.neighbors is not None:
            if refresh_pairs and self.neighbors.update(st.pos, h):
                self._pairs_version += 1
            from ._kernels.cells import pair_geometry

            pi, pj = self.neighbors.pi, self.neighbors.pj
            rij, dist = pair_geometry(st.pos, h, hinv, pi, pj)
        else:
            pi = pj = _EMPTY_I
            rij, dist = np.zeros((0, 2)), np.zeros(0)
        return StepContext(
            pos=st.pos, radius=st.radius, h=h, hinv=hinv, L=L, rate=rate, strain=st.strain,
            time=st.time, step=st.step, pi=pi, pj=pj, rij=rij, dist=dist,
            pairs_version=self._pairs_version, side=side,
        )

    def solve_velocities(self, ctx: StepContext, x0: np.ndarray | None = None, reuse: bool = False) -> np.ndarray:
        """Assemble ``A Delta = b`` from the interactions and solve it; returns Delta (3N,).
        ``reuse``: the predictor's solve, which a solver with ``reuses_factor`` may take with the
        factor of the step's start (solve.DirectSolver)."""
        from .solve import ResistanceSystem, SolverError

        n = ctx.n
        diag = np.zeros((n, 3, 3))
        blocks = np.zeros((ctx.pi.shape[0], 6, 6)) if self.uses_pair_resistance else None
        F = np.zeros((n, 2))
        T = np.zeros(n)
        for inter in self.interactions:
            if inter.one_body_resistance or inter.pair_resistance:
                inter.resistance(ctx, diag, blocks, F, T)
            if inter.rhs:
                inter.forces(ctx, F, T)
            if not (np.isfinite(F).all() and np.isfinite(T).all()):
                self._raise_nonfinite_forces(ctx, inter, F, T)
        rhs = np.empty(3 * n)
        rhs[0::3], rhs[1::3], rhs[2::3] = F[:, 0], F[:, 1], T
        system = ResistanceSystem(n=n, diag=diag, blocks=blocks, pi=ctx.pi, pj=ctx.pj,
                                  pattern_version=ctx.pairs_version)
        try:
            if reuse and getattr(self.solver, "reuses_factor", False):
                delta = self.solver.solve(system, rhs, x0, reuse=True)
            else:
                delta = self.solver.solve(system, rhs, x0)
        except SolverError as err:
            raise SimulationError(
                f"step {ctx.step} (strain {ctx.strain:.6g}): the resistance solve failed: {err}",
                step=ctx.step, kind="solver",
            ) from err
        if not np.all(np.isfinite(delta)):
            bad = np.unique(np.nonzero(~np.isfinite(delta))[0] // 3)
            raise SimulationError(
                f"step {ctx.step} (strain {ctx.strain:.6g}): non-finite velocities for particles "
                f"{bad[:10].tolist()}; likely a stiffness or step too large for the overlaps: "
                "lower run.max_displacement or the contact stiffness",
                step=ctx.step, particles=bad[:10], kind="nan",
            )
        return delta

    def instantaneous(self) -> tuple[StepContext, np.ndarray]:
        """(ctx, Delta) of the current state: a fresh solve, consistent with the stored
        contact histories (what the stress and energy observers use)."""
        ctx = self.context()
        return ctx, self.solve_velocities(ctx, self.delta)

    def _raise_nonfinite_forces(self, ctx, inter, F, T):
        bad = np.unique(np.concatenate([np.nonzero(~np.isfinite(F))[0], np.nonzero(~np.isfinite(T))[0]]))
        raise SimulationError(
            f"step {ctx.step} (strain {ctx.strain:.6g}): interactions.{inter.name} wrote non-finite "
            f"forces/torques (NaN/inf) for particle(s) {', '.join(str(int(k)) for k in bad[:10])}; likely an "
            f"overlap or a gap too small for its force law, or a step too long: lower run.max_displacement "
            f"or check the parameters of interactions.{inter.name}",
            step=ctx.step, particles=bad[:10], kind="nan",
        )

    # ----------------------------------------------------------------------------------------
    def step(self, remaining: float | None = None) -> None:
        """One generic time step (:class:`~activesusp.stepper.Stepper`; :meth:`run` gives the order)."""
        self.stepper.step(remaining)

    def _target_reached(self, strain, time, steps, start_step):
        st = self.state
        if strain is not None and policy.reached(st.strain, strain):
            return True
        if time is not None and policy.reached(st.time, time):
            return True
        if steps is not None and st.step - start_step >= steps:
            return True
        return False

    def _remaining(self, strain, time):
        st = self.state
        rem = policy.remaining_time(math.inf if strain is None else strain, st.strain, abs(self.rate),
                                    math.inf if time is None else time, st.time)
        return None if math.isinf(rem) else rem

    def run(self, strain: float | None = None, time: float | None = None,
            steps: int | None = None, progress=None) -> "Simulation":
        """Advance until the accumulated strain (or time, or number of steps) is reached.

        One time step, in order (data flows one way)::

            ctx   <- geometry: refresh the neighbour pairs if a pair within range could be
                     missing (2 max|displacement| + ||h h0^-1 - I|| r_list > skin, the
                     Lees-Edwards-aware rule of policy.list_stale), pair vectors r_ij
            for each interaction, in scene order:
                diag, blocks += its resistance        (if it declares resistance)
                F, T        += its forces/torques     (if it declares a right-hand side)
            Delta <- solve (diag + blocks) Delta = (F, T)   (diagonal when only drag resists,
                     else the block LDL^T, checked: SPD pivots, residual)
            dt    <- fixed, or max_displacement / fastest relative speed (particles, contact
                     slip, affine), at most dt_max and STIFF_DT / the fastest relaxation rate;
                     shortened to land on the target or a protocol breakpoint
            [pc]  predict (Euler), re-solve at the predicted configuration; a prediction that
                     moves faster than the step resolves is retried shorter; average
            state <- advance positions in fractional coordinates of the cell, advance the
                     cell with the flow (Lees-Edwards tilt; lattice reduction), wrap
            interactions advance their histories (contact stretches) with the same Delta
                     (Heun for pc), check the overlaps, adapt the automatic stiffness
            observers whose interval has elapsed record (stress only when one asks)

        The rules (step size, rejection, landing, target reached, list staleness) are the
        functions of :mod:`activesusp._kernels.policy`. For the scenes it admits
        (:func:`activesusp.fastpath.ineligible`) the compiled step runs exactly these lines
        for many steps per call, calling the same kernels and rules, and leaves every
        exceptional step (a lattice reduction, a shortened last step, a failure) to the
        generic step (:class:`activesusp.stepper.Stepper`).
        The last step is shortened so the run ends exactly at ``strain`` (or ``time``).
        SIGINT/SIGTERM end the run after the current step; observers then write a valid
        trajectory and a checkpoint (``status`` "interrupted") and ``run`` raises
        KeyboardInterrupt (SIGINT) or :class:`RunTerminated` (SIGTERM), so a script stops.
        A target the clock cannot reach is refused before the first step
        (:meth:`check_target`); a clock that stops advancing for ``STALL_STEPS`` steps stops the
        run with a SimulationError (kind "stalled").
        """
        self.check_target(strain, time, steps)
        start_step = self.state.step
        status = "completed"
        self._stop_requested = None
        old_handlers = self._install_signal_handlers()
        t0 = self._run_t0 = _time.perf_counter()
        strain0 = self.state.strain
        try:
            for obs in self.observers:
                obs.start(self)
            generic_next = False
            fused = self.fast_path
            if fused is not None:
                from ._kernels.fused import STOP_GENERIC
                from .fastpath import ineligible, next_due

                if ineligible(self) is not None:  # the integrator, solver or flow was changed
                    fused = None
            clock = None if steps is not None else ("strain" if strain is not None else "time")
            last_clock, last_move = (getattr(self.state, clock) if clock else None), self.state.step
            while not self._target_reached(strain, time, steps, start_step):
                if self._stop_requested is not None:
                    status = "interrupted"
                    break
                if clock is not None:
                    now = getattr(self.state, clock)
                    if now != last_clock:
                        last_clock, last_move = now, self.state.step
                    elif self.state.step - last_move >= STALL_STEPS:
                        raise SimulationError(
                            f"step {self.state.step} ({clock} {now:.6g}): the {clock} has not advanced for "
                            f"{STALL_STEPS} steps (flow rate {self.rate:g}); the target {clock} "
                            f"{strain if clock == 'strain' else time:g} cannot be reached: check the flow's rate "
                            "(protocols) or give run.time", step=self.state.step, kind="stalled")
                if fused is not None and not generic_next:
                    budget = fused.chunk
                    if steps is not None:
                        budget = min(budget, steps - (self.state.step - start_step))
                    done, stop = fused.advance(
                        math.inf if strain is None else strain, math.inf if time is None else time,
                        budget, next_due(self.observers, self))
                    generic_next = stop == STOP_GENERIC or done == 0  # the next step is the generic path's
                    if done == 0:
                        continue
                else:
                    self.step(self._remaining(strain, time))
                    generic_next = False
                for obs in self.observers:
                    obs.observe(self)
                if progress is not None:
                    progress(self)
        except SimulationError:
            status = "failed"
            raise
        finally:
            self.wall_time += _time.perf_counter() - t0
            self._run_t0 = None
            self.last_run_strain = self.state.strain - strain0
            self._restore_signal_handlers(old_handlers)
            for obs in self.observers:
                obs.finish(self, status)
            self.status = status
        if status == "interrupted":  # saved: now stop the caller too
            if self._stop_requested == signal.SIGINT:
                raise KeyboardInterrupt
            raise RunTerminated(self._stop_requested)
        return self

    def check_target(self, strain: float | None = None, time: float | None = None, steps: int | None = None) -> None:
        """Refuse, before any step, a target the clock cannot reach (ValueError naming the
        key): none or more than one of strain/time/steps, a value that is not a finite number
        (steps: a non-negative integer), a target behind the current clock, a strain target in
        a flow whose strain never advances (quiescent, or a constant rate of 0)."""
        given = {k: v for k, v in (("strain", strain), ("time", time), ("steps", steps)) if v is not None}
        if len(given) != 1:
            raise ValueError("give exactly one of run(strain=...), run(time=...) or run(steps=...)"
                             + (f"; got {', '.join(given)}" if given else ""))
        (key, v), = given.items()
        if key == "steps":
            if isinstance(v, bool) or not isinstance(v, (int, np.integer)) or v < 0:
                raise ValueError(f"run.steps={v!r} must be a non-negative integer")
            return
        if isinstance(v, bool) or not isinstance(v, (int, float, np.integer, np.floating)) or not math.isfinite(v):
            raise ValueError(f"run.{key}={v!r} must be a finite number")
        now = self.state.strain if key == "strain" else self.state.time
        if v < now - 1e-12 * max(1.0, abs(now)):
            raise ValueError(f"run.{key}={v:g} is behind the simulation, which is at {key} {now:g}: give a larger target")
        if key == "strain":
            rate = getattr(self.flow.spec, "rate", None)
            still = self.flow.strain_increment(1.0, 1.0) == 0.0 or (
                isinstance(rate, Protocol) and rate.is_constant and rate(0.0, 0.0) == 0.0)
            if still and v > now:
                raise ValueError(f"run.strain={v:g}: the strain never advances in flow '{self.flow.name}' "
                                 "(rate 0): give run.time instead, or a non-zero flow.rate")

    def _install_signal_handlers(self):
        def handler(signum, frame):
            self._stop_requested = signum

        old = {}
        try:
            for sig in (signal.SIGINT, signal.SIGTERM):
                old[sig] = signal.signal(sig, handler)
        except ValueError:  # not in the main thread: no signal handling
            return {}
        return old

    def _restore_signal_handlers(self, old):
        for sig, h in old.items():
            signal.signal(sig, h)

    @property
    def elapsed_wall_time(self) -> float:
        """Wall time of all runs so far, the one in progress included."""
        t0 = getattr(self, "_run_t0", None)
        return self.wall_time + (_time.perf_counter() - t0 if t0 is not None else 0.0)

    @property
    def seconds_per_strain(self) -> float:
        s = self.state.strain
        return self.wall_time / s if s > 0 else math.nan
