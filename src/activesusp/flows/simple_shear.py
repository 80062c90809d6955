"""Simple shear with Lees-Edwards boundaries."""

from __future__ import annotations

import numpy as np

from .base import Flow


class SimpleShear(Flow):
    r"""Simple shear ``U_inf = (gammadot y, 0)``: ``Omega_inf_z = -gammadot/2``,
    ``E_xy = E_yx = gammadot/2`` (MODEL.md section 3).

    Lees-Edwards boundaries (Lees & Edwards 1972) in the deforming-cell form: the tilt
    ``xy`` of the cell grows at ``gammadot`` and the offset ``xy Ly`` is reduced into
    ``[-Lx/2, Lx/2]`` by a lattice reduction, so the run can go on for any strain. Negative
    rates are allowed.

    Example
    -------
    >>> SimpleShear(rate=-1.0).gradient(-1.0).tolist()
    [[0.0, -1.0], [0.0, 0.0]]
    """

    name = "simple_shear"

    def gradient(self, rate):
        return np.array([[0.0, rate], [0.0, 0.0]])

    def deform(self, box, rate, dt):
        from ..box import Box

        h = box.h.copy()
        h[0, 1] += rate * dt * h[1, 1]  # exact: expm(L dt) = I + L dt for simple shear
        return Box(h)

    def reduce(self, box):
        from .._kernels.policy import TILT_LIMIT

        if abs(box.h[0, 1]) > TILT_LIMIT * box.h[0, 0]:  # offset beyond half a period in x
            return box.reduce()
        return box, None
