"""One-body Stokes drag."""

from __future__ import annotations

import attrs
import numpy as np

from ..units import rotational_drag, translational_drag
from .base import Interaction


@attrs.frozen
class StokesDragSpec:
    """Stokes drag has no free parameters (the solvent viscosity fixes the units)."""


class StokesDrag(Interaction):
    r"""Stokes drag on each sphere relative to the imposed flow (MODEL.md section 4)::

        F_S,i = -6 pi eta0 a_i (U_i - U_inf(x_i))
        T_S,i = -8 pi eta0 a_i^3 (Omega_i - Omega_inf)

    In simulation units (eta0 = 1/(6 pi)) the coefficients are ``a_i`` and ``4/3 a_i^3``.
    It writes the diagonal of the resistance matrix; with no other resistance the solve is
    a division.

    Example
    -------
    >>> from activesusp.interactions import StokesDrag
    >>> drag = StokesDrag()
    """

    name = "stokes_drag"
    Spec = StokesDragSpec
    one_body_resistance = True

    def attach(self, sim):
        super().attach(sim)
        r = sim.state.radius
        coef = np.stack([translational_drag(r), translational_drag(r), rotational_drag(r)], axis=1)
        self._block = np.zeros((r.shape[0], 3, 3))
        self._block[:, [0, 1, 2], [0, 1, 2]] = coef

    def resistance(self, ctx, diag, blocks, F, T):
        diag += self._block

    def fused_kernel(self):
        return "drag" if type(self) is StokesDrag else None

    def power(self, pk):
        """``D_drag = sum_k [6 pi eta0 a_k |Delta_U,k|^2 + 8 pi eta0 a_k^3 Delta_w,k^2]``."""
        d = pk.delta.reshape(-1, 3)
        a = pk.ctx.radius
        return {"D_drag": float(np.sum(translational_drag(a) * (d[:, 0] ** 2 + d[:, 1] ** 2)
                                       + rotational_drag(a) * d[:, 2] ** 2))}
