"""The Interaction plugin interface.

An interaction is described by an ``@attrs.frozen`` spec (serializable parameters, with
validators) and implemented by an :class:`Interaction` subclass. The simulation calls, per
step and in the order the scene lists them:

``resistance(ctx, diag, blocks, F, T)``
    add one-body blocks to ``diag`` (N,3,3) and pair blocks to ``blocks`` (P,6,6), and the
    velocity-independent part of the same forces (the imposed-flow terms R' : E_inf, the
    affine part of dashpots) to ``F``/``T`` — only if the class declares
    ``one_body_resistance`` / ``pair_resistance``; ``blocks`` is None when no interaction of
    the scene adds pair resistance;
``forces(ctx, F, T)``
    add the velocity-independent forces (N,2) and torques (N,) (springs, active torque,
    R' : E_inf, affine parts of dashpots) — only if ``rhs`` is declared;
``advance(ctx, ctx_new, delta, dt)``
    update internal state (contact histories) after the solve, with the geometry at the
    start (``ctx``) and end (``ctx_new``) of the step;
``pair_forces(ctx, delta)``
    per-pair force on i from j (P,2) for the stress virial (only when stress is asked for);
``log(ctx)``
    a dict of scalars for ``rheology.csv``.

``delta`` is the solved interleaved (3N,) disturbance vector (docs/internals.md). A class
declares what it contributes through the class attributes below; nothing undeclared is
called. ``cutoff(radius)`` is the largest centre-centre distance at which the pair law acts;
the neighbour list uses the largest over all interactions.
"""

from __future__ import annotations

from typing import Any, ClassVar

import attrs
import numpy as np


@attrs.frozen
class NoParameters:
    """An interaction without parameters."""


class Interaction:
    name: ClassVar[str] = ""
    Spec: ClassVar[type] = NoParameters
    #: declarations (what this interaction contributes)
    one_body_resistance: ClassVar[bool] = False
    pair_resistance: ClassVar[bool] = False
    rhs: ClassVar[bool] = False
    pairwise: ClassVar[bool] = False
    stateful: ClassVar[bool] = False

    def __init__(self, spec: Any = None, **params):
        if spec is not None and params:
            raise TypeError("give either a spec or keyword parameters, not both")
        self.spec = spec if spec is not None else self.Spec(**params)
        if not isinstance(self.spec, self.Spec):
            raise TypeError(f"{self.name}: spec must be a {self.Spec.__name__}")
        self.sim = None

    def __repr__(self):
        return f"{type(self).__name__}({self.spec!r})"

    #: method -> (the declarations of which one must be True for the core to call it, the fix)
    _CALLED_IF = {
        "forces": (("rhs",), "set rhs = True, or its forces are never added"),
        "resistance": (("one_body_resistance", "pair_resistance"),
                       "set one_body_resistance or pair_resistance = True, or its blocks are never added"),
        "pair_forces": (("pairwise",), "set pairwise = True, or it is given no pairs"),
        "cutoff": (("pairwise",), "set pairwise = True, or it is given no pairs"),
        "advance": (("stateful",), "set stateful = True, or its state is never advanced"),
        "advance_corrected": (("stateful",), "set stateful = True, or its state is never advanced"),
    }

    @classmethod
    def declaration_errors(cls) -> list[str]:
        """What this class defines but the core would never call, given its declarations (a
        plugin that silently does nothing): checked when it is registered and when a
        Simulation is built with it."""
        out = []
        for meth, (flags, fix) in cls._CALLED_IF.items():
            if getattr(cls, meth) is not getattr(Interaction, meth) and not any(getattr(cls, f) for f in flags):
                out.append(f"{cls.__name__} defines {meth}() but declares {' and '.join(f + ' = False' for f in flags)}: {fix}")
        return out

    # life cycle --------------------------------------------------------------------------
    def attach(self, sim) -> None:
        """Bind to a simulation (allocate arrays for the kernels)."""
        self.sim = sim

    def has_pair_resistance(self) -> bool:
        """Whether, with these parameters, the pair blocks can be non-zero."""
        return self.pair_resistance

    def cutoff(self, radius: np.ndarray) -> float:
        return 0.0

    # per step ----------------------------------------------------------------------------
    def resistance(self, ctx, diag: np.ndarray, blocks: np.ndarray | None, F: np.ndarray, T: np.ndarray) -> None:
        pass

    def forces(self, ctx, F: np.ndarray, T: np.ndarray) -> None:
        pass

    def advance(self, ctx, ctx_new, delta: np.ndarray, dt: float) -> None:
        pass

    def advance_corrected(self, ctx, ctx_p, ctx_new, delta: np.ndarray, delta_p: np.ndarray, dt: float) -> None:
        """The corrector of the "pc" integrator: update the state over the step from ``ctx``
        to ``ctx_new`` given the velocities at the start (``delta`` at ``ctx``) and at the
        predicted configuration (``delta_p`` at ``ctx_p``). Default: :meth:`advance` with the
        mean velocities (second order only if the state's rate does not depend on the
        geometry); override for a second-order update (Heun: the mean of the two rates)."""
        self.advance(ctx, ctx_new, 0.5 * (delta + delta_p), dt)

    def after_solve(self, ctx, delta: np.ndarray) -> None:
        """Called by the step after each of its solves (the predictor's included, not an
        observer's) with the solved disturbance velocities at ``ctx``: for state that the next
        solve's resistance takes from this one (the implicit tangential springs' lagged Coulomb
        set). Default: nothing."""

    def pair_forces(self, ctx, delta: np.ndarray) -> np.ndarray | None:
        return None

    def log(self, ctx) -> dict[str, float]:
        return {}

    #: attributes that are configuration, not state: never snapshot (see :meth:`save_state`)
    _NOT_STATE: ClassVar[frozenset] = frozenset({"sim", "spec"})

    def save_state(self):
        """Snapshot of the internal state of a stateful interaction: the predictor-corrector
        advances the state to its predicted configuration and then restores this snapshot, so
        a step advances it exactly once. The default snapshots everything a plugin may keep: a
        deep copy of its instance attributes (not ``sim``, ``spec``) and of its entries
        ``state.extra["<name>.*"]``. Override both this and :meth:`restore_state` for a cheaper
        snapshot (the contact laws keep references to arrays they never write in place)."""
        import copy

        own = {k: copy.deepcopy(v) for k, v in vars(self).items() if k not in self._NOT_STATE}
        extra = self.sim.state.extra if self.sim is not None else {}
        return own, {k: copy.deepcopy(v) for k, v in extra.items() if k.startswith(self.name + ".")}

    def restore_state(self, saved) -> None:
        """Put back what :meth:`save_state` returned (default: the instance attributes and the
        ``state.extra`` entries of this interaction, replacing what the prediction changed)."""
        own, extra = saved
        for k in [k for k in vars(self) if k not in self._NOT_STATE and k not in own]:
            delattr(self, k)  # made during the prediction
        vars(self).update(own)
        ex = self.sim.state.extra
        for k in [k for k in ex if k.startswith(self.name + ".") and k not in extra]:
            del ex[k]
        ex.update(extra)

    def surface_speed(self, ctx) -> float:
        """The largest speed relative to the flow that this interaction alone drives a
        particle's surface to (a freely spinning rotor: |T| / (8 pi eta0 a^2)); 0 = none. The
        automatic contact stiffness keeps a floor in proportion to it."""
        return 0.0

    def max_relaxation_rate(self, ctx) -> float:
        """The largest relaxation rate (1/time) of this interaction's explicit forces, for the
        step's stability bound (Stepper._relaxation_rate, lambda dt <= STIFF_DT); 0 = no bound."""
        return 0.0

    def gap_regularization(self) -> float | None:
        """The lubrication regularization delta this interaction uses (None: not a lubrication
        law). The study's contact dashpot takes its factors 1/delta and ln(1/delta) from it."""
        return None

    def replaces_lubrication_in_contact(self) -> bool:
        """True if this interaction supplies the whole hydrodynamic resistance of overlapping
        pairs (the study's contact model, ``damping = "relaxation_time"``): lubrication then
        acts only on pairs with a gap, as in LF_DEM."""
        return False

    #: a pair potential: the power its pair forces absorb is the rate of its ``energy(ctx)``
    conservative: ClassVar[bool] = False

    def torque_z(self, ctx) -> float:
        """The body torque T_z (force x a) this interaction applies to every particle (the
        active torque; 0 = none): the stress's antisymmetric part and Omega_0 use the sum."""
        return 0.0

    def stress_sum(self, ctx, delta: np.ndarray) -> np.ndarray | None:
        """This interaction's sum of pair stresslets (2x2) when it has its own stress form;
        None: the stress takes the symmetrized virial of :meth:`pair_forces`."""
        return None

    def bonds(self, sim):
        """Bonds to draw and store in the trajectory, ``(pi, pj, |F_n|, |F_t|)``, or None."""
        return None

    def energy(self, ctx) -> float | None:
        """Energy stored in this interaction at ``ctx`` (springs, a pair potential); None: none."""
        return None

    def power(self, pk) -> dict:
        """This interaction's terms of the power balance (:mod:`activesusp.energy`; ``pk`` a
        :class:`~activesusp.energy.PowerKinematics`): a dict with any of the keys ``P_flow``,
        ``P_flow_virial``, ``P_active``, ``D_drag``, ``D_lubrication``, ``D_dashpot``,
        ``D_slip``, ``dEdt_elastic``, ``E_elastic``, ``P_other_absorbed`` and counts. The
        default, for a pairwise plugin: the flow term ``sum F_ij . L r_ij`` of its
        :meth:`pair_forces` (no torques) and the power they absorb, ``sum F_ij . (U_j - U_i)``,
        as ``dEdt_elastic`` if ``conservative`` (with :meth:`energy`) else as
        ``P_other_absorbed``."""
        if not self.pairwise:
            return {}
        f = self.pair_forces(pk.ctx, pk.delta)
        if f is None:
            return {}
        w = float(np.sum(np.einsum("pa,pa->p", f, pk.ctx.rij @ pk.L.T)))
        absorbed = float(np.sum(np.einsum("pa,pa->p", f, pk.du)))
        out = {"P_flow": w, "P_flow_virial": w, ("dEdt_elastic" if self.conservative else "P_other_absorbed"): absorbed}
        if self.conservative and self.energy(pk.ctx) is not None:
            out["E_elastic"] = float(self.energy(pk.ctx))
        return out

    def fused_kernel(self) -> str | None:
        """Which part of the compiled loop (``activesusp.fastpath``) computes exactly this
        interaction: "drag", "torque", "contact" or "lubrication"; None (default): none, and a scene with
        this interaction takes the generic step. A subclass that changes the physics must not
        inherit the answer (the built-ins answer for their own class only)."""
        return None

    def max_slip_speed(self, ctx, delta: np.ndarray) -> float:
        """Largest relative speed this interaction needs resolved per step (0 = none)."""
        return 0.0
