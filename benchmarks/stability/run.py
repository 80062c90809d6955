"""Stability envelope (issue 6, item 5): N = 500, phi x T~_A x sign(gammadot) x composition.

Run:  python benchmarks/stability/run.py [--strain 20] [--budget 900] [--workers 2]
        [--compositions full,contact_only,lubrication_only] [--phi 0.3,0.5,0.7]
        [--torques -140,-20,0,20,140] [--n 500]
Writes benchmarks/stability/results.csv (one row per case) and prints a markdown table.
      python benchmarks/stability/run.py --merge a.csv b.csv ... [--out results.csv]
merges the rows of several partial runs (a case run in any file replaces "not run").

A case passes ("ok") when the run reaches the strain without SimulationError, every state
is finite, the largest overlap seen at any step stays under 5% of a and every solve met the
solver's residual check (a failed check raises, so "converged" = no SolverError). Columns:
max overlap (over all steps, relative to the smaller radius), min gap (smallest surface gap
h / a over all steps: negative = overlap), steps per strain, wall seconds, status.

Compositions (MODEL.md section 4; stiffness "auto", default run settings):
  full              stokes_drag + lubrication + frictional_contact (mu = inf) + active_torque
  contact_only      stokes_drag + frictional_contact (mu = inf) + active_torque
  lubrication_only  stokes_drag + lubrication + normal_contact + active_torque

Cases are ordered so that a limited --budget (seconds) covers every (composition, phi,
sign) at the extreme torques first; cases that do not start before the budget runs out are
listed as "not run". With --workers 2 two cases run at once (wall times then include the
contention of a 2-core machine).
"""

from __future__ import annotations

import os

for _v in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_v, "1")

import argparse  # noqa: E402
import csv  # noqa: E402
import itertools  # noqa: E402
import pathlib  # noqa: E402
import time  # noqa: E402
from concurrent.futures import ProcessPoolExecutor  # noqa: E402

import numpy as np  # noqa: E402

HERE = pathlib.Path(__file__).resolve().parent

from activesusp.testing.envelope import COMPOSITIONS, OVERLAP_LIMIT, GapMonitor, envelope_scene  # noqa: E402


def run_case(comp, phi, torque, sign, n=500, strain=1.0, seed=1):
    from activesusp.simulation import SimulationError

    scene = envelope_scene(comp, phi, torque, sign, n=n, strain=strain, seed=seed)
    mon = GapMonitor()
    sim = scene.build_simulation(observers=[mon])
    t0 = time.perf_counter()
    status, msg = "ok", ""
    try:
        sim.run(strain=strain)
    except SimulationError as e:
        status, msg = f"failed:{e.kind}", str(e)
    wall = time.perf_counter() - t0
    st = sim.state
    finite = all(np.all(np.isfinite(a)) for a in (st.pos, st.vel, st.omega, st.box.h))
    max_ov = mon.max_overlap
    if status == "ok" and not finite:
        status = "NaN"
    if status == "ok" and max_ov >= OVERLAP_LIMIT:
        status = "overlap>5%"
    return {
        "composition": comp, "phi": phi, "torque": torque, "rate": sign, "n": n,
        "strain_target": strain, "strain_run": st.strain, "steps": sim.steps_run,
        "steps_per_strain": sim.steps_run / st.strain if st.strain > 0 else float("nan"),
        "wall_s": wall, "max_overlap": max_ov, "min_gap": mon.min_gap, "finite": finite,
        "solver": type(sim.solver).__name__, "status": status, "message": msg[:300],
    }


def ordered_cases(comps, phis, torques):
    cases = list(itertools.product(comps, phis, torques, (1.0, -1.0)))
    ext = max(abs(t) for t in torques)

    def rank(c):  # extremes first, then the rest; spread over compositions
        comp, phi, t, s = c
        return (0 if abs(t) == ext else 1 if t == 0 else 2, comps.index(comp), phis.index(phi), t, -s)

    return sorted(cases, key=rank)


FIELDS = ["composition", "phi", "torque", "rate", "n", "strain_target", "strain_run", "steps",
          "steps_per_strain", "wall_s", "max_overlap", "min_gap", "finite", "solver", "status", "message"]


def print_table(rows):
    print("\n| composition | phi | T~_A | gammadot | strain run | max overlap / a | min gap / a | steps/strain | wall s | status |")
    print("|---|---|---|---|---|---|---|---|---|---|")
    for r in rows:
        if r["status"] == "not run" or r.get("wall_s", "") in ("", None):
            print(f"| {r['composition']} | {r['phi']} | {float(r['torque']):+g} | {float(r['rate']):+g} | - | - | - | - | - | {r['status']} |")
            continue
        f = {k: float(r[k]) for k in ("torque", "rate", "strain_run", "max_overlap", "min_gap", "steps_per_strain", "wall_s")}
        print(f"| {r['composition']} | {r['phi']} | {f['torque']:+g} | {f['rate']:+g} | {f['strain_run']:.3g} | "
              f"{f['max_overlap']:.4f} | {f['min_gap']:.4f} | {f['steps_per_strain']:.4g} | {f['wall_s']:.1f} | {r['status']} |")


def merge(files, out):
    comps = list(COMPOSITIONS)
    best = {}
    for fn in files:
        for r in csv.DictReader(open(fn)):
            key = (r["composition"], float(r["phi"]), float(r["torque"]), float(r["rate"]))
            if key not in best or best[key]["status"] == "not run":
                best[key] = r
    rows = [best[k] for k in sorted(best, key=lambda k: (comps.index(k[0]), k[1], k[2], -k[3]))]
    with open(out, "w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=FIELDS)
        w.writeheader()
        for r in rows:
            w.writerow({k: r.get(k, "") for k in FIELDS})
    print_table(rows)


def write_rows(rows, comps, out):
    """Write the finished cases to ``out`` (sorted; atomically, via a temporary file)."""
    rows = sorted(rows, key=lambda r: (comps.index(r["composition"]), r["phi"], r["torque"], -r["rate"]))
    tmp = pathlib.Path(str(out) + ".tmp")
    with open(tmp, "w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=FIELDS)
        w.writeheader()
        for r in rows:
            w.writerow({k: r.get(k, "") for k in FIELDS})
    os.replace(tmp, out)
    return rows


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--merge", nargs="+", help="merge these result CSVs into --out and print the table")
    ap.add_argument("--strain", type=float, default=20.0)
    ap.add_argument("--budget", type=float, default=float("inf"), help="seconds; later cases are skipped")
    ap.add_argument("--workers", type=int, default=1)
    ap.add_argument("--n", type=int, default=500)
    ap.add_argument("--compositions", default="full,contact_only,lubrication_only")
    ap.add_argument("--phi", default="0.3,0.5,0.7")
    ap.add_argument("--torques", default="-140,-20,0,20,140")
    ap.add_argument("--out", default=str(HERE / "results.csv"))
    ap.add_argument("--skip", nargs="+", metavar="CSV", default=(),
                    help="skip the cases these earlier result files already have (merge them afterwards)")
    ap.add_argument("--longest-first", metavar="PRIOR_CSV",
                    help="order the cases by the wall time they took in an earlier (shorter) run, longest first; "
                         "this shortens the total with several workers")
    args = ap.parse_args()
    if args.merge:
        merge(args.merge, args.out)
        return
    comps = args.compositions.split(",")
    phis = [float(x) for x in args.phi.split(",")]
    torques = [float(x) for x in args.torques.split(",")]
    cases = ordered_cases(comps, phis, torques)
    if args.longest_first:
        prior = {(r["composition"], float(r["phi"]), float(r["torque"]), float(r["rate"])): float(r["wall_s"] or 0)
                 for r in csv.DictReader(open(args.longest_first))}
        cases.sort(key=lambda c: -prior.get(c, float("inf")))
    done_before = {(r["composition"], float(r["phi"]), float(r["torque"]), float(r["rate"]))
                   for fn in args.skip for r in csv.DictReader(open(fn)) if r["status"] != "not run"}
    cases = [c for c in cases if c not in done_before]
    t_start = time.perf_counter()
    rows = []
    with ProcessPoolExecutor(max_workers=args.workers) as ex:
        pending = {}
        it = iter(cases)
        done_all = False
        while not done_all or pending:
            while not done_all and len(pending) < args.workers:
                c = next(it, None)
                if c is None:
                    done_all = True
                    break
                if time.perf_counter() - t_start > args.budget:
                    rows.append({"composition": c[0], "phi": c[1], "torque": c[2], "rate": c[3], "n": args.n,
                                 "strain_target": args.strain, "status": "not run"})
                    continue
                pending[ex.submit(run_case, *c, n=args.n, strain=args.strain)] = c
            if pending:
                from concurrent.futures import FIRST_COMPLETED, wait

                done, _ = wait(list(pending), return_when=FIRST_COMPLETED)
                for f in done:
                    c = pending.pop(f)
                    try:
                        r = f.result()
                    except Exception as e:  # noqa: BLE001 - record, go on
                        r = {"composition": c[0], "phi": c[1], "torque": c[2], "rate": c[3], "n": args.n,
                             "strain_target": args.strain, "status": f"error:{type(e).__name__}",
                             "message": str(e)[:300]}
                    rows.append(r)
                    write_rows(rows, comps, args.out)  # after every case: a stopped run keeps what it did
                    print(f"[{time.perf_counter() - t_start:6.0f} s] {r['composition']:16s} phi={r['phi']} "
                          f"T={r['torque']:+g} gd={r['rate']:+g}: {r['status']} "
                          f"ov={r.get('max_overlap', float('nan')):.4f} steps/strain={r.get('steps_per_strain', float('nan')):.4g} "
                          f"wall={r.get('wall_s', float('nan')):.1f}", flush=True)
    rows = write_rows(rows, comps, args.out)
    print(f"\ntotal {time.perf_counter() - t_start:.0f} s; {len(rows)} cases -> {args.out}")
    print_table(rows)


if __name__ == "__main__":
    main()
