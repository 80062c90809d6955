"""Plain-NumPy reference for :mod:`activesusp._kernels.packing`: every candidate is tested
against every placed disk (no cell list)."""

from __future__ import annotations

import numpy as np


def rsa_fill(cand, radius, pos, n_placed, lx, ly, gap):
    """As :func:`activesusp._kernels.packing.rsa_fill` (without the cell list); returns
    ``(pos, n_placed, candidates_used)`` with a new ``pos``."""
    pos = np.array(pos, dtype=np.float64)
    L = np.array([lx, ly])
    k, c = n_placed, 0
    for x in cand:
        if k >= radius.shape[0]:
            break
        c += 1
        d = pos[:k] - x
        d -= L * np.floor(d / L + 0.5)
        lim = (radius[k] + radius[:k]) * (1.0 + 0.5 * gap)
        if np.all(np.einsum("ij,ij->i", d, d) >= lim * lim):
            pos[k] = x
            k += 1
    return pos, k, c
