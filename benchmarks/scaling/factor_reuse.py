"""Can one factorization serve several solves (issue 13's "reuse one factorization for the
predictor and corrector solves with a few steps of preconditioned CG")? A measurement.

Run:  python benchmarks/scaling/factor_reuse.py N PHI TORQUE WARM_STRAIN  (output: factor_reuse.txt)

The full model (benchmarks/scaling/full_model.py's scene) is warmed to WARM_STRAIN; the
lubricated system of the state is captured (the generic solve's matrix and right-hand side),
then again after each of 16 further steps. All systems are put on the union of their pair
patterns (a pair absent from a state has a zero block there: exact, it is beyond the pair
range), the block LDL^T of the first state is computed, and the system k steps later is
solved by conjugate gradients preconditioned with that stale factor (x0 = M^-1 b), to a
relative residual 1e-8 / 1e-10 / 1e-12 (the direct solve reaches ~1e-15). One PCG iteration
costs one triangular solve, one matrix-vector product and five vector operations; the direct
solve costs one factorization and one triangular solve. The pieces are timed alone (min and
median of 15, wall time) on the first state.
"""

from __future__ import annotations

import os

for _v in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_v, "1")

import pathlib  # noqa: E402
import statistics  # noqa: E402
import sys  # noqa: E402
import time  # noqa: E402

import numpy as np  # noqa: E402

sys.path.insert(0, str(pathlib.Path(__file__).resolve().parent))
from full_model import FULL, build, capture  # noqa: E402

from activesusp._kernels import blockldl as BL  # noqa: E402
from activesusp.solve import BlockSymbolic  # noqa: E402

STALE = (1, 2, 4, 8, 16)
TOLS = (1e-8, 1e-10, 1e-12)


def capture_state(sim):
    """The generic solve's (diag, pair blocks, pairs, rhs) at the current state."""
    s, b = capture(sim)
    pi, pj, blocks = s._pairs()
    return dict(diag=np.ascontiguousarray(s.diag), blocks=np.array(blocks), pi=pi.copy(), pj=pj.copy(),
                b=b.copy(), step=sim.steps_run)


def on_union(states):
    keys = sorted(set().union(*[set(zip(s["pi"].tolist(), s["pj"].tolist())) for s in states]))
    slot = {k: q for q, k in enumerate(keys)}
    upi = np.array([k[0] for k in keys], dtype=states[0]["pi"].dtype)
    upj = np.array([k[1] for k in keys], dtype=states[0]["pj"].dtype)
    for s in states:
        B = np.zeros((len(keys),) + s["blocks"].shape[1:])
        for q, k in enumerate(zip(s["pi"].tolist(), s["pj"].tolist())):
            B[slot[k]] = s["blocks"][q]
        s["blocks"], s["pi"], s["pj"] = B, upi, upj
    return len(keys)


def timed(f, reps=15):
    f()
    out = []
    for _ in range(reps):
        c = time.perf_counter()
        f()
        out.append(time.perf_counter() - c)
    return min(out), statistics.median(out)


def pcg_iterates(sym, st):
    """The PCG iterates on ``st``'s system, preconditioned by ``sym``'s factor, from
    x0 = M^-1 b: yields (x_k, ||r_k|| / ||b||) for k = 0, 1, ... (x_k a copy)."""
    y = np.empty(st["b"].shape[0])

    def A(x):
        BL.block_matvec(st["diag"], st["blocks"], st["pi"], st["pj"], x, y)
        return y.copy()

    b = st["b"]
    bn = np.linalg.norm(b)
    x = sym.solve(b).copy()
    r = b - A(x)
    yield x.copy(), np.linalg.norm(r) / bn
    z = sym.solve(r).copy()
    p, rz = z.copy(), r @ z
    while True:
        Ap = A(p)
        al = rz / (p @ Ap)
        x += al * p
        r -= al * Ap
        yield x.copy(), np.linalg.norm(r) / bn
        z = sym.solve(r).copy()
        rz2 = r @ z
        p = z + (rz2 / rz) * p
        rz = rz2


def pcg(sym, st, tol, maxit=300):
    """The PCG iterations to a relative residual ``tol`` (at most ``maxit``)."""
    for it, (_, res) in enumerate(pcg_iterates(sym, st)):
        if res <= tol or it == maxit:
            return it


def main():
    n, phi, torque, warm = int(sys.argv[1]), float(sys.argv[2]), float(sys.argv[3]), float(sys.argv[4])
    sim = build(FULL, n, phi, torque)
    sim.run(strain=warm)
    states = [capture_state(sim)]
    for _ in range(max(STALE)):
        k0 = sim.steps_run
        while sim.steps_run == k0:  # exactly one step further (or the next after a hand-over)
            sim.run(strain=sim.state.strain + 0.25 / 1000)
        states.append(capture_state(sim))
    P = on_union(states)
    s0 = states[0]
    sym = BlockSymbolic(n, s0["pi"], s0["pj"])
    sym.factor(s0["diag"], s0["blocks"])
    tf = timed(sym.factor_assembled)
    ts = timed(lambda: sym.solve(s0["b"]))
    y = np.empty(3 * n)
    tm = timed(lambda: BL.block_matvec(s0["diag"], s0["blocks"], s0["pi"], s0["pj"], s0["b"], y))
    sym.factor(s0["diag"], s0["blocks"])
    gaps = [states[k + 1]["step"] - states[k]["step"] for k in range(len(states) - 1)]
    print(f"N = {n}, phi = {phi}, T~_A = {torque}, warmed to strain {warm}: {P} pairs (union of 17 states, "
          f"steps between them {sorted(set(gaps))}), nnz(L) = {sym.nnz_L} blocks")
    print(f"factor {1e3 * tf[0]:.3f} / {1e3 * tf[1]:.3f} ms, triangular solve {1e3 * ts[0]:.3f} / {1e3 * ts[1]:.3f}, "
          f"matvec {1e3 * tm[0]:.3f} / {1e3 * tm[1]:.3f} (min / median)")
    direct = tf[0] + ts[0]
    per_it = ts[0] + tm[0]
    print("| factor k steps old | PCG iterations to 1e-8 / 1e-10 / 1e-12 | PCG ms at 1e-12 (min times) | direct ms |")
    print("|---|---|---|---|")
    for k in STALE:
        its = [pcg(sym, states[k], tol) for tol in TOLS]
        cost = ts[0] + tm[0] + its[-1] * per_it  # x0 = M^-1 b, its residual, the iterations
        print(f"| {k} | {' / '.join(map(str, its))} | {1e3 * cost:.2f} | {1e3 * direct:.2f} |")


if __name__ == "__main__":
    main()
