"""Solvers for the per-step SPD system ``A @ Delta = b`` (MODEL.md section 5).

``A`` is the 3N x 3N resistance matrix (docs/internals.md): one-body blocks ``diag``
(N, 3, 3) plus pair blocks ``blocks`` (P, 6, 6) over ``(Delta_i, Delta_j)``; ``b`` is the
interleaved right-hand side (3N,) (or (N, 3)). A :class:`ResistanceSystem` carries these
arrays and assembles the scipy CSR matrix through the numba kernels of
:mod:`activesusp._kernels.assembly`, reusing the CSR pattern while ``pattern_version`` is
unchanged. Every solver has the same interface::

    x = solver.solve(system, rhs, x0=None)
    solver.info   # SolveInfo: backend, iterations, residual, refactorized, reused_symbolic

Which solver (the measurements are in benchmarks/solvers/results.md)
---------------------------------------------------------------------
* :class:`DiagonalSolver`: drag only, ``x = rhs / diag``; no matrix is built.
* :class:`DirectSolver`: sparse SPD factorization; backends

  - ``"blockldl"`` (numba, always available; the default): LDL^T with 3 x 3 blocks on the
    particle graph (:mod:`activesusp._kernels.blockldl`), ordered by AMD on that graph. The
    ordering and elimination tree are computed once per pair pattern, the numeric
    factorization every step; every pivot block is checked positive definite (SPD checked
    on every step for free). Measured on the demo's matrices (N = 500 / 3000, this 2-core
    machine, CPU time): assembly + factorization 0.13 / 0.93 ms against 0.76 / 6.0 ms for
    qdldl's bare ``update`` on the same matrices, the whole generic step 1.3 / 6.0 ms against
    1.8 / 8.3 ms with qdldl (benchmarks/scaling/results.md).
  - ``"qdldl"`` (``pip install qdldl``, a runtime dependency of activesusp): LDL^T with an AMD
    ordering. ``Solver.update`` reuses the ordering, the elimination tree and the
    factor's column counts (the whole symbolic analysis) and redoes only the numeric
    factorization: 5-10x faster than a first factorization (pattern + analysis +
    numeric), and 3-6x faster per step than SuperLU: the fastest option measured at
    every N. The SPD check reads D through ``factors()``, which copies L (~10% of a step).
    AMD keeps the 2D fill small: nnz(L) ~ 0.6-0.8 nnz(A) in the benchmark.
  - ``"superlu"`` (scipy, always available): LU run in symmetric mode with diagonal
    pivoting (``diag_pivot_thresh=0``), i.e. an LDL^T in disguise. scipy exposes no
    symbolic factorization, so what is reused is the *ordering*: the first matrix of a
    pattern is ordered by MMD on A + A^T; later matrices are permuted with that ordering
    by a precomputed gather of ``data`` and factored with ``permc_spec="NATURAL"``
    (about 2x faster). The column elimination tree and the symbolic structure are still
    recomputed by SuperLU on every call. SPD is checked on the pivots (U's diagonal).
    All backends give results that depend only on the current matrix, not on the
    solver's history (bitwise; SuperLU by always factoring the permuted matrix).
  - ``"cholespy"`` (``pip install cholespy``): CHOLMOD supernodal Cholesky (bundled, so
    no system SuiteSparse is needed, unlike scikit-sparse). Its API analyses and factors
    in one constructor, so nothing is reused between steps; its triangular solves are the
    fastest, which makes it a good CG preconditioner but the slowest direct step. CHOLMOD
    prints a warning on stderr when a matrix is not positive definite.

* :class:`CGSolver`: preconditioned conjugate gradient, warm-started from the previous
  solution and preconditioned by the factorization of an *earlier* matrix, which is
  refreshed only when the iteration count exceeds ``max_iter_before_refresh``. It also
  survives a change of pair pattern (same N) without refactoring.
* :func:`auto_solver` picks among them.

Every solve checks the relative residual ``||A x - b|| / ||b||`` against ``check_tol``
(default 1e-8) and raises :class:`SolverError` with a diagnostic message on failure, on
non-finite input, and when the matrix is not SPD (non-positive pivot).
"""

from __future__ import annotations

import importlib
from abc import ABC, abstractmethod
from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp
import scipy.sparse.linalg as spla

from activesusp._kernels import blockldl as BL
from activesusp._kernels.assembly import assemble_values, csr_pattern, diagonal_solve, sym_matvec_triangle

__all__ = [
    "SolverError", "SolveInfo", "ResistanceSystem", "Solver", "DiagonalSolver",
    "DirectSolver", "CGSolver", "auto_solver", "available_backends",
]

_COMPONENT = ("x", "y", "omega")


class SolverError(RuntimeError):
    """The linear solve failed: non-SPD or singular matrix, non-finite input, or a
    residual above tolerance. The message names N, nnz, residual, backend and a fix."""


@dataclass
class SolveInfo:
    """What the last :meth:`Solver.solve` did.

    backend: name of the path taken ("diagonal", "qdldl", "superlu", "cholespy",
        "cg+qdldl", ...); iterations: CG iterations (0 for direct and diagonal solves);
    residual: relative residual ||A x - b|| / ||b||; refactorized: a numeric factorization
        was computed during this call; reused_symbolic: that factorization reused an
        earlier ordering / symbolic analysis.
    """

    backend: str
    iterations: int = 0
    residual: float = float("nan")
    refactorized: bool = False
    reused_symbolic: bool = False


@dataclass
class _Pattern:
    indptr: np.ndarray
    indices: np.ndarray
    diag_pos: np.ndarray
    pair_pos: np.ndarray


@dataclass
class _PatternCache:
    """CSR patterns (per triangle) of one pair list, shared by the systems that have it."""

    key: tuple
    pi: np.ndarray
    pj: np.ndarray
    patterns: dict
    src_pi: object = None  # the caller's arrays (identity check; the copies above are the truth)
    src_pj: object = None

    def same_pairs(self, pi, pj):
        if pi is self.src_pi and pj is self.src_pj:  # the very arrays the pattern was built from
            return True
        return np.array_equal(pi, self.pi) and np.array_equal(pj, self.pj)


def _c(a, dtype):
    """``a`` itself when it is already a C-contiguous array of ``dtype`` (identity kept, so a
    pattern built from these pairs is recognized without comparing them), else a copy."""
    if isinstance(a, np.ndarray) and a.dtype == dtype and a.flags.c_contiguous:
        return a
    return np.ascontiguousarray(a, dtype=dtype)


class ResistanceSystem:
    """The arrays of one step's resistance problem, and their assembly into CSR.

    Parameters
    ----------
    n : number of particles N.
    diag : float64 (N, 3, 3), one-body resistance (drag writes diag(a, a, 4/3 a^3)).
    blocks : float64 (P, 6, 6) or None, symmetric pair blocks over (Delta_i, Delta_j).
    pi, pj : int64 (P,) or None, pairs with pi < pj.
    pattern_version : int, bumped by the owner whenever the pair list changes.

    The CSR pattern is cached under the key ``(n, P, pattern_version)``. Either keep one
    instance and update its attributes each step, or build a fresh one per step: every
    solver hands the pattern cache of the previous system it solved to a new system with
    the same key and the same pairs (an O(P) comparison, cheap next to the O(nnz)
    assembly), so the pattern, and in the solvers the ordering / symbolic analysis, are
    reused either way. A changed pair list under an unchanged version on the *same*
    instance raises ``ValueError``; on a fresh instance the pattern is simply rebuilt.
    """

    def __init__(self, n, diag, blocks=None, pi=None, pj=None, pattern_version=0):
        self.n = int(n)
        self.diag = diag
        self.blocks = blocks
        self.pi = pi
        self.pj = pj
        self.pattern_version = pattern_version
        self._cache: _PatternCache | None = None

    @property
    def n_pairs(self) -> int:
        return 0 if self.blocks is None or self.pi is None else len(self.pi)

    @property
    def has_pairs(self) -> bool:
        """True when pair blocks are present (the matrix is not block diagonal)."""
        return self.n_pairs > 0

    @property
    def pattern_key(self):
        """Solvers reuse symbolic work while this key (and the pair list) is unchanged."""
        return (self.n, self.n_pairs, self.pattern_version)

    def _pairs(self):
        if self.has_pairs:
            return _c(self.pi, np.int64), _c(self.pj, np.int64), _c(self.blocks, np.float64)
        e = np.empty(0, dtype=np.int64)
        return e, e, np.empty((0, 6, 6))

    def adopt_pattern(self, cache: _PatternCache | None) -> _PatternCache | None:
        """Take over ``cache`` (another system's patterns) if this fresh system has the same
        key and pairs; return this system's cache after the attempt."""
        if self._cache is None and cache is not None and cache.key == self.pattern_key:
            pi, pj, _ = self._pairs()
            if cache.same_pairs(pi, pj):
                self._cache = cache
        return self._cache

    def pattern_token(self) -> _PatternCache:
        """The validated pair pattern, one object per pattern (the identity a block
        factorization keys its symbolic analysis on); no CSR structure is built."""
        pi, pj, _ = self._pairs()
        key = self.pattern_key
        if self._cache is None or self._cache.key != key:
            # once per pattern: the kernels do no bounds checks, so validate here
            if len(pi) and not (np.all(pi < pj) and pi.min() >= 0 and pj.max() < self.n):
                raise ValueError(f"pairs must satisfy 0 <= pi < pj < N={self.n}")
            if len(np.unique(pi * self.n + pj)) != len(pi):
                raise ValueError("duplicate pairs in (pi, pj)")
            if 3 * self.n > np.iinfo(np.int32).max:
                raise ValueError(f"N={self.n} too large for 32-bit sparse indices")
            self._cache = _PatternCache(key, pi.copy(), pj.copy(), {}, self.pi, self.pj)
        elif not self._cache.same_pairs(pi, pj):
            raise ValueError(
                "ResistanceSystem: the pair list changed but pattern_version did not "
                f"(still {self.pattern_version}); increment system.pattern_version "
                "whenever the neighbour pairs are rebuilt")
        return self._cache

    def pattern(self, triangle: int = 0) -> _Pattern:
        """CSR pattern (full ``0``, upper ``1`` or lower ``-1``), cached per pattern key."""
        pi, pj, _ = self._pairs()
        self.pattern_token()
        pat = self._cache.patterns.get(triangle)
        if pat is None:
            indptr, indices, dpos, ppos = csr_pattern(self.n, pi, pj, triangle)
            idx = np.int32 if indptr[-1] < np.iinfo(np.int32).max else np.int64
            pat = _Pattern(indptr.astype(idx), indices.astype(idx), dpos, ppos)
            self._cache.patterns[triangle] = pat
        return pat

    def values(self, triangle: int = 0):
        """``(pattern, data)``: the assembled values on the cached pattern, without building a
        scipy object (the per-step path of the factorizations)."""
        diag = np.ascontiguousarray(self.diag, dtype=np.float64)
        pi, pj, blocks = self._pairs()
        pat = self.pattern(triangle)
        data = np.empty(len(pat.indices))
        assemble_values(diag, blocks, pi, pj, pat.diag_pos, pat.pair_pos, data)
        return pat, data

    def matrix(self, triangle: int = 0) -> sp.csr_matrix:
        """The assembled 3N x 3N matrix as scipy CSR (fresh ``data``, cached structure).

        ``triangle``: 0 full, 1 upper, -1 lower (the lower CSR arrays are the upper CSC
        arrays). Cost O(nnz) per call; the pattern costs O(nnz) once per pattern key.
        """
        diag = np.ascontiguousarray(self.diag, dtype=np.float64)
        if diag.shape != (self.n, 3, 3):
            raise ValueError(f"diag must have shape ({self.n}, 3, 3), got {diag.shape}")
        pi, pj, blocks = self._pairs()
        if blocks.shape != (len(pi), 6, 6) or len(pj) != len(pi):
            raise ValueError(f"blocks {blocks.shape}, pi {pi.shape}, pj {pj.shape}: "
                             "expected (P, 6, 6), (P,), (P,)")
        pat = self.pattern(triangle)
        data = np.empty(len(pat.indices))
        assemble_values(diag, blocks, pi, pj, pat.diag_pos, pat.pair_pos, data)
        m = 3 * self.n
        return sp.csr_matrix((data, pat.indices, pat.indptr), shape=(m, m), copy=False)


# --------------------------------------------------------------------------- helpers

def _flat_rhs(system, rhs):
    b = np.asarray(rhs, dtype=np.float64)
    if b.size != 3 * system.n:
        raise ValueError(f"rhs has {b.size} entries, expected 3N = {3 * system.n} "
                         "(interleaved (3N,) or (N, 3))")
    b = np.ascontiguousarray(b.reshape(-1))
    bad = np.flatnonzero(~np.isfinite(b))
    if bad.size:
        k = int(bad[0])
        raise SolverError(
            f"rhs contains {bad.size} non-finite value(s) (NaN/inf), first at unknown {k} "
            f"= particle {k // 3}, component {_COMPONENT[k % 3]} (N={system.n}). "
            "Cause is upstream of the solver: check the forces/torques written this step "
            "(overlapping particles, a spring or active torque producing inf).")
    return b


def _check_matrix_finite(A, system, backend):
    if not np.all(np.isfinite(A.data)):
        k = int(np.flatnonzero(~np.isfinite(A.data))[0])
        row = int(np.searchsorted(A.indptr, k, side="right") - 1)
        raise SolverError(
            f"{backend}: the resistance matrix has non-finite entries (first in row {row}, "
            f"particle {row // 3}; N={system.n}, nnz={A.nnz}). A one-body or pair block is "
            "NaN/inf: regularize the lubrication gap (minimum gap), check the drag radii, "
            "or reduce the time step.")


def _diag_hint(A):
    d = A.diagonal()
    dmin, dmax = float(d.min()), float(d.max())
    hint = f"diagonal of A in [{dmin:.3g}, {dmax:.3g}]"
    if dmin > 0:
        hint += f", condition number >~ {dmax / dmin:.2g}"
    return hint


def _describe(system, A, backend):
    return (f"backend={backend}, N={system.n}, 3N={3 * system.n}, P={system.n_pairs}, "
            f"nnz={A.nnz}, {_diag_hint(A)}")


def _residual(A, x, b):
    bn = np.linalg.norm(b)
    r = np.linalg.norm(A @ x - b)
    return float(r / bn) if bn > 0 else float(r)


def _not_spd(system, A, backend, detail):
    return SolverError(
        f"{backend}: matrix is not symmetric positive definite ({detail}; "
        f"{_describe(system, A, backend)}). Every resistance block must be symmetric "
        "positive semi-definite and each particle needs a positive one-body drag; check "
        "the interactions' blocks (sign, symmetry, NaN) and the drag term.")


def available_backends() -> list[str]:
    """Direct backends importable here, fastest first (see the module docstring)."""
    out = ["blockldl"]  # numba, always available
    for name in ("qdldl", "cholespy"):
        try:
            importlib.import_module(name)
            out.append(name)
        except ImportError:
            pass
    out.insert(2 if "qdldl" in out else 1, "superlu")
    return out


def _import_optional(name):
    try:
        return importlib.import_module(name)
    except ImportError as exc:
        raise ImportError(
            f"solver backend {name!r} needs the optional package {name!r}: "
            f"pip install {name}; "
            f"installed backends: {available_backends()}") from exc


# --------------------------------------------------------------- factorization backends

class _Factor(ABC):
    """A numeric factorization of ``system.matrix()`` with backend-specific reuse.

    ``factor(system)`` returns ``(A_full, reused_symbolic)``; ``solve(b)`` applies A^-1 of
    the last factored matrix. Symbolic work is reused exactly when ``system.pattern()`` is
    the same cached object as at the last analysis (same system, same pattern key), so two
    systems that happen to share a ``pattern_version`` can never be confused.
    """

    name = ""

    def __init__(self):
        self._pat = None  # the full CSR pattern object the symbolic work belongs to

    @abstractmethod
    def factor(self, system):
        """Factor ``system.matrix()``; return ``(A_full, reused_symbolic)``."""

    @abstractmethod
    def solve(self, b):
        """Apply the inverse of the last factored matrix to ``b`` (3N,)."""


class _SuperLU(_Factor):
    name = "superlu"
    _opts = dict(SymmetricMode=True)

    def factor(self, system):
        A = system.matrix()
        _check_matrix_finite(A, system, self.name)
        reused = system.pattern() is self._pat
        try:
            if not reused:  # factor once just for SuperLU's ordering (see _ordering)
                At = sp.csc_matrix((A.data, A.indices, A.indptr), shape=A.shape)  # = A
                lu = spla.splu(At, permc_spec="MMD_AT_PLUS_A", diag_pivot_thresh=0.0,
                               options=self._opts)
                self._ordering(A, lu.perm_c)
                self._pat = system.pattern()
            Ap = sp.csc_matrix((A.data[self._gather], self._pindices, self._pindptr),
                               shape=A.shape)
            lu = spla.splu(Ap, permc_spec="NATURAL", diag_pivot_thresh=0.0,
                           options=self._opts)
        except RuntimeError as exc:  # "Factor is exactly singular"
            raise _not_spd(system, A, self.name, f"SuperLU: {exc}") from exc
        piv = lu.U.diagonal()
        if not (np.all(lu.perm_r == lu.perm_c) and np.all(piv > 0)):
            k = int(np.argmin(piv))
            raise _not_spd(system, A, self.name,
                           f"pivot {piv[k]:.3g} at elimination step {k}"
                           if piv[k] <= 0 else "off-diagonal pivoting was needed")
        self._lu = lu
        return A, reused

    def _ordering(self, A, perm_c):
        """Precompute the symmetric permutation A[q][:, q] (q = inverse of perm_c) as a
        gather of ``A.data`` onto a fixed structure (CSR of a symmetric matrix == CSC).

        Every matrix, the first of a pattern included, is then factored through this
        permuted path, so the result depends only on the matrix and its pattern (the
        ordering is structural), never on the solver's history: a resumed run reproduces
        an uninterrupted one bit for bit. The price is one extra factorization per new
        pattern (pair-list rebuild), which SuperLU needs anyway to produce the ordering."""
        self._q = np.argsort(perm_c)
        tag = sp.csr_matrix((np.arange(1, A.nnz + 1, dtype=np.float64), A.indices, A.indptr),
                            shape=A.shape)
        tag = tag[self._q][:, self._q]
        tag.sort_indices()
        self._gather = tag.data.astype(np.int64) - 1
        self._pindices, self._pindptr = tag.indices, tag.indptr

    def solve(self, b):
        x = np.empty_like(b)
        x[self._q] = self._lu.solve(b[self._q])
        return x


class _SymTriangle:
    """A symmetric matrix held as one CSR triangle: what the residual check and the
    diagnostics need (``@``, ``data``, ``nnz``, ``indptr``, ``diagonal()``) without
    assembling the full matrix a second time."""

    def __init__(self, data, indices, indptr, shape):
        self.data, self.indices, self.indptr, self.shape = data, indices, indptr, shape
        self.nnz = 2 * data.shape[0] - shape[0]

    def __matmul__(self, x):
        return sym_matvec_triangle(self.indptr, self.indices, self.data, np.ascontiguousarray(x))

    def diagonal(self):
        return sp.csr_matrix((self.data, self.indices, self.indptr), shape=self.shape).diagonal()


class _RawCSC:
    """The attributes qdldl reads from a CSC matrix (data, indices, indptr, shape, nnz),
    without scipy's per-construction format checks; used for the per-step ``update`` only
    (the first factorization of a pattern gets a real scipy matrix). Tested against scipy
    input in tests/unit/test_solvers.py."""

    def __init__(self, data, indices, indptr, shape):
        self.data, self.indices, self.indptr, self.shape, self.nnz = data, indices, indptr, shape, data.shape[0]


class _QDLDL(_Factor):
    """qdldl LDL^T. The pivots (the SPD check) are inspected when a pattern is first
    factored; while the pattern holds, later matrices are sums of the same positive
    definite drag and positive semi-definite pair blocks (every interaction's blocks are
    tested PSD), so they stay SPD by construction and the per-step copy of the factors is
    skipped (``check_every`` > 1; set 1 to check every factorization). A NaN is still
    caught every step (matrix entries and the residual check)."""

    name = "qdldl"

    def __init__(self, check_every: int = 1):
        super().__init__()
        self._mod = _import_optional("qdldl")
        self._solver = None
        self.check_every = int(check_every)
        self._count = 0

    def factor(self, system):
        pat, data = system.values(triangle=-1)  # lower CSR arrays = the upper CSC arrays
        shape = (3 * system.n, 3 * system.n)
        A = _SymTriangle(data, pat.indices, pat.indptr, shape)
        _check_matrix_finite(A, system, self.name)
        reused = pat is self._pat and self._solver is not None
        try:
            if reused:
                self._solver.update(_RawCSC(data, pat.indices, pat.indptr, shape), upper=True)
            else:
                self._solver = None
                U = sp.csc_matrix((data, pat.indices, pat.indptr), shape=shape)
                self._solver = self._mod.Solver(U, upper=True)
                self._pat = system.pattern(triangle=-1)
        except RuntimeError as exc:  # zero pivot
            self._pat = None
            raise _not_spd(system, A, self.name, f"QDLDL: {exc}") from exc
        self._count += 1
        if not reused or (self.check_every > 0 and self._count % self.check_every == 0):
            d = self._solver.factors()[1]  # the D of L D L^T; LDL^T accepts indefinite A
            if not np.all(d > 0):  # also catches NaN (update does not raise)
                k = int(np.flatnonzero(~(d > 0))[0])
                raise _not_spd(system, A, self.name, f"pivot D[{k}] = {d[k]:.3g} (permuted order)")
        return A, reused

    def solve(self, b):
        return self._solver.solve(b)


class _Cholespy(_Factor):
    name = "cholespy"

    def __init__(self):
        super().__init__()
        self._mod = _import_optional("cholespy")

    def factor(self, system):
        A = system.matrix()
        _check_matrix_finite(A, system, self.name)
        low = system.matrix(triangle=-1)  # CHOLMOD reads one triangle
        m = A.shape[0]
        try:
            self._chol = self._mod.CholeskySolverD(
                m, low.indptr.astype(np.int32, copy=False),
                low.indices.astype(np.int32, copy=False), low.data, self._mod.MatrixType.CSR)
        except (ValueError, RuntimeError) as exc:
            raise _not_spd(system, A, self.name, f"CHOLMOD: {exc}") from exc
        return A, False

    def solve(self, b):
        x = np.zeros_like(b)
        self._chol.solve(np.ascontiguousarray(b), x)
        return x


def particle_ordering(n, pi, pj) -> np.ndarray:
    """A fill-reducing order of the particles for the block factorization: ``perm`` (N,), the
    particle eliminated k-th. Approximate minimum degree (qdldl's AMD, applied to the
    particle graph: one vertex per particle, one edge per listed pair), else SciPy's reverse
    Cuthill-McKee when qdldl is not installed (more fill, still correct)."""
    pi = np.ascontiguousarray(pi, dtype=np.int64)
    pj = np.ascontiguousarray(pj, dtype=np.int64)
    indptr, indices, data = BL.graph_upper(n, pi, pj)
    M = sp.csc_matrix((data, indices.astype(np.int32), indptr.astype(np.int32)), shape=(n, n))
    try:
        mod = importlib.import_module("qdldl")
    except ImportError:
        from scipy.sparse.csgraph import reverse_cuthill_mckee

        return np.asarray(reverse_cuthill_mckee((M + M.T).tocsr(), symmetric_mode=True), dtype=np.int64)
    # the diagonally dominant matrix on the graph: qdldl orders it by AMD on its pattern
    return np.asarray(mod.Solver(M, upper=True).factors()[2], dtype=np.int64)


class BlockSymbolic:
    """What a block factorization keeps while the pair list holds (one neighbour-list build):
    the particle order, the permuted upper block pattern, the elimination tree, the column
    pointers and row patterns of L (:mod:`activesusp._kernels.blockldl`), and the work arrays
    of the numeric factorization. Built in O(P log P) once per pattern."""

    def __init__(self, n, pi, pj):
        n = int(n)
        pi = np.ascontiguousarray(pi, dtype=np.int64)
        pj = np.ascontiguousarray(pj, dtype=np.int64)
        self.n, self.pi, self.pj = n, pi, pj
        self.perm = particle_ordering(n, pi, pj)
        self.pinv = np.empty_like(self.perm)
        self.pinv[self.perm] = np.arange(n, dtype=np.int64)
        self.Ap, self.Ai, self.Apair, self.Aflip = BL.block_pattern(n, pi, pj, self.pinv)
        self.pslot, self.pflip = BL.pair_slots(self.Apair, self.Aflip)
        self.parent, _, self.Lp = BL.block_etree(n, self.Ap, self.Ai)
        self.Rp, self.Rc, self.Rs, self.Li = BL.block_rows(n, self.Ap, self.Ai, self.parent, self.Lp)
        nnz = int(self.Lp[-1])
        self.Lx = np.empty((nnz, 3, 3))
        self.Dinv = np.empty((n, 3, 3))
        self.Adiag = np.empty((n, 3, 3))
        self.Ax = np.empty((pi.shape[0], 3, 3))
        self.y = np.zeros((n, 3, 3))
        self.z = np.empty((n, 3))
        self.w = np.empty((n, 3))
        self._work = None
        self._reuse = None

    @property
    def nnz_L(self) -> int:
        """Off-diagonal 3 x 3 blocks of L."""
        return int(self.Lp[-1])

    def factor(self, diag, blocks) -> int:
        """Assemble and factor; -1 on success, else the permuted index of a block that is not
        positive definite."""
        BL.assemble_blocks(diag, blocks, self.pi, self.pj, self.perm, self.pinv, self.Apair, self.Aflip,
                           self.Adiag, self.Ax)
        return self.factor_assembled()

    def assemble(self, diag, blocks) -> None:
        """Assemble a matrix on this pattern into ``Adiag, Ax`` without factoring it (the factor
        ``Lx, Dinv`` of an earlier matrix stays: :meth:`pcg` uses it as preconditioner)."""
        BL.assemble_blocks(diag, blocks, self.pi, self.pj, self.perm, self.pinv, self.Apair, self.Aflip,
                           self.Adiag, self.Ax)

    def pcg(self, b, rtol, maxit):
        """(x, iterations) for the assembled matrix by CG preconditioned with the held factor
        (``_kernels.blockldl.block_pcg``: iterations -1 not converged, -2 not SPD)."""
        m = 3 * self.n
        x = np.empty(m)
        if self._work is None:
            self._work = tuple(np.empty(m) for _ in range(4))
        r, p, q, s = self._work
        it = BL.block_pcg(self.n, self.perm, self.Lp, self.Li, self.Lx, self.Dinv, self.Adiag, self.Ap, self.Ai,
                          self.Ax, np.ascontiguousarray(b, dtype=np.float64), x, float(rtol), int(maxit), self.z,
                          self.w, r, p, q, s)
        return x, int(it)

    @property
    def reuse_iterations(self) -> int:
        """``_kernels.blockldl.reuse_iterations`` of this pattern (0: reuse never pays)."""
        if self._reuse is None:
            self._reuse = int(BL.reuse_iterations(self.n, self.Lp, self.pi.shape[0]))
        return self._reuse

    def factor_assembled(self) -> int:
        """Factor the values already in ``Adiag, Ax`` (what :meth:`factor` does after its
        assembly; the compiled step adds its pair blocks there directly)."""
        return int(BL.block_factor(self.n, self.Ap, self.Ai, self.Adiag, self.Ax, self.Rp, self.Rc, self.Rs, self.Lp,
                                   self.Li, self.Lx, self.Dinv, self.y))

    def solve(self, b):
        x = np.empty(3 * self.n)
        BL.block_solve(self.n, self.perm, self.Lp, self.Li, self.Lx, self.Dinv, b, x, self.z)
        return x


class _BlockOperator:
    """The symmetric matrix as its blocks: what the residual check and the diagnostics read
    (``@``, ``nnz``, ``diagonal()``) without assembling a scipy matrix."""

    def __init__(self, diag, blocks, pi, pj):
        self.diag, self.blocks, self.pi, self.pj = diag, blocks, pi, pj
        n = diag.shape[0]
        self.shape = (3 * n, 3 * n)
        self.nnz = 9 * (n + 2 * pi.shape[0])

    def __matmul__(self, x):
        y = np.empty(self.shape[0])
        BL.block_matvec(self.diag, self.blocks, self.pi, self.pj, np.ascontiguousarray(x, dtype=np.float64), y)
        return y

    def diagonal(self):
        d = np.array(np.diagonal(self.diag, axis1=1, axis2=2))
        for p, (i, j) in enumerate(zip(self.pi, self.pj)):
            d[i] += np.diagonal(self.blocks[p, :3, :3])
            d[j] += np.diagonal(self.blocks[p, 3:, 3:])
        return d.reshape(-1)


class _BlockLDL(_Factor):
    """Block LDL^T with 3 x 3 blocks on the particle graph (:mod:`activesusp._kernels.blockldl`):
    the ordering and the elimination tree are computed once per pattern, the numeric
    factorization every step; every factorization checks that each pivot block is positive
    definite (a 3 x 3 Cholesky), so SPD is checked on every step at no extra cost."""

    name = "blockldl"

    def __init__(self):
        super().__init__()
        self._sym = None

    def factor(self, system):
        n = system.n
        diag = np.ascontiguousarray(system.diag, dtype=np.float64)
        pi, pj, blocks = system._pairs()
        A = _BlockOperator(diag, blocks, pi, pj)
        bad = ~np.isfinite(diag).all(axis=(1, 2))
        badp = ~np.isfinite(blocks).all(axis=(1, 2))
        if bad.any() or badp.any():
            k = int(np.flatnonzero(bad)[0]) if bad.any() else int(pi[np.flatnonzero(badp)[0]])
            raise SolverError(
                f"{self.name}: the resistance matrix has non-finite entries (first at particle {k}; "
                f"N={n}, P={pi.shape[0]}). A one-body or pair block is NaN/inf: regularize the lubrication "
                "gap (minimum gap), check the drag radii, or reduce the time step.")
        pat = system.pattern_token()
        reused = self._sym is not None and pat is self._pat
        if not reused:
            self._sym = BlockSymbolic(n, pi, pj)
            self._pat = pat
        k = self._sym.factor(diag, blocks)
        if k >= 0:
            raise _not_spd(system, A, self.name,
                           f"pivot block of particle {int(self._sym.perm[k])} is not positive definite")
        return A, reused

    def solve(self, b):
        return self._sym.solve(b)

    def reuse(self, system, b, rtol, maxit):
        """(x, A, iterations) of ``system`` by CG preconditioned with the held factor, if the
        pattern is the held one and CG converges within ``maxit``; None otherwise (then factor:
        the factorization also diagnoses non-finite or indefinite matrices). The held factor is
        kept (the next solve may reuse it again)."""
        if self._sym is None or system.pattern_token() is not self._pat or maxit < 1:
            return None
        diag = np.ascontiguousarray(system.diag, dtype=np.float64)
        pi, pj, blocks = system._pairs()
        if not (np.isfinite(diag).all() and np.isfinite(blocks).all()):
            return None
        self._sym.assemble(diag, blocks)
        x, it = self._sym.pcg(b, rtol, maxit)
        if it < 0:
            return None
        return x, _BlockOperator(diag, blocks, pi, pj), it


_BACKENDS = {"superlu": _SuperLU, "qdldl": _QDLDL, "cholespy": _Cholespy, "blockldl": _BlockLDL}


def _make_factor(backend, spd_check_every=1):
    if backend == "auto":
        backend = available_backends()[0]
    if backend not in _BACKENDS:
        raise ValueError(f"unknown backend {backend!r}; choose one of {sorted(_BACKENDS)} "
                         f"or 'auto' (installed: {available_backends()})")
    return _BACKENDS[backend](spd_check_every) if backend == "qdldl" else _BACKENDS[backend]()


# ------------------------------------------------------------------------------ solvers

class Solver(ABC):
    """Interface: ``solve(system, rhs, x0=None) -> x`` (same shape as ``rhs``) and
    ``info`` (:class:`SolveInfo` of the last call). ``check_tol`` bounds the relative
    residual accepted; above it :class:`SolverError` is raised."""

    def __init__(self, check_tol: float = 1e-8):
        self.check_tol = float(check_tol)
        self.info = SolveInfo(backend="none")
        self._pattern_cache = None

    def _adopt(self, system):
        """Share the pattern of the previous system with a fresh one (same pairs)."""
        system.adopt_pattern(self._pattern_cache)
        system.pattern_token()
        self._pattern_cache = system._cache

    @abstractmethod
    def solve(self, system: ResistanceSystem, rhs, x0=None):
        """Solve ``system.matrix() @ x = rhs``; ``x0`` is a starting guess (used by CG)."""

    def _finish(self, system, A, x, b, rhs, info, what_to_change):
        if not np.all(np.isfinite(x)):
            raise SolverError(f"{info.backend}: solution has NaN/inf "
                              f"({_describe(system, A, info.backend)}). {what_to_change}")
        info.residual = _residual(A, x, b)
        self.info = info
        if not info.residual <= self.check_tol:
            raise SolverError(
                f"{info.backend}: relative residual {info.residual:.3g} > check_tol "
                f"{self.check_tol:.1g} ({_describe(system, A, info.backend)}). "
                f"{what_to_change}")
        return x.reshape(np.shape(rhs))


class DiagonalSolver(Solver):
    """Drag only: ``x = rhs / diag`` per unknown; no sparse matrix is built.

    Refuses (SolverError) a system with pair blocks, a ``diag`` whose 3 x 3 blocks have
    non-zero off-diagonal entries, and non-positive or non-finite diagonal entries.
    """

    def solve(self, system, rhs, x0=None):
        if system.has_pairs:
            raise SolverError(
                f"DiagonalSolver: system has {system.n_pairs} pair resistance blocks; "
                "use DirectSolver() or auto_solver(has_pair_resistance=True, n=...)")
        b = _flat_rhs(system, rhs)
        diag = np.ascontiguousarray(system.diag, dtype=np.float64)
        x = np.empty_like(b)
        status = diagonal_solve(diag, b, x)
        if status >= 0:
            i, code = divmod(status, 3)
            if code == 0:
                raise SolverError(
                    f"DiagonalSolver: one-body drag of particle {i} is {np.diagonal(diag[i]).tolist()}; it "
                    "must be positive and finite (radius > 0, viscosity > 0)")
            raise SolverError(
                f"DiagonalSolver: one-body block of particle {i} is not diagonal "
                f"({diag[i].tolist()}); an interaction couples x, y, omega: use DirectSolver()")
        self.info = SolveInfo(backend="diagonal", residual=0.0)
        return x.reshape(np.shape(rhs))


class DirectSolver(Solver):
    """Sparse SPD factorization of every step's matrix, reusing what the backend allows.

    backend: "auto" (the fastest: blockldl), "blockldl", "qdldl", "superlu", "cholespy".
    What is reused while ``system.pattern_key`` is unchanged: blockldl and qdldl the whole
    symbolic analysis (ordering, elimination tree, factor pattern); superlu the ordering
    only; cholespy nothing (see the module docstring).
    """

    #: the relative residual a reused factor's CG solve reaches (the direct solve's ~1e-15 is
    #: not needed: 1e-12 is four orders under the integration error of a step)
    REUSE_RTOL = 1e-12

    def __init__(self, backend: str = "auto", check_tol: float = 1e-8, spd_check_every: int = 1,
                 reuse: str | int = "never"):
        super().__init__(check_tol)
        self._factor = _make_factor(backend, spd_check_every)
        self.backend = self._factor.name
        if not (reuse in ("auto", "never") or (isinstance(reuse, int) and not isinstance(reuse, bool) and reuse >= 0)):
            raise ValueError(f"DirectSolver(reuse={reuse!r}): 'auto', 'never' or a number of CG iterations >= 0")
        self.reuse = reuse
        #: reused-factor solves that converged, and those that fell back to a factorization
        self.reused = 0
        self.reuse_fallbacks = 0

    @property
    def reuses_factor(self) -> bool:
        """Whether a predictor's solve may reuse the step's factor (blockldl only)."""
        return isinstance(self._factor, _BlockLDL) and self.reuse != "never" and self.reuse != 0

    def reuse_limit(self) -> int:
        """The CG iterations a reused factor may take on the held pattern (0: factor)."""
        if not self.reuses_factor or self._factor._sym is None:
            return 0
        return self._factor._sym.reuse_iterations if self.reuse == "auto" else int(self.reuse)

    def solve(self, system, rhs, x0=None, reuse=False):
        """``reuse`` (the solver's option, off by default): this is the predictor's solve of a
        step whose start was factored on the same pattern: CG preconditioned with that factor
        (:meth:`reuse_limit` iterations at most, to ``REUSE_RTOL``), else a factorization as
        always. ``reuse="auto"`` takes the limit from the pattern's estimated factorization cost
        (``_kernels.blockldl.reuse_iterations``: 0 where it cannot pay), an int fixes it.
        Measured (issue 13, benchmarks/scaling/factor_reuse.txt, reuse_ab.txt): a one-step-old
        factor takes 4-6 iterations at phi 0.5-0.7 (T~_A 20), 11-16 at T~_A 110, and the
        factorization costs ~4 iterations at phi 0.5, ~15 at phi 0.7; whole steps at N = 3000:
        0.84x the time with the plain frictional contact at phi 0.7, but 1.17x (phi 0.7) and
        1.35x (phi 0.6) with the study's contact dashpot, where contacts that open or close
        within the step change the matrix too much for CG to converge in time (most
        predictor solves fall back). Hence not the default."""
        b = _flat_rhs(system, rhs)
        self._adopt(system)
        got = None
        if reuse and self.reuses_factor:
            got = self._factor.reuse(system, b, self.REUSE_RTOL, self.reuse_limit())
            if got is not None:
                self.reused += 1
            elif self.reuse_limit() > 0:
                self.reuse_fallbacks += 1
        if got is not None:
            x, A, it = got
            info = SolveInfo(backend=self.backend, iterations=it, refactorized=False, reused_symbolic=True)
        else:
            A, reused = self._factor.factor(system)
            x = self._factor.solve(b)
            info = SolveInfo(backend=self.backend, refactorized=True, reused_symbolic=reused)
        # b^T x = x^T A x >= 0 for SPD A (a cheap necessary check; the bound allows round-off
        # and underflow of a tiny b, where the product can come out as exactly 0)
        dissipation = float(x @ b)
        if not dissipation >= -1e-12 * float(np.linalg.norm(x)) * float(np.linalg.norm(b)):
            raise _not_spd(system, A, self.backend, f"x^T A x = b^T x = {dissipation:.3g} < 0")
        return self._finish(system, A, x, b, rhs, info,
                            "The matrix is (nearly) singular: check for particles without "
                            "drag, huge lubrication blocks (minimum gap too small) or "
                            "try another backend.")


class CGSolver(Solver):
    """Preconditioned conjugate gradient with a lagging factorization as preconditioner.

    * warm start: from ``x0``, or (``x0=None``) from this solver's previous solution when
      the size matches; the step-to-step change of the velocities is small.
    * preconditioner: the factorization (``preconditioner`` backend, as in
      :class:`DirectSolver`) of an *earlier* matrix. It is refreshed (refactored on the
      current matrix, at the start of the next solve) when a solve took more than
      ``max_iter_before_refresh`` iterations; immediately if CG fails to converge within
      ``maxiter`` (the solve is then retried once with the fresh factor, which converges in
      one or two iterations).
    * the threshold is absolute, not "2x the count after refresh": right after a refresh
      the count is 1 (exact preconditioner), so a relative rule would refactor nearly every
      step. Its default (``None``) is the measured ratio refactorization time / CG iteration
      time of the backend (benchmarks/solvers/results.md): qdldl 6, superlu 15, cholespy
      40, i.e. refresh once the iterations cost about as much as a refactorization.
    * a changed pair pattern (same N) keeps the old factor: it is still a valid SPD
      preconditioner, and it is refreshed by the same rule.
    * ``rtol`` (default 1e-10) is the CG stopping tolerance on ||r|| / ||b||.

    Measured: even a one-step-old factor needs 6-11 iterations at rtol 1e-10 (lubrication
    blocks ~1/h change by O(1) for the closest pairs in one step) and a ten-step-old one
    16-61, so CG is not faster than :class:`DirectSolver` with qdldl at any N tested
    (500-30000, and 1e5 by hand); it is an option, not the default.
    """

    _REFRESH_ITERS = {"blockldl": 4, "qdldl": 6, "superlu": 15, "cholespy": 40}

    def __init__(self, preconditioner: str = "auto", rtol: float = 1e-10, maxiter: int = 200,
                 max_iter_before_refresh: int | None = None, check_tol: float = 1e-8):
        super().__init__(check_tol)
        self._factor = _make_factor(preconditioner)
        self.backend = "cg+" + self._factor.name
        self.rtol, self.maxiter = float(rtol), int(maxiter)
        if max_iter_before_refresh is None:
            max_iter_before_refresh = self._REFRESH_ITERS[self._factor.name]
        self.max_iter_before_refresh = int(max_iter_before_refresh)
        self._size = None  # size of the factored matrix; None: no factor yet
        self._stale = True
        self._last_x = None
        self.n_refresh = 0

    def _refresh(self, system):
        A, reused = self._factor.factor(system)
        self._size, self._stale = A.shape[0], False
        self.n_refresh += 1
        return A, reused

    def solve(self, system, rhs, x0=None):
        b = _flat_rhs(system, rhs)
        self._adopt(system)
        info = SolveInfo(backend=self.backend)
        if self._stale or self._size != b.size:
            A, info.reused_symbolic = self._refresh(system)
            info.refactorized = True
        else:
            A = system.matrix()
            _check_matrix_finite(A, system, self.backend)
        if x0 is not None:
            x = np.array(x0, dtype=np.float64).reshape(-1)
        elif self._last_x is not None and self._last_x.size == b.size:
            x = self._last_x.copy()
        else:
            x = np.zeros_like(b)
        x, it, ok = _pcg(A, b, x, self._factor.solve, self.rtol, self.maxiter, system,
                         self.backend)
        info.iterations = it
        if not ok and not info.refactorized:  # lagging preconditioner too far off
            A, info.reused_symbolic = self._refresh(system)
            info.refactorized = True
            x, it2, ok = _pcg(A, b, x, self._factor.solve, self.rtol, self.maxiter, system,
                              self.backend)
            info.iterations += it2
        if info.iterations > self.max_iter_before_refresh:
            self._stale = True
        x = self._finish(system, A, x, b, rhs, info,
                         f"CG did not reach rtol={self.rtol:g} in maxiter={self.maxiter}: "
                         "the matrix is ill-conditioned or not SPD; use DirectSolver().")
        self._last_x = x.reshape(-1).copy()
        return x


def _pcg(A, b, x, apply_m, rtol, maxiter, system, backend):
    """Preconditioned CG on A x = b from x; returns (x, iterations, converged).

    Stops when ||r|| <= rtol ||b|| (the recurrence residual, re-checked by the caller on
    the true residual). A non-positive curvature p^T A p raises SolverError (A not SPD).
    """
    bn = np.linalg.norm(b)
    if bn == 0:
        return np.zeros_like(b), 0, True
    r = b - A @ x
    target = rtol * bn
    if np.linalg.norm(r) <= target:
        return x, 0, True
    z = apply_m(r)
    p = z.copy()
    rz = float(r @ z)
    for k in range(1, maxiter + 1):
        Ap = A @ p
        pAp = float(p @ Ap)
        if not pAp > 0:
            raise _not_spd(system, A, backend, f"CG curvature p^T A p = {pAp:.3g} at "
                           f"iteration {k}")
        alpha = rz / pAp
        x += alpha * p
        r -= alpha * Ap
        if np.linalg.norm(r) <= target:
            return x, k, True
        z = apply_m(r)
        rz_new = float(r @ z)
        p *= rz_new / rz
        p += z
        rz = rz_new
    return x, maxiter, False


def auto_solver(has_pair_resistance: bool, n: int, **kwargs) -> Solver:
    """The cheapest valid solver for a problem of ``n`` particles.

    * no pair resistance: :class:`DiagonalSolver` (no matrix at all);
    * otherwise :class:`DirectSolver` with the fastest backend, at every N: blockldl (the
      block factorization of :mod:`activesusp._kernels.blockldl`, 4-6x faster than qdldl's
      refactorization on the same matrices), then qdldl (numeric refactorization on a
      reused symbolic analysis, 3-6x faster per step than SuperLU with a reused ordering),
      then scipy's SuperLU (faster per step than cholespy, which reuses nothing).

    Why never CG (benchmarks/solvers/results.md, N = 500 ... 30000, and a check at 1e5):
    a lagging preconditioner needs 6-11 iterations at rtol 1e-10 one step later and 16-61
    ten steps later, and each iteration (matvec + two triangular solves) costs 1/6 (qdldl)
    to 1/15 (superlu) of a refactorization. At best (one-step-old factor) CG ties the qdldl
    step; averaged over a refresh cycle it loses, for every backend. In 2D with AMD the
    fill stays small (nnz(L) < nnz(A) measured), so memory does not force an iterative
    method in this range either. ``n`` is kept in the signature for
    that decision; ``kwargs`` go to the solver's constructor.

    The simulation's matrices are SPD by construction (positive drag plus PSD pair blocks),
    so the qdldl pivots (a copy of the factor, ~6% of a step) are inspected when a pair
    pattern is first factored and then every 16th factorization (``spd_check_every=16``:
    ~0.4% of the time; a plugin writing a non-PSD block is caught within 16 steps), and
    every solve checks ``x^T b = x^T A x > 0`` and the residual; a NaN is caught every step.
    """
    if not has_pair_resistance:
        return DiagonalSolver(**kwargs)
    backend = available_backends()[0]
    if backend == "qdldl":
        kwargs.setdefault("spd_check_every", 16)
    return DirectSolver(backend=backend, **kwargs)
