"""Block LDL^T of the resistance matrix on a fixed elimination tree (numba kernels, plain arrays).

The 3N x 3N resistance matrix is block sparse: particle ``i`` owns the 3 x 3 block of
(x, y, omega), and the off-diagonal blocks are those of the listed pairs. Factoring it as
``A = L D L^T`` with *3 x 3 blocks* (L block unit lower triangular, D block diagonal and SPD)
is the scalar up-looking algorithm of QDLDL (Stellato, Banjac, Goulart, Bemporad, Boyd,
"OSQP: an operator splitting solver for quadratic programs", Math. Prog. Comp. 12 (2020);
T. A. Davis, "Direct Methods for Sparse Linear Systems", SIAM 2006, sections 4.1-4.5: the
elimination tree, the row pattern as its reach, the up-looking factorization) applied to
blocks: the same tree and row patterns, each scalar operation a 3 x 3 product. The index
work is then done once per block instead of once per entry (9x less), and the arithmetic
runs as short dense loops.

The ordering (a fill-reducing permutation of the particles) and the elimination tree belong
to the pair pattern and are computed once per neighbour-list build (:func:`block_pattern`,
:func:`block_etree`)
as are the row patterns of L (:func:`block_rows`);
every step then only assembles values (:func:`assemble_blocks`) and
factors (:func:`block_factor`), and every solve is two block triangular sweeps
(:func:`block_solve`).

Derivation (row k, up-looking). With ``y_c = D_c L_kc^T`` the k-th block column of the upper
triangle satisfies ``A_ik = y_i + sum_{c<i} L_ic y_c`` (i < k): a sparse forward substitution
over the reach of the nonzeros of column k in the elimination tree, taken in topological
order. Then ``L_kc = y_c^T D_c^-1`` and ``D_k = A_kk - sum_c L_kc y_c``. Each D_k is inverted
by its Cholesky factor: a non-positive pivot means A is not SPD (the caller's diagnostic).

Storage. Permuted particle order ``q`` (``perm[q]`` = original particle, ``pinv`` the
inverse). Upper block CSC: column ``k`` holds its rows ``Ai[Ap[k]:Ap[k+1]]`` (< k) with the
pair ``Apair`` and whether the stored block is the pair's ij part (``Aflip = 0``: the row
particle is ``pi``) or its transpose (1). L: block CSC ``Lp, Li, Lx (nnzL, 3, 3)``
``Dinv``
(N, 3, 3). The plain NumPy reference is :func:`activesusp.testing.reference_ldl.block_ldl`.
"""

from __future__ import annotations

import numpy as np
from numba import njit


@njit(cache=True)
def block_pattern(n, pi, pj, pinv):
    """Upper block CSC of the permuted pair pattern: ``(Ap (n+1,), Ai (P,), Apair (P,), Aflip (P,))``.

    Every pair gives one off-diagonal block in the upper triangle, at row min(pinv[i], pinv[j])
    of column max(...)
    rows are sorted within each column.
    """
    npair = pi.shape[0]
    count = np.zeros(n + 1, dtype=np.int64)
    for p in range(npair):
        a, b = pinv[pi[p]], pinv[pj[p]]
        count[max(a, b)] += 1
    Ap = np.zeros(n + 1, dtype=np.int64)
    for k in range(n):
        Ap[k + 1] = Ap[k] + count[k]
    fill = Ap[:n].copy()
    Ai = np.empty(npair, dtype=np.int64)
    Apair = np.empty(npair, dtype=np.int64)
    Aflip = np.empty(npair, dtype=np.int64)
    for p in range(npair):
        a, b = pinv[pi[p]], pinv[pj[p]]
        col, row = max(a, b), min(a, b)
        s = fill[col]
        fill[col] += 1
        Ai[s] = row
        Apair[s] = p
        Aflip[s] = 0 if a < b else 1
    for k in range(n):  # sort the rows of each column: insertion sort (a handful of entries)
        for t in range(Ap[k] + 1, Ap[k + 1]):
            r, p, f = Ai[t], Apair[t], Aflip[t]
            u = t - 1
            while u >= Ap[k] and Ai[u] > r:
                Ai[u + 1], Apair[u + 1], Aflip[u + 1] = Ai[u], Apair[u], Aflip[u]
                u -= 1
            Ai[u + 1], Apair[u + 1], Aflip[u + 1] = r, p, f
    return Ap, Ai, Apair, Aflip


@njit(cache=True)
def graph_upper(n, pi, pj):
    """The upper triangle, as CSC arrays ``(indptr, indices, data)`` with sorted rows, of the
    particle graph's matrix ``(degree + 1) I - adjacency``: diagonally dominant, so SPD
    a
    factorization package orders it by its pattern (the particle ordering of
    :func:`activesusp.solve.particle_ordering`)."""
    npair = pi.shape[0]
    deg = np.zeros(n, dtype=np.int64)
    count = np.ones(n + 1, dtype=np.int64)  # the diagonal
    count[n] = 0
    for p in range(npair):
        deg[pi[p]] += 1
        deg[pj[p]] += 1
        count[max(pi[p], pj[p])] += 1
    indptr = np.zeros(n + 1, dtype=np.int64)
    for k in range(n):
        indptr[k + 1] = indptr[k] + count[k]
    fill = indptr[:n].copy()
    indices = np.empty(indptr[n], dtype=np.int64)
    data = np.empty(indptr[n])
    for p in range(npair):
        c, r = max(pi[p], pj[p]), min(pi[p], pj[p])
        indices[fill[c]] = r
        data[fill[c]] = -1.0
        fill[c] += 1
    for k in range(n):  # the diagonal last: the largest row of its column
        indices[fill[k]] = k
        data[fill[k]] = deg[k] + 1.0
        for t in range(indptr[k] + 1, fill[k]):  # sort the off-diagonal rows
            r = indices[t]
            u = t - 1
            while u >= indptr[k] and indices[u] > r:
                indices[u + 1] = indices[u]
                u -= 1
            indices[u + 1] = r
    return indptr, indices, data


@njit(cache=True)
def block_etree(n, Ap, Ai):
    """Elimination tree ``parent`` (-1 at a root) and the block count of every column of L
    ``Lnz`` (QDLDL_etree on blocks). Returns ``(parent, Lnz, Lp)``."""
    parent = np.full(n, -1, dtype=np.int64)
    Lnz = np.zeros(n, dtype=np.int64)
    work = np.full(n, -1, dtype=np.int64)
    for k in range(n):
        work[k] = k
        for s in range(Ap[k], Ap[k + 1]):
            i = Ai[s]
            while work[i] != k:
                if parent[i] == -1:
                    parent[i] = k
                Lnz[i] += 1
                work[i] = k
                i = parent[i]
    Lp = np.zeros(n + 1, dtype=np.int64)
    for k in range(n):
        Lp[k + 1] = Lp[k] + Lnz[k]
    return parent, Lnz, Lp


@njit(cache=True)
def pair_slots(Apair, Aflip):
    """The inverse of :func:`block_pattern`'s slot map: ``(pslot, pflip)`` (P,), the slot of
    each pair in ``Ax`` and whether its stored block is the transpose (the row particle is
    ``pj``): what a kernel needs to add a pair block straight into the permuted matrix."""
    P = Apair.shape[0]
    pslot = np.empty(P, dtype=np.int64)
    pflip = np.empty(P, dtype=np.int64)
    for s in range(P):
        pslot[Apair[s]] = s
        pflip[Apair[s]] = Aflip[s]
    return pslot, pflip


@njit(cache=True)
def start_assembly(diag, perm, Adiag, Ax):
    """``Adiag`` = the one-body blocks in the permuted order, ``Ax`` = 0: the matrix before the
    pair blocks are added into it (``lubrication_assembled``, ``jo_dashpot_assembled``)."""
    n = diag.shape[0]
    for q in range(n):
        i = perm[q]
        for a in range(3):
            for b in range(3):
                Adiag[q, a, b] = diag[i, a, b]
    for s in range(Ax.shape[0]):
        for a in range(3):
            for b in range(3):
                Ax[s, a, b] = 0.0


@njit(cache=True)
def assemble_blocks(diag, blocks, pi, pj, perm, pinv, Apair, Aflip, Adiag, Ax):
    """Values of the permuted block matrix: ``Adiag`` (N, 3, 3) the diagonal blocks (one-body
    ``diag`` plus the ii / jj parts of the pair blocks), ``Ax`` (P, 3, 3) the off-diagonal
    upper blocks in the order of :func:`block_pattern` (the pair's ij part, or its transpose)."""
    start_assembly(diag, perm, Adiag, Ax)
    for p in range(pi.shape[0]):
        qi, qj = pinv[pi[p]], pinv[pj[p]]
        for a in range(3):
            for b in range(3):
                Adiag[qi, a, b] += blocks[p, a, b]
                Adiag[qj, a, b] += blocks[p, 3 + a, 3 + b]
    for s in range(Apair.shape[0]):
        p = Apair[s]
        if Aflip[s] == 0:
            for a in range(3):
                for b in range(3):
                    Ax[s, a, b] = blocks[p, a, 3 + b]
        else:
            for a in range(3):
                for b in range(3):
                    Ax[s, a, b] = blocks[p, b, 3 + a]


@njit(cache=True)
def _inv_spd3(M, out):
    """out = M^-1 for a symmetric 3 x 3 M through its Cholesky factor; returns the smallest
    pivot (<= 0 or NaN: M is not positive definite, ``out`` is then not written)."""
    l00 = M[0, 0]
    if not l00 > 0.0:
        return l00
    l00 = np.sqrt(l00)
    l10 = M[1, 0] / l00
    l20 = M[2, 0] / l00
    d1 = M[1, 1] - l10 * l10
    if not d1 > 0.0:
        return d1
    l11 = np.sqrt(d1)
    l21 = (M[2, 1] - l20 * l10) / l11
    d2 = M[2, 2] - l20 * l20 - l21 * l21
    if not d2 > 0.0:
        return d2
    l22 = np.sqrt(d2)
    # inverse of the lower factor, then M^-1 = Linv^T Linv
    i00 = 1.0 / l00
    i11 = 1.0 / l11
    i22 = 1.0 / l22
    i10 = -l10 * i00 * i11
    i21 = -l21 * i11 * i22
    i20 = -(l20 * i00 + l21 * i10) * i22
    out[0, 0] = i00 * i00 + i10 * i10 + i20 * i20
    out[0, 1] = i10 * i11 + i20 * i21
    out[0, 2] = i20 * i22
    out[1, 1] = i11 * i11 + i21 * i21
    out[1, 2] = i21 * i22
    out[2, 2] = i22 * i22
    out[1, 0] = out[0, 1]
    out[2, 0] = out[0, 2]
    out[2, 1] = out[1, 2]
    return min(d1, d2, M[0, 0])


@njit(cache=True)
def block_rows(n, Ap, Ai, parent, Lp):
    """The row patterns of L, once per pattern: ``(Rp, Rc, Rs, Li)``.

    Row ``k`` of L holds the columns ``Rc[Rp[k]:Rp[k + 1]]`` (the reach of column k of the
    upper pattern in the elimination tree, in the topological order :func:`block_factor`
    takes them: each path up the tree from a nonzero, the paths in the order of the
    nonzeros, reversed as a whole) and ``Rs`` the slot of ``L_kc`` in column c's storage; ``Li``
    the row index of every slot (column c's rows ascending). The factorization then only does
    arithmetic: this walk is the symbolic half of QDLDL's up-looking factorization (Davis
    2006, section 4.4), done every factorization there and here once per neighbour-list
    build (the pattern is fixed in between).
    """
    mark = np.full(n, -1, dtype=np.int64)
    stack = np.empty(n, dtype=np.int64)
    Rp = np.zeros(n + 1, dtype=np.int64)
    Rc = np.empty(Lp[n], dtype=np.int64)
    Rs = np.empty(Lp[n], dtype=np.int64)
    Li = np.empty(Lp[n], dtype=np.int64)
    nxt = Lp[:n].copy()
    for k in range(n):
        start = Rp[k]
        nnz = 0
        for s in range(Ap[k], Ap[k + 1]):
            i = Ai[s]
            top = 0
            while i != -1 and i < k and mark[i] != k:
                mark[i] = k
                stack[top] = i
                top += 1
                i = parent[i]
            while top > 0:  # the path, root side first
                top -= 1
                Rc[start + nnz] = stack[top]
                nnz += 1
        # processed last-found first: reverse the row in place
        lo, hi = start, start + nnz - 1
        while lo < hi:
            Rc[lo], Rc[hi] = Rc[hi], Rc[lo]
            lo += 1
            hi -= 1
        for t in range(start, start + nnz):
            c = Rc[t]
            Rs[t] = nxt[c]
            Li[nxt[c]] = k
            nxt[c] += 1
        Rp[k + 1] = start + nnz
    return Rp, Rc, Rs, Li


@njit(cache=True)
def block_factor(n, Ap, Ai, Adiag, Ax, Rp, Rc, Rs, Lp, Li, Lx, Dinv, y):
    """Numeric block LDL^T on the row patterns of :func:`block_rows`, in place in ``Lx, Dinv``.

    Work array: ``y`` (N, 3, 3) zeros, left as it was given. Returns -1 on success, else
    the permuted index of the first diagonal block that is not positive definite. The 3 x 3
    products are written out on scalars (the y_c block and D_k in registers): 12% faster
    than the same arithmetic on array views, bit for bit; the row patterns precomputed once
    per pattern save another 15% (the tree walk of every row, every factorization).
    """
    Dk = np.empty((3, 3))
    for k in range(n):
        for s in range(Ap[k], Ap[k + 1]):
            i = Ai[s]
            for a in range(3):
                for b in range(3):
                    y[i, a, b] = Ax[s, a, b]
        d00 = Adiag[k, 0, 0]
        d01 = Adiag[k, 0, 1]
        d02 = Adiag[k, 0, 2]
        d10 = Adiag[k, 1, 0]
        d11 = Adiag[k, 1, 1]
        d12 = Adiag[k, 1, 2]
        d20 = Adiag[k, 2, 0]
        d21 = Adiag[k, 2, 1]
        d22 = Adiag[k, 2, 2]
        for t in range(Rp[k], Rp[k + 1]):
            c = Rc[t]
            slot = Rs[t]
            y00 = y[c, 0, 0]
            y01 = y[c, 0, 1]
            y02 = y[c, 0, 2]
            y10 = y[c, 1, 0]
            y11 = y[c, 1, 1]
            y12 = y[c, 1, 2]
            y20 = y[c, 2, 0]
            y21 = y[c, 2, 1]
            y22 = y[c, 2, 2]
            for s in range(Lp[c], slot):  # the rows r < k already in column c
                r = Li[s]
                for a in range(3):
                    l0 = Lx[s, a, 0]
                    l1 = Lx[s, a, 1]
                    l2 = Lx[s, a, 2]
                    y[r, a, 0] -= l0 * y00 + l1 * y10 + l2 * y20
                    y[r, a, 1] -= l0 * y01 + l1 * y11 + l2 * y21
                    y[r, a, 2] -= l0 * y02 + l1 * y12 + l2 * y22
            # y_r -= L_rc y_c above; here L_kc = y_c^T D_c^-1, then D_k -= L_kc y_c
            for a in range(3):
                ya0 = y[c, 0, a]
                ya1 = y[c, 1, a]
                ya2 = y[c, 2, a]
                for b in range(3):
                    Lx[slot, a, b] = ya0 * Dinv[c, 0, b] + ya1 * Dinv[c, 1, b] + ya2 * Dinv[c, 2, b]
            l = Lx[slot]
            d00 -= l[0, 0] * y00 + l[0, 1] * y10 + l[0, 2] * y20
            d01 -= l[0, 0] * y01 + l[0, 1] * y11 + l[0, 2] * y21
            d02 -= l[0, 0] * y02 + l[0, 1] * y12 + l[0, 2] * y22
            d10 -= l[1, 0] * y00 + l[1, 1] * y10 + l[1, 2] * y20
            d11 -= l[1, 0] * y01 + l[1, 1] * y11 + l[1, 2] * y21
            d12 -= l[1, 0] * y02 + l[1, 1] * y12 + l[1, 2] * y22
            d20 -= l[2, 0] * y00 + l[2, 1] * y10 + l[2, 2] * y20
            d21 -= l[2, 0] * y01 + l[2, 1] * y11 + l[2, 2] * y21
            d22 -= l[2, 0] * y02 + l[2, 1] * y12 + l[2, 2] * y22
            for a in range(3):
                for b in range(3):
                    y[c, a, b] = 0.0
        # symmetrize against round-off before the 3 x 3 inverse
        Dk[0, 0] = d00
        Dk[1, 1] = d11
        Dk[2, 2] = d22
        Dk[0, 1] = Dk[1, 0] = 0.5 * (d01 + d10)
        Dk[0, 2] = Dk[2, 0] = 0.5 * (d02 + d20)
        Dk[1, 2] = Dk[2, 1] = 0.5 * (d12 + d21)
        piv = _inv_spd3(Dk, Dinv[k])
        if not piv > 0.0:
            return k
    return -1


@njit(cache=True)
def block_solve(n, perm, Lp, Li, Lx, Dinv, b, x, z):
    """x = A^-1 b for the factors of :func:`block_factor`; ``b`` and ``x`` (3N,) interleaved in
    the original particle order, ``z`` (N, 3) work."""
    for q in range(n):
        i = perm[q]
        z[q, 0] = b[3 * i]
        z[q, 1] = b[3 * i + 1]
        z[q, 2] = b[3 * i + 2]
    for c in range(n):  # L z = b
        z0, z1, z2 = z[c, 0], z[c, 1], z[c, 2]
        for s in range(Lp[c], Lp[c + 1]):
            r = Li[s]
            L = Lx[s]
            z[r, 0] -= L[0, 0] * z0 + L[0, 1] * z1 + L[0, 2] * z2
            z[r, 1] -= L[1, 0] * z0 + L[1, 1] * z1 + L[1, 2] * z2
            z[r, 2] -= L[2, 0] * z0 + L[2, 1] * z1 + L[2, 2] * z2
    for c in range(n):  # D w = z
        D = Dinv[c]
        z0, z1, z2 = z[c, 0], z[c, 1], z[c, 2]
        z[c, 0] = D[0, 0] * z0 + D[0, 1] * z1 + D[0, 2] * z2
        z[c, 1] = D[1, 0] * z0 + D[1, 1] * z1 + D[1, 2] * z2
        z[c, 2] = D[2, 0] * z0 + D[2, 1] * z1 + D[2, 2] * z2
    for c in range(n - 1, -1, -1):  # L^T x = w
        z0, z1, z2 = z[c, 0], z[c, 1], z[c, 2]
        for s in range(Lp[c], Lp[c + 1]):
            r = Li[s]
            L = Lx[s]
            z0 -= L[0, 0] * z[r, 0] + L[1, 0] * z[r, 1] + L[2, 0] * z[r, 2]
            z1 -= L[0, 1] * z[r, 0] + L[1, 1] * z[r, 1] + L[2, 1] * z[r, 2]
            z2 -= L[0, 2] * z[r, 0] + L[1, 2] * z[r, 1] + L[2, 2] * z[r, 2]
        z[c, 0], z[c, 1], z[c, 2] = z0, z1, z2
    for q in range(n):
        i = perm[q]
        x[3 * i] = z[q, 0]
        x[3 * i + 1] = z[q, 1]
        x[3 * i + 2] = z[q, 2]


@njit(cache=True)
def block_matvec(diag, blocks, pi, pj, x, y):
    """y = A x straight from the one-body and pair blocks (the residual check): (3N,) arrays."""
    n = diag.shape[0]
    for i in range(n):
        for a in range(3):
            y[3 * i + a] = diag[i, a, 0] * x[3 * i] + diag[i, a, 1] * x[3 * i + 1] + diag[i, a, 2] * x[3 * i + 2]
    for p in range(pi.shape[0]):
        i, j = pi[p], pj[p]
        B = blocks[p]
        for a in range(3):  # the ij part and its transpose, as the assembly stores them
            yi = 0.0
            yj = 0.0
            for b in range(3):
                yi += B[a, b] * x[3 * i + b] + B[a, 3 + b] * x[3 * j + b]
                yj += B[b, 3 + a] * x[3 * i + b] + B[3 + a, 3 + b] * x[3 * j + b]
            y[3 * i + a] += yi
            y[3 * j + a] += yj


@njit(cache=True)
def assembled_matvec(n, perm, Adiag, Ap, Ai, Ax, x, y, z, w):
    """y = A x from the permuted block matrix (``Adiag``, upper CSC ``Ap, Ai, Ax``): the residual
    check of a matrix assembled in place. ``x``, ``y`` (3N,) interleaved in the original
    particle order (as :func:`block_solve`), ``z``, ``w`` (N, 3) work."""
    for q in range(n):
        i = perm[q]
        z[q, 0] = x[3 * i]
        z[q, 1] = x[3 * i + 1]
        z[q, 2] = x[3 * i + 2]
    for k in range(n):
        D = Adiag[k]
        z0, z1, z2 = z[k, 0], z[k, 1], z[k, 2]
        w[k, 0] = D[0, 0] * z0 + D[0, 1] * z1 + D[0, 2] * z2
        w[k, 1] = D[1, 0] * z0 + D[1, 1] * z1 + D[1, 2] * z2
        w[k, 2] = D[2, 0] * z0 + D[2, 1] * z1 + D[2, 2] * z2
    for k in range(n):
        z0, z1, z2 = z[k, 0], z[k, 1], z[k, 2]
        a0 = 0.0
        a1 = 0.0
        a2 = 0.0
        for s in range(Ap[k], Ap[k + 1]):
            r = Ai[s]
            X = Ax[s]  # the block (row r, column k) and its transpose (row k, column r)
            w[r, 0] += X[0, 0] * z0 + X[0, 1] * z1 + X[0, 2] * z2
            w[r, 1] += X[1, 0] * z0 + X[1, 1] * z1 + X[1, 2] * z2
            w[r, 2] += X[2, 0] * z0 + X[2, 1] * z1 + X[2, 2] * z2
            a0 += X[0, 0] * z[r, 0] + X[1, 0] * z[r, 1] + X[2, 0] * z[r, 2]
            a1 += X[0, 1] * z[r, 0] + X[1, 1] * z[r, 1] + X[2, 1] * z[r, 2]
            a2 += X[0, 2] * z[r, 0] + X[1, 2] * z[r, 1] + X[2, 2] * z[r, 2]
        w[k, 0] += a0
        w[k, 1] += a1
        w[k, 2] += a2
    for q in range(n):
        i = perm[q]
        y[3 * i] = w[q, 0]
        y[3 * i + 1] = w[q, 1]
        y[3 * i + 2] = w[q, 2]


@njit(cache=True)
def _dot(x, y):
    s = 0.0
    for k in range(x.shape[0]):
        s += x[k] * y[k]
    return s


@njit(cache=True)
def block_pcg(n, perm, Lp, Li, Lx, Dinv, Adiag, Ap, Ai, Ax, b, x, rtol, maxit, z, w, r, p, q, s):
    """x = A^-1 b by conjugate gradients on the assembled matrix (``Adiag``, ``Ap, Ai, Ax`` as
    :func:`assembled_matvec`), preconditioned by the block LDL^T ``Lp, Li, Lx, Dinv`` of another
    matrix on the same pattern (:func:`block_solve`), from ``x0 = M^-1 b``: the predictor's solve
    with the factor of the start of the step (solve.DirectSolver ``reuse``). Stops when the
    recurrence residual ``||r|| <= rtol ||b||``. Returns the iterations (>= 0), -1 if ``maxit``
    did not suffice, -2 on a curvature ``p^T A p <= 0`` (A not SPD). Work: ``z, w`` (N, 3),
    ``r, p, q, s`` (3N,). The same recurrence as solve._pcg (its NumPy reference)."""
    block_solve(n, perm, Lp, Li, Lx, Dinv, b, x, z)
    assembled_matvec(n, perm, Adiag, Ap, Ai, Ax, x, q, z, w)
    bn = 0.0
    rn = 0.0
    for k in range(3 * n):
        r[k] = b[k] - q[k]
        bn += b[k] * b[k]
        rn += r[k] * r[k]
    target = rtol * rtol * bn
    if rn <= target:
        return 0
    block_solve(n, perm, Lp, Li, Lx, Dinv, r, s, z)
    rz = _dot(r, s)
    for k in range(3 * n):
        p[k] = s[k]
    for it in range(1, maxit + 1):
        assembled_matvec(n, perm, Adiag, Ap, Ai, Ax, p, q, z, w)
        pq = _dot(p, q)
        if not pq > 0.0:
            return -2
        alpha = rz / pq
        rn = 0.0
        for k in range(3 * n):
            x[k] += alpha * p[k]
            r[k] -= alpha * q[k]
            rn += r[k] * r[k]
        if rn <= target:
            return it
        block_solve(n, perm, Lp, Li, Lx, Dinv, r, s, z)
        rz_new = _dot(r, s)
        beta = rz_new / rz
        for k in range(3 * n):
            p[k] = s[k] + beta * p[k]
        rz = rz_new
    return -1


#: the reuse rule's calibration (benchmarks/scaling/factor_reuse.txt, AMD EPYC, N = 3000): the
#: factorization's cost over one PCG iteration's (triangular solve + matvec) against the work
#: ratio x = sum_j c_j^2 / (nnz(L) + P + N) of the pattern: 3.7 at x = 4.0 (phi 0.5), 14.4 at
#: x = 33 (phi 0.7), fitted as FACTOR_COST_SCALE * x ** FACTOR_COST_POWER
FACTOR_COST_SCALE = 1.51
FACTOR_COST_POWER = 0.645


@njit(cache=True)
def reuse_iterations(n, Lp, n_pairs):
    """The most PCG iterations a predictor's solve may take with the start's factor before it is
    cheaper to factor (0: never reuse on this pattern): the factorization's estimated cost in
    iteration costs, less one for the preconditioned start ``M^-1 b`` and one of margin; below
    3 the reuse cannot win (a one-step-old factor needs 4-6 iterations to 1e-12)."""
    work = 0.0
    for c in range(n):
        k = Lp[c + 1] - Lp[c]
        work += k * k
    x = work / (Lp[n] + n_pairs + n)
    k = int(FACTOR_COST_SCALE * x ** FACTOR_COST_POWER) - 2
    return k if k >= 3 else 0
