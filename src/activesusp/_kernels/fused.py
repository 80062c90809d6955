"""The compiled step: many predictor-corrector steps in one call.

A scene whose one-body resistance is the Stokes drag (``stokes_drag``), whose constant
right-hand side is the one-body part (``active_torque``; constant within a call: a
piecewise-constant protocol's segment), with one contact
law (``normal_contact`` / ``frictional_contact``: springs, with either no dashpot or the
study's dashpot) and optionally ``lubrication``, in simple shear or planar extension
(Kraynik-Reinelt cells, ``OneBody.extension``) at a rate constant within the call, or without flow. Without pair resistance the solve is diagonal (the contact-only scenes); with it
(``PairLaw.on``: lubrication or the study's dashpot) it is the block LDL^T of
:mod:`activesusp._kernels.blockldl` on the listed pairs. The generic :meth:`Simulation.step`
spends most of its time in Python around its numba kernels (issues 6 and 13,
benchmarks/scaling/results.md); :func:`pc_steps` runs the *common* step, the same arithmetic
as the generic path, calling the same kernels and the same step policy
(:mod:`activesusp._kernels.policy`), in one compiled loop:

    geometry at the start (the listed pairs), the solve (springs, pair blocks, factorization),
    adaptive dt, predictor (Euler to the end of the step, stretches advanced, overlap check,
    stiffness adapted as the generic predictor does), solve at the predicted state, step
    rejection test, corrector (mean velocities, Heun stretches), overlap check, history
    commit, stiffness adaptation, state update.

Anything else is left to the caller, by stopping *before* the step concerned, so that each
exceptional case is handled (and diagnosed) in exactly one place:

    the neighbour list must be rebuilt (the caller rebuilds it and calls again), the cell is
    due a Lees-Edwards reduction, the box is too small for the interaction range, the step
    would be shortened to land on the run's target, the step falls under dt_min, a
    predicted step is rejected 16 times, an overlap beyond the hard bound, a failed solve,
    any non-finite value (the generic step then takes the step, or raises the diagnostic).

The plain NumPy reference is the generic path itself (``Simulation(..., fast_path=False)``);
``tests/kernels/test_fused.py`` compares the two step by step.

Return codes of :func:`pc_steps` (``out_i[1]``): 0 the step budget ``max_steps`` is used up,
1 the next step needs the generic path (``out_i[2]``: the reason, GENERIC_REASONS), 2 the
run's target is reached, 3 the output clock reached ``clock_due`` (an observer is due).
"""

from __future__ import annotations

import math
from collections import namedtuple

import numpy as np
from numba import njit

from .policy import (MAX_ATTEMPTS, TILT_LIMIT, adaptive_dt, lands_on, list_stale, prediction_accepted, reached,
                     remaining_time, retry_dt, shortens)
from .cells import norm2 as _norm2
from .cells import pair_geometry, reduced_basis, wrapped_displacement2
from .blockldl import assembled_matvec, block_factor, block_pcg, block_solve, start_assembly
from .contact import (adapted_stiffness, advance_stretch, contact_springs, contact_stats, dashpot_rate, heun_stretch,
                      implicit_tangential_assembled, jo_dashpot_assembled, max_slip_speed, spring_rate, update_sliding)
from .lubrication import lubrication_assembled

STOP_BUDGET, STOP_GENERIC, STOP_TARGET, STOP_DUE = 0, 1, 2, 3
#: the reason of a stop for a neighbour-list rebuild (the caller rebuilds and calls again)
REASON_REBUILD = 2
#: out_i[2] after STOP_GENERIC
GENERIC_REASONS = {0: "", 1: "box too small for the pair range", 2: "neighbour list rebuild", 3: "non-finite velocities or a failed solve",
                   4: "non-finite speed", 5: "step under dt_min", 6: "shortened last step", 7: "Lees-Edwards reduction",
                   8: "predicted overlap beyond the hard bound", 9: "non-finite predicted velocities or a failed solve",
                   10: "predictor rejected 16 times", 11: "overlap beyond the hard bound",
                   12: "a pair moved more than the near-pair margin", 13: "Kraynik-Reinelt reduction",
                   14: "protocol breakpoint"}
#: the Hencky strain period of the Kraynik-Reinelt cell (flows.planar_extension.PERIOD)
KR_PERIOD = math.log((3.0 + math.sqrt(5.0)) / 2.0)


@njit(cache=True)
def _inv2(h):
    """Inverse of a 2x2 matrix, the closed form :class:`activesusp.Box` uses."""
    a, b, c, d = h[0, 0], h[0, 1], h[1, 0], h[1, 1]
    det = a * d - b * c
    out = np.empty((2, 2))
    out[0, 0], out[0, 1], out[1, 0], out[1, 1] = d / det, -b / det, -c / det, a / det
    return out


@njit(cache=True)
def _sheared(h, rate, dt, extension=False):
    """The cell after dt: simple shear h[0, 1] += rate dt h[1, 1] (flows.SimpleShear.deform),
    or planar extension (``extension``) h -> diag(e^{rate dt}, e^{-rate dt}) h
    (flows.PlanarExtension.deform, the same operations)."""
    out = h.copy()
    if extension:
        f = math.exp(rate * dt)
        g = 1.0 / f
        out[0, 0] = h[0, 0] * f
        out[0, 1] = h[0, 1] * f
        out[1, 0] = h[1, 0] * g
        out[1, 1] = h[1, 1] * g
    else:
        out[0, 1] += rate * dt * h[1, 1]
    return out


@njit(cache=True)
def _needs_reduction(hd, extension):
    """Whether the cell ``hd`` at the end of a step is one the flow reduces (flows.*.reduce):
    the Lees-Edwards tilt beyond TILT_LIMIT, or the Kraynik-Reinelt cell strain
    ``e = ln(|row 0| / |row 1|) / 2`` at a whole period (planar_extension.cell_strain)."""
    if extension:
        e = 0.5 * math.log(math.hypot(hd[0, 0], hd[0, 1]) / math.hypot(hd[1, 0], hd[1, 1]))
        return int(e / KR_PERIOD) != 0
    return abs(hd[0, 1]) > TILT_LIMIT * hd[0, 0]


@njit(cache=True)
def _solve(pi, pj, rij, dist, radius, stretch, kn, kt, F0, T0, drag, delta, F, T):
    """Springs plus the constant part, divided by the drag: ``delta`` (3N,). ``F`` (N, 2),
    ``T`` (N,) are zeroed work arrays (left zeroed). Returns (every value finite, the
    largest |Delta_U|)."""
    n = radius.shape[0]
    contact_springs(pi, pj, rij, dist, radius, stretch, kn, kt, F, T, np.empty(0), np.empty((0, 2)))
    ok = True
    m = 0.0
    for k in range(n):
        fx = F[k, 0] + F0[k, 0]
        fy = F[k, 1] + F0[k, 1]
        tz = T[k] + T0[k]
        F[k, 0] = 0.0
        F[k, 1] = 0.0
        T[k] = 0.0
        dx = fx / drag[k, 0]
        dy = fy / drag[k, 1]
        dw = tz / drag[k, 2]
        delta[3 * k] = dx
        delta[3 * k + 1] = dy
        delta[3 * k + 2] = dw
        if not (math.isfinite(dx) and math.isfinite(dy) and math.isfinite(dw)):
            ok = False
        v = dx * dx + dy * dy
        if v > m:
            m = v
    return ok, math.sqrt(m)


@njit(cache=True)
def _solve_pairs(pi, pj, rij, dist, radius, stretch, kn, kt, F0, T0, law, fac, L, delta, F, T, reuse=0, counts=None,
                 sliding=None, mu=math.inf, dt_c=0.0):
    """The sparse solve of a lubricated scene (Simulation.solve_velocities with the blockldl
    backend): pair blocks of the lubrication and of the study's contact dashpot with their
    affine right-hand side, with ``law.implicit`` the implicit tangential springs (the lagged
    Coulomb set ``sliding``, the contact's ``mu``, the dashpot's step ``dt_c``;
    FrictionalContact.resistance), the springs, the constant part, the block LDL^T and its residual
    check. ``F``, ``T`` zeroed work arrays (left zeroed). Returns (a valid solve, the largest
    |Delta_U|); not valid: a non-finite value, a pivot block not positive definite or a
    residual above ``law.check_tol`` (the generic step then raises the diagnostic).
    ``reuse`` > 0 (the predictor's solve, DirectSolver ``reuse``): first CG preconditioned with
    the held factor, at most ``reuse`` iterations to ``law.reuse_rtol`` (``block_pcg``), then
    the factorization if that did not converge; ``counts`` (2,) += (reused, fell back)."""
    n = radius.shape[0]
    P = pi.shape[0]
    # the pair blocks go straight into the permuted matrix (what assemble_blocks makes of them)
    start_assembly(law.diag, fac.perm, fac.Adiag, fac.Ax)
    if law.lub:
        lubrication_assembled(pi, pj, rij, dist, radius, fac.lub_factors, law.delta, law.xi_max, L, fac.pinv,
                              fac.pslot, fac.pflip, fac.Adiag, fac.Ax, F, T, law.skip_contact)
    if law.jo:
        cn = 4.0 * kn * law.t_n if law.t_n > 0.0 else law.cn0
        ct = 6.0 * kt * law.t_t if law.t_t > 0.0 else law.ct0
        jo_dashpot_assembled(pi, pj, rij, dist, radius, cn, ct, L, fac.pinv, fac.pslot, fac.pflip, fac.Adiag, fac.Ax,
                             F, T)
    if law.implicit:
        implicit_tangential_assembled(pi, pj, rij, dist, radius, stretch, sliding, kn, kt, mu, dt_c, law.scaled, L,
                                      fac.pinv, fac.pslot, fac.pflip, fac.Adiag, fac.Ax, F, T)
    contact_springs(pi, pj, rij, dist, radius, stretch, kn, kt, F, T, np.empty(0), np.empty((0, 2)), law.scaled)
    b = fac.b
    bn = 0.0
    for k in range(n):
        b[3 * k] = F[k, 0] + F0[k, 0]
        b[3 * k + 1] = F[k, 1] + F0[k, 1]
        b[3 * k + 2] = T[k] + T0[k]
        F[k, 0] = 0.0
        F[k, 1] = 0.0
        T[k] = 0.0
        bn += b[3 * k] ** 2 + b[3 * k + 1] ** 2 + b[3 * k + 2] ** 2
    if not math.isfinite(bn):
        return False, 0.0
    done = False
    if reuse > 0 and _all_finite(fac.Adiag) and _all_finite(fac.Ax):  # as DirectSolver.solve(reuse=True)
        m3 = 3 * n
        it = block_pcg(n, fac.perm, fac.Lp, fac.Li, fac.Lx, fac.Dinv, fac.Adiag, fac.Ap, fac.Ai, fac.Ax, b, delta,
                       law.reuse_rtol, reuse, fac.z, fac.w, np.empty(m3), np.empty(m3), np.empty(m3), np.empty(m3))
        done = it >= 0
        if counts is not None:
            counts[0 if done else 1] += 1.0
    if not done:
        # a NaN in a block reaches a pivot (not positive definite), an inf the residual: no scan
        if block_factor(n, fac.Ap, fac.Ai, fac.Adiag, fac.Ax, fac.Rp, fac.Rc, fac.Rs, fac.Lp, fac.Li, fac.Lx,
                        fac.Dinv, fac.y) >= 0:
            return False, 0.0
        block_solve(n, fac.perm, fac.Lp, fac.Li, fac.Lx, fac.Dinv, b, delta, fac.z)
    r = fac.r
    assembled_matvec(n, fac.perm, fac.Adiag, fac.Ap, fac.Ai, fac.Ax, delta, r, fac.z, fac.w)
    rn = 0.0
    xb = 0.0
    m = 0.0
    for q in range(3 * n):
        rn += (r[q] - b[q]) ** 2
        xb += delta[q] * b[q]
    for k in range(n):
        v = delta[3 * k] ** 2 + delta[3 * k + 1] ** 2
        if v > m:
            m = v
    rel = math.sqrt(rn / bn) if bn > 0.0 else math.sqrt(rn)
    # DirectSolver's checks: x^T b = x^T A x >= 0 and the relative residual
    if not (math.isfinite(m) and rel <= law.check_tol and xb >= -1e-12 * math.sqrt(bn) * math.sqrt(
            _sum_sq(delta))):
        return False, 0.0
    return True, math.sqrt(m)


@njit(cache=True)
def _all_finite(a):
    for v in a.ravel():
        if not math.isfinite(v):
            return False
    return True


@njit(cache=True)
def _sum_sq(x):
    s = 0.0
    for q in range(x.shape[0]):
        s += x[q] * x[q]
    return s


@njit(cache=True)
def _solve_any(pi, pj, rij, dist, radius, stretch, kn, kt, F0, T0, drag, law, fac, L, delta, F, T, sliding, mu, dt_c,
               reuse=0, counts=None):
    """The step's solve: the diagonal one of a contact scene, or the sparse one (``law.on``;
    ``reuse``: the predictor's; ``sliding``, ``mu``, ``dt_c``: the implicit springs'; see
    :func:`_solve_pairs`). With ``law.implicit`` a valid solve updates the lagged Coulomb set
    (FrictionalContact.after_solve)."""
    if law.on:
        ok, m = _solve_pairs(pi, pj, rij, dist, radius, stretch, kn, kt, F0, T0, law, fac, L, delta, F, T, reuse,
                             counts, sliding, mu, dt_c)
        if ok and law.implicit:
            update_sliding(pi, pj, rij, dist, radius, stretch, sliding, delta, L, dt_c, kn, kt, mu)
        return ok, m
    return _solve(pi, pj, rij, dist, radius, stretch, kn, kt, F0, T0, drag, delta, F, T)


@njit(cache=True)
def _relaxation_rate(law, kn, kt, frictional, a_min, a_max):
    """The fastest relaxation rate the step resolves (Stepper._relaxation_rate): the springs
    against drag alone in a contact scene; with pair resistance the normal springs against the
    pair's normal resistance, the study's dashpot with t_n > 0 or the squeeze resistance at
    contact 1/delta (t_n = 1/(4 k_n delta); NormalContact.max_relaxation_rate)."""
    if not law.on:
        return spring_rate(kn, kt if frictional else 0.0, a_min)
    if law.jo and law.t_n > 0.0:
        return dashpot_rate(kn, law.t_n, a_min, a_max, law.scaled)
    if law.jo and law.cn0 > 0.0:  # the study's dashpot with t_n = 0: c_n = 1/delta
        return dashpot_rate(kn, law.cn0 / (4.0 * kn), a_min, a_max, law.scaled)
    if not law.jo and law.lub and law.delta > 0.0:  # the lubrication held at its contact value
        return dashpot_rate(kn, 1.0 / (4.0 * kn * law.delta), a_min, a_max, law.scaled)
    return 0.0


@njit(cache=True)
def _speed(pi, pj, rij, dist, radius, delta, L, slip, affine, vmax):
    """The speed the step resolves (Stepper._speed): the fastest particle ``vmax``, the
    fastest contact slip (``slip``: friction, with the slip bound on), plus ``affine`` =
    ||L|| a_max (pairs interact)."""
    v = vmax
    if slip:
        v = max(v, max_slip_speed(pi, pj, rij, dist, radius, delta, L))
    return v + affine


@njit(cache=True)
def _advance(pos, h, delta, dt, rate, wrapped, shift, extension=False):
    """Positions after a predictor-corrector step of ``dt`` (Stepper._advance_positions):
    ``s = h^-1 x + h_mid^-1 Delta dt`` in the cell at mid-step, ``x = h_end s``, then wrapped
    into the end cell as Box.wrap does (``shift``: the image change). Returns the end cell."""
    hinv = _inv2(h)
    mid = _inv2(_sheared(h, rate, 0.5 * dt, extension))
    hd = _sheared(h, rate, dt, extension)
    hdinv = _inv2(hd)
    for k in range(pos.shape[0]):
        x, y = pos[k, 0], pos[k, 1]
        dx, dy = delta[3 * k], delta[3 * k + 1]
        s0 = (x * hinv[0, 0] + y * hinv[0, 1]) + (dx * mid[0, 0] + dy * mid[0, 1]) * dt
        s1 = (x * hinv[1, 0] + y * hinv[1, 1]) + (dx * mid[1, 0] + dy * mid[1, 1]) * dt
        x = s0 * hd[0, 0] + s1 * hd[0, 1]
        y = s0 * hd[1, 0] + s1 * hd[1, 1]
        s0 = x * hdinv[0, 0] + y * hdinv[0, 1]
        s1 = x * hdinv[1, 0] + y * hdinv[1, 1]
        i0 = np.floor(s0)
        i1 = np.floor(s1)
        s0 -= i0
        s1 -= i1
        if s0 >= 1.0:
            s0 -= 1.0
        if s1 >= 1.0:
            s1 -= 1.0
        wrapped[k, 0] = s0 * hd[0, 0] + s1 * hd[0, 1]
        wrapped[k, 1] = s0 * hd[1, 0] + s1 * hd[1, 1]
        shift[k, 0] = np.int64(i0)
        shift[k, 1] = np.int64(i1)
    return hd


@njit(cache=True)
def _displacement_since(pos, h, s0_list):
    """max_k |h wrap(h^-1 x_k - s0_k)| (NeighborList._needs_rebuild, in one pass)."""
    hinv = _inv2(h)
    m = 0.0
    for k in range(pos.shape[0]):
        d0 = pos[k, 0] * hinv[0, 0] + pos[k, 1] * hinv[0, 1] - s0_list[k, 0]
        d1 = pos[k, 0] * hinv[1, 0] + pos[k, 1] * hinv[1, 1] - s0_list[k, 1]
        m = max(m, wrapped_displacement2(d0, d1, h))
    return math.sqrt(m)


#: the particles and the cell, updated in place: pos (N, 2) wrapped, image (N, 2) int64, angle
#: (N,), vel (N, 2), omega (N,), delta (3N,) the mean velocities of the last step, h (2, 2)
Particles = namedtuple("Particles", "pos image angle vel omega delta h")
#: the one-body part (constant within a call: between protocol breakpoints): radius (N,), F0 (N, 2) / T0 (N,) the
#: right-hand side, drag (N, 3) the diagonal resistance, rate, extension (the flow: planar
#: extension L = diag(rate, -rate) with Kraynik-Reinelt cells, else simple shear L_xy = rate)
OneBody = namedtuple("OneBody", "radius F0 T0 drag rate extension")
#: the contact law: the pairs pi, pj (P,), stretch (P, 2) aligned with them (updated in place),
#: k (2,) = (k_n, k_t) (updated in place), frictional, mu, auto, the targets, floor (k_n's bound)
#: with the implicit tangential springs (PairLaw.implicit) sliding (P,) int8 the lagged Coulomb set (updated in
#: place) and dt_last (1,) the step that made the state (the dashpot's k_t dt at the start of a step; updated)
Contact = namedtuple("Contact", "pi pj stretch k frictional mu auto target_overlap target_stretch floor sliding "
                                "dt_last")
#: the neighbour list's reference: s0 (N, 2) fractional positions and h0inv (2, 2) at the last
#: build, r_list = cutoff + skin, skin
ListReference = namedtuple("ListReference", "s0 h0inv r_list skin")
#: the step control: dt_fixed (> 0: a fixed step, 0: adaptive), max_displacement, dt_min,
#: dt_max, max_overlap (the hard bound)
StepControl = namedtuple("StepControl", "dt_fixed max_displacement dt_min dt_max max_overlap slip_bound")
#: the clock (in place: clock (time, strain, dt of the last step), step (1,)) and the stops;
#: bp_strain / bp_time: the next breakpoint of a piecewise-constant protocol of strain / time
#: (inf: none), on which the generic step lands (Stepper._choose_dt)
Clock = namedtuple("Clock", "clock step strain_target time_target clock_due quiescent max_steps bp_strain bp_time")
#: what the loop reports: the start of the last step (prev_pos, prev_h, prev_clock), out_i,
#: out_f (below)
Report = namedtuple("Report", "prev_pos prev_h prev_clock out_i out_f")
#: the pair resistance of a lubricated scene (``on`` False: the diagonal solve of a contact
#: scene, and the rest is unused): lub / delta / xi_max / skip_contact the lubrication, jo /
#: t_n / t_t / cn0 / ct0 the study's contact dashpot (c_n = 4 k_n t_n, else cn0; c_t = 6 k_t
#: t_t, else ct0), scaled springs, diag (N, 3, 3) the one-body resistance, check_tol the
#: residual bound of DirectSolver, reuse / reuse_rtol the predictor's CG iterations with the
#: start's factor (0: factor it) and their tolerance (DirectSolver reuse, REUSE_RTOL)
PairLaw = namedtuple("PairLaw", "on lub delta xi_max skip_contact jo t_n t_t cn0 ct0 scaled diag check_tol reuse "
                                "reuse_rtol implicit")
#: the block factorization of the listed pairs (solve.BlockSymbolic: its analysis, the slot of
#: each pair in the permuted matrix, and work arrays) with b and r (3N,) work arrays, and the
#: pairs' lubrication radius factors (P, 17) (_kernels.lubrication.pair_radius_factors:
#: constant while the list holds)
Factor = namedtuple("Factor", "perm pinv Ap Ai pslot pflip Rp Rc Rs Lp Li Lx Dinv Adiag Ax y z w b r lub_factors")


@njit(cache=True)
def pc_steps(particles, one_body, contact, reference, control, clock, report, law, fac):
    """Up to ``max_steps`` predictor-corrector steps of a diagonal contact scene, in place. The
    arguments are the named tuples above (:class:`Particles`, :class:`OneBody`,
    :class:`Contact`, :class:`ListReference`, :class:`StepControl`, :class:`Clock`,
    :class:`Report`, :class:`PairLaw`, :class:`Factor`). With ``law.on`` the solve is the
    sparse one of a lubricated scene (every listed pair enters every step: the factorization's
    pattern is the list's), else the diagonal one of a contact scene.

    State (updated in place): pos (N, 2) wrapped, image (N, 2) int64, angle, vel (N, 2),
    omega (N,), delta_out (3N,) the mean velocities of the last step, h_io (2, 2) the cell,
    stretch_io (P, 2) aligned with (pi, pj) (zeros without friction), k_io (2,) = (k_n, k_t),
    clock_io = (time, strain, dt of the last step), step_io (1,). Constant: radius, the
    pairs, F0 (N, 2) / T0 (N,) the one-body right-hand side, drag (N, 3) the diagonal
    resistance, rate, the contact parameters (floor: the automatic k_n's lower bound), the neighbour list's reference (s0_list,
    h0inv_list, r_list = cutoff + skin, skin), the step control (dt_fixed > 0: a fixed step,
    0: adaptive), the hard overlap bound.
    Stops: strain_target / time_target (inf: none), clock_due (the output clock, strain, or
    time when ``quiescent``, at which an observer is due), and before a step that would land on
    the protocol breakpoint bp_strain / bp_time (inf: none; the generic step takes it). prev_pos / prev_h / prev_clock
    receive the start of the last step (its geometry, for the observers' context). out_i =
    (steps done, kind of the last stop, why the generic step is needed: GENERIC_REASONS);
    out_f[0] = the largest overlap (relative to the smaller radius) at the end of any step
    taken, out_f[1] = the number of predictor retries (rejected predictions); with 4 entries,
    out_f[2], out_f[3] = the predictor solves that reused the start's factor / fell back to a
    factorization (``law.reuse``).
    """
    pos, image, angle, vel, omega, delta_out, h_io = particles
    radius, F0, T0, drag, rate, extension = one_body
    pi, pj, stretch_io, k_io, frictional, mu, auto, target_overlap, target_stretch, floor, sliding, dt_last = contact
    s0_list, h0inv_list, r_list, skin = reference
    dt_fixed, max_displacement, dt_min, dt_max, max_overlap, slip_bound = control
    # whether the step resolves the contacts' slip (IntegratorSpec; not the implicit springs': FrictionalContact)
    slip = frictional and slip_bound and not law.implicit
    dt_c = dt_last[0]  # the implicit springs' dashpot step at the start of a step: the last step's
    sl_save = sliding.copy()  # the lagged set at the start of the step (put back if the generic step takes it)
    clock_io, step_io, strain_target, time_target, clock_due, quiescent, max_steps, bp_strain, bp_time = clock
    prev_pos, prev_h, prev_clock, out_i, out_f = report
    n = pos.shape[0]
    L = np.zeros((2, 2))
    if extension:
        L[0, 0] = rate
        L[1, 1] = -rate
    else:
        L[0, 1] = rate
    omega_inf = 0.5 * (L[1, 0] - L[0, 1])
    lnorm = _norm2(L)
    a_max = radius.max()
    a_min = radius.min()
    affine = lnorm * a_max  # contact scenes are pairwise (Simulation._speed)
    speed_rate = abs(rate)
    strain_per_time = 0.0 if quiescent else abs(rate)
    kn, kt = k_io[0], k_io[1]
    xi0 = stretch_io.copy()
    delta = np.empty(3 * n)
    delta_p = np.empty(3 * n)
    dmean = np.empty(3 * n)
    pos_p = np.empty((n, 2))
    new_pos = np.empty((n, 2))
    Fw = np.zeros((n, 2))
    Tw = np.zeros(n)
    shift = np.empty((n, 2), dtype=np.int64)
    shift_p = np.empty((n, 2), dtype=np.int64)
    t, strain = clock_io[0], clock_io[1]
    step = step_io[0]
    h = h_io.copy()
    done = 0
    stop = STOP_BUDGET
    out_f[0] = 0.0
    out_f[1] = 0.0
    reuse_counts = np.zeros(2)  # predictor solves with the start's factor: (converged, fell back)
    full_pi, full_pj = pi, pj
    P = pi.shape[0]
    sel = np.arange(P)
    # the near-pair margin (see the check after the predictor): an adaptive step moves a
    # pair by at most ~6 max_displacement relative to each other
    near = max(10.0 * max_displacement, 0.02) if dt_fixed == 0.0 else max(0.05, 10.0 * max_displacement)
    if law.on:
        near = math.inf  # every listed pair: the factorization's pattern is the list's
    # The near set is selected from the whole list's geometry and then kept over steps: `acc`
    # bounds how far any listed pair has moved relative to its partner since the selection
    # (the per-step bound below, summed), so no pair left out can touch while acc < near. It
    # is selected afresh before that can happen (`fresh`). `have`: rij, dist hold the
    # geometry of the current pairs at (pos, h), the last corrector's (the same arrays the
    # start of the step would compute, bit for bit).
    m = P if law.on else 0
    idx = sel
    rij = np.empty((0, 2))
    dist = np.empty(0)
    xi_s = xi0
    have = False
    fresh = True
    acc = 0.0
    last_bound = 0.0
    while done < max_steps:
        sl_save[:] = sliding
        # --- the start of the step: would the generic context rebuild the list? -----------
        hr, _ = reduced_basis(h)
        area = abs(h[0, 0] * h[1, 1] - h[0, 1] * h[1, 0])
        hmin = min(area / math.sqrt(hr[0, 1] ** 2 + hr[1, 1] ** 2), area / math.sqrt(hr[0, 0] ** 2 + hr[1, 0] ** 2))
        if not r_list < 0.5 * hmin:
            stop = STOP_GENERIC
            out_i[2] = 1
            break
        hinv = _inv2(h)
        d_max = _displacement_since(pos, h, s0_list)
        hh = np.empty((2, 2))
        for a in range(2):
            for b in range(2):
                hh[a, b] = h[a, 0] * h0inv_list[0, b] + h[a, 1] * h0inv_list[1, b] - (1.0 if a == b else 0.0)
        if list_stale(d_max, _norm2(hh), r_list, skin):
            stop = STOP_GENERIC
            out_i[2] = REASON_REBUILD
            break
        # the near pairs: only they can touch within this step (checked below); the others
        # have no stretch and no force at any geometry of the step, so every pair kernel
        # runs over the near pairs, in list order (the same sums as over the whole list)
        if law.on:  # every pair (the factorization's pattern): no gather
            if not have:
                rij, dist = pair_geometry(pos, h, hinv, full_pi, full_pj)
            pi, pj, xi_s = full_pi, full_pj, xi0  # xi0 is written at the commit only
        elif fresh or acc + 1.5 * last_bound >= near:  # (fresh also at the first step)
            rij_f, dist_f = pair_geometry(pos, h, hinv, full_pi, full_pj)
            m = 0
            for q in range(P):
                if dist_f[q] - radius[full_pi[q]] - radius[full_pj[q]] < near:
                    sel[m] = q
                    m += 1
            idx = sel[:m]
            pi = full_pi[idx]
            pj = full_pj[idx]
            rij = rij_f[idx]
            dist = dist_f[idx]
            xi_s = xi0[idx]
            acc = 0.0
            fresh = False
        xi_p = np.zeros((m, 2))
        xi_new = np.zeros((m, 2))
        ok, vmax = _solve_any(pi, pj, rij, dist, radius, xi_s, kn, kt, F0, T0, drag, law, fac, L, delta, Fw, Tw,
                              sliding, mu, dt_c)
        if not ok:
            stop = STOP_GENERIC
            out_i[2] = 3
            break
        v = _speed(pi, pj, rij, dist, radius, delta, L, slip, affine, vmax)
        if not math.isfinite(v):
            stop = STOP_GENERIC
            out_i[2] = 4
            break
        if dt_fixed > 0.0:
            dt = dt_fixed
        else:
            dt = adaptive_dt(v, max_displacement, dt_max, _relaxation_rate(law, kn, kt, frictional, a_min, a_max))
        if dt_fixed == 0.0 and dt < dt_min:
            stop = STOP_GENERIC
            out_i[2] = 5
            break
        rem = remaining_time(strain_target, strain, speed_rate, time_target, t)
        if math.isfinite(rem) and shortens(rem, dt):
            stop = STOP_GENERIC  # the shortened last step
            out_i[2] = 6
            break
        # a step that would reach or cross a protocol breakpoint lands on it: the generic step's
        # (the protocol values are constant up to it, the chunk's one-body part is theirs)
        bp = remaining_time(bp_strain, strain, speed_rate, bp_time, t)
        if math.isfinite(bp) and lands_on(bp, dt):
            stop = STOP_GENERIC
            out_i[2] = 14
            break
        # --- predictor, with the step rejection of Stepper._predict_accepted ---------------
        # (a predicted overlap beyond the hard bound halves dt; a predicted speed that the
        # step does not resolve (by more than 2x) shortens it to max_displacement / v_p)
        reason = 0
        vmax_p = 0.0
        for attempt in range(MAX_ATTEMPTS):
            hd = _sheared(h, rate, dt, extension)
            if not quiescent and _needs_reduction(hd, extension):
                reason = 13 if extension else 7  # a reduction of the cell in this step
                break
            hd = _advance(pos, h, delta, dt, rate, pos_p, shift_p, extension)
            hdinv = _inv2(hd)
            rij_p, dist_p = pair_geometry(pos_p, hd, hdinv, pi, pj)
            t_p = t + dt
            if frictional:
                advance_stretch(pi, pj, rij, dist, rij_p, dist_p, radius, xi_s, delta, L, dt, kn, kt, mu, xi_p)
            ov_p, xs_p, _ = contact_stats(pi, pj, dist_p, radius, xi_p)
            if ov_p > max_overlap:
                if dt_fixed > 0.0 or attempt == MAX_ATTEMPTS - 1:
                    reason = 8  # the generic step raises the diagnostic
                    break
                out_f[1] += 1.0
                dt = 0.5 * dt
                continue
            kn_p, kt_p = kn, kt
            if auto:
                kn_p, kt_p = adapted_stiffness(kn, kt, t, t_p, ov_p, xs_p, target_overlap, target_stretch, floor,
                                               frictional)
            ok, vmax_p = _solve_any(pi, pj, rij_p, dist_p, radius, xi_p, kn_p, kt_p, F0, T0, drag, law, fac, L, delta_p,
                                    Fw, Tw, sliding, mu, dt, law.reuse, reuse_counts)
            if not ok:
                reason = 9
                break
            if dt_fixed > 0.0:
                break
            v_p = _speed(pi, pj, rij_p, dist_p, radius, delta_p, L, slip, affine, vmax_p)
            if prediction_accepted(v_p, dt, max_displacement):
                break
            if attempt == MAX_ATTEMPTS - 1:
                reason = 10  # never accepted: the generic step decides
                break
            out_f[1] += 1.0
            dt = retry_dt(v_p, max_displacement, _relaxation_rate(law, kn, kt, frictional, a_min, a_max))
            if dt < dt_min:
                reason = 5
                break
        if reason != 0:
            stop = STOP_GENERIC
            out_i[2] = reason
            break
        # no listed pair beyond `near` at the start can have come into contact: the relative
        # displacement of a pair over the step is at most ||L|| |r| dt (affine) plus
        # (1 + ||L|| dt / 2) 2 max|Delta| dt (the disturbance, mapped through the mid cell)
        dmax = max(vmax, vmax_p)
        bound = lnorm * (r_list + skin) * dt + (1.0 + 0.5 * lnorm * dt) * 2.0 * dmax * dt
        if not law.on and acc + bound >= near:
            if acc > 0.0:  # the set was selected at an earlier step: select it afresh, redo the step
                fresh = True
                last_bound = bound
                continue
            stop = STOP_GENERIC
            out_i[2] = 12
            break
        # --- corrector ----------------------------------------------------------------------
        for q in range(3 * n):
            dmean[q] = 0.5 * (delta[q] + delta_p[q])
        hd = _advance(pos, h, dmean, dt, rate, new_pos, shift, extension)
        rij_n, dist_n = pair_geometry(new_pos, hd, hdinv, pi, pj)
        if frictional:
            xi_new = heun_stretch(pi, pj, rij, dist, rij_p, dist_p, rij_n, dist_n, radius, xi_s, xi_p,
                                  delta, delta_p, L, L, dt, kn, kt, mu)
        ov, xs, _ = contact_stats(pi, pj, dist_n, radius, xi_new)
        if ov > max_overlap:
            stop = STOP_GENERIC  # the generic step raises the diagnostic
            out_i[2] = 11
            break
        # --- accept: commit the state ---------------------------------------------------
        out_f[0] = max(out_f[0], ov)
        prev_h[:, :] = h
        prev_clock[0], prev_clock[1], prev_clock[2] = t, strain, float(step)
        t_new = t + dt
        if auto:
            kn, kt = adapted_stiffness(kn, kt, t, t_new, ov, xs, target_overlap, target_stretch, floor, frictional)
        for k in range(n):
            prev_pos[k, 0] = pos[k, 0]
            prev_pos[k, 1] = pos[k, 1]
            vel[k, 0] = (pos[k, 0] * L[0, 0] + pos[k, 1] * L[0, 1]) + dmean[3 * k]
            vel[k, 1] = (pos[k, 0] * L[1, 0] + pos[k, 1] * L[1, 1]) + dmean[3 * k + 1]
            angle[k] = angle[k] + (omega_inf + dmean[3 * k + 2]) * dt
            omega[k] = omega_inf + dmean[3 * k + 2]
            pos[k, 0] = new_pos[k, 0]
            pos[k, 1] = new_pos[k, 1]
            image[k, 0] += shift[k, 0]
            image[k, 1] += shift[k, 1]
        if frictional:
            for q in range(m):
                xi0[idx[q], 0] = xi_new[q, 0]
                xi0[idx[q], 1] = xi_new[q, 1]
        # the next step starts from this geometry and stretch (the near set's, or the list's)
        rij, dist = rij_n, dist_n
        if not law.on:
            xi_s = xi_new
        have = True
        acc += bound
        last_bound = bound
        h = hd
        t = t_new
        strain = strain + strain_per_time * dt
        step += 1
        done += 1
        clock_io[2] = dt
        dt_c = dt
        # --- the run loop's stops ---------------------------------------------------------
        if (math.isfinite(strain_target) and reached(strain, strain_target)) or (
                math.isfinite(time_target) and reached(t, time_target)):
            stop = STOP_TARGET
            break
        if (t if quiescent else strain) >= clock_due:
            stop = STOP_DUE
            break
    if stop == STOP_GENERIC:  # the generic step takes this step from its start
        sliding[:] = sl_save
    dt_last[0] = dt_c
    for q in range(3 * n):
        delta_out[q] = dmean[q] if done > 0 else delta_out[q]
    h_io[:, :] = h
    stretch_io[:, :] = xi0
    k_io[0], k_io[1] = kn, kt
    clock_io[0], clock_io[1] = t, strain
    step_io[0] = step
    if out_f.shape[0] >= 4:
        out_f[2] = reuse_counts[0]
        out_f[3] = reuse_counts[1]
    out_i[0] = done
    out_i[1] = stop
    if stop != STOP_GENERIC:
        out_i[2] = 0
