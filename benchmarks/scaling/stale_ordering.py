"""Can a neighbour-list rebuild keep the previous list's particle order? A measurement (issue
13: the AMD order is ~10% of a run at N = 3000 with max_displacement 3e-2, where the list is
rebuilt every ~7 steps; cProfile of the run, 2026-12-24).

Run:  python benchmarks/scaling/stale_ordering.py N PHI MAX_DISPLACEMENT [STEPS]   (stale_ordering.txt)

The full model (full_model.py's scene) is warmed to strain 0.5, then advanced in STEPS (default
10) strain increments of 0.01 (~1 list rebuild each at the default bound). At each, the
off-diagonal blocks of L (the fill: the factorization's work grows faster than it) are counted
for the listed pairs under a fresh AMD order (solve.particle_ordering) and under the order of the
first list, and the fresh order is timed.
"""

from __future__ import annotations

import os

for _v in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_v, "1")

import pathlib  # noqa: E402
import sys  # noqa: E402
import time  # noqa: E402

import numpy as np  # noqa: E402

sys.path.insert(0, str(pathlib.Path(__file__).resolve().parent))
import full_model  # noqa: E402

from activesusp._kernels import blockldl as BL  # noqa: E402
from activesusp.solve import particle_ordering  # noqa: E402


def fill(n, pi, pj, perm):
    """Off-diagonal blocks of L for the pairs under the order ``perm``."""
    pinv = np.empty_like(perm)
    pinv[perm] = np.arange(n)
    Ap, Ai, _, _ = BL.block_pattern(n, pi, pj, pinv)
    return int(BL.block_etree(n, Ap, Ai)[2][-1])


def main(argv):
    n, phi, md = int(argv[0]), float(argv[1]), float(argv[2])
    steps = int(argv[3]) if len(argv) > 3 else 10
    full_model.RUN["max_displacement"] = md
    sim = full_model.build(full_model.FULL, n, phi, 20.0)
    sim.run(strain=0.5)
    print(f"N = {n}, phi = {phi}, T~_A = 20, max_displacement {md}: fill of L (off-diagonal 3x3 blocks) "
          f"under a fresh AMD order and under the order of the list at strain 0.5")
    print("| strain | list rebuilds since 0.5 | pairs | fresh order | order of strain 0.5 | ratio | AMD ms |")
    print("|---|---|---|---|---|---|---|")
    first = None
    r0 = sim.fast_path.rebuilds if sim.fast_path is not None else 0
    for _ in range(steps + 1):
        ctx = sim.context()
        pi = np.ascontiguousarray(ctx.pi, dtype=np.int64)
        pj = np.ascontiguousarray(ctx.pj, dtype=np.int64)
        t = time.perf_counter()
        fresh = particle_ordering(n, pi, pj)
        ta = time.perf_counter() - t
        first = fresh if first is None else first
        f, s = fill(n, pi, pj, fresh), fill(n, pi, pj, first)
        rb = (sim.fast_path.rebuilds if sim.fast_path is not None else 0) - r0
        print(f"| {sim.state.strain:.2f} | {rb} | {pi.shape[0]} | {f} | {s} | {s / f:.2f} | {1e3 * ta:.1f} |",
              flush=True)
        sim.run(strain=sim.state.strain + 0.01)


if __name__ == "__main__":
    main(sys.argv[1:])
