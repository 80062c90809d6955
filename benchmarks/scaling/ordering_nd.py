"""Would a geometric nested dissection order the block factorization better than AMD (issue 13:
the factorization is the floor of the lubricated step, and at phi 0.7 nearly all of it)?

Run:  python benchmarks/scaling/ordering_nd.py  (output: ordering_nd.txt)

The full model's pair graph (benchmarks/scaling/full_model.py's scene, warmed briefly) is
ordered two ways: the default (solve.particle_ordering: AMD on the particle graph) and a
nested dissection by coordinate bisection in the cell's fractional coordinates (the torus:
the first cut of a periodic direction makes two cuts; the longer side of a region in real
length is halved; the vertex separator is the smaller set of endpoints of the cut edges;
leaves of <= 32 particles in list order; separators last). Compared: nnz(L) in 3x3 blocks and
sum_j c_j^2 over the column counts of L (the factorization's work, up to a constant). This
is a simple ND (no separator refinement, no ordering inside the leaves): it measures whether
the geometric structure alone beats AMD at the study's sizes.
"""

from __future__ import annotations

import pathlib
import sys
import time

import numpy as np
import scipy.sparse as sp

sys.path.insert(0, str(pathlib.Path(__file__).resolve().parent))
from full_model import FULL, build  # noqa: E402

from activesusp._kernels import blockldl as BL  # noqa: E402
from activesusp.solve import particle_ordering  # noqa: E402

CASES = [(3000, 0.5, 0.3), (3000, 0.7, 0.05), (10000, 0.5, 0.05), (10000, 0.7, 0.02)]


def factor_size(n, pi, pj, perm):
    pinv = np.empty_like(perm)
    pinv[perm] = np.arange(n)
    Ap, Ai, _, _ = BL.block_pattern(n, pi, pj, pinv)
    _, _, Lp = BL.block_etree(n, Ap, Ai)
    c = np.diff(Lp).astype(float)
    return int(Lp[-1]), float((c ** 2).sum())


def nested_dissection(n, pi, pj, frac, lengths, leaf=32):
    A = sp.coo_matrix((np.ones(len(pi)), (pi, pj)), shape=(n, n)).tocsr()
    A = (A + A.T).tocsr()
    order = []

    def split(idx, lo, hi):
        if len(idx) <= leaf:
            order.extend(idx.tolist())
            return
        d = int(np.argmax([(hi[k] - lo[k]) * lengths[k] for k in range(2)]))
        mid = 0.5 * (lo[d] + hi[d])
        in_a = frac[idx, d] < mid
        side = np.full(n, -1)
        side[idx[in_a]], side[idx[~in_a]] = 0, 1
        sub = A[idx][:, idx].tocoo()
        u, v = idx[sub.row], idx[sub.col]
        cut = (side[u] == 0) & (side[v] == 1)
        ua, vb = np.unique(u[cut]), np.unique(v[cut])
        sep = ua if len(ua) <= len(vb) else vb
        is_sep = np.zeros(n, bool)
        is_sep[sep] = True
        hi_a, lo_b = list(hi), list(lo)
        hi_a[d], lo_b[d] = mid, mid
        split(idx[in_a & ~is_sep[idx]], lo, hi_a)
        split(idx[~in_a & ~is_sep[idx]], lo_b, hi)
        order.extend(sep.tolist())

    split(np.arange(n), [0.0, 0.0], [1.0, 1.0])
    return np.array(order, dtype=np.int64)


def main():
    print("| N | phi | ordering | nnz(L) blocks | sum c_j^2 | ordering time ms |")
    print("|---|---|---|---|---|---|")
    for n, phi, warm in CASES:
        sim = build(FULL, n, phi, 20.0)
        sim.run(strain=warm)
        ctx = sim.context()
        pi, pj = np.asarray(ctx.pi, np.int64), np.asarray(ctx.pj, np.int64)
        h = np.array(sim.state.box.h)
        frac = np.linalg.solve(h, sim.state.pos.T).T % 1.0
        lengths = [np.linalg.norm(h[:, 0]), np.linalg.norm(h[:, 1])]
        t = time.perf_counter()
        amd = particle_ordering(n, pi, pj)
        t_amd = time.perf_counter() - t
        t = time.perf_counter()
        nd = nested_dissection(n, pi, pj, frac, lengths)
        t_nd = time.perf_counter() - t
        assert np.array_equal(np.sort(nd), np.arange(n))
        for name, perm, tt in (("AMD (default)", amd, t_amd), ("geometric ND", nd, t_nd)):
            nnz, work = factor_size(n, pi, pj, perm)
            print(f"| {n} | {phi} | {name} | {nnz} | {work:.3g} | {1e3 * tt:.1f} |", flush=True)


if __name__ == "__main__":
    main()
