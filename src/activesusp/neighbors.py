"""Verlet neighbour list over the cell-list kernels, valid under any box deformation.

The list holds every pair within ``cutoff + skin`` of the configuration at the last build
and is rebuilt only when some pair might have come within ``cutoff`` unseen. The box may
deform arbitrarily between updates (Lees-Edwards tilt, Kraynik-Reinelt lattice): the
criterion accounts for the affine change of the lattice as well as particle motion.
"""

from __future__ import annotations

import math

import numpy as np

from activesusp._kernels.cells import build_pairs, max_fractional_displacement, reduced_basis
from activesusp._kernels.cells import norm2 as _norm2
from activesusp._kernels.policy import list_stale

_LIST_STALE = getattr(list_stale, "py_func", list_stale)  # the same rule as the fused loop

__all__ = ["NeighborList", "perpendicular_heights", "lattice_heights"]


def perpendicular_heights(h):
    """Perpendicular heights ``(H_1, H_2)`` of the cell with lattice vectors ``h[:, 0], h[:, 1]``.

    ``H_1 = |det h| / |a2|`` is the spacing of the lattice lines ``s_1 = const`` and
    ``H_2 = |det h| / |a1|`` that of ``s_2 = const`` (units of a). A separation shorter
    than ``min(H_1, H_2) / 2`` has a unique shortest image, the fractional minimum image.
    """
    (a, b), (c, d) = np.asarray(h, dtype=np.float64).tolist()
    area = abs(a * d - b * c)
    return area / math.hypot(b, d), area / math.hypot(a, c)


def lattice_heights(h):
    """Perpendicular heights of the Lagrange-Gauss reduced basis of the lattice of ``h``.

    The largest smaller height over all bases of the lattice: separations shorter than
    ``min(lattice_heights(h)) / 2`` have a unique shortest image, which the kernels find
    (they work in that basis). Equals :func:`perpendicular_heights` for a reduced ``h``
    (rectangles, Lees-Edwards tilt in [-1/2, 1/2]); larger for skewed cells (Kraynik-Reinelt).
    """
    return perpendicular_heights(reduced_basis(np.ascontiguousarray(h, dtype=np.float64))[0])


class NeighborList:
    """Pairs within ``cutoff + skin``, rebuilt when a pair within ``cutoff`` could be missing.

    Parameters
    ----------
    cutoff : float > 0, the largest interaction range (units of a).
    skin : float >= 0, extra list range; a larger skin rebuilds less often, lists more pairs.

    Guarantee: after ``update(pos, h)`` every pair whose current minimum-image distance is
    below ``cutoff`` is in ``(pi, pj)`` (pi < pj, int64). Listed pairs may be farther apart;
    kernels must test the distance themselves.

    Rebuild criterion. At a build we store ``s0 = h0^-1 x0`` and ``h0``. With the current
    ``s, h`` let ``d_k = h @ wrap(s_k - s0_k)`` (fractional minimum image of the change) and
    ``M = h h0^-1 - I``; rebuild when ``2 max_k |d_k| + ||M||_2 (cutoff + skin) > skin``.

    Proof (r_l = cutoff + skin). Any current image ``r = h u`` of a pair is
    ``r = (I + M) r0 + d_j - d_i`` with ``r0 = h0 (u - delta_j + delta_i)`` an image at build,
    so ``|r| >= (1 - ||M||) |r0| - 2 max|d|``; an unlisted pair has ``|r0| >= r_l`` for all
    images, hence ``|r| >= r_l - ||M|| r_l - 2 max|d| >= r_l - skin = cutoff`` while the
    criterion holds (which also gives ``||M|| < 1``). []

    The displacement of a particle between two updates must stay below half the box
    (fractional wrap); call :meth:`invalidate` after any discontinuous change (lattice
    reduction of the box, particles inserted or teleported).
    """

    def __init__(self, cutoff: float, skin: float):
        cutoff = float(cutoff)
        skin = float(skin)
        if not (np.isfinite(cutoff) and cutoff > 0.0):
            raise ValueError(f"cutoff must be finite and > 0, got {cutoff}")
        if not (np.isfinite(skin) and skin >= 0.0):
            raise ValueError(f"skin must be finite and >= 0, got {skin}")
        self._cutoff = cutoff
        self._skin = skin
        self._pi = np.empty(0, dtype=np.int64)
        self._pj = np.empty(0, dtype=np.int64)
        self._s0 = None
        self._h0inv = None
        self._n_builds = 0

    @property
    def cutoff(self) -> float:
        return self._cutoff

    @property
    def skin(self) -> float:
        return self._skin

    @property
    def reference_positions(self) -> np.ndarray | None:
        """(N, 2) fractional positions at the last build (None before the first): the rebuild
        check measures displacements from them."""
        return self._s0

    @property
    def reference_cell_inverse(self) -> np.ndarray | None:
        """(2, 2) inverse cell matrix at the last build (None before the first)."""
        return self._h0inv

    @property
    def pi(self) -> np.ndarray:
        """(P,) int64, first particle of each pair (pi < pj)."""
        return self._pi

    @property
    def pj(self) -> np.ndarray:
        """(P,) int64, second particle of each pair."""
        return self._pj

    @property
    def n_builds(self) -> int:
        """Number of rebuilds so far."""
        return self._n_builds

    def export(self) -> dict:
        """The list and its reference configuration (for checkpoints: a restart then uses the
        very same pairs in the same order, so it continues bit for bit)."""
        if self._s0 is None:
            return {}
        return {"neighbors.pi": self._pi, "neighbors.pj": self._pj, "neighbors.s0": self._s0,
                "neighbors.h0inv": self._h0inv, "neighbors.range": np.array([self._cutoff, self._skin])}

    def restore(self, data: dict) -> bool:
        """Adopt an exported list if it was built for the same cutoff and skin."""
        rng = data.get("neighbors.range")
        if rng is None or not np.array_equal(rng, [self._cutoff, self._skin]):
            return False
        self._pi, self._pj = data["neighbors.pi"], data["neighbors.pj"]
        self._s0, self._h0inv = data["neighbors.s0"], data["neighbors.h0inv"]
        return True

    def invalidate(self) -> None:
        """Force a rebuild at the next :meth:`update`."""
        self._s0 = None

    def update(self, pos, h) -> bool:
        """Refresh for positions ``pos`` (N, 2) (Cartesian, wrapped) in box ``h`` (2, 2).

        Returns True if the list was rebuilt. Raises ValueError if ``cutoff + skin`` is not
        below half the smallest perpendicular height of the reduced basis of ``h``
        (:func:`lattice_heights`).
        """
        pos = np.ascontiguousarray(pos, dtype=np.float64)
        h = np.ascontiguousarray(h, dtype=np.float64)
        if pos.ndim != 2 or pos.shape[1] != 2 or h.shape != (2, 2):
            raise ValueError(f"expected pos (N, 2) and h (2, 2), got {pos.shape} and {h.shape}")
        r_list = self._cutoff + self._skin
        h_min = min(lattice_heights(h))
        if not r_list < 0.5 * h_min:
            raise ValueError(
                f"box too small for the interaction range: cutoff + skin = {r_list:.6g} must be "
                f"below half the smallest perpendicular height of the cell ({0.5 * h_min:.6g}); "
                "use more particles (a larger box) or a smaller cutoff/skin"
            )
        hinv = np.linalg.inv(h)
        s = pos @ hinv.T
        if not self._needs_rebuild(s, h):
            return False
        self._pi, self._pj = build_pairs(pos, h, hinv, r_list)
        self._s0 = s
        self._h0inv = hinv
        self._n_builds += 1
        return True

    def _needs_rebuild(self, s, h) -> bool:
        if self._s0 is None or self._s0.shape != s.shape:
            return True
        d_max = max_fractional_displacement(s, self._s0, h)
        strain = _norm2(h @ self._h0inv - np.eye(2))
        return _LIST_STALE(d_max, strain, self._cutoff + self._skin, self._skin)
