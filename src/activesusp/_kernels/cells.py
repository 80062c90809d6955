"""Cell-list neighbour search in fractional coordinates (numba kernels, plain arrays).

Conventions (docs/internals.md): ``h`` (2, 2) float64 has the lattice vectors as columns,
``hinv = inv(h)``, positions ``pos`` (N, 2) are Cartesian (units of the reference radius
a) and wrapped, i.e. ``s = hinv @ x`` lies in [0, 1)^2. The minimum image of a separation
``dr`` is ``h @ (s - rint(s))`` with ``s = hinv @ dr``.

Algorithm of :func:`build_pairs`
--------------------------------
Let ``A = |det h|`` and ``H_1 = A / |a2|``, ``H_2 = A / |a1|`` the perpendicular heights
(the spacing of the lattice lines ``s_1 = const`` and ``s_2 = const``). The unit square of
fractional coordinates is cut into ``n_1 x n_2`` cells with ``n_k = floor(H_k / rc)``
(at least 1), so a cell is ``H_k / n_k >= rc`` high across direction k.

Correctness: ``s_k = b_k . dr`` with ``b_k`` the k-th row of ``hinv`` and ``|b_k| = 1/H_k``.
A pair at minimum-image distance ``|dr| < rc`` therefore has ``|ds_k| < rc / H_k <= 1/n_k``,
so (periodically) its cell indices differ by at most one along each direction, and the
3 x 3 block of cells around a particle's cell holds all its partners. This holds for any
``h``: Lees-Edwards at any tilt, rotated and distorted Kraynik-Reinelt cells. When
``n_k < 3`` the offsets {-1, 0, 1} are deduplicated modulo ``n_k`` so that no cell is
visited twice. Every unordered pair is reported once: cell ``c`` is paired with each
distinct neighbouring cell ``c'`` and only ``i < j`` (``i`` in ``c``, ``j`` in ``c'``) is kept.

Both kernels first replace ``h`` by its Lagrange-Gauss reduced basis ``h_r = h U`` (U
integer unimodular, :func:`reduced_basis`): the same lattice, so the same images, but the
basis with the largest smallest perpendicular height. All statements above then hold with
the heights of ``h_r``, so the search and the minimum image are exact for
``rc < min(H_1, H_2)(h_r) / 2`` however skewed ``h`` is (a Kraynik-Reinelt cell near the end
of its period, a Lees-Edwards cell at large tilt).

Particles are sorted into cells by a counting sort (O(N + n_cells)); the number of cells
is capped at ``4 N + 16`` (coarser cells are still correct, just slower), so memory and time
are O(N) for a bounded density.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

# relative safety margin on the cell height: a cell is at least rc * (1 + _MARGIN) high
_MARGIN = 1e-10


@njit(cache=True)
def min_image(dx, dy, h, hinv):
    """Minimum image of the separation (dx, dy) (fractional rounding).

    ``s = hinv @ dr; s -= rint(s); return h @ s`` as two floats. It is the shortest image
    whenever that image is shorter than half the smallest perpendicular height of ``h``.
    """
    s0 = hinv[0, 0] * dx + hinv[0, 1] * dy
    s1 = hinv[1, 0] * dx + hinv[1, 1] * dy
    s0 -= np.rint(s0)
    s1 -= np.rint(s1)
    return h[0, 0] * s0 + h[0, 1] * s1, h[1, 0] * s0 + h[1, 1] * s1


@njit(cache=True)
def reduced_basis(h):
    """Lagrange-Gauss reduced basis of the lattice of ``h``: ``(hr, hrinv)``.

    ``hr = h @ U`` with U integer and unimodular (the same lattice) and columns ``b1, b2``
    with ``|b1| <= |b2|`` and ``|b1 . b2| <= |b1|^2 / 2`` (Lagrange 1773, Gauss 1801; the 2D
    case of lattice reduction; Hunt 2016 for KR cells). ``b1, b2`` are the
    successive minima of the lattice, so among all bases ``hr`` has the largest smaller
    perpendicular height ``|det h| / |b2|``. Loop: ``b2 -= rint(b1.b2 / |b1|^2) b1``, swap
    while ``|b2| < |b1|`` (|b1| decreases strictly, so it ends).
    """
    b1x, b1y, b2x, b2y = h[0, 0], h[1, 0], h[0, 1], h[1, 1]
    if b1x * b1x + b1y * b1y > b2x * b2x + b2y * b2y:
        b1x, b1y, b2x, b2y = b2x, b2y, b1x, b1y
    for _ in range(200):
        mu = np.rint((b1x * b2x + b1y * b2y) / (b1x * b1x + b1y * b1y))
        b2x -= mu * b1x
        b2y -= mu * b1y
        if b2x * b2x + b2y * b2y >= b1x * b1x + b1y * b1y:
            break
        b1x, b1y, b2x, b2y = b2x, b2y, b1x, b1y
    hr = np.empty((2, 2))
    hr[0, 0], hr[1, 0], hr[0, 1], hr[1, 1] = b1x, b1y, b2x, b2y
    det = b1x * b2y - b2x * b1y
    hrinv = np.empty((2, 2))
    hrinv[0, 0], hrinv[0, 1], hrinv[1, 0], hrinv[1, 1] = b2y / det, -b2x / det, -b1y / det, b1x / det
    return hr, hrinv


@njit(cache=True)
def _n_cells(h, rc, n_particles):
    """Cells along each lattice direction: n_k = floor(H_k / rc), >= 1, capped in total."""
    area = abs(h[0, 0] * h[1, 1] - h[0, 1] * h[1, 0])
    len1 = np.sqrt(h[0, 0] ** 2 + h[1, 0] ** 2)
    len2 = np.sqrt(h[0, 1] ** 2 + h[1, 1] ** 2)
    w = rc * (1.0 + _MARGIN)
    f1 = area / len2 / w  # H_1 / rc
    f2 = area / len1 / w  # H_2 / rc
    cap = 4.0 * n_particles + 16.0
    if f1 * f2 > cap:  # coarsen uniformly; larger cells stay correct
        scale = np.sqrt(cap / (f1 * f2))
        f1 *= scale
        f2 *= scale
    n1 = max(1, int(min(f1, cap)))
    n2 = max(1, int(min(f2, cap)))
    return n1, n2


@njit(cache=True)
def _offsets(n):
    """Distinct cell offsets among {-1, 0, 1} modulo n (n = 1: [0]; n = 2: [0, 1])."""
    if n == 1:
        return np.zeros(1, dtype=np.int64)
    if n == 2:
        return np.arange(2, dtype=np.int64)
    return np.arange(-1, 2, dtype=np.int64)


@njit(cache=True)
def _cell_index(s, n):
    """Cell index of fractional coordinate s along a direction with n cells (wrap + clip)."""
    s = s - np.floor(s)
    c = int(s * n)
    if c < 0:
        c = 0
    elif c >= n:
        c = n - 1
    return c


@njit(cache=True)
def build_pairs(pos, h, hinv, rc):
    """All pairs at minimum-image distance < rc, each once.

    The search runs in the reduced basis of ``h`` (:func:`reduced_basis`); it is exact for
    ``rc`` below half the smallest perpendicular height of that basis.

    Parameters
    ----------
    pos : (N, 2) float64, Cartesian, wrapped (fractional coordinates in [0, 1); round-off
        excursions are tolerated).
    h, hinv : (2, 2) float64 box matrix (columns = lattice vectors) and its inverse.
    rc : float, cutoff distance (units of a). rc <= 0 gives no pairs.

    Returns
    -------
    pi, pj : (P,) int64 with pi < pj, in cell order (not sorted).
    """
    n = pos.shape[0]
    if n < 2 or not rc > 0.0:
        return np.empty(0, dtype=np.int64), np.empty(0, dtype=np.int64)
    rc2 = rc * rc
    h, hinv = reduced_basis(h)
    n1, n2 = _n_cells(h, rc, n)
    ncell = n1 * n2

    # counting sort of particles into cells
    cell = np.empty(n, dtype=np.int64)
    start = np.zeros(ncell + 1, dtype=np.int64)
    for i in range(n):
        s0 = hinv[0, 0] * pos[i, 0] + hinv[0, 1] * pos[i, 1]
        s1 = hinv[1, 0] * pos[i, 0] + hinv[1, 1] * pos[i, 1]
        c = _cell_index(s0, n1) * n2 + _cell_index(s1, n2)
        cell[i] = c
        start[c + 1] += 1
    for c in range(ncell):
        start[c + 1] += start[c]
    fill = start[:-1].copy()
    order = np.empty(n, dtype=np.int64)
    for i in range(n):  # ascending i, so each cell's particles are in increasing order
        order[fill[cell[i]]] = i
        fill[cell[i]] += 1

    off1 = _offsets(n1)
    off2 = _offsets(n2)
    cap = 8 * n + 16
    pi = np.empty(cap, dtype=np.int64)
    pj = np.empty(cap, dtype=np.int64)
    npair = 0
    for c1 in range(n1):
        for c2 in range(n2):
            ca = c1 * n2 + c2
            for d1 in off1:
                for d2 in off2:
                    cb = ((c1 + d1) % n1) * n2 + (c2 + d2) % n2
                    for a in range(start[ca], start[ca + 1]):
                        i = order[a]
                        xi = pos[i, 0]
                        yi = pos[i, 1]
                        for b in range(start[cb], start[cb + 1]):
                            j = order[b]
                            if j <= i:
                                continue
                            dx, dy = min_image(pos[j, 0] - xi, pos[j, 1] - yi, h, hinv)
                            if dx * dx + dy * dy < rc2:
                                if npair == cap:  # grow the buffers
                                    cap *= 2
                                    new_i = np.empty(cap, dtype=np.int64)
                                    new_j = np.empty(cap, dtype=np.int64)
                                    new_i[:npair] = pi[:npair]
                                    new_j[:npair] = pj[:npair]
                                    pi = new_i
                                    pj = new_j
                                pi[npair] = i
                                pj[npair] = j
                                npair += 1
    return pi[:npair].copy(), pj[:npair].copy()


@njit(cache=True)
def pair_geometry(pos, h, hinv, pi, pj):
    """Minimum-image separations of listed pairs (fractional rounding in the reduced basis
    of ``h``: the shortest image whenever it is shorter than half the smallest perpendicular
    height of :func:`reduced_basis` ``(h)``).

    Returns ``rij`` (P, 2) = x_j - x_i (minimum image, units of a) and ``dist`` (P,) = |rij|.
    """
    h, hinv = reduced_basis(h)
    npair = pi.shape[0]
    rij = np.empty((npair, 2), dtype=np.float64)
    dist = np.empty(npair, dtype=np.float64)
    for p in range(npair):
        i = pi[p]
        j = pj[p]
        dx, dy = min_image(pos[j, 0] - pos[i, 0], pos[j, 1] - pos[i, 1], h, hinv)
        rij[p, 0] = dx
        rij[p, 1] = dy
        dist[p] = np.sqrt(dx * dx + dy * dy)
    return rij, dist


@njit(cache=True)
def norm2(m):
    """Spectral norm of a 2x2 matrix (closed form of its largest singular value)."""
    t = m[0, 0] ** 2 + m[0, 1] ** 2 + m[1, 0] ** 2 + m[1, 1] ** 2
    det = m[0, 0] * m[1, 1] - m[0, 1] * m[1, 0]
    return math.sqrt(max(0.5 * (t + math.sqrt(max(t * t - 4.0 * det * det, 0.0))), 0.0))


@njit(cache=True)
def max_fractional_displacement(s, s0, h):
    """max_k |h @ wrap(s_k - s0_k)|: the largest Cartesian displacement since a build, with
    the fractional difference taken to its nearest image (particles wrap)."""
    m = 0.0
    for k in range(s.shape[0]):
        m = max(m, wrapped_displacement2(s[k, 0] - s0[k, 0], s[k, 1] - s0[k, 1], h))
    return math.sqrt(m)


@njit(cache=True)
def wrapped_displacement2(d0, d1, h):
    """|h (d - rint(d))|^2 of a fractional displacement d = (d0, d1): the squared Cartesian
    length of its nearest image."""
    d0 -= np.rint(d0)
    d1 -= np.rint(d1)
    x = h[0, 0] * d0 + h[0, 1] * d1
    y = h[1, 0] * d0 + h[1, 1] * d1
    return x * x + y * y
