"""Plain NumPy reference of the block LDL^T (:mod:`activesusp._kernels.blockldl`).

Dense and obvious: the matrix is assembled as a dense 3N x 3N array (the assembly's reference,
``A_ij`` from the pair blocks as docs/internals.md defines them), permuted by the particle order, and factored
block by block with the textbook recurrence ``D_k = A_kk - sum_{c<k} L_kc D_c L_kc^T``,
``L_ik = (A_ik - sum_{c<k} L_ic D_c L_kc^T) D_k^-1`` (Golub & Van Loan, Matrix Computations,
4th ed., section 4.1, the LDL^T factorization by blocks). O(N^3): for tests only.
"""

from __future__ import annotations

import numpy as np

from .reference_assembly import dense_matrix as _dense


def dense_matrix(diag, blocks, pi, pj) -> np.ndarray:
    """The 3N x 3N resistance matrix (:func:`activesusp.testing.reference_assembly.dense_matrix`)."""
    return _dense(diag.shape[0], diag, blocks, pi, pj)


def block_ldl(A: np.ndarray, perm: np.ndarray):
    """``(L, D)`` of the permuted matrix ``A[q][:, q]`` (q the unknowns of ``perm``'s particles in
    order): ``L`` (N, N, 3, 3) block unit lower triangular, ``D`` (N, 3, 3)."""
    n = perm.shape[0]
    q = (3 * perm[:, None] + np.arange(3)[None, :]).reshape(-1)
    M = A[np.ix_(q, q)]
    blk = M.reshape(n, 3, n, 3).transpose(0, 2, 1, 3)
    L = np.zeros((n, n, 3, 3))
    D = np.zeros((n, 3, 3))
    for k in range(n):
        D[k] = blk[k, k] - sum((L[k, c] @ D[c] @ L[k, c].T for c in range(k)), np.zeros((3, 3)))
        L[k, k] = np.eye(3)
        Dk_inv = np.linalg.inv(D[k])
        for i in range(k + 1, n):
            s = blk[i, k] - sum((L[i, c] @ D[c] @ L[k, c].T for c in range(k)), np.zeros((3, 3)))
            L[i, k] = s @ Dk_inv
    return L, D


def block_solve(L, D, perm, b) -> np.ndarray:
    """x = A^-1 b from the factors of :func:`block_ldl` (b (3N,), original order)."""
    n = perm.shape[0]
    q = (3 * perm[:, None] + np.arange(3)[None, :]).reshape(-1)
    Ld = L.transpose(0, 2, 1, 3).reshape(3 * n, 3 * n)
    Dd = np.zeros((3 * n, 3 * n))
    for k in range(n):
        Dd[3 * k:3 * k + 3, 3 * k:3 * k + 3] = D[k]
    z = np.linalg.solve(Ld, b[q])
    w = np.linalg.solve(Dd, z)
    xq = np.linalg.solve(Ld.T, w)
    x = np.empty_like(b)
    x[q] = xq
    return x
