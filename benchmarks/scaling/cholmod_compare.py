"""Is the floor a floor? The compiled step's block LDL^T against CHOLMOD on the same matrices
(issue 13: the floor is the numeric factorization and triangular solve the step performs; a
library that factors the same matrix faster would lower it).

Run:  python benchmarks/scaling/cholmod_compare.py N PHI WARM_STRAIN  (output: cholmod_compare.txt)

Needs scikit-sparse (CHOLMOD, SuiteSparse; `apt-get install libsuitesparse-dev && pip install
scikit-sparse`), which is not a dependency of activesusp: this script is the reason it is not.
The full model (full_model.py's scene, T~_A 20) is warmed to WARM_STRAIN, the generic solve's
system captured and assembled as a scipy CSC matrix (one-body 3x3 blocks, pair 6x6 blocks).
Timed alone (min and median of 15, wall time, one thread): our numeric factorization on the
fixed pattern (BlockSymbolic.factor_assembled) and triangular solve, and CHOLMOD's numeric
refactorization (Factor.cholesky_inplace on a fixed analysis) and solve, for its supernodal and
simplicial modes and the AMD, METIS and nested-dissection orderings; the solutions agree to the
printed relative error.
"""

from __future__ import annotations

import os

for _v in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_v, "1")

import pathlib  # noqa: E402
import sys  # noqa: E402

import numpy as np  # noqa: E402
import scipy.sparse as sp  # noqa: E402

sys.path.insert(0, str(pathlib.Path(__file__).resolve().parent))
from factor_reuse import timed as timed_s  # noqa: E402
from full_model import FULL, build, capture  # noqa: E402

from activesusp.solve import BlockSymbolic  # noqa: E402


def assembled(n, diag, pi, pj, blocks):
    I3 = np.arange(3)
    rows, cols, vals = [], [], []
    for i in range(n):
        r, c = np.meshgrid(3 * i + I3, 3 * i + I3, indexing="ij")
        rows.append(r.ravel()), cols.append(c.ravel()), vals.append(diag[i].ravel())
    for p in range(len(pi)):
        d = np.r_[3 * pi[p] + I3, 3 * pj[p] + I3]
        r, c = np.meshgrid(d, d, indexing="ij")
        rows.append(r.ravel()), cols.append(c.ravel()), vals.append(blocks[p].ravel())
    A = sp.coo_matrix((np.concatenate(vals), (np.concatenate(rows), np.concatenate(cols))), shape=(3 * n, 3 * n))
    A = A.tocsc()
    A.sum_duplicates()
    return A


def timed(f):
    """min and median of 15 (factor_reuse.timed), in ms."""
    return tuple(1e3 * t for t in timed_s(f))


def main():
    from sksparse.cholmod import analyze

    n, phi, warm = int(sys.argv[1]), float(sys.argv[2]), float(sys.argv[3])
    sim = build(FULL, n, phi, 20.0)
    sim.run(strain=warm)
    s, b = capture(sim)
    pi, pj, blocks = s._pairs()
    diag, blocks = np.ascontiguousarray(s.diag), np.array(blocks)
    A = assembled(n, diag, pi, pj, blocks)
    sym = BlockSymbolic(n, pi, pj)
    sym.factor(diag, blocks)
    x0 = sym.solve(b).copy()
    tf, ts = timed(sym.factor_assembled), timed(lambda: sym.solve(b))
    print(f"N = {n}, phi = {phi}, warmed to strain {warm}: {len(pi)} pairs, 3N = {3 * n}; |A - A^T| max "
          f"{abs(A - A.T).max():.1e}")
    print("| solver | nnz(L) (scalars) | factor ms min / median | solve ms min / median | rel. difference |")
    print("|---|---|---|---|---|")
    print(f"| activesusp block LDL^T (AMD on the particle graph) | {9 * sym.nnz_L + 6 * n} | {tf[0]:.2f} / {tf[1]:.2f} "
          f"| {ts[0]:.3f} / {ts[1]:.3f} | - |")
    for mode in ("supernodal", "simplicial"):
        for order in ("amd", "metis", "nesdis"):
            f = analyze(A, mode=mode, ordering_method=order)
            f.cholesky_inplace(A)
            x = f.solve_A(b)
            tcf, tcs = timed(lambda: f.cholesky_inplace(A)), timed(lambda: f.solve_A(b))
            err = float(np.abs(x - x0).max() / np.abs(x0).max())
            print(f"| CHOLMOD {mode}, {order} | {f.L().nnz} | {tcf[0]:.2f} / {tcf[1]:.2f} | {tcs[0]:.3f} / {tcs[1]:.3f} "
                  f"| {err:.1e} |")
    print()


if __name__ == "__main__":
    main()
