"""Work-precision study of the time integrators (issue 6, item 2).

The demo scene (N = 500, phi = 0.5, T~_A = +20, lubrication + frictional contact, simple
shear) is run from one initial state with each integrator (euler, pc) and a range of step
bounds ``run.max_displacement``; for each run we record

- the wall time and the number of steps per unit strain;
- (a) the short-time trajectory error: RMS over particles of the difference of the unwrapped
  positions at strain 1 against a reference run (pc, a bound ten times tighter than the
  tightest swept one), in units of a;
- (b) the steady shear viscosity eta and coordination number Z: mean over the strain window
  [3, 8] (shorter than the ideal of the issue, given the time budget of the study),
  with block-average error bars (10 blocks of 0.5 strain), compared with a steady
  reference run (pc at the tightest bound).

The contact stiffness is held fixed (``stiffness = "fixed"``, k_n = 2000, k_t = 1000, the
demo's starting values) so that every run integrates the same equations: in the automatic
mode k_n changes by a factor per *step* (0.999 ... 1.01), so its history (and the physics)
depends on the number of steps per strain. A few "auto" runs measure that effect on eta and Z.

Usage::

    python benchmarks/work_precision/run.py            # the study (11 min at load 5-11, 2 processes)
    python benchmarks/work_precision/run.py --analyze  # only re-analyze the cached runs
    python benchmarks/work_precision/run.py --quick    # a smoke test (small N, short strain)

Runs are cached in ``--cache`` (default /tmp/activesusp_work_precision) so an interrupted
study resumes; outputs (results.csv, table.md, work_precision.png) go next to this file.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import platform
import subprocess
import sys
import time
from multiprocessing import get_context
from pathlib import Path

os.environ.setdefault("OMP_NUM_THREADS", "1")
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
os.environ.setdefault("MKL_NUM_THREADS", "1")

import numpy as np  # noqa: E402

HERE = Path(__file__).resolve().parent
LOG_EVERY = 0.05
TRAJ_STRAIN = 1.0
WINDOW = (3.0, 8.0)
N_BLOCKS = 10
#: ms per step measured interleaved on an unloaded moment (timing.py, 2026-12-13 01:09, load 1.6):
#: euler 0.89/1.01, pc 1.71/1.84 at bounds 2e-3/1e-2. The wall times of the study itself ran
#: at load 5-11 and are kept in the CSV, but the plot uses steps/strain x these costs.
MS_PER_STEP = {"euler": 0.95, "pc": 1.78}


def build_scene(integrator, bound, stiffness="fixed", n=500):
    from activesusp.scene import demo_scene_text
    from activesusp.scene import Scene

    over = [
        (["system", "n"], n),
        (["run", "integrator"], integrator),
        (["run", "max_displacement"], bound),
        (["interactions", "frictional_contact", "stiffness"], stiffness),
    ]
    return Scene.from_toml(demo_scene_text()).with_overrides(over)


def job_name(job):
    return f"{job['role']}_{job['integrator']}_{job['bound']:g}_{job['stiffness']}_s{job['strain']:g}"


def run_job(job, cache, n):
    """Run one case; log eta, Z, kn every LOG_EVERY strain; save positions at strain 1."""
    from activesusp.stress import measures

    out = Path(cache) / (job_name(job) + ".npz")
    if out.exists():
        return str(out)
    scene = build_scene(job["integrator"], job["bound"], job["stiffness"], n=n)
    sim = scene.build_simulation()
    contact = next(i for i in sim.interactions if i.name == "frictional_contact")
    rows = []
    pos1 = None
    steps1 = wall1 = None
    nlog = int(round(job["strain"] / LOG_EVERY))
    for k in range(1, nlog + 1):
        sim.run(strain=k * LOG_EVERY)
        ctx, delta = sim.instantaneous()
        m = measures(sim, ctx, delta)
        lg = contact.log(ctx)
        rows.append((sim.state.strain, m["eta"], lg["Z"], lg["kn"], lg["max_overlap"], sim.steps_run, sim.wall_time))
        if abs(sim.state.strain - TRAJ_STRAIN) < 1e-9:
            pos1 = sim.state.unwrapped().copy()
            steps1, wall1 = sim.steps_run, sim.wall_time
    np.savez(out, rows=np.array(rows), pos1=pos1, steps1=steps1, wall1=wall1,
             job=json.dumps(job), host=platform.node())
    return str(out)


def _worker(args):
    job, cache, n = args
    t0 = time.perf_counter()
    path = run_job(job, cache, n)
    return job_name(job), path, time.perf_counter() - t0


def jobs_for(quick=False):
    """The cases. 'ref_traj': the trajectory reference (pc, 10x tighter than the tightest
    swept bound); 'ref_steady': the steady reference (pc, the tightest bound, to strain 8);
    'sweep': steady runs to strain 8 (they also give the strain-1 trajectory point);
    'auto': runs in the automatic stiffness mode (the demo as shipped). Sized for a loaded
    2-core machine (11 min with 2 processes at load 5-11); a 'traj' role (strain 1 only) is
    supported for tighter bounds."""
    end = WINDOW[1]
    J = []

    def add(role, integ, bound, strain, stiffness="fixed"):
        J.append(dict(role=role, integrator=integ, bound=bound, strain=strain, stiffness=stiffness))

    if quick:
        add("ref_traj", "pc", 5e-4, TRAJ_STRAIN)
        add("ref_steady", "pc", 2e-3, 4.0)
        for integ in ("euler", "pc"):
            for b in (5e-3, 2e-2):
                add("sweep", integ, b, 4.0)
        return J
    add("ref_traj", "pc", 2e-4, TRAJ_STRAIN)
    add("ref_steady", "pc", 2e-3, end)
    for b in (2e-3, 5e-3, 1e-2, 2e-2):
        add("sweep", "euler", b, end)
    for b in (5e-3, 1e-2, 2e-2):
        add("sweep", "pc", b, end)
    for b in (2e-3, 1e-2):
        add("auto", "euler", b, end, stiffness="auto")
    return J


def est_cost(job):
    steps = 9.0 / job["bound"] * job["strain"]
    return steps * (1.5 if job["integrator"] == "pc" else 1.0)


# ------------------------------------------------------------------------------------------
def block_mean(t, y, lo, hi, nb=N_BLOCKS):
    m = (t > lo + 1e-9) & (t <= hi + 1e-9)
    y = y[m]
    if y.size < nb:
        return float(np.mean(y)) if y.size else math.nan, math.nan
    blocks = np.array([b.mean() for b in np.array_split(y, nb)])
    return float(y.mean()), float(blocks.std(ddof=1) / math.sqrt(nb))


def analyze(cache, quick=False):
    cache = Path(cache)
    data = {}
    for job in jobs_for(quick):
        p = cache / (job_name(job) + ".npz")
        if p.exists():
            z = np.load(p, allow_pickle=False)
            data[job_name(job)] = (job, z)
    ref_t = [v for v in data.values() if v[0]["role"] == "ref_traj"]
    ref_s = [v for v in data.values() if v[0]["role"] == "ref_steady"]
    pos_ref = ref_t[0][1]["pos1"] if ref_t else None
    lo, hi = (3.0, 4.0) if quick else WINDOW
    ref_eta = ref_Z = None
    if ref_s:
        r = ref_s[0][1]["rows"]
        ref_eta = block_mean(r[:, 0], r[:, 1], lo, hi)
        ref_Z = block_mean(r[:, 0], r[:, 2], lo, hi)
    out = []
    for name, (job, z) in data.items():
        rows = z["rows"]
        steps1, wall1 = float(z["steps1"]), float(z["wall1"])
        row = dict(role=job["role"], integrator=job["integrator"], bound=job["bound"], stiffness=job["stiffness"],
                   strain=job["strain"], steps_per_strain_0_1=steps1 / TRAJ_STRAIN,
                   s_per_strain_0_1=wall1 / TRAJ_STRAIN)
        row["traj_err"] = (float(np.sqrt(np.mean(np.sum((z["pos1"] - pos_ref) ** 2, axis=1))))
                           if pos_ref is not None and job["role"] != "ref_traj" else math.nan)
        if job["strain"] >= hi - 1e-9:
            s = rows[:, 0]
            m1 = np.argmin(np.abs(s - TRAJ_STRAIN))
            dsteps = rows[-1, 5] - rows[m1, 5]
            dwall = rows[-1, 6] - rows[m1, 6]
            row["steps_per_strain_1_end"] = dsteps / (s[-1] - s[m1])
            row["s_per_strain_1_end"] = dwall / (s[-1] - s[m1])
            row["eta"], row["eta_err"] = block_mean(s, rows[:, 1], lo, hi)
            row["Z"], row["Z_err"] = block_mean(s, rows[:, 2], lo, hi)
            row["kn_end"] = float(rows[-1, 3])
            row["max_overlap_window"] = float(np.max(rows[(s > lo) & (s <= hi + 1e-9), 4]))
            if ref_eta is not None:
                row["eta_dev_sigma"] = (row["eta"] - ref_eta[0]) / math.hypot(row["eta_err"], ref_eta[1])
                row["Z_dev_sigma"] = (row["Z"] - ref_Z[0]) / math.hypot(row["Z_err"], ref_Z[1])
        out.append(row)
    order = {"ref_traj": 0, "ref_steady": 1, "sweep": 2, "traj": 3, "auto": 4}
    out.sort(key=lambda r: (r["stiffness"] != "fixed", r["integrator"], r["bound"], order[r["role"]]))
    return out


def write_outputs(rows, outdir, quick=False):
    import csv

    outdir = Path(outdir)
    keys = ["role", "integrator", "bound", "stiffness", "strain", "steps_per_strain_0_1", "s_per_strain_0_1",
            "steps_per_strain_1_end", "s_per_strain_1_end", "traj_err", "eta", "eta_err", "eta_dev_sigma",
            "Z", "Z_err", "Z_dev_sigma", "kn_end", "max_overlap_window"]
    suffix = "_quick" if quick else ""
    with open(outdir / f"results{suffix}.csv", "w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=keys)
        w.writeheader()
        for r in rows:
            w.writerow({k: r.get(k, "") for k in keys})

    def fmt(v, spec):
        return "" if v is None or (isinstance(v, float) and math.isnan(v)) else format(v, spec)

    lines = ["| integrator | bound | stiffness | run | steps/strain | s/strain | traj err (a) | eta +- err | "
             "(eta-ref)/sigma | Z +- err | (Z-ref)/sigma |",
             "|---|---|---|---|---|---|---|---|---|---|---|"]
    for r in rows:
        long = "eta" in r
        sps = r.get("steps_per_strain_1_end") if long else r["steps_per_strain_0_1"]
        spt = r.get("s_per_strain_1_end") if long else r["s_per_strain_0_1"]
        lines.append(
            f"| {r['integrator']} | {r['bound']:g} | {r['stiffness']} | {r['role']} (to {r['strain']:g}) | "
            f"{fmt(sps, '.0f')} | {fmt(spt, '.3g')} | {fmt(r['traj_err'], '.2e')} | "
            + (f"{r['eta']:.3f} +- {r['eta_err']:.3f} | {fmt(r.get('eta_dev_sigma'), '+.1f')} | "
               f"{r['Z']:.3f} +- {r['Z_err']:.3f} | {fmt(r.get('Z_dev_sigma'), '+.1f')} |" if long else " | | | |"))
    (outdir / f"table{suffix}.md").write_text("\n".join(lines) + "\n")

    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    def est(r, key):
        return r[key] * MS_PER_STEP[r["integrator"]] / 1e3

    fig, axes = plt.subplots(1, 3, figsize=(14, 4.2))
    marker = {"euler": "o", "pc": "s"}
    for integ in ("euler", "pc"):
        sel = sorted([r for r in rows if r["integrator"] == integ and r["stiffness"] == "fixed"
                      and not math.isnan(r["traj_err"])], key=lambda r: r["bound"])
        if sel:
            xs = [est(r, "steps_per_strain_0_1") for r in sel]
            axes[0].loglog(xs, [r["traj_err"] for r in sel], marker[integ] + "-", label=integ)
            for r, x in zip(sel, xs):
                axes[0].annotate(f"{r['bound']:g}", (x, r["traj_err"]), fontsize=7,
                                 textcoords="offset points", xytext=(3, 3))
    # steady panels: value +- block error against the cost; the band is the reference +- the
    # run-to-run standard deviation over every steady run (the honest uncertainty, see results.md)
    steady = [r for r in rows if "eta" in r]
    extra = []
    ps = outdir / "pc_patched_steady.csv"
    if ps.exists() and not quick:
        with open(ps) as f:
            extra = [dict(integrator="pc", bound=float(r["bound"]), stiffness="patched",
                          steps_per_strain_1_end=float(r["steps_per_strain_1_8"]), eta=float(r["eta"]),
                          eta_err=float(r["eta_err"]), Z=float(r["Z"]), Z_err=float(r["Z_err"]), role="patched")
                     for r in csv.DictReader(f)]
    allst = steady + extra
    ref = [r for r in rows if r["role"] == "ref_steady"]
    styles = {("euler", "fixed"): ("o", "C0"), ("euler", "auto"): ("o", "C1"), ("pc", "fixed"): ("s", "C2"),
              ("pc", "patched"): ("^", "C3")}
    for ax, key in ((axes[1], "eta"), (axes[2], "Z")):
        if ref and len(allst) > 2:
            sd = float(np.std([r[key] for r in allst], ddof=1))
            x0 = ref[0][key]
            ax.axhspan(x0 - sd, x0 + sd, color="grey", alpha=0.15, label=f"ref +- run-to-run sd ({sd:.3f})")
            ax.axhline(x0, color="grey", lw=0.8)
        for (integ, stiff), (mk, col) in styles.items():
            ss = sorted([r for r in allst if r["integrator"] == integ and r["stiffness"] == stiff
                         and r["role"] != "ref_steady"], key=lambda r: r["bound"])
            if not ss:
                continue
            x = [est(r, "steps_per_strain_1_end") for r in ss]
            lab = {"fixed": "", "auto": " (auto k)", "patched": " (corrector patch)"}[stiff]
            ax.errorbar(x, [r[key] for r in ss], yerr=[r[key + "_err"] for r in ss], fmt=mk + "-", color=col,
                        capsize=2, label=integ + lab, alpha=0.85)
            for r, xi in zip(ss, x):
                ax.annotate(f"{r['bound']:g}", (xi, r[key]), fontsize=7, textcoords="offset points", xytext=(3, 3))
        ax.set_xscale("log")
    patched = outdir / "pc_patched.csv"
    if patched.exists() and not quick:
        with open(patched) as f:
            pr = [r for r in csv.DictReader(f) if r["integrator"].startswith("pc")]
        pr.sort(key=lambda r: float(r["bound"]))
        xs = [float(r["steps_per_strain_0_1"]) * MS_PER_STEP["pc"] / 1e3 for r in pr]
        axes[0].loglog(xs, [float(r["traj_err_vs_patched_ref"]) for r in pr], "^--", label="pc, corrector patch")
        for r, x in zip(pr, xs):
            axes[0].annotate(f"{float(r['bound']):g}", (x, float(r["traj_err_vs_patched_ref"])), fontsize=7,
                             textcoords="offset points", xytext=(3, 3))
    axes[0].axhline(0.1, color="grey", lw=0.8, ls=":")
    axes[0].set_xlabel("s per unit strain (steps/strain x interleaved ms/step)")
    axes[0].set_ylabel("RMS position error at strain 1 (a)")
    axes[0].set_title("trajectory error vs pc reference")
    for ax, key in ((axes[1], "eta"), (axes[2], "Z")):
        ax.set_xlabel("s per unit strain, strain 1-8 (steps/strain x ms/step)")
        ax.set_ylabel(f"{key} (mean over strain {WINDOW[0]:g}-{WINDOW[1]:g}, block error)")
        ax.set_title(f"{key}: reference pc 2e-3 (grey line)")
    from matplotlib.ticker import NullFormatter

    for ax in axes:
        ax.xaxis.set_minor_formatter(NullFormatter())
        ax.legend(fontsize=7)
        ax.grid(True, which="both", alpha=0.3)
    fig.tight_layout()
    fig.savefig(outdir / f"work_precision{suffix}.png", dpi=110)


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--cache", default="/tmp/activesusp_work_precision")
    p.add_argument("--procs", type=int, default=2)
    p.add_argument("--quick", action="store_true")
    p.add_argument("--analyze", action="store_true", help="only analyze the cached runs")
    a = p.parse_args(argv)
    n = 150 if a.quick else 500
    cache = Path(a.cache + ("_quick" if a.quick else ""))
    cache.mkdir(parents=True, exist_ok=True)
    if not a.analyze:
        jobs = sorted(jobs_for(a.quick), key=est_cost, reverse=True)  # longest first
        t0 = time.perf_counter()
        meta = {"started": time.strftime("%Y-%m-%dT%H:%M:%S%z"), "uptime_start": _sh("uptime"),
                "lscpu": _sh("lscpu | head -15"), "python": sys.version.split()[0]}
        with get_context("fork").Pool(a.procs) as pool:
            for name, path, dt in pool.imap_unordered(_worker, [(j, str(cache), n) for j in jobs]):
                print(f"[{time.perf_counter() - t0:7.1f} s] {name}: {dt:.1f} s", flush=True)
        meta.update({"wall_s": time.perf_counter() - t0, "uptime_end": _sh("uptime"),
                     "finished": time.strftime("%Y-%m-%dT%H:%M:%S%z")})
        (cache / "meta.json").write_text(json.dumps(meta, indent=2))
        print(json.dumps(meta, indent=2))
    rows = analyze(cache, a.quick)
    write_outputs(rows, HERE, a.quick)
    print((HERE / ("table_quick.md" if a.quick else "table.md")).read_text())


def _sh(cmd):
    try:
        return subprocess.run(cmd, shell=True, capture_output=True, text=True, timeout=10).stdout.strip()
    except Exception as e:  # pragma: no cover
        return str(e)


if __name__ == "__main__":
    main()
