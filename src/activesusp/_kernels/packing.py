"""Random sequential addition of disks (numba kernel, plain arrays; ``State.random(packing="rsa")``).

Random sequential addition (RSA; Widom 1966, Feder 1980): disks are placed one at a time at
uniformly random positions, a candidate overlapping an already placed disk is rejected and the
next candidate tried, placed disks never move. For equal disks it jams at phi_J = 0.547
(Hinrichsen, Feder & Jossang, J. Stat. Phys. 44, 793 (1986)); the approach is slow, the
coverage missing ~ t^(-1/2) at t attempts per site. The kernel tries candidates from a
pre-drawn array in order (so the result is fixed by the caller's random stream) and keeps
placed disks in a periodic cell list of cells at least one largest diameter wide, so a test
looks at the 3 x 3 neighbouring cells only (a cell seen twice in a small box is harmless).
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit


@njit(cache=True)
def rsa_fill(cand, radius, pos, n_placed, lx, ly, ncx, ncy, head, nxt, gap):
    """Place disks ``n_placed, n_placed + 1, ...`` of ``radius`` (N,) at the first candidates of
    ``cand`` (M, 2) (points in [0, lx) x [0, ly)) that keep a surface distance of at least
    ``gap (a_i + a_j) / 2`` to every placed disk (periodic, nearest image).

    ``pos`` (N, 2) receives the accepted centres; ``head`` (ncx * ncy,) and ``nxt`` (N,) are the
    cell list of the placed disks (-1 terminated; updated in place); cells are ``lx / ncx`` by
    ``ly / ncy`` and must be at least ``2 max(radius) (1 + gap / 2)`` wide. Returns
    ``(n_placed, candidates_used)``."""
    n = radius.shape[0]
    k = n_placed
    c = 0
    m = cand.shape[0]
    wx = lx / ncx
    wy = ly / ncy
    while c < m and k < n:
        x = cand[c, 0]
        y = cand[c, 1]
        c += 1
        ak = radius[k]
        cx = min(int(x / wx), ncx - 1)
        cy = min(int(y / wy), ncy - 1)
        ok = True
        for ox in range(-1, 2):
            if not ok:
                break
            for oy in range(-1, 2):
                if not ok:
                    break
                cell = ((cx + ox) % ncx) * ncy + (cy + oy) % ncy
                j = head[cell]
                while j >= 0:
                    dx = pos[j, 0] - x
                    dy = pos[j, 1] - y
                    dx -= lx * math.floor(dx / lx + 0.5)
                    dy -= ly * math.floor(dy / ly + 0.5)
                    lim = (ak + radius[j]) * (1.0 + 0.5 * gap)
                    if dx * dx + dy * dy < lim * lim:
                        ok = False
                        break
                    j = nxt[j]
        if ok:
            pos[k, 0] = x
            pos[k, 1] = y
            cell = cx * ncy + cy
            nxt[k] = head[cell]
            head[cell] = k
            k += 1
    return k, c
