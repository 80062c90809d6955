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

``rate SCENE TORQUE PHI MAX_DISPLACEMENT [OVERRIDE ...]``: at 5 states 0.1 strain apart after
the warm-up (at MAX_DISPLACEMENT), the fastest relaxation rates of the particles' positions:
the eigenvalues of largest modulus of J = d Delta_xy / d x (the disturbance velocities' Jacobian
in the positions, contact stretches held, by central differences of two solves, ARPACK) and
lambda dt with the run's mean step; then the same for the sticking contacts' tangential springs
(d u_t / d xi over the contacts below the Coulomb bound, positions held: ``tangential_rates``).
SCENE is study or demo (slip_bound.py's scene()).

    python benchmarks/work_precision/bound_probes.py slips 110 0.5
    python benchmarks/work_precision/bound_probes.py error 20,0.5,0.01 20,0.7,0.02
    python benchmarks/work_precision/bound_probes.py rate demo 20 0.7 0.01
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


def jacobian_rates(sim, k=4, eps=1e-7):
    """The ``k`` eigenvalues of largest modulus of d Delta_xy / d x at the current state."""
    import copy

    from scipy.sparse.linalg import LinearOperator, eigs

    st = sim.state
    n = st.n

    def delta_at(pos):
        s = copy.copy(st)
        s.pos = pos
        return sim.solve_velocities(sim.context(s, refresh_pairs=False), sim.delta).reshape(-1, 3)[:, :2]

    def matvec(v):
        v = np.asarray(v).reshape(n, 2)
        scale = eps / max(np.abs(v).max(), 1e-300)
        dp, dm = delta_at(st.pos + scale * v), delta_at(st.pos - scale * v)
        return ((dp - dm) / (2.0 * scale)).ravel()

    sim.context()  # the pair list of this state
    op = LinearOperator((2 * n, 2 * n), matvec=matvec, dtype=float)
    return eigs(op, k=k, which="LM", tol=1e-4, maxiter=2000, return_eigenvectors=False)


def tangential_rates(sim, c, k=4, eps=1e-9):
    """The ``k`` eigenvalues of largest modulus of d u_t / d xi over the sticking contacts
    (|xi| below the Coulomb bound): the tangential springs relaxing against the resistance of
    the slip (positions held), u_t the contacts' tangential slip, xi the stretch along t."""
    from scipy.sparse.linalg import LinearOperator, eigs

    ctx = sim.context()
    key = f"{c.name}.stretch"
    xi0 = c.stretch(ctx)
    h = ctx.dist - ctx.radius[ctx.pi] - ctx.radius[ctx.pj]
    cap = -c.spec.mu * np.asarray(c.kn) * h / np.asarray(c.kt)
    stick = np.flatnonzero((h < 0.0) & (np.hypot(xi0[:, 0], xi0[:, 1]) < 0.999 * cap))
    if stick.size < k + 2:
        return np.zeros(0), stick.size
    n = ctx.rij[stick] / ctx.dist[stick, None]
    t = np.column_stack([-n[:, 1], n[:, 0]])

    def ut_at(xi):
        sim.state.extra[key] = xi
        try:
            d = sim.solve_velocities(ctx, sim.delta)
        finally:
            sim.state.extra[key] = xi0
        return K.contact_slips(ctx.pi, ctx.pj, ctx.rij, ctx.dist, ctx.radius, d, ctx.L)[1][stick]

    def matvec(v):
        v = np.asarray(v)
        scale = eps / max(np.abs(v).max(), 1e-300)
        xp, xm = xi0.copy(), xi0.copy()
        xp[stick] += scale * v[:, None] * t
        xm[stick] -= scale * v[:, None] * t
        return (ut_at(xp) - ut_at(xm)) / (2.0 * scale)

    op = LinearOperator((stick.size, stick.size), matvec=matvec, dtype=float)
    return eigs(op, k=k, which="LM", tol=1e-4, maxiter=2000, return_eigenvectors=False), stick.size


def rate(which, torque, phi, md, overrides):
    sim = scene(torque, phi, 1, md, which=which, overrides=overrides).build_simulation()
    sim.run(strain=2.0)
    c = next(i for i in sim.interactions if i.name == "frictional_contact")
    for j in range(5):
        s0, n0 = sim.state.strain, sim.steps_run
        sim.run(strain=2.0 + 0.1 * (j + 1))
        dt = (sim.state.strain - s0) / (sim.steps_run - n0)  # unit shear rate: time = strain
        lam = jacobian_rates(sim)
        big = lam[np.argmax(np.abs(lam))]
        z = c.log(sim.context())["Z"]  # 2 x (pairs with h < 0) / N, as slip_bound.py counts it
        kn = float(np.mean(c.kn))
        print(f"{which} T~_A {torque:g} phi {phi} md {md:g} {' '.join(overrides)} strain {sim.state.strain:.2f}: "
              f"dt {dt:.2e} k_n {kn:.3g} Z {z:.3f} |lambda|max {abs(big):.3g} (Re {big.real:.3g}, Im {big.imag:.3g})"
              f" lambda dt {abs(big) * dt:.3f}  top {np.sort(np.abs(lam))[::-1].round(0)}", flush=True)
        lt, nstick = tangential_rates(sim, c)
        if lt.size:
            bt = lt[np.argmax(np.abs(lt))]
            kt = float(np.mean(c.kt))
            print(f"    tangential, {nstick} sticking contacts, k_t {kt:.3g}: |lambda|max {abs(bt):.3g} (Re {bt.real:.3g}) "
                  f"lambda dt {abs(bt) * dt:.3f}  top {np.sort(np.abs(lt))[::-1].round(0)}", flush=True)


if __name__ == "__main__":
    if sys.argv[1:2] == ["slips"]:
        slips(float(sys.argv[2]), float(sys.argv[3]))
    elif sys.argv[1:2] == ["rate"]:
        rate(sys.argv[2], float(sys.argv[3]), float(sys.argv[4]), float(sys.argv[5]), sys.argv[6:])
    elif sys.argv[1:2] == ["error"]:
        error(sys.argv[2:])
    else:
        raise SystemExit(__doc__)
