"""How far does the two-way active set of implicit_tangential.py move per re-solve, and can a
re-solve be a few CG iterations on the solve's own factor instead of a factorization? A probe
(issue 13; implicit_tangential.md, "two-way active sets").

    python benchmarks/work_precision/implicit_resolve_pcg.py N PHI STRAIN     e.g.  500 0.7 0.2

The study's scene (examples/study/stripes.toml) at N, PHI, T~_A 20, seed 1, warmed (strain 2
at N = 500, else 0.5) with the default step, then STRAIN units on the generic step without the
slip bound, with the implicit tangential springs and the consistent active set
(ImplicitTangential.consistent_solve). Each solve is factored; its re-solves (the set changed)
are taken by CG preconditioned with that factor (DirectSolver reuse, at most 60 iterations to
REUSE_RTOL 1e-12, else a factorization). Prints the contacts changing set per check, the
re-solves per solve, and the CG iterations per re-solve by the number of contacts whose set differs
from the factored solve's (the rank of the change CG has to absorb: k changes, k + 1 iterations in
exact arithmetic).
"""

import sys

import attrs
import numpy as np

import implicit_tangential as IT
from activesusp.scene import Scene
from pec import WARM


def main(n, phi, strain):
    sc = Scene.load(IT.ROOT / "examples" / "study" / "stripes.toml").with_overrides(
        [f"system.n={n}", f"system.phi={phi}", "system.seed=1", "interactions.active_torque.torque=20"])
    sim = sc.build_simulation()
    sim.run(strain=WARM if n == 500 else 0.5)
    sim.fast_path = None
    sim.integrator = attrs.evolve(sim.integrator, slip_bound=False)
    sim.solver.reuse = 60
    contact = next(i for i in sim.interactions if i.name == "frictional_contact")
    probe = IT.ImplicitTangential(contact, active_set=True, consistent=True)
    probe.pcg = True
    probe.attach(sim)
    sim.interactions.append(probe)
    plain = sim.solve_velocities
    sim.solve_velocities = lambda ctx, x0=None, reuse=False: probe.solve(plain, ctx, x0, reuse)
    sim.run(strain=sim.state.strain + strain)
    c = np.array(probe.changes)
    it, rs = np.array(probe.pcg_iters), np.array(probe.resolve_sizes)
    ok = it >= 0
    print(f"N {n}, phi {phi}: {len(probe.iterations)} solves, {len(it) / len(probe.iterations):.2f} re-solves per solve")
    print(f"contacts changing set per check: median {np.median(c):g}, mean {c.mean():.1f}, 90th percentile "
          f"{np.percentile(c, 90):g}, no change {100 * (c == 0).mean():.0f}%")
    print(f"CG re-solves: {100 * (~ok).mean():.0f}% fell back; iterations median {np.median(it[ok]):g}, "
          f"mean {it[ok].mean():.1f}, 90th percentile {np.percentile(it[ok], 90):g}")
    for lo, hi in ((1, 3), (3, 10), (10, 30), (30, 10 ** 6)):
        m = ok & (rs >= lo) & (rs < hi)
        if m.any():
            print(f"  {lo}-{hi - 1 if hi < 10 ** 6 else 'more'} contacts changed since the factor: {m.sum()} re-solves, "
                  f"{it[m].mean():.1f} iterations (mean)")


if __name__ == "__main__":
    main(int(sys.argv[1]), float(sys.argv[2]), float(sys.argv[3]))
