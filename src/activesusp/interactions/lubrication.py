"""The ``lubrication`` plugin: pairwise near-field hydrodynamics.

The pair law is the numba kernel module :mod:`activesusp._kernels.lubrication`, whose
docstring carries every formula and its source (leading singular terms of Jeffrey & Onishi
1984 / Jeffrey 1992, regularized, restricted exactly to (U_x, U_y, Omega_z)).
"""

from __future__ import annotations

import math

import attrs
import numpy as np

from .._kernels import lubrication as K
from .base import Interaction


def _delta(inst, attr, v):
    if not (0.0 < v < 1.0):
        raise ValueError(f"{attr.name}={v} must be in (0, 1) (the gap regularization; 1e-3 is usual)")


def _ximax(inst, attr, v):
    if not (0.0 < v <= 2.0 and math.isfinite(v)):
        raise ValueError(f"{attr.name}={v} must be in (0, 2] (reduced gap of the cutoff; 0.5 is usual)")


@attrs.frozen
class LubricationSpec:
    """Lubrication parameters.

    delta : gap regularization, 1/(xi + delta) and ln(1/(xi + delta)) (default 1e-3).
    xi_max : cutoff on the reduced gap xi = 2 r/(a_i + a_j) - 2 (default 0.5).
    stress : how lubrication enters the stress: "virial" (default: the pair-force virial, as
        the study writes it) or "stresslet" (LF_DEM's form, the pair stresslet from the
        resistance couplings R_SU . (V - V_inf) + R_SE : E_inf). One or the other, never both.
    """

    delta: float = attrs.field(default=1e-3, validator=_delta)
    xi_max: float = attrs.field(default=0.5, validator=_ximax)
    stress: str = attrs.field(default="virial", validator=attrs.validators.in_(("virial", "stresslet")))


class Lubrication(Interaction):
    r"""Pairwise lubrication between near-contact spheres (MODEL.md section 4)::

        (F_i, T_i, F_j, T_j)_H = -R_L,ij . (Delta_i, Delta_j) + R'_L,ij : E_inf

    R_L is a symmetric positive semi-definite 6x6 pair block (squeeze X^A ~ 1/(xi+delta);
    shear, pump, spin Y^A, Y^B, Y^C ~ ln(1/(xi+delta))), R'_L : E_inf the force and torque
    that the imposed strain exerts through the gap (X^G, Y^G, Y^H). It acts for xi < xi_max
    and is held at its contact value for xi <= 0, unless a contact law of the scene has
    ``damping = "relaxation_time"`` (the study's contact model, docs/contact_models.md): then
    overlapping pairs get that law's dashpot instead and lubrication skips them. With it the
    solve is a sparse SPD system.

    Example
    -------
    >>> Lubrication(delta=1e-3, xi_max=0.5).spec.stress
    'virial'
    """

    name = "lubrication"
    Spec = LubricationSpec
    pair_resistance = True
    pairwise = True

    skip_contact = False  # set at attach: a contact law supplies the in-contact dashpot

    def cutoff(self, radius):
        return float(radius.max()) * (2.0 + self.spec.xi_max)

    def attach(self, sim):
        super().attach(sim)
        self.skip_contact = any(i.replaces_lubrication_in_contact() for i in sim.interactions if i is not self)

    def fused_kernel(self):
        return "lubrication" if type(self) is Lubrication else None

    def gap_regularization(self):
        return self.spec.delta

    def resistance(self, ctx, diag, blocks, F, T):
        self._active = K.lubrication_blocks(ctx.pi, ctx.pj, ctx.rij, ctx.dist, ctx.radius, self.spec.delta,
                                            self.spec.xi_max, ctx.L, blocks, F, T, self.skip_contact)

    def pair_forces(self, ctx, delta):
        if self.spec.stress == "stresslet":
            return None
        return self.pair_forces_and_torques(ctx, delta)[0]

    def pair_forces_and_torques(self, ctx, delta):
        P = ctx.pi.shape[0]
        f, t = np.zeros((P, 2)), np.zeros((P, 2))
        K.lubrication_pair_forces(ctx.pi, ctx.pj, ctx.rij, ctx.dist, ctx.radius, self.spec.delta, self.spec.xi_max,
                                  ctx.L, delta, f, t, self.skip_contact)
        return f, t

    def stresslets(self, ctx, delta) -> np.ndarray:
        """Per-pair in-plane stresslet S (P,2,2) in LF_DEM's form."""
        s = np.zeros((ctx.pi.shape[0], 2, 2))
        K.lubrication_stresslets(ctx.pi, ctx.pj, ctx.rij, ctx.dist, ctx.radius, self.spec.delta, self.spec.xi_max,
                                 ctx.L, delta, s, self.skip_contact)
        return s

    def stress_sum(self, ctx, delta) -> np.ndarray | None:
        """sum of pair stresslets (2x2) when ``stress = "stresslet"``, else None (use the virial)."""
        if self.spec.stress != "stresslet":
            return None
        return self.stresslets(ctx, delta).sum(axis=0)

    def power(self, pk):
        """The flow term with the contact lever rho (its forces respond to the lever points),
        the same with r (``P_flow_virial``), ``D_lubrication`` and, for the virial stress, the
        lever mismatch ``sum (d - a_i - a_j) F_ij . E n`` of the study's stress (energy.py)."""
        ctx = pk.ctx
        f, tq = self.pair_forces_and_torques(ctx, pk.delta)
        out = {"P_flow": float(np.sum(pk.flow_terms(pk.lever, f, tq))),
               "P_flow_virial": float(np.sum(pk.flow_terms(ctx.rij, f, tq))),
               "D_lubrication": self.dissipation(ctx, pk.delta)}
        if self.spec.stress != "stresslet":
            a = ctx.radius
            out["lever_mismatch"] = float(np.sum((ctx.dist - (a[ctx.pi] + a[ctx.pj]))
                                                 * np.einsum("pa,pa->p", f, pk.n @ pk.e.T)))
        return out

    def dissipation(self, ctx, delta) -> float:
        return float(K.lubrication_dissipation(ctx.pi, ctx.pj, ctx.rij, ctx.dist, ctx.radius, self.spec.delta,
                                               self.spec.xi_max, ctx.L, delta, self.skip_contact))

    def log(self, ctx):
        if ctx.pi.size == 0:
            return {"pairs": 0, "min_gap": math.nan}
        xi = 2.0 * ctx.dist / (ctx.radius[ctx.pi] + ctx.radius[ctx.pj]) - 2.0
        act = xi < self.spec.xi_max
        return {"pairs": int(np.count_nonzero(act)), "min_gap": float(xi.min())}
