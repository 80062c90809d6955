"""Two probes of what bounds the adaptive step (issue 13; looser_bound.md), on the study's scene
(examples/study/stripes.toml) at N = 500, seed 1, warmed to strain 2 on the default step control.

``slips TORQUE PHI``: at 10 states 0.1 strain apart, the fastest particle |Delta_U| against the
fastest contact slip, over all contacts and over the contacts not sliding at the Coulomb
bound (|xi| < 0.999 mu k_n |h| / k_t): the two terms of the step's speed.

``error TORQUE,PHI,MAX_DISPLACEMENT ...``: over strain 2 -> 2.1 on the generic step, per step
Heun's local error estimate (dt / 2) |Delta_p - Delta_0| of each particle (the predicted
minus the start velocities): its largest value over the particles (median and 90th
percentile over the steps), its rms over the particles (median) and the same largest value
for the rotation angle.

    python benchmarks/work_precision/bound_probes.py slips 110 0.5
    python benchmarks/work_precision/bound_probes.py error 20,0.5,0.01 20,0.7,0.02
"""

import sys

import numpy as np

from activesusp._kernels import contact as K
from activesusp.stepper import Stepper
from slip_bound import scene  # the same scene as the statistics (this folder is on sys.path)


def warmed(torque, phi, md=1e-2):
    sim = scene(torque, phi, 1, md).build_simulation()
    sim.run(strain=2.0)
    return sim


def slips(torque, phi):
    sim = warmed(torque, phi)
    c = next(i for i in sim.interactions if i.name == "frictional_contact")
    for k in range(10):
        sim.run(strain=2.0 + 0.1 * (k + 1))
        ctx = sim.context()
        d = sim.solve_velocities(ctx, sim.delta)
        _, ut, on = K.contact_slips(ctx.pi, ctx.pj, ctx.rij, ctx.dist, ctx.radius, d, ctx.L)
        xi = c.stretch(ctx)
        h = ctx.dist - ctx.radius[ctx.pi] - ctx.radius[ctx.pj]
        sliding = on & (np.hypot(xi[:, 0], xi[:, 1]) >= 0.999 * (-c.spec.mu * c.kn * h / c.kt))
        dd = d.reshape(-1, 3)
        a = np.abs(ut)
        stick = on & ~sliding
        print(f"strain {sim.state.strain:5.2f} contacts {int(on.sum()):4d} sliding {int(sliding.sum()):4d}  "
              f"fastest particle {np.hypot(dd[:, 0], dd[:, 1]).max():7.2f}  fastest slip {a[on].max() if on.any() else 0:7.2f}"
              f"  fastest slip not sliding {a[stick].max() if stick.any() else 0:7.2f}", flush=True)


def error(specs):
    rec = []
    orig = Stepper._predict_accepted

    def recorded(self, st, ctx, delta, dt, landing):
        dt, landing, ctx_p, delta_p = orig(self, st, ctx, delta, dt, landing)
        d0, dp = delta.reshape(-1, 3), delta_p.reshape(-1, 3)
        e = 0.5 * dt * np.hypot(dp[:, 0] - d0[:, 0], dp[:, 1] - d0[:, 1])
        rec.append((e.max(), np.sqrt(np.mean(e ** 2)), 0.5 * dt * np.abs(dp[:, 2] - d0[:, 2]).max()))
        return dt, landing, ctx_p, delta_p

    Stepper._predict_accepted = recorded
    try:
        for spec in specs:
            torque, phi, md = map(float, spec.split(","))
            sim = warmed(torque, phi, md)
            sim.fast_path = None
            rec.clear()
            sim.run(strain=2.1)
            a = np.array(rec)
            print(f"T~_A {torque:5.0f} phi {phi} max_displacement {md:.3f}: steps {len(a)}  largest: median "
                  f"{np.median(a[:, 0]):.2e} p90 {np.percentile(a[:, 0], 90):.2e}  rms median {np.median(a[:, 1]):.2e}"
                  f"  rotation largest median {np.median(a[:, 2]):.2e}", flush=True)
    finally:
        Stepper._predict_accepted = orig


if __name__ == "__main__":
    if sys.argv[1:2] == ["slips"]:
        slips(float(sys.argv[2]), float(sys.argv[3]))
    elif sys.argv[1:2] == ["error"]:
        error(sys.argv[2:])
    else:
        raise SystemExit(__doc__)
