"""How the block factorization's work grows with N: a count, not a timing (issue 13's cost
exponent; this machine's timings of one N swing by up to 1.5x between runs).

Run:  python benchmarks/scaling/factor_work.py [PHI]   (output: factor_work.txt)

For the full model (full_model.py's scene, phi 0.5 by default, T~_A 20) at N = 500, 3000,
10000 and 30000, each warmed to strain 0.05 on the default step: the listed pairs, the
off-diagonal 3x3 blocks of L under the default AMD order (solve.BlockSymbolic), and the
factorization's work sum_j c_j^2 (c_j the blocks of column j of L: a column's updates cost
~c_j^2 block products). The fitted exponents of N are the floor's own growth: a step that is
a fixed multiple of its factorization cannot grow more slowly.
"""

from __future__ import annotations

import os

for _v in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_v, "1")

import pathlib  # noqa: E402
import sys  # noqa: E402

import numpy as np  # noqa: E402

sys.path.insert(0, str(pathlib.Path(__file__).resolve().parent))
from full_model import FULL, build  # noqa: E402

from activesusp.solve import BlockSymbolic  # noqa: E402

NS = (500, 3000, 10000, 30000)


def main(argv):
    phi = float(argv[0]) if argv else 0.5
    print(f"phi = {phi}, T~_A = 20, warmed to strain 0.05")
    print("| N | pairs | blocks of L | work sum_j c_j^2 |")
    print("|---|---|---|---|")
    rows = []
    for n in NS:
        sim = build(FULL, n, phi, 20.0)
        sim.run(strain=0.05)
        ctx = sim.context()
        sym = BlockSymbolic(n, ctx.pi, ctx.pj)
        c = np.diff(sym.Lp).astype(float)
        rows.append((n, ctx.pi.shape[0], sym.nnz_L, float((c * c).sum())))
        print(f"| {n} | {rows[-1][1]} | {rows[-1][2]} | {rows[-1][3]:.3e} |", flush=True)
    ln = np.log(np.array([r[0] for r in rows], dtype=float))
    b_l = np.polyfit(ln, np.log([r[2] for r in rows]), 1)[0]
    b_w = np.polyfit(ln, np.log([r[3] for r in rows]), 1)[0]
    print(f"\nblocks of L ~ N^{b_l:.2f}, work ~ N^{b_w:.2f} (N = {NS[0]} -> {NS[-1]})")


if __name__ == "__main__":
    main(sys.argv[1:])
