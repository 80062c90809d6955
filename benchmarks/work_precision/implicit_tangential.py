"""Fewer steps with implicit tangential springs? A probe (issue 13: "an implicit treatment of the
contact springs"; benchmarks/work_precision/slip_bound.md: without the slip bound phi 0.7 loses
contacts; pec.md: so does a step with half Heun's stability interval).

The explicit step gives a sticking contact the spring force k_t xi of the stretch at the start
of the solve. Backward Euler for that force over the step, k_t (xi + dt u_t) with u_t the
contact's tangential slip speed (linear in the unknown velocities: u_t = b . x + u_aff over the
pair's six degrees of freedom x = (Delta_i, Omega_i, Delta_j, Omega_j)), is a dashpot of
coefficient c = k_t dt on the slip: the pair block gains c b b^T and the right-hand side
-c u_aff b, and the stretch advance, which already integrates the solved slip, then makes the
next step's explicit force exactly the implicit one. A relaxation at rate lambda becomes one at
lambda / (1 + lambda dt) (lambda dt < 1 for any dt: inside Heun's interval). Applied to sticking
contacts only (k_t |xi| < 0.99 mu k_n |h|: a sliding contact's force is the Coulomb bound, which
the dashpot must not resist), with dt the previous step's (the step is chosen after the solve).

This is a probe, not an option: :class:`ImplicitTangential` is an interaction added to a built
simulation on the generic step (pair_forces gives its part of the contact force to the stress).

One run: the study's scene (examples/study/stripes.toml) at N = 500, phi, T~_A, seed; warmed to
strain 2 with the default step, then STRAIN units on the generic step with run.slip_bound on or
off and the implicit springs on or off; eta and Z sampled every 0.1 strain (as pec.py). Prints
one JSON line (implicit_tangential.jsonl; --table prints implicit_tangential.md's table).

    python benchmarks/work_precision/implicit_tangential.py TORQUE PHI MODE on|off SEED STRAIN [MAX_DISPLACEMENT [ALPHA]]
    python benchmarks/work_precision/implicit_tangential.py --table

MODE: explicit (the default step), implicit (the dashpot on the contacts sticking at the start of
the solve), implicit_coulomb (the Coulomb bound inside the solve: a contact whose implicit force
would exceed it is taken off the implicit set and the system solved again, ImplicitTangential.solve),
implicit_coulomb_warm (the same, each solve's active set started from the last solve's sliding
pairs), implicit_limited (no re-solve: each contact's dashpot limited to its Coulomb margin over the slip
the last step's velocities give it, c <= (mu k_n |h| - k_t |xi|) abar / |u_est|),
implicit_consistent (a two-way active set, ImplicitTangential.consistent_solve: started from the
last solve's sliding set; a sliding contact gets the Coulomb bound's force, mu k_n |h| along its
sliding direction, and slides on while its slip goes the way that force resists; a sticking
contact slides when its implicit force would exceed the bound).
"""

import json
import sys
from pathlib import Path

import attrs
import numpy as np

from activesusp.interactions.base import Interaction
from activesusp.scene import Scene
from pec import WARM, sample  # the same warm-up and sampling as pec.py

ROOT = Path(__file__).resolve().parents[2]
HERE = Path(__file__).resolve().parent
STICK = 0.99


def _slip(ctx, q, b, u_aff, delta):
    """The tangential slip speeds u_t = b . x + u_aff of the pairs ``q`` for velocities ``delta``."""
    d = delta.reshape(-1, 3)
    x = np.concatenate([d[ctx.pi[q]], d[ctx.pj[q]]], axis=1)
    return np.einsum("ij,ij->i", b, x) + u_aff


class ImplicitTangential(Interaction):
    """The backward-Euler increment k_t dt u_t of the sticking contacts' tangential springs, as a
    pair resistance (module docstring)."""

    name = "implicit_tangential"
    pair_resistance = True
    pairwise = True

    def __init__(self, contact, active_set=False, limited=False, warm=False, consistent=False):
        super().__init__()
        self.contact = contact
        self.active_set = active_set
        self.limited = limited
        self.warm = warm  # start each solve's active set from the last solve's sliding pairs
        # the set decided by the trial stretch of every contact, both ways (consistent_solve)
        self.consistent = consistent
        self.last_sliding = None if consistent else set()
        self.sliding = None  # (ctx, pair indices) taken off the implicit set in this solve's iteration
        self.iterations = []
        self.changes = []  # consistent mode: contacts changing set at each check
        self.alpha = 1.0  # the dashpot k_t alpha dt: 1 backward Euler (first order), >= 1/2 stable
        self.max_resolves = 5  # consistent mode: re-solves per solve at most
        self.pcg = False  # consistent mode: re-solve by CG with the solve's factor (solver.reuse)
        # CG iterations per re-solve (-1: fell back) and the contacts whose set differs from the
        # factored solve's
        self.pcg_iters, self.resolve_sizes = [], []

    def consistent_solve(self, solve_velocities, ctx, x0=None, reuse=False):
        """The Coulomb bound as a two-way active set, warm-started: the first guess is the last
        solve's sliding set (new contacts stick); after each solve every contact's trial stretch
        xi + dt u_t t (u_t the slip of this solve's velocities) decides it, sticking where
        k_t |trial| <= mu k_n |h| (backward Euler's return mapping), sliding beyond; the system is
        solved again while the set changes (at most 6 solves)."""
        keys = ctx.pi.astype(np.int64) * ctx.n + ctx.pj
        a = ctx.radius
        h = ctx.dist - a[ctx.pi] - a[ctx.pj]
        touching = h < 0.0
        xi_all = self.contact.stretch(ctx)  # the stretches and stiffnesses of this ctx (fixed in the loop)
        kn, kt, mu = self.contact.kn, self.contact.kt, float(self.contact.spec.mu)
        if self.last_sliding is None:  # the first solve: sliding where the stretch is at the bound
            xi = xi_all
            slide = touching & (kt * np.hypot(xi[:, 0], xi[:, 1]) >= STICK * mu * kn * (-h))
        else:
            slide = touching & np.isin(keys, self.last_sliding)
        self.sliding = (ctx, np.nonzero(slide)[0])
        self.slide_sign = np.sign(np.einsum("ij,ij->i", xi_all[self.sliding[1]], self._rows(ctx, self.sliding[1])[0]))
        delta = solve_velocities(ctx, x0, False if self.pcg else reuse)  # factored: the re-solves' preconditioner
        factored = self.sliding[1]
        it = 0
        lag = None
        q = np.nonzero(touching)[0]
        if q.size and self._dt() > 0.0:
            for it in range(self.max_resolves + 1):
                t, b, u_aff = self._rows(ctx, q)
                ut = _slip(ctx, q, b, u_aff, delta)
                xi = xi_all[q]
                trial = xi + self._dt() * ut[:, None] * t
                over = kt * np.hypot(trial[:, 0], trial[:, 1]) > mu * kn * (-h[q])
                # a sliding contact (the bound's force) slides on while its slip goes the way the
                # force resists; it sticks when the slip reverses (complementarity, not the trial)
                was = np.isin(q, self.sliding[1])
                if was.any():
                    sgn = np.zeros(q.size)
                    sgn[np.searchsorted(q, self.sliding[1])] = self.slide_sign
                    over[was] = sgn[was] * ut[was] > 0.0
                new = q[over]
                self.changes.append(np.setxor1d(new, self.sliding[1]).size)
                if np.array_equal(new, self.sliding[1]) or it == self.max_resolves:
                    if it == self.max_resolves:  # lagged: this check's set is the next solve's guess
                        lag = new
                    break
                self.sliding = (ctx, new)
                self.resolve_sizes.append(np.setxor1d(new, factored).size)  # against the factored set
                sign_new = np.sign(np.einsum("ij,ij->i", trial, t))
                if was.any():
                    sign_new[was] = sgn[was]
                self.slide_sign = sign_new[over]
                delta = solve_velocities(ctx, delta, reuse or self.pcg)
                if self.pcg:  # the re-solve by CG preconditioned with this solve's factor
                    info = self.sim.solver.info
                    self.pcg_iters.append(info.iterations if not info.refactorized else -1)
        self.iterations.append(it)
        self.last_sliding = keys[self.sliding[1] if lag is None else lag]
        return delta

    @staticmethod
    def _rows(ctx, q):
        """(t (m, 2), b (m, 6), u_aff (m,)) of the pairs ``q``: the tangent t = (-n_y, n_x), the
        slip's row over (Delta_i, Omega_i, Delta_j, Omega_j) and its imposed-flow part, so that
        the tangential slip speed is u_t = b . x + u_aff."""
        a = ctx.radius
        ai, aj = a[ctx.pi[q]], a[ctx.pj[q]]
        n = ctx.rij[q] / ctx.dist[q, None]
        t = np.stack([-n[:, 1], n[:, 0]], axis=1)
        b = np.stack([-t[:, 0], -t[:, 1], -ai, t[:, 0], t[:, 1], -aj], axis=1)
        L = ctx.L
        omega_inf = 0.5 * (L[1, 0] - L[0, 1])
        u_aff = np.einsum("ij,ij->i", t, ctx.rij[q] @ L.T) - (ai + aj) * omega_inf
        return t, b, u_aff

    def _coulomb_terms(self, ctx):
        """(pairs q, generalized-force rows b (m, 6), f (m,)): the force that brings each sliding
        contact's tangential spring force k_t s (s = xi . t) to the Coulomb bound in the trial's
        direction, -mu k_n |h| sign(s_trial) (consistent mode only); the pair's generalized
        tangential force is -f b."""
        if not self.consistent or self.sliding is None or self.sliding[0] is not ctx or not self.sliding[1].size:
            return np.zeros(0, dtype=np.int64), np.zeros((0, 6)), np.zeros(0)
        q = self.sliding[1]
        a = ctx.radius
        ai, aj = a[ctx.pi[q]], a[ctx.pj[q]]
        t, b, _ = self._rows(ctx, q)
        kn, kt, mu = self.contact.kn, self.contact.kt, float(self.contact.spec.mu)
        abar = 0.5 * (ai + aj) if self.contact.scaled else np.ones(q.size)
        h = ctx.dist[q] - ai - aj
        s_now = np.einsum("ij,ij->i", self.contact.stretch(ctx)[q], t)
        sign = np.where(self.slide_sign == 0.0, np.sign(s_now), self.slide_sign)
        f = abar * (mu * kn * (-h) * sign - kt * s_now)
        return q, b, f

    def solve(self, solve_velocities, ctx, x0=None, reuse=False):
        """The solve with the Coulomb bound inside it (``active_set``): a contact whose implicit
        force k_t |xi + dt u_t| would exceed mu k_n |h| slides in this step, so it is taken off
        the implicit set and the system solved again, until no contact leaves (at most 4)."""
        if self.consistent:
            return self.consistent_solve(solve_velocities, ctx, x0, reuse)
        start = np.zeros(0, dtype=np.int64)
        if self.warm and self.last_sliding:
            keys = ctx.pi.astype(np.int64) * ctx.n + ctx.pj
            start = np.nonzero(np.isin(keys, np.fromiter(self.last_sliding, dtype=np.int64)))[0]
        self.sliding = (ctx, start)
        delta = solve_velocities(ctx, x0, reuse)
        if not self.active_set:
            return delta
        for it in range(4):
            q, c, b, u_aff = self._terms(ctx)
            if q.size == 0:
                break
            ut = _slip(ctx, q, b, u_aff, delta)
            xi = self.contact.stretch(ctx)[q]
            kn, kt, mu = self.contact.kn, self.contact.kt, float(self.contact.spec.mu)
            h = ctx.dist[q] - ctx.radius[ctx.pi[q]] - ctx.radius[ctx.pj[q]]
            xi_new = xi + self._dt() * ut[:, None] * b[:, 3:5]
            over = kt * np.hypot(xi_new[:, 0], xi_new[:, 1]) > mu * kn * (-h)
            if not over.any():
                break
            self.sliding = (ctx, np.union1d(self.sliding[1], q[over]))
            delta = solve_velocities(ctx, delta, reuse)
        self.iterations.append(it if q.size else 0)
        if self.warm:
            sl = self.sliding[1]
            self.last_sliding = set((ctx.pi[sl].astype(np.int64) * ctx.n + ctx.pj[sl]).tolist())
        return delta

    def _dt(self):
        """The previous step's dt (0 before the first step)."""
        return float(getattr(self.sim.ctx, "dt", 0.0) or 0.0) if self.sim.ctx is not None else 0.0

    def _terms(self, ctx):
        """(pairs q, c, b (m, 6), u_aff (m,)) of the sticking contacts of ctx."""
        sim = self.sim
        dt = self._dt()
        c_spec = self.contact.spec
        kn, kt, mu = self.contact.kn, self.contact.kt, float(c_spec.mu)
        a = ctx.radius
        ai, aj = a[ctx.pi], a[ctx.pj]
        h = ctx.dist - ai - aj
        xi = self.contact.stretch(ctx)
        stuck = (h < 0.0) & (kt * np.hypot(xi[:, 0], xi[:, 1]) < STICK * mu * kn * (-h))
        if self.consistent:
            stuck = h < 0.0  # the set is the solve's (consistent_solve)
        if self.sliding is not None and self.sliding[0] is ctx and self.sliding[1].size:
            stuck[self.sliding[1]] = False
        q = np.nonzero(stuck)[0]
        if dt <= 0.0 or q.size == 0:
            return q[:0], np.zeros(0), np.zeros((0, 6)), np.zeros(0)
        # the pairs' k_t (pair_stiffness: k_t abar with the study's mean-radius scaling)
        abar = 0.5 * (ai[q] + aj[q]) if self.contact.scaled else np.ones(q.size)
        c = kt * abar * dt * self.alpha
        _, b, u_aff = self._rows(ctx, q)
        if self.limited:
            # no re-solve: the implicit increment c |u| may not exceed the contact's Coulomb margin
            # for the slip the last step's velocities give it here (c <= margin / |u_est|)
            u_est = np.abs(_slip(ctx, q, b, u_aff, sim.delta))
            margin = abar * (mu * kn * (-h[q]) - kt * np.hypot(xi[q, 0], xi[q, 1]))
            with np.errstate(divide="ignore"):
                c = np.minimum(c, np.where(u_est > 0.0, margin / u_est, np.inf))
        return q, c, b, u_aff

    def resistance(self, ctx, diag, blocks, F, T):
        if blocks is None:
            return
        qs, bs, fs = self._coulomb_terms(ctx)
        if qs.size:
            g = -fs[:, None] * bs
            i, j = ctx.pi[qs], ctx.pj[qs]
            np.add.at(F, i, g[:, 0:2])
            np.add.at(T, i, g[:, 2])
            np.add.at(F, j, g[:, 3:5])
            np.add.at(T, j, g[:, 5])
        q, c, b, u_aff = self._terms(ctx)
        if q.size == 0:
            return
        blocks[q] += c[:, None, None] * b[:, :, None] * b[:, None, :]
        g = -(c * u_aff)[:, None] * b  # the affine part's generalized force on (i, j)
        i, j = ctx.pi[q], ctx.pj[q]
        np.add.at(F, i, g[:, 0:2])
        np.add.at(T, i, g[:, 2])
        np.add.at(F, j, g[:, 3:5])
        np.add.at(T, j, g[:, 5])

    def pair_forces(self, ctx, delta):
        out = np.zeros((ctx.pi.shape[0], 2))
        qs, bs, fs = self._coulomb_terms(ctx)
        out[qs] = fs[:, None] * bs[:, 3:5]
        q, c, b, u_aff = self._terms(ctx)
        if q.size == 0:
            return out
        ut = _slip(ctx, q, b, u_aff, delta)
        t = b[:, 3:5]  # the tangent t = (-n_y, n_x)
        out[q] = (c * ut)[:, None] * t  # on i from j: k_t dt u_t t, as k_t xi
        return out


def table():
    """The table of implicit_tangential.md (with pec.jsonl's default pc runs at phi 0.7 as the reference)."""
    rows = [json.loads(l) for l in open(HERE / "implicit_tangential.jsonl")]
    ref = [json.loads(l) for l in open(HERE / "pec.jsonl")]
    ref = [r for r in ref if r["phi"] == 0.7 and r["mode"] == "pc"]
    ref += [r for r in rows if r["mode"] == "explicit" and r["slip"] == "on" and r["md"] == 0.01]  # seeds 3, 4
    rows = [r for r in rows if not any(r is x for x in ref)]
    for r in ref: r["mode"], r["slip"] = "explicit (pc default)", "on"
    groups = {}
    for r in ref + rows:
        groups.setdefault((r["mode"], r["slip"], r["md"], 1.0 if r.get("alpha") is None else r["alpha"]), []).append(r)
    def comb(rs, k):
        v = np.array([r[k] for r in rs]); e = np.array([r[k + "_err"] or np.nan for r in rs])
        inrun = float(np.sqrt(np.mean(e**2)) / np.sqrt(v.size))
        return v.mean(), inrun if v.size == 1 else max(v.std(ddof=1) / np.sqrt(v.size), inrun)
    R = {k: comb(groups[("explicit (pc default)", "on", 0.01, 1.0)], k) for k in ("eta", "Z")}
    print("| tangential springs | slip bound | max_displacement | alpha | seeds | steps/strain | solves per step | eta | Z "
          "| against the default: eta, Z (sigma) | per seed Z |")
    print("|---|---|---|---|---|---|---|---|---|---|---|")
    for (mode, slip, md, alpha), rs in groups.items():
        st = np.mean([r["steps_per_strain"] for r in rs])
        sol = 2 * (1 + np.mean([r.get("extra_solves_per_step", 0.0) for r in rs]))
        e, z = comb(rs, "eta"), comb(rs, "Z")
        d = "" if mode.startswith("explicit (pc") else ", ".join(
            "%+.1f%% (%+.1f)" % (100 * (g[0]-R[k][0])/R[k][0], (g[0]-R[k][0])/np.hypot(g[1], R[k][1])) for k, g in (("eta", e), ("Z", z)))
        zs = " / ".join("%.3f" % r["Z"] for r in rs)
        al = "-" if mode.startswith("explicit") else f"{alpha:g}"
        print(f"| {mode} | {slip} | {md:g} | {al} | {','.join(str(r['seed']) for r in rs)} | {st:.0f} | {sol:.1f} | {e[0]:.2f} +- {e[1]:.2f} | {z[0]:.3f} +- {z[1]:.3f} | {d} | {zs} |")


def main(argv):
    if argv and argv[0] == "--table":
        return table()
    torque, phi, mode, slip, seed, strain = (float(argv[0]), float(argv[1]), argv[2], argv[3], int(argv[4]),
                                             float(argv[5]))
    modes = ("explicit", "implicit", "implicit_coulomb", "implicit_coulomb_warm", "implicit_limited",
             "implicit_consistent", "implicit_lagged", "implicit_lagged1")
    if mode not in modes or slip not in ("on", "off"):
        raise SystemExit(f"give one of {', '.join(modes)} and on|off")
    sc = Scene.load(ROOT / "examples" / "study" / "stripes.toml").with_overrides(
        ["system.n=500", f"system.phi={phi}", f"system.seed={seed}", f"interactions.active_torque.torque={torque}"])
    sim = sc.build_simulation()
    sim.run(strain=WARM)
    sim.fast_path = None
    sim.integrator = attrs.evolve(sim.integrator, slip_bound=slip == "on")
    if len(argv) > 6:  # MAX_DISPLACEMENT (default the scene's, 0.01)
        sim.integrator = attrs.evolve(sim.integrator, max_displacement=float(argv[6]))
    contact = next(i for i in sim.interactions if i.name == "frictional_contact")
    probe = None
    if mode.startswith("implicit"):
        probe = ImplicitTangential(contact, active_set=mode.startswith("implicit_coulomb"),
                                   limited=mode == "implicit_limited", warm=mode == "implicit_coulomb_warm",
                                   consistent=mode in ("implicit_consistent", "implicit_lagged", "implicit_lagged1"))
        probe.max_resolves = {"implicit_lagged": 0, "implicit_lagged1": 1}.get(mode, 5)
        probe.attach(sim)
        sim.interactions.append(probe)
        plain = sim.solve_velocities
        sim.solve_velocities = lambda ctx, x0=None, reuse=False: probe.solve(plain, ctx, x0, reuse)
    if probe is not None and len(argv) > 7:  # ALPHA: the dashpot k_t alpha dt (default 1)
        probe.alpha = float(argv[7])
    got = sample(sim, contact, strain)
    print(json.dumps(dict(torque=torque, phi=phi, n=500, mode=mode, slip=slip, md=float(sim.integrator.max_displacement),
                          seed=seed, alpha=probe.alpha if probe is not None else None, **got,
                          extra_solves_per_step=(float(np.sum(probe.iterations)) / max(1, len(probe.iterations)))
                          if probe is not None else 0.0)), flush=True)


if __name__ == "__main__":
    main(sys.argv[1:])
