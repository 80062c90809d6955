"""Where the time of the fused contact step goes (issue 6, item 4: the contact-only target).

cProfile and py-spy see one compiled call per chunk of steps; this script times the pieces
of ``activesusp._kernels.fused.pc_steps`` instead, each inside a compiled loop of K calls
(CPU time, time.process_time, so other jobs on a shared machine matter less), on the
contact-only scene (phi = 0.5, T~_A = +20; mu = 1 as in full_model.py's contact-only row, or
``--mu``) after strain 0.1, and the whole loop for
comparison. One step calls: the rebuild check, the full-list geometry, the near-pair
selection, then over the near pairs 2 x (springs + solve, slip speed), 2 x geometry, the
stretch advance, 2 x contact statistics and the Heun stretch, and over the particles 2 x
advance+wrap and the commit.

Run:  python benchmarks/scaling/fused_parts.py [N ...] [--mu MU]   (default N = 500 3000, mu 1)
"""

from __future__ import annotations

import os

for _v in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_v, "1")

import sys  # noqa: E402
import time  # noqa: E402

import numpy as np  # noqa: E402
from numba import njit  # noqa: E402

from activesusp._kernels import cells as KS  # noqa: E402
from activesusp._kernels import contact as KC  # noqa: E402
from activesusp._kernels import fused as F  # noqa: E402
from activesusp.scene import Scene  # noqa: E402


@njit
def _geometry(k, pos, h, hinv, pi, pj):
    for _ in range(k):
        KS.pair_geometry(pos, h, hinv, pi, pj)


@njit
def _solve(k, pi, pj, rij, dist, radius, xi, F0, T0, drag, delta, Fw, Tw):
    for _ in range(k):
        F._solve(pi, pj, rij, dist, radius, xi, 2000.0, 1000.0, F0, T0, drag, delta, Fw, Tw)


@njit
def _speed(k, pi, pj, rij, dist, radius, delta, L):
    for _ in range(k):
        F._speed(pi, pj, rij, dist, radius, delta, L, True, 1.0, 0.0)


@njit
def _advance(k, pos, h, delta):
    w = np.empty_like(pos)
    sh = np.empty(pos.shape, dtype=np.int64)
    for _ in range(k):
        F._advance(pos, h, delta, 1e-4, 1.0, w, sh)


@njit
def _rebuild_check(k, pos, h, s0):
    for _ in range(k):
        F._displacement_since(pos, h, s0)


@njit
def _stretch(k, pi, pj, rij, dist, radius, xi, delta, L, mu):
    out = np.empty_like(xi)
    for _ in range(k):
        KC.advance_stretch(pi, pj, rij, dist, rij, dist, radius, xi, delta, L, 1e-4, 2000.0, 1000.0, mu, out)


@njit
def _stats(k, pi, pj, dist, radius, xi):
    for _ in range(k):
        KC.contact_stats(pi, pj, dist, radius, xi)


@njit
def _heun(k, pi, pj, rij, dist, radius, xi, delta, L, mu):
    for _ in range(k):
        F.heun_stretch(pi, pj, rij, dist, rij, dist, rij, dist, radius, xi, xi, delta, delta, L, L, 1e-4,
                       2000.0, 1000.0, mu)


def timed(f, *args, k=400):
    f(1, *args)
    t = time.process_time()
    f(k, *args)
    return 1e6 * (time.process_time() - t) / k


def main(ns, mu=1.0):
    for n in ns:
        sc = Scene.from_dict({
            "system": {"n": n, "phi": 0.5, "seed": 1}, "flow": {"kind": "simple_shear", "rate": 1.0},
            "interactions": {"stokes_drag": {}, "frictional_contact": {"mu": mu},
                             "active_torque": {"torque": 20.0}}, "run": {"strain": 1.0}})
        sim = sc.build_simulation()
        sim.run(strain=0.1)
        st, ctx = sim.state, sim.context(refresh_pairs=False)
        fp = sim.fast_path
        xi = np.array(fp.contact.stretch(ctx))
        pi, pj, h, hinv, radius = ctx.pi, ctx.pj, st.box.h.copy(), st.box.hinv.copy(), st.radius
        drag, F0, T0, _ = fp._constant_parts(ctx)
        delta = np.array(sim.delta)
        near = (ctx.dist - radius[pi] - radius[pj]) < 10 * sim.integrator.max_displacement
        npi, npj, nrij, ndist, nxi = pi[near], pj[near], ctx.rij[near], ctx.dist[near], xi[near]
        Fw, Tw = np.zeros((n, 2)), np.zeros(n)
        rows = [
            ("rebuild check (particles)", 1, timed(_rebuild_check, st.pos, h, sim.neighbors._s0)),
            ("geometry, all listed pairs", 1, timed(_geometry, st.pos, h, hinv, pi, pj)),
            ("geometry, near pairs", 2, timed(_geometry, st.pos, h, hinv, npi, npj)),
            ("springs + solve (near pairs, particles)", 2,
             timed(_solve, npi, npj, nrij, ndist, radius, nxi, F0, T0, drag, delta, Fw, Tw)),
            ("slip speed (near pairs)", 2, timed(_speed, npi, npj, nrij, ndist, radius, delta, ctx.L)),
            ("advance + wrap (particles)", 2, timed(_advance, st.pos, h, delta)),
            ("stretch advance (near pairs)", 1, timed(_stretch, npi, npj, nrij, ndist, radius, nxi, delta, ctx.L, mu)),
            ("contact statistics (near pairs)", 2, timed(_stats, npi, npj, ndist, radius, nxi)),
            ("Heun stretch (near pairs)", 1, timed(_heun, npi, npj, nrij, ndist, radius, nxi, delta, ctx.L, mu)),
        ]
        import activesusp.fastpath as FP

        kernel = FP.K.pc_steps
        acc = {"cpu": 0.0, "steps": 0}

        def timed_kernel(*args):
            c = time.process_time()
            kernel(*args)
            acc["cpu"] += time.process_time() - c
            acc["steps"] += int(args[6].out_i[0])  # the Report (after law, factor): steps done

        sim.run(strain=sim.state.strain + 0.02)  # warm segment
        FP.K.pc_steps = timed_kernel
        try:
            c0, k0 = time.process_time(), sim.steps_run
            sim.run(strain=sim.state.strain + 0.1)
            whole = 1e6 * (time.process_time() - c0) / (sim.steps_run - k0)
        finally:
            FP.K.pc_steps = kernel
        in_kernel = 1e6 * acc["cpu"] / max(acc["steps"], 1)
        total = sum(c * t for _, c, t in rows)
        print(f"\nN = {n}, mu = {mu:g}: {pi.shape[0]} listed pairs, {int(near.sum())} near (h < {10 * sim.integrator.max_displacement:g} a), "
              f"{int((ctx.dist < radius[pi] + radius[pj]).sum())} in contact")
        print("| piece | calls per step | us per call (CPU) | us per step |")
        print("|---|---|---|---|")
        for name, c, t in rows:
            print(f"| {name} | {c} | {t:.1f} | {c * t:.1f} |")
        print(f"| sum of the pieces | | | {total:.0f} |")
        print(f"| the compiled loop per fused step (allocations, selection, checks included) | | | {in_kernel:.0f} |")
        print(f"| the whole run per step (strain 0.1: + generic hand-overs, chunk glue) | | | {whole:.0f} |")
        print(f"hand-overs to the generic step: {dict(fp.handed_over)}; predictor retries in the loop: {fp.retries}")


if __name__ == "__main__":
    args = sys.argv[1:]
    mu = 1.0
    if "--mu" in args:
        k = args.index("--mu")
        mu = float(args[k + 1])
        del args[k:k + 2]
    main([int(x) for x in args] or [500, 3000], mu)
