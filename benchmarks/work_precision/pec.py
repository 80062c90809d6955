"""One solve per step: Heun's method in PEC mode against the default pc (PECE), statistics of
the study's scene (issue 13: "reuse one factorization for the predictor and corrector solves",
the cheapest form of it: no second solve at all).

pc (PECE: predict, evaluate, correct, evaluate) solves twice per step: at the start x_n and at
the Euler prediction x_p. In PEC mode the start velocities of step n+1 are the predicted ones
of step n, U(x_p), instead of a fresh solve at x_{n+1} (x_{n+1} - x_p = dt (U_p - U_n) / 2):
one solve per step, still second order for smooth right-hand sides, but its real stability
interval is lambda dt in [-1, 0] instead of Heun's [-2, 0] (J. D. Lambert, Numerical Methods
for Ordinary Differential Systems, Wiley 1991, section 4.x on PEC and PECE modes; for the test
equation the PEC amplification matrix has characteristic polynomial
mu^2 - (1 + 3z/2) mu + z/2, a root at -1 for z = -1).

This is a probe, not an option of activesusp: the PEC step below replaces Stepper.step on the
generic path for one run (both modes run on the generic step, so they take the same code path
apart from the carried velocities; the warm-up to strain 2 is the default compiled pc for
both).

One run: the study's scene (examples/study/stripes.toml) at N and the given phi, T~_A, seed and
run.max_displacement; warmed to strain 2, then eta (activesusp.stress.measures on a fresh
solve, sim.instantaneous()) and Z (the contact law's log) sampled every 0.1 strain for STRAIN
units; means with 10-block errors. Prints one JSON line.

    python benchmarks/work_precision/pec.py TORQUE PHI N pc|pec MAX_DISPLACEMENT SEED STRAIN
    python benchmarks/work_precision/pec.py --table benchmarks/work_precision/pec.jsonl

The second form prints the table of pec.md: per (phi, T~_A, mode) the mean over seeds, with
the standard error over seeds (or, for one seed or where larger, the in-run block errors'
rms / sqrt(seeds)), and the pec - pc difference in units of its error.
"""

import json
import sys
import time
from pathlib import Path

import numpy as np

from activesusp import stepper as stepper_module
from activesusp.scene import Scene
from activesusp.stress import measures

ROOT = Path(__file__).resolve().parents[2]
WARM = 2.0


def pec_step(self, remaining=None):
    """Stepper.step of "pc" with the start solve replaced by the previous step's predicted
    velocities when the state is the one that step produced (one solve per step)."""
    sim = self.sim
    st = sim.state
    ctx = sim.context()
    carry = getattr(sim, "_pec_carry", None)
    if carry is not None and carry[0] is st:
        delta = carry[1]
        sim.pec_reused = getattr(sim, "pec_reused", 0) + 1
    else:
        delta = sim.solve_velocities(ctx, sim.delta)
    dt, landing = self._choose_dt(ctx, delta, remaining)
    ctx.dt = dt
    dt, landing, ctx_p, delta_p = self._predict_accepted(st, ctx, delta, dt, landing)
    ctx.dt = dt
    delta0, delta = delta, 0.5 * (delta + delta_p)
    new = self._advance_positions(st, delta, dt, ctx.rate, landing)
    ctx_new = sim.context(new, refresh_pairs=False)
    for inter in sim.interactions:
        if inter.stateful:
            inter.advance_corrected(ctx, ctx_p, ctx_new, delta0, delta_p, dt)
    sim.state = new
    sim.ctx = ctx
    sim.delta = delta
    sim.steps_run += 1
    sim._pec_carry = (new, delta_p)


def sample(sim, contact, strain):
    """Run ``strain`` units from the warm-up, eta and eta_rot (on a fresh solve) and Z every 0.1 strain: the
    means with their 10-block errors, the steps per strain and the CPU seconds."""
    k0, t0 = sim.steps_run, time.process_time()
    eta, rot, z = [], [], []
    for k in range(1, int(round(strain / 0.1)) + 1):
        sim.run(strain=WARM + 0.1 * k)
        ctx, delta = sim.instantaneous()
        m = measures(sim, ctx, delta)
        eta.append(m["eta"])
        rot.append(m["eta_rot"])
        z.append(contact.log(ctx)["Z"])
    return dict(strain=strain, steps_per_strain=(sim.steps_run - k0) / strain, cpu_s=time.process_time() - t0,
                eta=float(np.mean(eta)), eta_err=block_error(eta), eta_rot=float(np.mean(rot)),
                eta_rot_err=block_error(rot), Z=float(np.mean(z)), Z_err=block_error(z))


def block_error(x, nb=10):
    b = np.array([c.mean() for c in np.array_split(np.asarray(x), nb)])
    return float(b.std(ddof=1) / np.sqrt(nb))


def _combine(rows, key):
    v = np.array([r[key] for r in rows])
    e = np.array([r[key + "_err"] for r in rows])
    inrun = float(np.sqrt(np.mean(e ** 2)) / np.sqrt(v.size))
    return float(v.mean()), inrun if v.size == 1 else max(float(v.std(ddof=1) / np.sqrt(v.size)), inrun)


def table(path):
    groups = {}
    for line in open(path):
        if line.strip():
            d = json.loads(line)
            groups.setdefault((d["phi"], d["torque"], d["n"], d["strain"]), {}).setdefault((d["mode"], d["md"]), []).append(d)
    print("| phi | T~_A | mode | max_displacement | seeds | steps/strain | solves/strain | CPU ms/step (generic) | eta | Z "
          "| against pc 0.01: eta, Z (sigma) |")
    print("|---|---|---|---|---|---|---|---|---|---|---|")
    for (phi, torque, n, strain), runs in sorted(groups.items()):
        got = {key: {q: _combine(rows, q) for q in ("eta", "Z")} for key, rows in runs.items()}
        ref = got.get(("pc", 0.01))
        for (mode, md), rows in sorted(runs.items(), key=lambda kv: (kv[0][0] != "pc", -kv[0][1])):
            steps = float(np.mean([r["steps_per_strain"] for r in rows]))
            ms = 1e3 * sum(r["cpu_s"] for r in rows) / sum(r["steps_per_strain"] * r["strain"] for r in rows)
            g = got[(mode, md)]
            diff = ""
            if ref is not None and (mode, md) != ("pc", 0.01):
                diff = ", ".join(f"{(g[q][0] - ref[q][0]) / ref[q][0]:+.1%} "
                                 f"({(g[q][0] - ref[q][0]) / np.hypot(g[q][1], ref[q][1]):+.1f})" for q in ("eta", "Z"))
            seeds = ",".join(str(r["seed"]) for r in rows)
            (e, de), (z, dz) = g["eta"], g["Z"]
            solves = steps * (1 if mode == "pec" else 2)
            print(f"| {phi:g} | {torque:g} | {mode} | {md:g} | {seeds} | {steps:.0f} | {solves:.0f} | {ms:.2f} | "
                  f"{e:.3f} +- {de:.3f} | {z:.3f} +- {dz:.3f} | {diff} |")


def main(argv):
    if argv and argv[0] == "--table":
        return table(argv[1])
    torque, phi, n, mode, md, seed, strain = (float(argv[0]), float(argv[1]), int(argv[2]), argv[3], float(argv[4]),
                                              int(argv[5]), float(argv[6]))
    if mode not in ("pc", "pec"):
        raise SystemExit(f"mode {mode!r}: give pc or pec")
    sc = Scene.load(ROOT / "examples" / "study" / "stripes.toml").with_overrides(
        [f"system.n={n}", f"system.phi={phi}", f"system.seed={seed}", f"interactions.active_torque.torque={torque}",
         f"run.max_displacement={md}"])
    sim = sc.build_simulation()
    sim.run(strain=WARM)
    sim.fast_path = None  # both modes on the generic step from here
    if mode == "pec":
        stepper_module.Stepper.step = pec_step
    contact = next(i for i in sim.interactions if i.name == "frictional_contact")
    print(json.dumps(dict(torque=torque, phi=phi, n=n, mode=mode, md=md, seed=seed, **sample(sim, contact, strain),
                          reused=getattr(sim, "pec_reused", 0))), flush=True)


if __name__ == "__main__":
    main(sys.argv[1:])
