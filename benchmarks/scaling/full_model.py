"""Speed of the full model (issue 13): the target table, before and after, in one run.

Run:  python benchmarks/scaling/full_model.py [--only NAME ...] [--rounds 3] [--exponent]
          [--max-displacement X] [--skin S] [--tangential-springs implicit] [--no-before] [--out FILE]
Prints markdown tables and writes benchmarks/scaling/full_model.csv (results.md is written by
hand from them, with the machine, date and load).

Paths compared on the *same* warmed state (a deep copy), the segments interleaved round by
round so a load burst hits both:

  new     the default: the compiled step (activesusp.fastpath) with the block LDL^T
  before  the generic Python step with qdldl (spd_check_every = 16) and skin 0.3, the
          default up to commit 0a2def2 (``Simulation(fast_path=False)`` +
          ``DirectSolver("qdldl")``); for the contact-only scene the previous default was
          already the compiled step (unchanged since: benchmarks/scaling/results.md)

Scenes (phi, T~_A, N): the demo's physics (stokes_drag + lubrication + frictional_contact mu = 1
+ active_torque, simple shear, the default step control and contact stiffness), and the
contact-only ablation (no lubrication). Each is warmed up on the new path to strain ``WARM``
(the random start relaxes, the automatic stiffness settles), then measured over ``rounds``
segments of ``SEG`` strain per path. s/strain = median (CPU s/step) x median (steps/strain);
CPU time (time.process_time) is robust to other jobs on this shared 2-core machine.

The floor (issue 13): the linear algebra a step cannot avoid, the numeric block factorizations
and triangular solves it performs (two per accepted step, one more per rejected prediction),
timed alone on the matrix of the state at the end of the window; the ratio is the compiled
step's CPU time over it. The solves: the same count of the compiled step's whole solves
(``_kernels.fused._solve_pairs``: the matrix's values as well, the lubrication and dashpot
blocks, the springs and the residual check), timed alone on the same state; what is left of the
step beyond them is its geometry, advance, stretches and step control.
"""

from __future__ import annotations

import os

for _v in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_v, "1")

import argparse  # noqa: E402
import contextlib  # noqa: E402
import copy  # noqa: E402
import csv  # noqa: E402
import pathlib  # noqa: E402
import platform  # noqa: E402
import statistics  # noqa: E402
import subprocess  # noqa: E402
import time  # noqa: E402

import numpy as np  # noqa: E402

from numba import njit  # noqa: E402

from activesusp._kernels import fused as KF  # noqa: E402
from activesusp._kernels.cells import pair_geometry  # noqa: E402
from activesusp.scene import Scene  # noqa: E402
from activesusp.solve import BlockSymbolic, DirectSolver  # noqa: E402

HERE = pathlib.Path(__file__).resolve().parent
WARM = 1.0

FULL = {"stokes_drag": {}, "lubrication": {}, "frictional_contact": {"mu": 1.0}, "active_torque": {"torque": 20.0}}
CONTACT = {"stokes_drag": {}, "frictional_contact": {"mu": 1.0}, "active_torque": {"torque": 20.0}}
#: name: (interactions, N, phi, torque, segment strain, target s/strain)
SCENES = {
    "full N=500": (FULL, 500, 0.5, 20.0, 0.1, 0.5),
    "full N=3000": (FULL, 3000, 0.5, 20.0, 0.05, 3.0),
    "full N=10000": (FULL, 10000, 0.5, 20.0, 0.02, 12.0),
    "full N=3000 T+110": (FULL, 3000, 0.5, 110.0, 0.02, 10.0),
    "full N=3000 phi 0.7": (FULL, 3000, 0.7, 20.0, 0.02, 15.0),
    "contact N=3000": (CONTACT, 3000, 0.5, 20.0, 0.05, 0.8),
}
EXPONENT_N = (500, 3000, 10000, 30000)


#: [run] keys every scene is built with (``--max-displacement``: a step bound other than the default)
RUN = {}
#: [interactions.frictional_contact] keys every scene is built with (``--tangential-springs``)
CONTACT_KEYS = {}


def build(inter, n, phi, torque):
    inter = copy.deepcopy(inter)
    inter["active_torque"]["torque"] = torque
    inter["frictional_contact"].update(CONTACT_KEYS)
    data = {"system": {"n": n, "phi": phi, "seed": 1}, "flow": {"kind": "simple_shear", "rate": 1.0},
            "interactions": inter, "run": {"strain": 1.0, **RUN}}
    return Scene.from_dict(data).build_simulation()


def before_path(sim):
    """A deep copy of ``sim`` on the previous default: the generic step with qdldl."""
    from activesusp.neighbors import NeighborList

    old = copy.deepcopy(sim)
    old.fast_path = None
    if old.uses_pair_resistance:
        old.solver = DirectSolver("qdldl", spd_check_every=16)
    old.skin = 0.3  # the previous default skin (rebuilt at the first step)
    old.neighbors = NeighborList(old.cutoff, old.skin)
    return old


def segment(sim, strain):
    k0, g0 = sim.steps_run, sim.state.strain
    c0, t0 = time.process_time(), time.perf_counter()
    sim.run(strain=sim.state.strain + strain)
    return (time.process_time() - c0, time.perf_counter() - t0, sim.steps_run - k0, sim.state.strain - g0)


@contextlib.contextmanager
def recorded_solves(sim, record):
    """Within the block, ``sim.solver`` is one that calls ``record(system, rhs)`` for every
    generic solve, then solves as the blockldl DirectSolver."""
    solver = DirectSolver("blockldl")
    orig = sim.solver

    class Recorder:
        check_tol = orig.check_tol

        def solve(self, system, rhs, x0=None):
            record(system, rhs)
            return solver.solve(system, rhs, x0)

    sim.solver = Recorder()
    try:
        yield
    finally:
        sim.solver = orig


def capture(sim):
    """The generic solve's system and right-hand side at the current state."""
    cap = {}
    with recorded_solves(sim, lambda system, rhs: cap.update(s=system, b=rhs)):
        sim.instantaneous()
    return cap["s"], np.ascontiguousarray(cap["b"], dtype=np.float64)


def floor(sim, reps=20):
    """CPU s of one numeric block factorization + one triangular solve on the current matrix,
    assembled (median of reps)."""
    s, b = capture(sim)
    pi, pj, blocks = s._pairs()
    sym = BlockSymbolic(s.n, pi, pj)
    diag = np.ascontiguousarray(s.diag)
    sym.factor(diag, blocks)  # the assembly, not timed: the compiled step adds its blocks in place
    out = []
    for _ in range(reps):
        c0 = time.process_time()
        sym.factor_assembled()
        sym.solve(b)
        out.append(time.process_time() - c0)
    return statistics.median(out), sym.nnz_L, len(pi)


@njit
def _solves(k, pi, pj, rij, dist, radius, stretch, kn, kt, F0, T0, law, fac, L, delta, F, T):
    ok = True
    counts = np.zeros(2)
    sliding = np.zeros(pi.shape[0], dtype=np.int8)  # the lagged Coulomb set (implicit springs only)
    for _ in range(k):
        ok = KF._solve_pairs(pi, pj, rij, dist, radius, stretch, kn, kt, F0, T0, law, fac, L, delta, F, T, 0, counts,
                             sliding, np.inf, 0.0)[0] and ok
    return ok


def solve_floor(sim, reps=20, k=10):
    """CPU s of one whole solve of the compiled step (``_kernels.fused._solve_pairs``: the
    lubrication and dashpot blocks added into the permuted matrix, the springs, the numeric
    factorization, the triangular solve and the residual check) on the current state, in a
    compiled loop of ``k`` calls (median of reps): what each of the step's two solves costs
    before anything else a step does (geometry, advance, stretches, step control)."""
    fp = sim.fast_path
    ctx = sim.context()
    law, fac = fp._law_and_factor(ctx)
    st = sim.state
    h = np.array(st.box.h, dtype=np.float64)
    pi, pj = np.ascontiguousarray(ctx.pi, dtype=np.int64), np.ascontiguousarray(ctx.pj, dtype=np.int64)
    rij, dist = pair_geometry(np.ascontiguousarray(st.pos, dtype=np.float64), h, np.linalg.inv(h), pi, pj)
    c = fp.contact
    k_io = st.extra[f"{c.name}.k"]
    stretch = np.array(c.stretch(ctx), dtype=np.float64) if fp.frictional else np.zeros((pi.shape[0], 2))
    _, F0, T0, _ = fp._parts[1]
    L = np.zeros((2, 2))
    L[0, 1] = float(ctx.rate)
    radius = np.ascontiguousarray(st.radius, dtype=np.float64)
    n = radius.shape[0]
    delta = np.empty(3 * n)
    Fw, Tw = np.zeros((n, 2)), np.zeros(n)
    args = (pi, pj, rij, dist, radius, stretch, float(k_io[0]), float(k_io[1]), F0, T0, law, fac, L, delta, Fw, Tw)
    if not _solves(1, *args):
        raise RuntimeError("solve floor: the captured solve failed its checks")
    out = []
    for _ in range(reps):
        c0 = time.process_time()
        _solves(k, *args)
        out.append((time.process_time() - c0) / k)
    return statistics.median(out)


def measure(name, rounds, before=True):
    inter, n, phi, torque, seg, target = SCENES[name]
    t0 = time.perf_counter()
    sim = build(inter, n, phi, torque)
    sim.run(strain=WARM)
    warm_s = time.perf_counter() - t0
    print(f"{name}: warmed to strain {WARM} in {warm_s:.0f} s ({sim.steps_run} steps)", flush=True)
    paths = {"new": sim}
    if before:
        paths["before"] = before_path(sim)
    res = {p: [] for p in paths}
    r0 = (sim.fast_path.retries, sim.fast_path.steps) if sim.fast_path is not None else (0, 0)
    for _ in range(rounds):
        for p, s in paths.items():
            res[p].append(segment(s, seg))
    row = {"scene": name, "n": n, "phi": phi, "torque": torque, "target": target, "warm_s": warm_s,
           "max_displacement": sim.integrator.max_displacement, "skin": sim.skin,
           "tangential_springs": CONTACT_KEYS.get("tangential_springs", "explicit")}
    for p, segs in res.items():
        cpu_step = statistics.median(c / k for c, _, k, _ in segs)
        wall_step = statistics.median(w / k for _, w, k, _ in segs)
        sps = statistics.median(k / g for _, _, k, g in segs)
        row[f"{p}_cpu_ms_step"] = 1e3 * cpu_step
        row[f"{p}_wall_ms_step"] = 1e3 * wall_step
        row[f"{p}_steps_strain"] = sps
        row[f"{p}_s_strain"] = cpu_step * sps
    fp = sim.fast_path
    if fp is not None:
        retries, steps = fp.retries - r0[0], fp.steps - r0[1]
        row["retries_per_step"] = retries / max(steps, 1)
        row["handed_over"] = dict(fp.handed_over)
        row["rebuilds"] = fp.rebuilds
    if sim.uses_pair_resistance:
        f, nnzl, npairs = floor(sim)
        per_step = (2.0 + row.get("retries_per_step", 0.0)) * f
        solves = (2.0 + row.get("retries_per_step", 0.0)) * solve_floor(sim)
        row.update(floor_ms_step=1e3 * per_step, floor_ratio=row["new_cpu_ms_step"] / (1e3 * per_step),
                   nnz_L_blocks=nnzl, pairs=npairs, solves_ms_step=1e3 * solves,
                   solves_ratio=row["new_cpu_ms_step"] / (1e3 * solves),
                   solves_s_strain=solves * row["new_steps_strain"])
    print(row, flush=True)
    return row


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--only", nargs="*", default=None, help="scene names (default: all)")
    ap.add_argument("--rounds", type=int, default=3)
    ap.add_argument("--exponent", action="store_true", help="also the new path's cost at N = 500 ... 30000")
    ap.add_argument("--out", default=str(HERE / "full_model.csv"))
    ap.add_argument("--max-displacement", type=float, default=None,
                    help="build every scene with this run.max_displacement (default: the scene default, 1e-2); "
                         "benchmarks/work_precision/looser_bound.md says where a looser one keeps the statistics, "
                         "resolved_friction.md where the default is already biased (phi 0.7)")
    ap.add_argument("--skin", type=float, default=None, help="build every scene with this run.skin")
    ap.add_argument("--no-slip-bound", action="store_true",
                    help="build every scene with run.slip_bound = false (looser_bound.md: within errors at phi 0.5, T~_A 20 with 2e-2 and 3e-2; not at phi 0.7)")
    ap.add_argument("--no-before", action="store_true", help="time the compiled (new) path only")
    ap.add_argument("--tangential-springs", choices=("explicit", "implicit"), default=None,
                    help="build every scene with this frictional_contact.tangential_springs (implicit needs pair "
                         "resistance: the lubricated scenes only; implicit_springs.md: 5e-3 at phi 0.7)")
    args = ap.parse_args()
    if args.max_displacement is not None:
        RUN["max_displacement"] = args.max_displacement
    if args.skin is not None:
        RUN["skin"] = args.skin
    if args.no_slip_bound:
        RUN["slip_bound"] = False
    if args.tangential_springs is not None:
        CONTACT_KEYS["tangential_springs"] = args.tangential_springs
    commit = subprocess.run(["git", "rev-parse", "--short", "HEAD"], capture_output=True, text=True,
                            cwd=HERE).stdout.strip()
    print(f"# {time.strftime('%Y-%m-%d %H:%M UTC', time.gmtime())}, commit {commit}, {platform.processor() or platform.machine()}, "
          f"{os.cpu_count()} cores, load {os.getloadavg()[0]:.2f}")
    rows = [measure(name, args.rounds, before=not args.no_before) for name in (args.only or SCENES)]
    exp_rows = []
    if args.exponent:
        done = {r["scene"]: r for r in rows}
        for n in EXPONENT_N:
            key = f"full N={n}"
            if key in done:  # measured above (with the before path): the same scene
                exp_rows.append(done[key])
                continue
            SCENES.setdefault(key, (FULL, n, 0.5, 20.0, 0.01 if n > 10000 else 0.02, float("nan")))
            exp_rows.append(measure(key, max(1, args.rounds - 1), before=False))
    allrows = rows + [r for r in exp_rows if r not in rows]
    keys = sorted({k for r in allrows for k in r}, key=lambda k: (k not in ("scene", "n"), k))
    with open(args.out, "w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=keys)
        w.writeheader()
        w.writerows(allrows)
    print("\n| scene | before s/strain | new s/strain | target | met | speed-up | steps/strain (before, new) | "
          "new CPU ms/step | floor ms/step | step / floor | solves ms/step | step / solves | solves x steps/strain |")
    print("|---|---|---|---|---|---|---|---|---|---|---|---|---|")
    for r in rows:
        b = r.get("before_s_strain", float("nan"))
        print(f"| {r['scene']} | {b:.3g} | {r['new_s_strain']:.3g} | {r['target']:g} | "
              f"{'yes' if r['new_s_strain'] <= r['target'] else 'no'} | {b / r['new_s_strain']:.2f}x | "
              f"{r.get('before_steps_strain', float('nan')):.0f}, {r['new_steps_strain']:.0f} | "
              f"{r['new_cpu_ms_step']:.3g} | {r.get('floor_ms_step', float('nan')):.3g} | "
              f"{r.get('floor_ratio', float('nan')):.2f} | {r.get('solves_ms_step', float('nan')):.3g} | "
              f"{r.get('solves_ratio', float('nan')):.2f} | {r.get('solves_s_strain', float('nan')):.3g} |")
    if exp_rows:
        ns = np.array([r["n"] for r in exp_rows], dtype=float)
        b1, _ = np.polyfit(np.log(ns), np.log([r["new_cpu_ms_step"] for r in exp_rows]), 1)
        b2, _ = np.polyfit(np.log(ns), np.log([r["new_s_strain"] for r in exp_rows]), 1)
        print("\n| N | s/strain | steps/strain | CPU ms/step | floor ms/step | step / floor |\n|---|---|---|---|---|---|")
        for r in exp_rows:
            print(f"| {r['n']} | {r['new_s_strain']:.3g} | {r['new_steps_strain']:.0f} | {r['new_cpu_ms_step']:.3g} | "
                  f"{r['floor_ms_step']:.3g} | {r['floor_ratio']:.2f} |")
        print(f"\nexponent: s/step ~ N^{b1:.2f}, s/strain ~ N^{b2:.2f}")


if __name__ == "__main__":
    main()
