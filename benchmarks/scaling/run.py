"""Scaling benchmark: wall seconds per unit strain for three scene kinds vs N (issue 6, item 3).

Run:  python benchmarks/scaling/run.py [--quick | --targets-only] [--rounds 3] [--no-profile]
Writes benchmarks/scaling/{results.csv, scaling.png, profile_*.txt} and prints a markdown
table; benchmarks/scaling/results.md is written by hand from that output (machine, date,
load, interpretation).

Scene kinds (phi = 0.5, T~_A = +20, gammadot = +1, monodisperse a = 1, seed 1):
  drag_torque   stokes_drag + active_torque: diagonal solve, no neighbour search
  contact       stokes_drag + frictional_contact (gamma_n = gamma_t = 0, auto stiffness,
                mu = inf) + active_torque: diagonal solve + neighbour list
  contact_generic  the contact scene with Simulation(fast_path=False): the generic step
                (the contact scene takes the fused compiled step of activesusp.fastpath)
  full          stokes_drag + lubrication + frictional_contact + active_torque
                (the demo's physics with mu = inf): sparse SPD solve (qdldl)

Wall time and CPU time (time.process_time, robust to other jobs on a shared machine) are
both recorded. The targets are measured twice: in the early window above and over strain
1 to 1.5 after a warm-up to strain 1 ("steady"), where the steps per strain have settled.

Method. Every simulation is built first and warmed up (numba compilation happens on the
first steps; the random initial state relaxes) over ``warmup`` strain. Then ``rounds``
measurement segments of ``seg`` strain are run, the cases interleaved round by round (a
load burst on the shared 2-core machine hits all cases of one round, not one case), and
the per-case value is the median over rounds of s/step and steps/strain; s/strain is their
product. No observers (no output, no stress): the cost of the dynamics only. Peak memory:
tracemalloc peak during 3 extra steps of each case (NumPy buffers are traced) and the
process ru_maxrss at the end. The growth exponent b of s/step ~ N^b is a least-squares fit
in log-log over the N measured for that kind.
"""

from __future__ import annotations

import os

for _v in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_v, "1")

import argparse  # noqa: E402
import cProfile  # noqa: E402
import csv  # noqa: E402
import io  # noqa: E402
import pathlib  # noqa: E402
import pstats  # noqa: E402
import resource  # noqa: E402
import statistics  # noqa: E402
import time  # noqa: E402
import tracemalloc  # noqa: E402

import numpy as np  # noqa: E402

from activesusp.scene import Scene  # noqa: E402

HERE = pathlib.Path(__file__).resolve().parent

KINDS = {
    "drag_torque": {"stokes_drag": {}, "active_torque": {"torque": 20.0}},
    "contact": {"stokes_drag": {}, "frictional_contact": {"mu": float("inf")}, "active_torque": {"torque": 20.0}},
    "full": {"stokes_drag": {}, "lubrication": {}, "frictional_contact": {"mu": float("inf")},
             "active_torque": {"torque": 20.0}},
}
KINDS["contact_generic"] = KINDS["contact"]  # the same scene on the generic step (fast_path=False)
NS = {"drag_torque": [500, 3000, 10000, 30000], "contact": [500, 3000, 10000, 30000],
      "contact_generic": [500, 3000, 10000], "full": [500, 3000, 10000]}
# (warm-up strain, segment strain) per kind: drag_torque takes dt = dt_max (20 steps/strain)
STRAIN = {"drag_torque": (1.0, 1.0), "contact": (0.2, 0.05), "contact_generic": (0.2, 0.05), "full": (0.2, 0.05)}
# the targets again over a later, longer window (strain 1 to 1.5): steps/strain settle
STEADY = (1.0, 0.5)
TARGETS = {("full", 500): 2.0, ("full", 3000): 15.0, ("contact", 3000): 1.0}


def build(kind, n):
    data = {"system": {"n": n, "phi": 0.5, "seed": 1}, "flow": {"kind": "simple_shear", "rate": 1.0},
            "interactions": KINDS[kind], "run": {"strain": 1.0}}
    sim = Scene.from_dict(data).build_simulation()
    if kind == "contact_generic":
        sim.fast_path = None
    elif kind == "contact":
        assert sim.fast_path is not None, sim.fast_path_skipped
    return sim


def segment(sim, strain):
    s0, k0 = sim.state.strain, sim.steps_run
    t0, c0 = time.perf_counter(), time.process_time()
    sim.run(strain=sim.state.strain + strain)
    dt = time.perf_counter() - t0
    segment.cpu = time.process_time() - c0
    steps = sim.steps_run - k0
    return dt, steps, sim.state.strain - s0


def profile_case(sim, strain, path):
    pr = cProfile.Profile()
    pr.enable()
    dt, steps, ds = segment(sim, strain)
    pr.disable()
    s = io.StringIO()
    st = pstats.Stats(pr, stream=s).sort_stats("tottime")
    st.print_stats(25)
    s2 = io.StringIO()
    pstats.Stats(pr, stream=s2).sort_stats("cumulative").print_stats(30)
    path.write_text(f"{steps} steps over strain {ds:.4g}, {dt:.3f} s under cProfile\n\n"
                    f"== by tottime ==\n{s.getvalue()}\n== by cumulative ==\n{s2.getvalue()}")
    return dt, steps


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--quick", action="store_true", help="small N only (a smoke test)")
    ap.add_argument("--rounds", type=int, default=3)
    ap.add_argument("--no-profile", action="store_true")
    ap.add_argument("--targets-only", action="store_true", help="only the three target cases of issue 6")
    args = ap.parse_args()
    ns = {k: [n for n in v if n <= 3000] for k, v in NS.items()} if args.quick else NS
    if args.targets_only:
        ns = {k: [n for (kk, n) in TARGETS if kk == k] for k in NS}
        ns = {k: v for k, v in ns.items() if v}
    t_start = time.perf_counter()
    cases = {}
    for kind, nlist in ns.items():
        for n in nlist:
            t0 = time.perf_counter()
            sim = build(kind, n)
            warm, _ = STRAIN[kind]
            segment(sim, warm)
            cases[(kind, n)] = {"sim": sim, "dt": [], "cpu": [], "steps": [], "ds": [],
                                "build_warm_s": time.perf_counter() - t0}
            print(f"built+warmed {kind} N={n}: {time.perf_counter() - t0:.1f} s, "
                  f"{sim.steps_run} steps to strain {sim.state.strain:.3g}", flush=True)
    for r in range(args.rounds):
        for key, c in cases.items():
            dt, steps, ds = segment(c["sim"], STRAIN[key[0]][1])
            c["dt"].append(dt)
            c["cpu"].append(segment.cpu)
            c["steps"].append(steps)
            c["ds"].append(ds)
        print(f"round {r + 1}/{args.rounds} done at {time.perf_counter() - t_start:.0f} s", flush=True)
    rows = []
    for (kind, n), c in cases.items():
        sim = c["sim"]
        s_per_step = statistics.median(d / s for d, s in zip(c["dt"], c["steps"]))
        steps_per_strain = statistics.median(s / x for s, x in zip(c["steps"], c["ds"]))
        tracemalloc.start()
        tracemalloc.reset_peak()
        sim.run(steps=3)
        _, peak = tracemalloc.get_traced_memory()
        tracemalloc.stop()
        npairs = int(sim.neighbors.pi.shape[0]) if sim.neighbors is not None else 0
        kn = float(sim.state.extra["frictional_contact.k"][0]) if "frictional_contact.k" in sim.state.extra else float("nan")
        rows.append({
            "kind": kind, "n": n, "solver": type(sim.solver).__name__,
            "strain_measured": round(sum(c["ds"]), 6), "steps_measured": sum(c["steps"]),
            "steps_per_strain": steps_per_strain, "s_per_step": s_per_step,
            "s_per_strain": s_per_step * steps_per_strain,
            "s_per_step_min": min(d / s for d, s in zip(c["dt"], c["steps"])),
            "s_per_step_max": max(d / s for d, s in zip(c["dt"], c["steps"])),
            "cpu_s_per_step": statistics.median(d / s for d, s in zip(c["cpu"], c["steps"])),
            "pairs": npairs, "kn": kn, "tracemalloc_peak_MB": peak / 2**20,
            "warmup_strain": STRAIN[kind][0],
        })
    maxrss = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
    fits = {}
    for kind in ns:
        rr = [r for r in rows if r["kind"] == kind]
        if len(rr) >= 2:
            b, _ = np.polyfit(np.log([r["n"] for r in rr]), np.log([r["s_per_step"] for r in rr]), 1)
            b2, _ = np.polyfit(np.log([r["n"] for r in rr]), np.log([r["s_per_strain"] for r in rr]), 1)
            fits[kind] = (b, b2)
    tag = "_quick" if args.quick else "_targets" if args.targets_only else ""
    out = HERE / f"results{tag}.csv"
    with open(out, "w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=list(rows[0]))
        w.writeheader()
        w.writerows(rows)
    print(f"\nprocess ru_maxrss {maxrss:.0f} MB; measurement total {time.perf_counter() - t_start:.0f} s")
    print("\n| kind | N | solver | steps/strain | ms/step (median [min, max]) | CPU ms/step | s/strain | pairs | tracemalloc peak MB |")
    print("|---|---|---|---|---|---|---|---|---|")
    for r in rows:
        print(f"| {r['kind']} | {r['n']} | {r['solver']} | {r['steps_per_strain']:.4g} | "
              f"{1e3 * r['s_per_step']:.3g} [{1e3 * r['s_per_step_min']:.3g}, {1e3 * r['s_per_step_max']:.3g}] | "
              f"{1e3 * r['cpu_s_per_step']:.3g} | {r['s_per_strain']:.3g} | {r['pairs']} | {r['tracemalloc_peak_MB']:.1f} |")
    print("\n| kind | exponent b (s/step ~ N^b) | exponent (s/strain) |\n|---|---|---|")
    for k, (b, b2) in fits.items():
        print(f"| {k} | {b:.2f} | {b2:.2f} |")
    steady = {}
    for (kind, n) in TARGETS:
        if (kind, n) not in cases:
            continue
        sim = cases[(kind, n)]["sim"]
        if sim.state.strain < STEADY[0]:
            segment(sim, STEADY[0] - sim.state.strain)
        dt, steps, ds = segment(sim, STEADY[1])
        steady[(kind, n)] = (dt / ds, segment.cpu / ds, steps / ds, sim.state.strain)
    print("\n| target | early window s/strain | steady s/strain (wall, CPU) | steady steps/strain | met (steady wall) |")
    print("|---|---|---|---|---|")
    for (kind, n), tgt in TARGETS.items():
        r = next((r for r in rows if r["kind"] == kind and r["n"] == n), None)
        if r and (kind, n) in steady:
            w, c, sps, _ = steady[(kind, n)]
            print(f"| {kind} N={n} < {tgt} s/strain | {r['s_per_strain']:.3g} | {w:.3g}, {c:.3g} | {sps:.4g} | "
                  f"{'yes' if w < tgt else 'NO'} |")
    try:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt

        fig, axs = plt.subplots(1, 2, figsize=(10, 4))
        for kind in ns:
            rr = [r for r in rows if r["kind"] == kind]
            nn = [r["n"] for r in rr]
            lab = f"{kind} (b={fits[kind][0]:.2f})" if kind in fits else kind
            axs[0].loglog(nn, [r["s_per_step"] for r in rr], "o-", label=lab)
            axs[1].loglog(nn, [r["s_per_strain"] for r in rr], "o-", label=kind)
        for (kind, n), tgt in TARGETS.items():
            axs[1].plot([n], [tgt], "k_", ms=14)
        axs[1].plot([], [], "k_", ms=14, label="targets")
        axs[0].set(xlabel="N", ylabel="s / step", title="cost per step")
        axs[1].set(xlabel="N", ylabel="s / unit strain", title="cost per unit strain (phi=0.5, T~_A=+20)")
        for a in axs:
            a.legend(fontsize=8)
            a.grid(True, which="both", alpha=0.3)
        fig.tight_layout()
        fig.savefig(HERE / f"scaling{tag}.png", dpi=110)
    except Exception as e:  # plotting is optional
        print("plot failed:", e)
    if not args.no_profile:
        for (kind, n), tgt in TARGETS.items():
            if (kind, n) in cases:
                dt, steps = profile_case(cases[(kind, n)]["sim"], STRAIN[kind][1], HERE / f"profile_{kind}_{n}.txt")
                print(f"profiled {kind} N={n}: {steps} steps, {dt:.2f} s (with cProfile overhead)")
    print(f"total wall {time.perf_counter() - t_start:.0f} s")


if __name__ == "__main__":
    main()
