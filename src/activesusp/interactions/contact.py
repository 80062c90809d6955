"""Contact plugins: ``normal_contact`` (excluded volume) and ``frictional_contact``.

The pair laws (spring-dashpot contact of Cundall & Strack 1979; tangential stretch as in
Luding 2008 and Mari, Seto, Morris & Denn, J. Rheol. 58, 1693 (2014)) are the numba kernels
of :mod:`activesusp._kernels.contact`, whose docstring carries every formula. This module
keeps the per-run state: the stiffnesses (adapted in the automatic mode) and, for friction,
the stretch history keyed by pair (i, j), so it survives neighbour-list rebuilds, periodic
wraps and Lees-Edwards reductions (the stretch is a Cartesian vector and the pair key does
not depend on the image).
"""

from __future__ import annotations

import math

import attrs
import numpy as np

from .._kernels import contact as K
from ..errors import SceneError, SimulationError
from .._validators import non_negative as _nonneg
from .._validators import positive as _pos
from .._validators import positive_or_none as _pos_or_none
from .._kernels.cells import norm2 as _norm2
from .base import Interaction


def _mu(inst, attr, v):
    if not (v >= 0) or math.isnan(v):
        raise ValueError(f"{attr.name}={v} must be >= 0 (inf: no sliding, the study's model; 1: the usual choice)")


#: the default overlap/stretch targets of the automatic stiffness (docs/convergence.md): where pair
#: resistance (lubrication, dashpots) resists the contacts, and where drag alone does
TARGET_RESISTED = 1e-3
TARGET_DRAG = 2e-2

DAMPINGS = ("lubrication", "relaxation_time")
SCALINGS = ("none", "mean_radius")
TANGENTIAL_SPRINGS = ("explicit", "implicit")

MODEL_PARAMETERS = """The contact model's parameters, shared by both contact laws.

    damping : what resists the relative motion of overlapping pairs.
        "lubrication" (default, activesusp's continuous model): the lubrication of the scene,
        held at its contact value, plus the optional dashpots gamma_n, gamma_t.
        "relaxation_time" (the study's model, LF_DEM's contact dashpot): lubrication is
        switched off in contact and replaced by a Jeffrey-Onishi dashpot whose normal factor is
        4 k_n t_n (t_n = relaxation_time; 1/delta if t_n = 0) and whose tangential factor is
        ln(1/delta) (6 k_t t_t if relaxation_time_tan > 0), with the imposed-flow term at the
        actual separation and torques a_i n x F, a_j n x F (docs/contact_models.md).
    relaxation_time : t_n of damping = "relaxation_time" (LF_DEM's default 1e-3; units
        1/|gammadot|); 0 means the squeeze value 1/delta of the scene's lubrication.
    relaxation_time_tan : t_t of damping = "relaxation_time"; 0 (default) means the
        lubrication's tangential value ln(1/delta) (none without lubrication).
    stiffness_scaling : "none" (F_n = k_n h n, F_t = k_t xi) or "mean_radius" (LF_DEM:
        F_n = k_n abar h n, F_t = k_t abar xi, abar = (a_i + a_j)/2; identical for unit radii).
"""


def _check_model(spec):
    if spec.damping == "relaxation_time":
        extra = [f for f in ("gamma_n", "gamma_t") if getattr(spec, f, 0.0) > 0]
        if extra:
            raise ValueError(
                f"{extra[0]}={getattr(spec, extra[0])}: the extra dashpot belongs to damping='lubrication'; with "
                "damping='relaxation_time' the contact dashpot is set by relaxation_time (and relaxation_time_tan): "
                f"remove {extra[0]} or use damping='lubrication'")


@attrs.frozen
class NormalContactSpec:
    """Normal contact.

    kn : normal stiffness (units 6 pi eta0 a |gammadot|, force per length); the initial value
        in the automatic mode.
    gamma_n : normal dashpot (units 6 pi eta0 a); implicit (enters the resistance matrix).
    stiffness : "fixed" or "auto" (adapt kn so the largest overlap stays under target_overlap).
    target_overlap : the overlap bound of the automatic mode, relative to the smaller radius;
        None (default): TARGET_RESISTED (0.1%) where pair resistance (lubrication, dashpots)
        resists the contacts, TARGET_DRAG (2%) where drag alone does (docs/convergence.md).
    damping, relaxation_time, relaxation_time_tan, stiffness_scaling : the contact model
        (:data:`MODEL_PARAMETERS`).
    """

    kn: float = attrs.field(default=2000.0, validator=_pos)
    gamma_n: float = attrs.field(default=0.0, validator=_nonneg)
    stiffness: str = attrs.field(default="auto", validator=attrs.validators.in_(("fixed", "auto")))
    target_overlap: float | None = attrs.field(default=None, validator=_pos_or_none)
    damping: str = attrs.field(default="lubrication", validator=attrs.validators.in_(DAMPINGS))
    relaxation_time: float = attrs.field(default=1e-3, validator=_nonneg)
    relaxation_time_tan: float = attrs.field(default=0.0, validator=_nonneg)
    stiffness_scaling: str = attrs.field(default="none", validator=attrs.validators.in_(SCALINGS))

    def __attrs_post_init__(self):
        _check_model(self)


@attrs.frozen
class FrictionalContactSpec(NormalContactSpec):
    """Frictional contact: normal contact (every field of :class:`NormalContactSpec`) plus the
    tangential spring.

    kt : tangential stiffness (default 0: kt = kn / 2, the ratio used by Mari et al. 2014).
    gamma_t : tangential dashpot (implicit).
    mu : Coulomb friction coefficient (inf = never slides, the study's model).
    target_stretch : the stretch bound of the automatic mode (relative to the smaller radius);
        None (default): as target_overlap.
    tangential_springs : how the step integrates the tangential springs. "explicit" (default):
        the spring force k_t xi of the stretch at each solve (resolved only with a step far
        shorter than the default's, benchmarks/work_precision/resolved_friction.md). "implicit":
        backward Euler, k_t (xi + dt u_t t), in the solve (a dashpot k_t dt on the sticking
        contacts' slip; the sliding contacts at the Coulomb force, the set lagged by one solve:
        :class:`FrictionalContact`); needs pair resistance in the scene (lubrication or the
        study's dashpot), and the slip bound no longer bounds the step.
    """

    kt: float = attrs.field(default=0.0, validator=_nonneg)
    gamma_t: float = attrs.field(default=0.0, validator=_nonneg)
    mu: float = attrs.field(default=math.inf, validator=_mu)
    target_stretch: float | None = attrs.field(default=None, validator=_pos_or_none)
    tangential_springs: str = attrs.field(default="explicit",
                                          validator=attrs.validators.in_(TANGENTIAL_SPRINGS))


class NormalContact(Interaction):
    r"""Excluded volume: for overlapping pairs (h = r - a_i - a_j < 0) the force on i is

        F_C,ij = k_n h n_ij + gamma_n n n . (U_j - U_i)

    (MODEL.md section 4). The spring is a right-hand-side force; the dashpot is implicit (a
    pair resistance block), so large gamma_n does not force a small step, and with
    gamma_n = 0 and no other pair resistance the solve stays diagonal.

    Automatic stiffness (``stiffness = "auto"``): per 2e-3 of time (``ADAPT_DT``; a step of
    dt applies the factor to the power dt/ADAPT_DT, so the adaptation does not depend on the
    step) k_n is multiplied by ``min(max_overlap / (0.5 target), 1.05)`` when the largest
    overlap exceeds half the target, and by 0.9995 when it is under a quarter of it, so the largest overlap is held
    near half the target (by default 0.1% of a where lubrication or dashpots resist the contacts,
    2% where drag alone does; :attr:`target_overlap`) with room for fluctuations above it. It never falls below
    ``kn_floor``, half of ``(v_rotor + ||L|| a_max) / target`` with ``v_rotor`` the surface speed of a
    free rotor (``ActiveTorque.surface_speed``): in a dilute suspension the overlaps
    stay small between rare collisions and k_n would otherwise decay until a collision of fast
    rotors overshoots (the 20-strain stability envelope found k_n = 309 and an overlap of 0.1 a
    at phi = 0.3, T~_A = 140). The run stops with a diagnostic if an overlap exceeds the
    simulation's hard bound ``max_overlap``.

    Example
    -------
    >>> NormalContact(kn=500.0, gamma_n=1.0, stiffness="fixed").spec.kn
    500.0
    """

    name = "normal_contact"
    Spec = NormalContactSpec
    pair_resistance = True
    rhs = True
    pairwise = True
    stateful = True
    frictional = False

    def has_pair_resistance(self):
        if self.spec.damping == "relaxation_time":
            return any(c > 0 for c in self.dashpot_factors())
        return self.spec.gamma_n > 0 or getattr(self.spec, "gamma_t", 0.0) > 0

    @property
    def target_overlap(self) -> float:
        """The overlap target of the automatic stiffness: the spec's, or by default
        :data:`TARGET_RESISTED` where the scene resists contacts with pair resistance and
        :data:`TARGET_DRAG` where drag alone does (docs/convergence.md: with lubrication the
        rheology and Z converge in k_n only near 0.1%, and stiff springs cost little there; with
        drag alone the explicit spring bound makes the cost grow like k_n)."""
        v = self.spec.target_overlap
        return v if v is not None else (TARGET_RESISTED if self.sim.uses_pair_resistance else TARGET_DRAG)

    @property
    def target_stretch(self) -> float:
        """The stretch target of the automatic stiffness (as :attr:`target_overlap`)."""
        v = getattr(self.spec, "target_stretch", None)
        return v if v is not None else (TARGET_RESISTED if self.sim.uses_pair_resistance else TARGET_DRAG)

    @property
    def scaled(self) -> bool:
        """Whether the springs are scaled by the pair's mean radius (stiffness_scaling)."""
        return self.spec.stiffness_scaling == "mean_radius"

    def replaces_lubrication_in_contact(self):
        return self.spec.damping == "relaxation_time"

    def dashpot_factors(self) -> tuple[float, float]:
        """``(c_n, c_t)`` of the study's contact dashpot (damping = "relaxation_time"; LF_DEM
        ContactDashpot.cpp:65-105, with the unscaled k_n, k_t): ``c_n = 4 k_n t_n`` for
        ``t_n > 0``, else ``1/delta``; ``c_t = 6 k_t t_t`` for ``t_t > 0``, else ``ln(1/delta)``,
        with delta the scene's lubrication regularization (without lubrication: 0)."""
        sp = self.spec
        delta = self._lub_delta
        cn = 4.0 * self.kn * sp.relaxation_time if sp.relaxation_time > 0 else (
            1.0 / delta if delta is not None else 0.0)
        ct = 6.0 * self.kt * sp.relaxation_time_tan if sp.relaxation_time_tan > 0 else (
            math.log(1.0 / delta) if delta is not None else 0.0)
        return cn, ct

    def cutoff(self, radius):
        return 2.0 * float(radius.max())

    def attach(self, sim):
        super().attach(sim)
        deltas = [d for i in sim.interactions if i is not self and (d := i.gap_regularization()) is not None]
        self._lub_delta = deltas[0] if deltas else None
        ex = sim.state.extra
        key = f"{self.name}.k"
        if key not in ex:
            kt = getattr(self.spec, "kt", 0.0) if self.frictional else 0.0
            if self.frictional and kt == 0.0:
                kt = 0.5 * self.spec.kn
            ex[key] = np.array([self.spec.kn, kt])

    # stiffness and history ---------------------------------------------------------------
    @property
    def kn(self) -> float:
        return float(self.sim.state.extra[f"{self.name}.k"][0])

    @property
    def kt(self) -> float:
        return float(self.sim.state.extra[f"{self.name}.k"][1])

    def stretch(self, ctx) -> np.ndarray:
        """The stretch of every pair of ``ctx`` (P, 2) (zero without friction)."""
        return np.zeros((ctx.pi.shape[0], 2))

    def _gammas(self):
        return self.spec.gamma_n, getattr(self.spec, "gamma_t", 0.0)

    # per step ------------------------------------------------------------------------------
    def resistance(self, ctx, diag, blocks, F, T):
        if blocks is None or not self.has_pair_resistance():
            return
        if self.spec.damping == "relaxation_time":
            cn, ct = self.dashpot_factors()
            K.jo_dashpot_blocks(ctx.pi, ctx.pj, ctx.rij, ctx.dist, ctx.radius, cn, ct, ctx.L, blocks, F, T)
            return
        gn, gt = self._gammas()
        K.contact_dashpot_blocks(ctx.pi, ctx.pj, ctx.rij, ctx.dist, ctx.radius, gn, gt, ctx.L, blocks, F, T)

    def forces(self, ctx, F, T):
        P = ctx.pi.shape[0]
        fn, ft = np.zeros(P), np.zeros((P, 2))
        K.contact_springs(ctx.pi, ctx.pj, ctx.rij, ctx.dist, ctx.radius, self.stretch(ctx), self.kn, self.kt,
                          F, T, fn, ft, self.scaled)

    def advance(self, ctx, ctx_new, delta, dt):
        self._accept(ctx, ctx_new, self._advance_history(ctx, ctx_new, delta, dt), dt)

    def advance_corrected(self, ctx, ctx_p, ctx_new, delta, delta_p, dt):
        self._accept(ctx, ctx_new, self._corrected_history(ctx, ctx_p, ctx_new, delta, delta_p, dt), dt)

    def _corrected_history(self, ctx, ctx_p, ctx_new, delta, delta_p, dt):
        return np.zeros((ctx_new.pi.shape[0], 2))

    def _accept(self, ctx, ctx_new, new_hist, dt):
        """Check the overlaps of the new geometry, store the history (and the step ``dt`` that
        made it), adapt the stiffness."""
        max_ov, max_xi, _ = K.contact_stats(ctx_new.pi, ctx_new.pj, ctx_new.dist, ctx_new.radius, new_hist)
        hard = self.sim.max_overlap
        if max_ov > hard:
            h = ctx_new.dist - ctx_new.radius[ctx_new.pi] - ctx_new.radius[ctx_new.pj]
            p = int(np.argmin(h / np.minimum(ctx_new.radius[ctx_new.pi], ctx_new.radius[ctx_new.pj])))
            raise SimulationError(
                f"step {ctx.step} (strain {ctx.strain:.6g}): overlap {max_ov:.3g} a between particles "
                f"{int(ctx_new.pi[p])} and {int(ctx_new.pj[p])} exceeds the hard bound run.max_overlap={hard:g}; "
                + (f"the automatic stiffness (k_n={self.kn:.4g} now) could not follow a collision this fast: lower "
                   f"interactions.{self.name}.target_overlap or run.max_displacement, or raise the hard bound"
                   if self.spec.stiffness == "auto" else
                   f"k_n={self.kn:.4g} is too soft for the forces or the step too long: use "
                   f"interactions.{self.name}.stiffness='auto', raise kn, or lower run.max_displacement"),
                step=ctx.step, particles=(ctx_new.pi[p], ctx_new.pj[p]), kind="overlap",
            )
        self.commit_history(ctx, new_hist, dt)  # only once the step is accepted
        if self.spec.stiffness == "auto":
            k = self.sim.state.extra[f"{self.name}.k"]
            k[0], k[1] = _ADAPTED(float(k[0]), float(k[1]), ctx.time, ctx_new.time, float(max_ov), float(max_xi),
                                  self.target_overlap, self.target_stretch if self.frictional else 1.0,
                                  self.kn_floor(ctx), self.frictional)

    def kn_floor(self, ctx) -> float:
        """The automatic mode never lets k_n fall below this when drag alone resists the
        contacts (no pair resistance in the scene; :func:`activesusp._kernels.contact.kn_floor`):
        the contact-point speed scale is the fastest surface speed the other interactions
        drive (a free rotor, ``surface_speed``) plus the affine speed ``||L|| a_max``. With
        lubrication the films slow every approach and there is no floor."""
        if self.sim.uses_pair_resistance:
            return 0.0
        v = max([i.surface_speed(ctx) for i in self.sim.interactions if i is not self], default=0.0)
        return K.kn_floor(v, _norm2(ctx.L) * float(ctx.radius.max()), self.target_overlap)

    def max_relaxation_rate(self, ctx) -> float:
        """Where drag alone resists the contacts (no pair resistance in the scene), the
        springs relax at ``k_n (1/a_i + 1/a_j)`` (normal) and ``k_t (1/a_i + 1/a_j + 3/4
        (1/a_i + 1/a_j))`` (tangential: translation and rotation of the contact points, drag
        a and 4/3 a^3): at most :func:`activesusp._kernels.contact.spring_rate`. An explicit
        step beyond ~2 / rate makes the stretch oscillate and grow, and the automatic k_t
        chases it (seen at T~_A = 140, phi = 0.3). With pair resistance (lubrication,
        dashpots) the bound is the normal springs' against the pair's normal resistance
        (:meth:`dashpot_rate`): the study's dashpot with ``relaxation_time`` t_n > 0, which by
        design lets an overlap relax in ~t_n, or the squeeze resistance at contact, 1/delta
        (t_n = 1/(4 k_n delta): k_n / (1/(4 delta) + 1/2) for unit spheres, 435 at k_n = 1.09e5,
        as measured in benchmarks/work_precision/rate_probe.txt). At the default step that bound
        is far from binding (lambda dt <= 0.6); it binds where the automatic k_n has grown at a
        long step (the implicit tangential springs at phi 0.7 and 1e-2, whose k_n otherwise runs
        away: implicit_springs.md). A sticking contact's tangential spring does
        not: the resistance to slip is only logarithmic, and its relaxation rate is ~0.6 k_t
        (4e4-7e4 at the automatic stiffness, lambda dt 19-38 at the default step;
        benchmarks/work_precision/resolved_friction.md). A bound on it would take 10-50x the
        steps; the slip bound instead holds the stretch's chatter to ``max_displacement`` per
        step, which keeps phi <= 0.5 converged but not phi 0.7 (that note)."""
        if self.spec.damping == "relaxation_time" and self.spec.relaxation_time > 0:
            return self.dashpot_rate(ctx.radius)
        if self.sim.uses_pair_resistance:
            if self._lub_delta is not None and self._lub_delta > 0:
                # the normal springs against the squeeze resistance at contact, c_n = 1/delta (the
                # lubrication held at its contact value, or the study's dashpot with t_n = 0): the
                # dashpot's rate with t_n = 1/(4 k_n delta)
                return self.dashpot_rate(ctx.radius, 1.0 / (4.0 * self.kn * self._lub_delta))
            return 0.0
        s = float(ctx.radius.max()) if self.scaled else 1.0  # the largest abar
        return K.spring_rate(s * self.kn, s * self.kt if self.frictional else 0.0, float(ctx.radius.min()))

    def dashpot_rate(self, radius, t_n=None) -> float:
        """The relaxation rate of an overlap under the study's normal dashpot: the pair's
        normal spring ``k`` (``k_n``, or ``k_n abar`` when scaled) against the dashpot
        ``X^A_11 = 4 k_n t_n 2 a^2 b^2 / s^3`` in parallel with the two drags in series
        (``a b / s``), ``k / (X^A_11 + a b / s)`` (< ~1/t_n; = k_n / (k_n t_n + 1/2) for unit
        spheres), the largest over the smallest and largest radii."""
        return float(K.dashpot_rate(self.kn, self.spec.relaxation_time if t_n is None else t_n, float(radius.min()),
                                    float(radius.max()), self.scaled))

    def _advance_history(self, ctx, ctx_new, delta, dt):
        return np.zeros((ctx_new.pi.shape[0], 2))

    def commit_history(self, ctx, new, dt):
        """Store ``new`` (P, 2) as the stretch history of the pairs of ``ctx`` after a step of
        ``dt`` (an accepted step; the generic step and the compiled loop both commit through
        here). Nothing without friction."""

    def after_solve(self, ctx, delta):
        """Nothing (the implicit tangential springs' lagged Coulomb set: FrictionalContact)."""

    def save_state(self):
        # the history arrays are replaced on every update, never written in place, so the
        # references are the snapshot; the stiffness array is adapted in place: copied
        return {k: (v.copy() if k == f"{self.name}.k" else v)
                for k, v in self.sim.state.extra.items() if k.startswith(self.name + ".")}

    def restore_state(self, saved):
        self.sim.state.extra.update(saved)

    def max_slip_speed(self, ctx, delta):
        return 0.0

    # outputs -------------------------------------------------------------------------------
    def pair_forces(self, ctx, delta):
        return self.pair_forces_and_torques(ctx, delta)[0]

    def pair_forces_and_torques(self, ctx, delta):
        """Per pair the contact force on i from j (P, 2) and the torques (T_i, T_j) (P, 2):
        springs plus dashpots (the study's contact dashpot with damping = "relaxation_time")."""
        study = self.spec.damping == "relaxation_time"
        gn, gt = (0.0, 0.0) if study else self._gammas()
        f, t = K.contact_pair_forces(ctx.pi, ctx.pj, ctx.rij, ctx.dist, ctx.radius, self.stretch(ctx),
                                     self.kn, self.kt, gn, gt, ctx.L, delta, self.scaled)
        if study:
            cn, ct = self.dashpot_factors()
            fd, td = K.jo_dashpot_pair_forces(ctx.pi, ctx.pj, ctx.rij, ctx.dist, ctx.radius, cn, ct, ctx.L, delta)
            f, t = f + fd, t + td
        return f, t

    def energy(self, ctx) -> float:
        return float(K.contact_energy(ctx.pi, ctx.pj, ctx.dist, ctx.radius, self.stretch(ctx), self.kn, self.kt,
                                      self.scaled))

    def dissipation(self, ctx, delta) -> float:
        """Power dissipated by the contact dashpots. For damping = "relaxation_time" it is minus
        the lab-frame power of the dashpot's forces and torques, ``sum_p F_ij . (U_j - U_i) -
        T_i Omega_i - T_j Omega_j`` (the model's affine term is not ``-R . V_inf`` for unequal
        radii, so the quadratic form alone would not close the power balance)."""
        if self.spec.damping == "relaxation_time":
            cn, ct = self.dashpot_factors()
            f, t = K.jo_dashpot_pair_forces(ctx.pi, ctx.pj, ctx.rij, ctx.dist, ctx.radius, cn, ct, ctx.L, delta)
            d = delta.reshape(-1, 3)
            du = d[ctx.pj, :2] - d[ctx.pi, :2] + ctx.rij @ ctx.L.T
            om = ctx.omega_inf
            return float(np.sum(f * du) - np.sum(t[:, 0] * (d[ctx.pi, 2] + om) + t[:, 1] * (d[ctx.pj, 2] + om)))
        gn, gt = self._gammas()
        return float(K.dissipation(ctx.pi, ctx.pj, ctx.rij, ctx.dist, ctx.radius, gn, gt, ctx.L, delta))

    def fused_kernel(self):
        return "contact" if type(self) in (NormalContact, FrictionalContact) else None

    def power(self, pk):
        """The contact terms of the power balance (energy.py): the flow term of the springs and
        dashpots, ``D_dashpot``, the elastic rate and Coulomb slip (:meth:`elastic_rates`), the
        stored energy and the overlap couple of the study's stress."""
        ctx = pk.ctx
        f, tq = self.pair_forces_and_torques(ctx, pk.delta)
        w = float(np.sum(pk.flow_terms(ctx.rij, f, tq)))
        a = ctx.radius
        h = ctx.dist - a[ctx.pi] - a[ctx.pj]
        dedt, dslip, ns, ncap, nc = self.elastic_rates(pk)
        return {"P_flow": w, "P_flow_virial": w, "D_dashpot": self.dissipation(ctx, pk.delta),
                "overlap_couple": float(np.sum(np.where(h < 0.0, h, 0.0) * np.einsum("pa,pa->p", pk.t, f))),
                "dEdt_elastic": dedt, "D_slip": dslip, "n_sliding": ns, "n_at_cap": ncap, "n_contacts": nc,
                "E_elastic": self.energy(ctx)}

    def elastic_rates(self, pk):
        """(dE_el/dt, D_slip, n_sliding, n_at_cap, n_contacts) at the instant ``pk``.

        Normal spring: d(k_n h^2/2)/dt = k_n h u_n (dh/dt = u_n exactly).
        Tangential spring: the power it absorbs is k_t xi . U_rel with U_rel the relative velocity
        of the contact points (= u_t t + u_n n; xi is kept perpendicular to n, so this is
        k_t xi_t u_t up to round-off). Sticking: d xi/dt = u_t t + xi_t dt/dt, hence
        dE_t/dt = k_t xi_t u_t. At the cap |xi| = mu k_n |h| / k_t, if the sticking rate of |xi|,
        v_stick = sign(xi_t) u_t, exceeds the rate of the cap, v_cap = -mu k_n u_n / k_t, the
        contact slides: dE_t/dt = k_t |xi| v_cap and D_slip = k_t |xi| (v_stick - v_cap) > 0.
        With stiffness_scaling the constants are the pair's k abar.
        """
        ctx, n, t, du = pk.ctx, pk.n, pk.t, pk.du
        a = ctx.radius
        ai, aj = a[ctx.pi], a[ctx.pj]
        h = ctx.dist - ai - aj
        c = h < 0.0
        kn, kt = self.kn, self.kt
        if self.scaled:
            kn, kt = kn * 0.5 * (ai + aj), kt * 0.5 * (ai + aj)
        un = np.einsum("pa,pa->p", n, du)
        ut = np.einsum("pa,pa->p", t, du) - ai * pk.om_i - aj * pk.om_j
        dedt = float(np.sum((kn * h * un)[c]))
        n_c = int(np.count_nonzero(c))
        if not self.frictional or self.kt == 0.0:
            return dedt, 0.0, 0, 0, n_c
        xi = self.stretch(ctx)
        xin = np.einsum("pa,pa->p", xi, n)
        xit = np.einsum("pa,pa->p", xi, t)
        p_t = kt * (xin * un + xit * ut)  # power absorbed by the tangential spring
        slip = np.zeros_like(p_t)
        mu = float(self.spec.mu)
        n_cap = n_slide = 0
        if math.isfinite(mu):
            mag = np.hypot(xi[:, 0], xi[:, 1])
            cap = mu * kn * (-h)
            at_cap = c & (mag > 0.0) & (kt * mag >= cap * (1.0 - CAP_RTOL))
            sgn = np.where(xit >= 0.0, 1.0, -1.0)
            v_stick = sgn * ut
            v_cap = -mu * kn * un / kt
            sliding = at_cap & (v_stick > v_cap)
            slip[sliding] = (kt * np.abs(xit) * (v_stick - v_cap))[sliding]
            n_cap, n_slide = int(np.count_nonzero(at_cap)), int(np.count_nonzero(sliding))
        d_slip = float(np.sum(slip[c]))
        dedt += float(np.sum(p_t[c])) - d_slip
        return dedt, d_slip, n_slide, n_cap, n_c

    def stats(self, ctx):
        max_ov, max_xi, nc = K.contact_stats(ctx.pi, ctx.pj, ctx.dist, ctx.radius, self.stretch(ctx))
        return max_ov, max_xi, nc

    def log(self, ctx):
        max_ov, max_xi, nc = self.stats(ctx)
        out = {"max_overlap": max_ov, "Z": 2.0 * nc / ctx.n, "kn": self.kn}
        if self.frictional:
            out.update({"max_stretch": max_xi, "kt": self.kt})
        return out

    def bonds(self, sim):
        """Current contacts: (pi, pj, |F_n|, |F_t|) of the springs, for the trajectory."""
        ctx = sim.context(refresh_pairs=False)
        P = ctx.pi.shape[0]
        fn, ft = np.zeros(P), np.zeros((P, 2))
        K.contact_springs(ctx.pi, ctx.pj, ctx.rij, ctx.dist, ctx.radius, self.stretch(ctx), self.kn, self.kt,
                          np.zeros((ctx.n, 2)), np.zeros(ctx.n), fn, ft, self.scaled)
        h = ctx.dist - ctx.radius[ctx.pi] - ctx.radius[ctx.pj]
        m = h < 0
        return ctx.pi[m], ctx.pj[m], -fn[m], np.hypot(ft[m, 0], ft[m, 1])


ADAPT_DT = K.ADAPT_DT  # the time over which one adaptation factor applies (1/|rate| units)
#: a contact is at the Coulomb cap when k_t |xi| >= mu k_n |h| (1 - CAP_RTOL); the stored
#: stretch is rescaled exactly onto the cap (``advance_stretch``), so this only absorbs
#: round-off in |xi|
CAP_RTOL = 1e-9


#: the stiffness rule's Python body (the same source as the fused loop's, no dispatch per call)
_ADAPTED = getattr(K.adapted_stiffness, "py_func", K.adapted_stiffness)


class FrictionalContact(NormalContact):
    r"""Frictional contact: normal contact plus the tangential spring ``F_t = k_t xi``
    (+ optional dashpot gamma_t) with the torques ``T_i = a_i n x F_t``, ``T_j = a_j n x F_t``.

    The stretch xi starts at 0 when a contact forms and integrates the relative tangential
    velocity of the contact points, ``U^(t) = (I - n n)[U_j - U_i - (a_i Omega_i + a_j Omega_j) x n]``
    (the Lees-Edwards velocity offset enters through U_j - U_i = Delta_j - Delta_i + L r),
    is rotated with the pair to stay perpendicular to n, is reset when the pair separates,
    and with a finite ``mu`` slides at ``|F_t| = mu |F_n|`` (MODEL.md section 4). In the
    automatic mode k_t is adapted like k_n, to the stretch target.

    Example
    -------
    >>> FrictionalContact(mu=1.0).spec.mu
    1.0
    """

    name = "frictional_contact"
    Spec = FrictionalContactSpec
    frictional = True

    def attach(self, sim):
        super().attach(sim)
        if self.implicit and not any(i.has_pair_resistance() for i in sim.interactions):
            raise SceneError(
                f"interactions.{self.name}.tangential_springs='implicit' needs pair resistance in the scene (the "
                "implicit springs are a dashpot k_t dt in the pair blocks): add [interactions.lubrication] or "
                "damping='relaxation_time', or use tangential_springs='explicit' (a contact-only scene's springs "
                "are resolved by the spring bound)")

    # The history is stored aligned with the neighbour pairs: ``keys`` (P,) = pi * N + pj of
    # the pair list it belongs to and ``stretch`` (P, 2) (zero for pairs not in contact). While
    # the pair list is unchanged no lookup is needed; after a rebuild it is gathered by key.
    def _history(self):
        ex = self.sim.state.extra
        kk, ks = f"{self.name}.keys", f"{self.name}.stretch"
        if kk not in ex:
            ex[kk] = np.zeros(0, dtype=np.int64)
            ex[ks] = np.zeros((0, 2))
        return ex[kk], ex[ks]

    def stretch(self, ctx):
        keys, hist = self._history()
        cached = getattr(self, "_aligned", None)
        if cached is not None and cached[0] is ctx.pi and cached[1] is keys:
            return hist
        q = ctx.pi.astype(np.int64) * ctx.n + ctx.pj
        if not (keys.shape == q.shape and np.array_equal(keys, q)):
            order = np.argsort(keys, kind="stable")
            out = np.empty((q.shape[0], 2))
            K.align_stretch(keys[order], hist[order], ctx.pi, ctx.pj, ctx.n, out)
            ex = self.sim.state.extra
            fl = ex.get(f"{self.name}.sliding")
            if fl is not None and fl.shape[0] == keys.shape[0]:  # the lagged set goes with its pairs
                ks = keys[order]
                at = np.minimum(np.searchsorted(ks, q), max(ks.shape[0] - 1, 0))
                hit = ks[at] == q if ks.shape[0] else np.zeros(q.shape[0], dtype=bool)
                new_fl = np.zeros(q.shape[0], dtype=np.int8)
                new_fl[hit] = fl[order][at[hit]]
                ex[f"{self.name}.sliding"] = new_fl
            ex[f"{self.name}.keys"], ex[f"{self.name}.stretch"] = keys, hist = q, out
        self._aligned = (ctx.pi, keys)
        return hist

    def _advance_history(self, ctx, ctx_new, delta, dt):
        xi = self.stretch(ctx)
        new = np.empty_like(xi)
        K.advance_stretch(ctx.pi, ctx.pj, ctx.rij, ctx.dist, ctx_new.rij, ctx_new.dist, ctx.radius, xi, delta,
                          ctx.L, dt, self.kn, self.kt, self.spec.mu, new)
        return new

    def commit_history(self, ctx, new, dt):
        ex = self.sim.state.extra
        ex[f"{self.name}.stretch"] = new
        self._aligned = (ctx.pi, ex[f"{self.name}.keys"])
        if self.implicit:
            ex[f"{self.name}.dt"] = np.array([float(dt)])

    # implicit tangential springs (tangential_springs = "implicit"; _kernels/contact.py) ---------
    @property
    def implicit(self) -> bool:
        """Whether the tangential springs are integrated implicitly (the spec's tangential_springs)."""
        return self.spec.tangential_springs == "implicit"

    def implicit_dt(self) -> float:
        """The dashpot's step ``dt`` of the implicit springs (k_t dt): the step that made the
        state solved (the last accepted one; in the predictor's solve, the step predicted), a
        stand-in for the step about to be taken (0 before the first step: explicit then)."""
        v = self.sim.state.extra.get(f"{self.name}.dt")
        return float(v[0]) if v is not None else 0.0

    def sliding(self, ctx) -> np.ndarray:
        """The lagged Coulomb set of the pairs of ``ctx`` (P,) int8, 1 = sliding in this solve
        (:func:`activesusp._kernels.contact.update_sliding`), aligned with the stretch history.
        Where no set is stored (a new run, a checkpoint of the explicit springs) the contacts at
        the Coulomb bound slide (``k_t |xi| >= STICK_FRACTION mu k_n |h|``)."""
        xi = self.stretch(ctx)
        ex = self.sim.state.extra
        key = f"{self.name}.sliding"
        fl = ex.get(key)
        if fl is None or fl.shape[0] != xi.shape[0]:
            h = ctx.dist - ctx.radius[ctx.pi] - ctx.radius[ctx.pj]
            mu = float(self.spec.mu)
            fl = ((h < 0.0) & (self.kt * np.hypot(xi[:, 0], xi[:, 1]) >= K.STICK_FRACTION * mu * self.kn * (-h))
                  if math.isfinite(mu) else np.zeros(xi.shape[0], dtype=bool)).astype(np.int8)
            ex[key] = fl
        return fl

    def resistance(self, ctx, diag, blocks, F, T):
        super().resistance(ctx, diag, blocks, F, T)
        if self.implicit and blocks is not None:
            K.implicit_tangential_blocks(ctx.pi, ctx.pj, ctx.rij, ctx.dist, ctx.radius, self.stretch(ctx),
                                         self.sliding(ctx), self.kn, self.kt, float(self.spec.mu), self.implicit_dt(),
                                         self.scaled, ctx.L, blocks, F, T)

    def after_solve(self, ctx, delta):
        """The implicit springs' lagged Coulomb set for the next solve, from this solve's slips
        (:func:`activesusp._kernels.contact.update_sliding`; in place). Called by the step after
        each of its solves, the predictor's included; not by observers' solves."""
        if self.implicit:
            K.update_sliding(ctx.pi, ctx.pj, ctx.rij, ctx.dist, ctx.radius, self.stretch(ctx), self.sliding(ctx),
                             delta, ctx.L, self.implicit_dt(), self.kn, self.kt, float(self.spec.mu))

    def save_state(self):
        # the lagged set is the last solve's, the predictor's included: not restored after it
        saved = super().save_state()
        saved.pop(f"{self.name}.sliding", None)
        return saved

    def pair_forces_and_torques(self, ctx, delta):
        f, t = super().pair_forces_and_torques(ctx, delta)
        if self.implicit:
            fi, ti = self._implicit_pair_forces(ctx, delta)
            f, t = f + fi, t + ti
        return f, t

    def _implicit_pair_forces(self, ctx, delta):
        return K.implicit_tangential_pair_forces(ctx.pi, ctx.pj, ctx.rij, ctx.dist, ctx.radius, self.stretch(ctx),
                                                 self.sliding(ctx), self.kn, self.kt, float(self.spec.mu),
                                                 self.implicit_dt(), self.scaled, ctx.L, delta)

    def dissipation(self, ctx, delta) -> float:
        """The contact dashpots' dissipation (NormalContact) plus, with the implicit springs, the
        power the implicit terms take from the particles, ``sum_p g u_t`` (the force g t on i,
        the lab-frame slip u_t): the step's stand-in for the elastic power of the spring's
        increment over the step and for the Coulomb slip."""
        d = super().dissipation(ctx, delta)
        if not self.implicit:
            return d
        f, t = self._implicit_pair_forces(ctx, delta)
        dd = delta.reshape(-1, 3)
        du = dd[ctx.pj, :2] - dd[ctx.pi, :2] + ctx.rij @ ctx.L.T
        om = ctx.omega_inf
        return d + float(np.sum(f * du) - np.sum(t[:, 0] * (dd[ctx.pi, 2] + om) + t[:, 1] * (dd[ctx.pj, 2] + om)))

    def _corrected_history(self, ctx, ctx_p, ctx_new, delta, delta_p, dt):
        """Heun for the stretch (:func:`activesusp._kernels.contact.heun_stretch`), from the
        predictor's stretch (the Euler step to ``ctx_p``)."""
        xi0 = self.stretch(ctx)
        kn, kt, mu = self.kn, self.kt, self.spec.mu
        xi_p = np.empty_like(xi0)  # the predictor's stretch, s_p t_p
        K.advance_stretch(ctx.pi, ctx.pj, ctx.rij, ctx.dist, ctx_p.rij, ctx_p.dist, ctx.radius, xi0, delta, ctx.L,
                          dt, kn, kt, mu, xi_p)
        return K.heun_stretch(ctx.pi, ctx.pj, ctx.rij, ctx.dist, ctx_p.rij, ctx_p.dist, ctx_new.rij, ctx_new.dist,
                              ctx.radius, xi0, xi_p, delta, delta_p, ctx.L, ctx_p.L, dt, kn, kt, mu)

    def max_slip_speed(self, ctx, delta):
        """Largest tangential slip speed of a contact (bounds the stretch increment per step;
        0 with the implicit springs, which do not chatter: the slip bound is theirs)."""
        if self.implicit:
            return 0.0
        return float(K.max_slip_speed(ctx.pi, ctx.pj, ctx.rij, ctx.dist, ctx.radius, delta, ctx.L))
