"""Normal and frictional contact between overlapping spheres (numba kernels, plain arrays).

Model (MODEL.md section 4): the linear spring-dashpot contact of Cundall & Strack (1979),
with the tangential spring ("stretch") handled as in Luding (2008) and Mari, Seto, Morris
& Denn, J. Rheol. 58, 1693 (2014) (LF_DEM). Everything is in-plane: U = (U_x, U_y),
Omega = Omega_z; ``Omega x n = Omega (-n_y, n_x)`` and ``n x F = n_x F_y - n_y F_x``.

Geometry of a pair p = (i, j) (docs/internals.md): ``r = rij[p] = x_j - x_i`` (minimum
image), ``d = dist[p] = |r|``, ``n = r / d`` (from i to j), ``t = e_z x n = (-n_y, n_x)``,
overlap ``h = d - a_i - a_j``; the pair is in contact iff ``h < 0`` and every kernel skips
pairs with ``h >= 0``.

Forces, with ``F_ij`` the force on i exerted by j (the force on j is ``-F_ij``)::

    F_ij = k_n h n + gamma_n n n . (U_j - U_i)            normal (h < 0: repulsive)
         + k_t xi + gamma_t U^(t)                          tangential
    U^(t) = (I - n n) [U_j - U_i - (a_i Omega_i + a_j Omega_j) x n]
    T_i = a_i n x F_t,   T_j = a_j n x F_t                 (same sign: gears)

with ``F_t = k_t xi + gamma_t U^(t)`` and ``xi`` (P, 2) the tangential stretch, kept
perpendicular to n. In 2D ``U^(t) = u_t t`` with the scalar slip velocity
``u_t = t . (U_j - U_i) - a_i Omega_i - a_j Omega_j``.

Velocities are split into the imposed flow and the unknown disturbance ``Delta``
(interleaved (3N,), [D0x, D0y, D0w, D1x, ...]): for the image of j nearest to i,
``U_j - U_i = Delta_j - Delta_i + L r`` and ``Omega_k = Delta_kw + Omega_inf`` with
``Omega_inf = (L[1,0] - L[0,1]) / 2``. Writing ``L r = E r + Omega_inf x r`` the affine
(Delta-independent) parts of the relative velocities are

    normal:      n . L r = n . E r
    tangential:  (I - n n)[E r + (d - a_i - a_j) Omega_inf x n] = (t . E r + h Omega_inf) t

(the rotation of the imposed flow moves the two contact points by ``Omega_inf d`` and
``(a_i + a_j) Omega_inf``; they differ by ``h Omega_inf`` because the spheres overlap).
The dashpots are linear in Delta, so in the generalized pair vector
``V = (Delta_i, Delta_j)`` (6 components: x, y, w of i then of j)::

    u_n = b_n . V + n . L r,        b_n = (-n_x, -n_y, 0,    n_x,  n_y, 0)
    u_t = b_t . V + t . L r - (a_i + a_j) Omega_inf,
                                    b_t = ( n_y, -n_x, -a_i, -n_y, n_x, -a_j)
    (F_i, T_i, F_j, T_j)_dashpot = -gamma_n b_n u_n - gamma_t b_t u_t

hence the pair block ``gamma_n b_n b_n^T + gamma_t b_t b_t^T`` (symmetric, positive
semi-definite, rank <= 2) and the affine right-hand-side part
``-gamma_n b_n (n . L r) - gamma_t b_t (t . L r - (a_i + a_j) Omega_inf)``.

Units (docs/internals.md, eta0 = 1/(6 pi)): lengths in a (the reference radius), forces in
``6 pi eta0 a^2 |gammadot|``, torques in ``6 pi eta0 a^3 |gammadot|``, velocities in
``a |gammadot|``, time in ``1/|gammadot|``. So k_n, k_t are in ``6 pi eta0 a |gammadot|``
(force per length), gamma_n, gamma_t in ``6 pi eta0 a`` (the Stokes drag of a unit
sphere, = 1), the stretch in a, energies in ``6 pi eta0 a^3 |gammadot|`` and dissipated
power in ``6 pi eta0 a^3 |gammadot|^2``.

Sign conventions: ``fn_out[p] = k_n h`` (<= 0), the component along ``n_ij`` of the spring
force on i (negative = repulsive; ``-fn_out`` is the bond's normal force magnitude);
``ft_out[p] = k_t xi`` is the tangential spring force on i. Pair-force outputs are always
the force on i (the lower-listed particle of the pair) exerted by j.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from .lubrication import _block, _block_into, coefficients


@njit(cache=True)
def _slip_velocity(i, j, rx, ry, nx, ny, ai, aj, delta, L):
    """Relative normal and tangential velocities (u_n, u_t) of a pair, in the lab frame.

    ``du = Delta_j - Delta_i + L r`` (image of j nearest to i), ``u_n = n . du``,
    ``u_t = t . du - a_i Omega_i - a_j Omega_j`` with ``Omega_k = Delta_kw + Omega_inf``.
    """
    omega_inf = 0.5 * (L[1, 0] - L[0, 1])
    dux = delta[3 * j] - delta[3 * i] + L[0, 0] * rx + L[0, 1] * ry
    duy = delta[3 * j + 1] - delta[3 * i + 1] + L[1, 0] * rx + L[1, 1] * ry
    un = nx * dux + ny * duy
    ut = (-ny * dux + nx * duy) - ai * (delta[3 * i + 2] + omega_inf) - aj * (delta[3 * j + 2] + omega_inf)
    return un, ut


#: the time over which one factor of :func:`adapt_factor` applies (1/|rate| units)
ADAPT_DT = 2e-3


@njit(cache=True)
def adapt_factor(value, target):
    """Multiplicative stiffness update per ADAPT_DT of time in the automatic mode
    (interactions.contact.NormalContact): ``min(value / (target / 2), 1.05)`` above half the
    target, 0.9995 under a quarter of it, else 1."""
    if value > 0.5 * target:
        return min(value / (0.5 * target), 1.05)
    if value < 0.25 * target:
        return 0.9995
    return 1.0


@njit(cache=True)
def adapted_stiffness(kn, kt, t0, t1, max_overlap, max_stretch, target_overlap, target_stretch, floor, frictional):
    """The automatic stiffness after a step from time ``t0`` to ``t1`` (the one rule, for the
    generic step and the fused loop): the factors of :func:`adapt_factor` to the power
    ``(t1 - t0) / ADAPT_DT`` (so the adaptation runs per unit time, not per step), k_n never
    below ``floor``; k_t adapted to the stretch only with friction. Returns ``(k_n, k_t)``."""
    w = (t1 - t0 if t1 > t0 else 0.0) / ADAPT_DT
    kn = max(kn * adapt_factor(max_overlap, target_overlap) ** w, floor)
    if frictional:
        kt = kt * adapt_factor(max_stretch, target_stretch) ** w
    return kn, kt


@njit(cache=True)
def kn_floor(surface_speed, affine_speed, target_overlap):
    """The lowest normal stiffness of the automatic mode, ``(v_s + v_a) / (2 target)``: a
    contact point moves at ``v ~ v_s + v_a`` (the surface speed of a free rotor plus the affine
    speed ``||L|| a_max``), and an overdamped pair (drag 1 per particle, a = 1) approaching
    head-on at ``v`` stops within ``v / (2 k_n)``, which at the floor is the overlap target;
    colliding rotors approach at a fraction of ``v``."""
    return 0.5 * (surface_speed + affine_speed) / target_overlap


@njit(cache=True)
def spring_rate(kn, kt, a_min):
    """The largest relaxation rate of a contact spring under drag alone (units of the
    simulation: translational drag a, rotational 4/3 a^3): ``max(2 k_n, 3.5 k_t) / a_min``."""
    return max(2.0 * kn, 3.5 * kt) / a_min


@njit(cache=True)
def dashpot_rate(kn, t_n, a0, a1, scaled):
    """The relaxation rate of an overlap under the study's normal dashpot (``t_n > 0``): the
    pair's normal spring ``k`` (``k_n``, or ``k_n abar`` when ``scaled``) against the dashpot
    ``X^A_11 = 4 k_n t_n 2 a^2 b^2 / s^3`` in parallel with the two drags in series
    (``a b / s``), ``k / (X^A_11 + a b / s)``, the largest over the radius pairs of the smallest
    ``a0`` and largest ``a1`` radius (= k_n / (k_n t_n + 1/2) for unit spheres)."""
    rate = 0.0
    for q in range(3):
        a = a0 if q < 2 else a1
        b = a0 if q == 0 else a1
        s = a + b
        k = kn * (0.5 * s if scaled else 1.0)
        rate = max(rate, k / (8.0 * kn * t_n * a * a * b * b / s ** 3 + a * b / s))
    return rate


@njit(cache=True)
def pair_stiffness(kn, kt, ai, aj, scaled):
    """The spring constants of a pair: ``(k_n, k_t)``, or with ``scaled`` ``(k_n abar, k_t
    abar)``, ``abar = (a_i + a_j) / 2`` (LF_DEM's convention, Contact.cpp:35-45: the springs
    act on the reduced overlap h / abar with constants k abar^2). The Coulomb bound
    ``k_t |xi| <= mu k_n |h|`` is the same either way (abar cancels)."""
    if scaled:
        abar = 0.5 * (ai + aj)
        return kn * abar, kt * abar
    return kn, kt


@njit(cache=True)
def contact_springs(pi, pj, rij, dist, radius, stretch, kn, kt, F, T, fn_out, ft_out, scaled=False):
    """Add the contact springs of overlapping pairs into ``F`` (N, 2) and ``T`` (N,).

    For every pair with ``h = dist - a_i - a_j < 0``::

        F_i += k_n h n + k_t xi,    F_j -= k_n h n + k_t xi
        T_i += a_i n x (k_t xi),    T_j += a_j n x (k_t xi)

    (Cundall & Strack 1979; tangential spring as in Luding 2008 and Mari et al. 2014).
    ``kt = 0`` gives normal-only (frictionless) contact. With ``scaled`` (the study's
    ``stiffness_scaling = "mean_radius"``, LF_DEM Contact.cpp:35-45) both springs are scaled
    by the pair's mean radius ``abar = (a_i + a_j) / 2``: ``k_n abar h n + k_t abar xi``
    (:func:`pair_stiffness`). Writes, for every pair,
    ``fn_out[p] = k_n h`` (<= 0, negative = repulsive; 0 if not in contact) and
    ``ft_out[p] = k_t xi`` (force on i; 0 if not in contact).

    Arguments: pi, pj (P,) int particle indices; rij (P, 2) = x_j - x_i (minimum image);
    dist (P,) = |rij|; radius (N,); stretch (P, 2) the tangential stretch xi (length);
    kn, kt spring constants (force per length); F (N, 2), T (N,) accumulated in place;
    fn_out (P,), ft_out (P, 2) overwritten (of length 0: not written, the sums alone).
    """
    store = fn_out.shape[0] > 0
    for p in range(pi.shape[0]):
        i = pi[p]
        j = pj[p]
        ai = radius[i]
        aj = radius[j]
        d = dist[p]
        h = d - ai - aj
        if h >= 0.0:
            if store:
                fn_out[p] = 0.0
                ft_out[p, 0] = 0.0
                ft_out[p, 1] = 0.0
            continue
        nx = rij[p, 0] / d
        ny = rij[p, 1] / d
        knp, ktp = pair_stiffness(kn, kt, ai, aj, scaled)
        fn = knp * h
        ftx = ktp * stretch[p, 0]
        fty = ktp * stretch[p, 1]
        fx = fn * nx + ftx
        fy = fn * ny + fty
        F[i, 0] += fx
        F[i, 1] += fy
        F[j, 0] -= fx
        F[j, 1] -= fy
        tq = nx * fty - ny * ftx
        T[i] += ai * tq
        T[j] += aj * tq
        if store:
            fn_out[p] = fn
            ft_out[p, 0] = ftx
            ft_out[p, 1] = fty


@njit(cache=True)
def contact_dashpot_blocks(pi, pj, rij, dist, radius, gamma_n, gamma_t, L, blocks, F, T):
    """Add the implicit contact dashpots: pair blocks and their affine right-hand side.

    The dashpot force law of overlapping pairs (module docstring)::

        F_ij = gamma_n n n . (U_j - U_i) + gamma_t U^(t),   T_i = a_i n x F_t, T_j = a_j n x F_t

    is written ``(F_i, T_i, F_j, T_j) = -B V + f_aff`` with ``V = (Delta_i, Delta_j)``:

        blocks[p] += gamma_n b_n b_n^T + gamma_t b_t b_t^T          (6 x 6, symmetric, PSD)
        (F_i, T_i, F_j, T_j) += -gamma_n b_n (n . L r) - gamma_t b_t (t . L r - (a_i + a_j) Omega_inf)

    where ``t . L r - (a_i + a_j) Omega_inf = t . E r + h Omega_inf``. gamma_t = 0 gives
    the normal dashpot only. Non-overlapping pairs (h >= 0) contribute nothing.

    Arguments: pi, pj, rij, dist, radius as in :func:`contact_springs`; gamma_n, gamma_t
    dashpot coefficients (force per velocity); L (2, 2) velocity gradient; blocks (P, 6, 6)
    over (Delta_i, Delta_j), F (N, 2), T (N,) accumulated in place.
    """
    omega_inf = 0.5 * (L[1, 0] - L[0, 1])
    bn = np.zeros(6)
    bt = np.zeros(6)
    for p in range(pi.shape[0]):
        i = pi[p]
        j = pj[p]
        ai = radius[i]
        aj = radius[j]
        d = dist[p]
        if d - ai - aj >= 0.0:
            continue
        rx = rij[p, 0]
        ry = rij[p, 1]
        nx = rx / d
        ny = ry / d
        bn[0] = -nx
        bn[1] = -ny
        bn[2] = 0.0
        bn[3] = nx
        bn[4] = ny
        bn[5] = 0.0
        bt[0] = ny
        bt[1] = -nx
        bt[2] = -ai
        bt[3] = -ny
        bt[4] = nx
        bt[5] = -aj
        for a in range(6):
            for b in range(a, 6):
                v = gamma_n * (bn[a] * bn[b]) + gamma_t * (bt[a] * bt[b])
                blocks[p, a, b] += v
                if b != a:
                    blocks[p, b, a] += v
        lrx = L[0, 0] * rx + L[0, 1] * ry
        lry = L[1, 0] * rx + L[1, 1] * ry
        fn = gamma_n * (nx * lrx + ny * lry)
        ft = gamma_t * ((-ny * lrx + nx * lry) - (ai + aj) * omega_inf)
        fx = fn * nx - ft * ny
        fy = fn * ny + ft * nx
        F[i, 0] += fx
        F[i, 1] += fy
        F[j, 0] -= fx
        F[j, 1] -= fy
        T[i] += ai * ft
        T[j] += aj * ft


@njit(cache=True)
def advance_stretch(pi, pj, rij_old, dist_old, rij_new, dist_new, radius, stretch, delta, L, dt,
                    kn, kt, mu, stretch_out):
    """Advance the tangential stretch over one step (Luding 2008; Mari et al. 2014).

    For each pair, with the old geometry (start of the step, the one the solve used) and the
    new geometry (after the positions were advanced):

    1. if the pair is not in contact at the new geometry (h_new >= 0): ``xi = 0``;
    2. if it was not in contact at the old geometry (h_old >= 0) the contact is new and
       starts unstretched: ``xi = 0``;
    3. otherwise integrate the slip at the old geometry: ``xi' = xi + U^(t) dt``, with
       ``U^(t)`` evaluated from ``delta`` (3N,), ``L`` and rij_old, dist_old;
    4. rotate ``xi'`` by the rotation R that takes n_old to n_new and project it onto the
       plane perpendicular to n_new, keeping its magnitude:
       ``xi = |xi'| P R xi' / |P R xi'|`` with ``P = I - n_new n_new``, i.e.
       ``xi = sign(t_old . xi') |xi'| t_new``.
       For ``xi'`` perpendicular to n_old (the invariant) this is the rigid rotation of the
       stretch with the pair, and it equals LF_DEM's project-then-rescale whenever n turns
       by less than 90 degrees in a step. If ``R xi'`` has no tangential component
       (``xi'`` parallel to n_old) the stretch is set to 0;
    5. Coulomb slip (only if mu is finite): if ``k_t |xi| > mu k_n |h_new|`` rescale to
       ``|xi| = mu k_n |h_new| / k_t`` (sliding). mu = inf never slides. The bound uses the
       spring part of the normal force at the new geometry.

    Arguments: pi, pj (P,); rij_old, dist_old, rij_new, dist_new the pair geometry at the
    start and at the end of the step (the same pairs, minimum images); radius (N,); stretch
    (P, 2) the stretch at the start of the step; delta (3N,) the solved disturbance
    velocities; L (2, 2); dt the step; kn, kt, mu; stretch_out (P, 2) overwritten (may be
    the same array as ``stretch``).
    """
    capped = math.isfinite(mu) and kt > 0.0
    for p in range(pi.shape[0]):
        i = pi[p]
        j = pj[p]
        ai = radius[i]
        aj = radius[j]
        d_new = dist_new[p]
        h_new = d_new - ai - aj
        h_old = dist_old[p] - ai - aj
        if h_new >= 0.0 or h_old >= 0.0:
            stretch_out[p, 0] = 0.0
            stretch_out[p, 1] = 0.0
            continue
        cap = -mu * kn * h_new / kt if capped else 0.0
        stretch_out[p, 0], stretch_out[p, 1] = _advanced(
            i, j, ai, aj, rij_old[p, 0], rij_old[p, 1], dist_old[p], h_old, h_new, rij_new[p, 0] / d_new,
            rij_new[p, 1] / d_new, stretch[p, 0], stretch[p, 1], delta, L, dt, capped, cap, True)


@njit(cache=True)
def _advanced(i, j, ai, aj, rx, ry, d_old, h_old, h_new, nnx, nny, sx, sy, delta, L, dt, capped, cap, slip):
    """One pair of :func:`advance_stretch`: the stretch ``(sx, sy)`` at the old geometry
    (``rx, ry, d_old``; gap ``h_old``) advanced to the new one (gap ``h_new``, normal
    ``nnx, nny``); with ``capped`` its magnitude is at most ``cap`` (the Coulomb bound
    ``-mu k_n h_new / k_t``, computed once per pair by the caller). ``slip`` False: the slip
    integral is left out (a step of ``dt = 0``, the rotation alone: ``xi + u_t dt`` is ``xi``
    for any finite ``u_t``, up to the sign of a zero)."""
    if h_new >= 0.0 or h_old >= 0.0:
        return 0.0, 0.0
    nox = rx / d_old
    noy = ry / d_old
    xx = sx
    xy = sy
    if slip:
        _, ut = _slip_velocity(i, j, rx, ry, nox, noy, ai, aj, delta, L)
        xx = sx - ut * noy * dt
        xy = sy + ut * nox * dt
    return _put_along(xx, xy, nox, noy, nnx, nny, capped, cap)


@njit(cache=True)
def _put_along(xx, xy, nox, noy, nnx, nny, capped, cap):
    """The stretch ``(xx, xy)`` of a pair whose normal turned from n_old to n_new, put along
    t_new with its magnitude (at most ``cap`` when ``capped``) and the sign of its component
    along t_old: ``t_new . (R xi) = (R t_old) . (R xi) = t_old . xi``; no t_old component: 0."""
    tang = -noy * xx + nox * xy
    mag = math.sqrt(xx * xx + xy * xy)
    if tang == 0.0:
        mag = 0.0
    if capped:
        mag = min(mag, cap)
    sgn = 1.0 if tang > 0.0 else -1.0
    return -sgn * mag * nny, sgn * mag * nnx


@njit(cache=True)
def heun_stretch(pi, pj, rij, dist, rij_p, dist_p, rij_n, dist_n, radius, xi0, xi_p, delta, delta_p,
                 L, L_p, dt, kn, kt, mu):
    """The predictor-corrector (Heun) stretch at the new geometry, for the pairs of a step
    from the start geometry (rij, dist; stretch xi0, velocities delta) through the predicted
    one (rij_p, dist_p; the predictor's stretch xi_p, velocities delta_p) to the new one
    (rij_n, dist_n). In 2D the stretch is a scalar along t, ``xi = s t``, with ``ds/dt =
    u_t(geometry, Delta)``; the corrector is the mean of the start value rotated to the new
    geometry and the Euler step from the predicted state, ``s_new = (s_0 + s_p + u_t(p,
    Delta_p) dt) / 2 = s_0 + dt (u_t,0 + u_t,p) / 2`` (u_t at the start geometry with the mean
    velocities is only first order). A contact that forms during the step starts at
    ``u_t,p dt / 2``; a pair in contact at the start and the end but not at the predicted
    geometry takes the mean-velocity update; with a finite mu the Coulomb cap is applied at
    the new geometry. L and L_p: the velocity gradient at the start and at the predicted
    state. Returns the new stretch (P, 2)."""
    # One pass over the pairs (the four passes of advance_stretch it stands for, pair by pair:
    # the start stretch rotated, the Euler step from the prediction, the mean-velocity update
    # of a pair open at the prediction only, the Coulomb cap at the new geometry)
    P = pi.shape[0]
    coulomb = math.isfinite(mu)
    capped = coulomb and kt > 0.0
    new = np.empty((P, 2))
    dm = np.empty(6)  # the mean velocities of one pair (the mean-velocity branch)
    for p in range(P):
        i = pi[p]
        j = pj[p]
        ai = radius[i]
        aj = radius[j]
        dn = dist_n[p]
        h_n = dn - ai - aj
        if h_n >= 0.0:
            new[p, 0] = 0.0
            new[p, 1] = 0.0
            continue
        nnx = rij_n[p, 0] / dn
        nny = rij_n[p, 1] / dn
        cap = -mu * kn * h_n / kt if capped else 0.0  # every Coulomb bound of the pair is at h_n
        lo = ai + aj
        if dist[p] - lo < 0.0 and dist_p[p] - lo >= 0.0 and dist_n[p] - lo < 0.0:
            for c in range(3):
                dm[c] = 0.5 * (delta[3 * i + c] + delta_p[3 * i + c])
                dm[3 + c] = 0.5 * (delta[3 * j + c] + delta_p[3 * j + c])
            sx, sy = _advanced(0, 1, ai, aj, rij[p, 0], rij[p, 1], dist[p], dist[p] - ai - aj, h_n, nnx, nny,
                               xi0[p, 0], xi0[p, 1], dm, L, dt, capped, cap, True)
        else:
            r0x, r0y = _advanced(i, j, ai, aj, rij[p, 0], rij[p, 1], dist[p], dist[p] - ai - aj, h_n, nnx, nny,
                                 xi0[p, 0], xi0[p, 1], delta, L, 0.0, False, 0.0, False)
            ex, ey = _advanced(i, j, ai, aj, rij_p[p, 0], rij_p[p, 1], dist_p[p], dist_p[p] - ai - aj, h_n, nnx,
                               nny, xi_p[p, 0], xi_p[p, 1], delta_p, L_p, dt, capped, cap, True)
            sx = 0.5 * (r0x + ex)
            sy = 0.5 * (r0y + ey)
        if coulomb:
            # the cap at the new geometry (advance_stretch from and to it, without slip)
            sx, sy = _put_along(sx, sy, nnx, nny, nnx, nny, capped, cap)
        new[p, 0] = sx
        new[p, 1] = sy
    return new


@njit(cache=True)
def contact_energy(pi, pj, dist, radius, stretch, kn, kt, scaled=False):
    """Elastic energy ``sum_{h<0} (k_n h^2 / 2 + k_t |xi|^2 / 2)`` of the contact springs
    (with ``scaled`` the pair constants of :func:`pair_stiffness`)."""
    e = 0.0
    for p in range(pi.shape[0]):
        ai = radius[pi[p]]
        aj = radius[pj[p]]
        h = dist[p] - ai - aj
        if h < 0.0:
            knp, ktp = pair_stiffness(kn, kt, ai, aj, scaled)
            e += 0.5 * knp * h * h + 0.5 * ktp * (stretch[p, 0] ** 2 + stretch[p, 1] ** 2)
    return e


@njit(cache=True)
def contact_stats(pi, pj, dist, radius, stretch):
    """Return ``(max_overlap_over_a, max_stretch_over_a, n_contacts)`` over pairs with h < 0.

    Overlap and stretch of a pair are measured relative to the smaller radius of the pair,
    ``-h / min(a_i, a_j)`` and ``|xi| / min(a_i, a_j)`` (the 2%-of-a criterion of MODEL.md
    section 4 is then the strict one for polydisperse suspensions). Returns (0.0, 0.0, 0)
    when no pair is in contact.
    """
    max_h = 0.0
    max_xi = 0.0
    n = 0
    for p in range(pi.shape[0]):
        ai = radius[pi[p]]
        aj = radius[pj[p]]
        h = dist[p] - ai - aj
        if h < 0.0:
            amin = min(ai, aj)
            n += 1
            max_h = max(max_h, -h / amin)
            max_xi = max(max_xi, math.sqrt(stretch[p, 0] ** 2 + stretch[p, 1] ** 2) / amin)
    return max_h, max_xi, n


@njit(cache=True)
def contact_slips(pi, pj, rij, dist, radius, delta, L):
    """Per pair the lab-frame normal and tangential slip velocities ``(u_n, u_t)`` of the
    contact (zero for pairs not in contact) and the contact mask, for the velocities
    ``delta``."""
    P = pi.shape[0]
    un = np.zeros(P)
    ut = np.zeros(P)
    on = np.zeros(P, dtype=np.bool_)
    for p in range(P):
        i = pi[p]
        j = pj[p]
        ai = radius[i]
        aj = radius[j]
        d = dist[p]
        if d - ai - aj >= 0.0:
            continue
        rx = rij[p, 0]
        ry = rij[p, 1]
        un[p], ut[p] = _slip_velocity(i, j, rx, ry, rx / d, ry / d, ai, aj, delta, L)
        on[p] = True
    return un, ut, on


@njit(cache=True)
def dissipation(pi, pj, rij, dist, radius, gamma_n, gamma_t, L, delta):
    """Power dissipated by the contact dashpots for the velocities ``delta`` (>= 0).

    ``sum_{h<0} (gamma_n u_n^2 + gamma_t u_t^2)`` with the lab-frame relative velocities
    ``u_n = n . (U_j - U_i)`` and ``u_t = t . U^(t)``; it equals minus the power of the
    dashpot forces and torques ``sum_k (F_k . U_k + T_k Omega_k)``.
    """
    un, ut, _ = contact_slips(pi, pj, rij, dist, radius, delta, L)
    w = 0.0
    for p in range(un.shape[0]):
        w += gamma_n * un[p] * un[p] + gamma_t * ut[p] * ut[p]
    return w


@njit(cache=True)
def contact_pair_forces(pi, pj, rij, dist, radius, stretch, kn, kt, gamma_n, gamma_t, L, delta, scaled=False):
    """Per-pair contact force and torques (springs + dashpots) for the velocities ``delta``.

    Returns ``(fij, tij)``: ``fij`` (P, 2) the force on i exerted by j,
    ``F_ij = k_n h n + gamma_n u_n n + k_t xi + gamma_t u_t t``, and ``tij`` (P, 2) the
    torques ``(T_i, T_j) = (a_i, a_j) n x F_t`` with ``F_t = k_t xi + gamma_t u_t t``.
    Zero for pairs not in contact. Used for the stress virial ``-sum r_ij F_ij``. ``scaled``:
    the pair constants of :func:`pair_stiffness`.
    """
    P = pi.shape[0]
    fij = np.zeros((P, 2))
    tij = np.zeros((P, 2))
    for p in range(P):
        i = pi[p]
        j = pj[p]
        ai = radius[i]
        aj = radius[j]
        d = dist[p]
        h = d - ai - aj
        if h >= 0.0:
            continue
        rx = rij[p, 0]
        ry = rij[p, 1]
        nx = rx / d
        ny = ry / d
        un, ut = _slip_velocity(i, j, rx, ry, nx, ny, ai, aj, delta, L)
        knp, ktp = pair_stiffness(kn, kt, ai, aj, scaled)
        fn = knp * h + gamma_n * un
        ftx = ktp * stretch[p, 0] - gamma_t * ut * ny
        fty = ktp * stretch[p, 1] + gamma_t * ut * nx
        fij[p, 0] = fn * nx + ftx
        fij[p, 1] = fn * ny + fty
        tq = nx * fty - ny * ftx
        tij[p, 0] = ai * tq
        tij[p, 1] = aj * tq
    return fij, tij


@njit(cache=True)
def align_stretch(keys, hist, pi, pj, n, out):
    """Gather the stored stretch of each current pair: ``out[p] = hist[k]`` where
    ``keys[k] == pi[p] * n + pj[p]`` (keys sorted ascending), else 0. Binary search per pair."""
    m = keys.shape[0]
    for p in range(pi.shape[0]):
        q = pi[p] * n + pj[p]
        lo = 0
        hi = m
        while lo < hi:
            mid = (lo + hi) // 2
            if keys[mid] < q:
                lo = mid + 1
            else:
                hi = mid
        if lo < m and keys[lo] == q:
            out[p, 0] = hist[lo, 0]
            out[p, 1] = hist[lo, 1]
        else:
            out[p, 0] = 0.0
            out[p, 1] = 0.0


@njit(cache=True)
def max_slip_speed(pi, pj, rij, dist, radius, delta, L):
    """Largest |u_t| (tangential slip speed of the contact points) over pairs in contact."""
    _, ut, _ = contact_slips(pi, pj, rij, dist, radius, delta, L)
    m = 0.0
    for p in range(ut.shape[0]):
        if abs(ut[p]) > m:
            m = abs(ut[p])
    return m


# --- the study's contact dashpot (LF_DEM's ContactDashpot) ---------------------------------


@njit(cache=True)
def _jo_strain(nx, ny, rx, ry, ai, aj, k_x, k_y, be_i, be_j, L):
    """Affine force on i and torques of the study's contact dashpot (LF_DEM
    ContactDashpot.cpp:342-441): the dashpot's force for the imposed velocities at the actual
    separation r, with the torques split by the radii::

        F_i^E = k_x (n . L r) n + k_y (t . L r) t - (be_i + be_j) Omega_inf t
        T_i^E = a_i n x F_i^E = a_i t . F_i^E,   T_j^E = a_j t . F_i^E

    Returns (Fx_i, Fy_i, T_i, T_j); the force on j is -F_i^E."""
    omega_inf = 0.5 * (L[1, 0] - L[0, 1])
    lrx = L[0, 0] * rx + L[0, 1] * ry
    lry = L[1, 0] * rx + L[1, 1] * ry
    fn = k_x * (nx * lrx + ny * lry)
    ft = k_y * (-ny * lrx + nx * lry) - (be_i + be_j) * omega_inf
    return fn * nx - ft * ny, fn * ny + ft * nx, ai * ft, aj * ft


@njit(cache=True)
def _jo_pair(p, pi, pj, rij, dist, radius, cn, ct):
    """``(i, j, a_i, a_j, coefficients, n_x, n_y)`` of a pair p in contact, for the study's dashpot."""
    i = pi[p]
    j = pj[p]
    ai = radius[i]
    aj = radius[j]
    d = dist[p]
    return i, j, ai, aj, coefficients(ai, aj, cn, ct), rij[p, 0] / d, rij[p, 1] / d


@njit(cache=True)
def jo_dashpot_blocks(pi, pj, rij, dist, radius, cn, ct, L, blocks, F, T):
    r"""Add the study's contact dashpot of overlapping pairs (h < 0): pair blocks and their
    affine right-hand side (docs/contact_models.md; LF_DEM ContactDashpot.cpp:65-441).

    The velocity part is the leading-term two-sphere block of the lubrication kernel
    (``_kernels.lubrication``: Jeffrey & Onishi's X^A, Y^A, Y^B, Y^C) with the squeeze factor
    1/(xi + delta) replaced by ``cn`` and the log factor by ``ct``::

        X^A_11 = a_i g1(lambda) c_n,  Y^A_11 = a_i g2A(lambda) c_t,  Y^B_11 = (2/3) a_i^2 g2B(lambda) c_t, ...

    and the affine part is :func:`_jo_strain` (at the actual separation, torques a_i n x F and
    a_j n x F), which for unequal radii is *not* ``-R . V_inf`` (the block keeps the Y^B couplings).

    Arguments: pi, pj, rij, dist, radius as in :func:`contact_springs`; cn, ct the normal and
    tangential factors (``4 k_n t_n`` or ``1/delta``; ``ln(1/delta)``, ``6 k_t t_t`` or 0);
    L (2, 2); blocks (P, 6, 6), F (N, 2), T (N,) accumulated in place.
    """
    e = np.empty(0, dtype=np.int64)
    _jo_dashpot(pi, pj, rij, dist, radius, cn, ct, L, blocks, F, T, False, e, e, e, blocks[:0, :3, :3],
                blocks[:0, :3, :3])


@njit(cache=True)
def jo_dashpot_assembled(pi, pj, rij, dist, radius, cn, ct, L, pinv, pslot, pflip, Adiag, Ax, F, T):
    """:func:`jo_dashpot_blocks` adding each pair block straight into the permuted block matrix
    (``_kernels.lubrication.lubrication_assembled`` explains the arguments)."""
    _jo_dashpot(pi, pj, rij, dist, radius, cn, ct, L, np.empty((0, 6, 6)), F, T, True, pinv, pslot, pflip, Adiag, Ax)


@njit(cache=True)
def _jo_dashpot(pi, pj, rij, dist, radius, cn, ct, L, blocks, F, T, assembled, pinv, pslot, pflip, Adiag, Ax):
    for p in range(pi.shape[0]):
        if dist[p] - radius[pi[p]] - radius[pj[p]] >= 0.0:
            continue
        i, j, ai, aj, co, nx, ny = _jo_pair(p, pi, pj, rij, dist, radius, cn, ct)
        if assembled:
            _block_into(co[0], co[1], co[2], co[3], co[4], co[5], co[6], nx, ny, Adiag, Ax, pinv[i], pinv[j],
                        pslot[p], pflip[p])
        else:
            _block(co[0], co[1], co[2], co[3], co[4], co[5], co[6], nx, ny, blocks[p])
        fx, fy, ti, tj = _jo_strain(nx, ny, rij[p, 0], rij[p, 1], ai, aj, co[0], co[1], co[2], co[3], L)
        F[i, 0] += fx
        F[i, 1] += fy
        F[j, 0] -= fx
        F[j, 1] -= fy
        T[i] += ti
        T[j] += tj


@njit(cache=True)
def jo_dashpot_pair_forces(pi, pj, rij, dist, radius, cn, ct, L, delta):
    """Per-pair force on i and torques (T_i, T_j) of the study's contact dashpot for the solved
    disturbance ``delta`` (3N,): ``-R_D . (Delta_i, Delta_j) + (F^E, T^E)``
    (:func:`jo_dashpot_blocks`); zero for pairs not in contact. Returns (fij, tij), (P, 2) each."""
    P = pi.shape[0]
    fij = np.zeros((P, 2))
    tij = np.zeros((P, 2))
    blk = np.empty((6, 6))
    v = np.empty(6)
    for p in range(P):
        if dist[p] - radius[pi[p]] - radius[pj[p]] >= 0.0:
            continue
        i, j, ai, aj, co, nx, ny = _jo_pair(p, pi, pj, rij, dist, radius, cn, ct)
        blk[:, :] = 0.0
        _block(co[0], co[1], co[2], co[3], co[4], co[5], co[6], nx, ny, blk)
        for c in range(3):
            v[c] = delta[3 * i + c]
            v[3 + c] = delta[3 * j + c]
        fx, fy, ti, tj = _jo_strain(nx, ny, rij[p, 0], rij[p, 1], ai, aj, co[0], co[1], co[2], co[3], L)
        for c in range(6):
            fx -= blk[0, c] * v[c]
            fy -= blk[1, c] * v[c]
            ti -= blk[2, c] * v[c]
            tj -= blk[5, c] * v[c]
        fij[p, 0] = fx
        fij[p, 1] = fy
        tij[p, 0] = ti
        tij[p, 1] = tj
    return fij, tij


# --- implicit tangential springs (FrictionalContactSpec.tangential_springs = "implicit") -----
#
# The explicit step gives a sticking contact the spring force k_t xi of the stretch at the
# solve; its relaxation rate ~0.63 k_t is 20-60 times faster than the step resolves
# (benchmarks/work_precision/resolved_friction.md). Backward Euler for the spring over a step dt,
# k_t (xi + dt u_t t), is the explicit force plus a dashpot c = k_t dt on the slip u_t = b_t . V
# + t . L r - (a_i + a_j) Omega_inf (module docstring): the pair block c b_t b_t^T and the
# right-hand side -c b_t (t . L r - (a_i + a_j) Omega_inf). A sliding contact instead gets the
# Coulomb force mu k_n |h| sign(s) t (s = xi . t), i.e. the spring force plus the correction
# g = mu k_n |h| sign(s) - k_t s along t. Which contacts slide is lagged by one solve: after each
# solve of the step (the predictor's included) a sticking contact slides if its implicit stretch
# xi + dt u_t t would exceed the Coulomb bound (backward Euler's trial), a sliding one sticks
# again when its slip reverses (sign(s) u_t <= 0); new contacts stick
# (benchmarks/work_precision/implicit_tangential.md, "implicit_lagged"). The generalized force
# of a term g along t on the pair is -g b_t: g t on i, -g t on j, torques a_i g, a_j g.

#: a contact whose stretch is at least this fraction of the Coulomb bound starts sliding when
#: the implicit springs are switched on with no lagged set (a new run, an explicit checkpoint)
STICK_FRACTION = 0.99


@njit(cache=True)
def _implicit_pair(p, pi, pj, rij, dist, radius, stretch, sliding, kn, kt, mu, dt, scaled, L):
    """``(i, j, ai, aj, nx, ny, c, g)`` of a pair in contact: ``c`` the dashpot ``k_t dt`` of a
    sticking contact (0 for a sliding one), ``g`` the right-hand side's force on i along t
    (sticking: ``c (t . L r - (a_i + a_j) Omega_inf)``; sliding: the Coulomb correction)."""
    i = pi[p]
    j = pj[p]
    ai = radius[i]
    aj = radius[j]
    d = dist[p]
    h = d - ai - aj
    nx = rij[p, 0] / d
    ny = rij[p, 1] / d
    tx = -ny
    ty = nx
    knp, ktp = pair_stiffness(kn, kt, ai, aj, scaled)
    if sliding[p] != 0:
        s = stretch[p, 0] * tx + stretch[p, 1] * ty
        sg = 1.0 if s > 0.0 else (-1.0 if s < 0.0 else 0.0)
        return i, j, ai, aj, nx, ny, 0.0, mu * knp * (-h) * sg - ktp * s
    c = ktp * dt
    omega_inf = 0.5 * (L[1, 0] - L[0, 1])
    lrx = L[0, 0] * rij[p, 0] + L[0, 1] * rij[p, 1]
    lry = L[1, 0] * rij[p, 0] + L[1, 1] * rij[p, 1]
    u_aff = tx * lrx + ty * lry - (ai + aj) * omega_inf
    return i, j, ai, aj, nx, ny, c, c * u_aff


@njit(cache=True)
def _implicit_tangential(pi, pj, rij, dist, radius, stretch, sliding, kn, kt, mu, dt, scaled, L, blocks, F, T,
                         assembled, pinv, pslot, pflip, Adiag, Ax):
    for p in range(pi.shape[0]):
        if dist[p] - radius[pi[p]] - radius[pj[p]] >= 0.0:
            continue
        i, j, ai, aj, nx, ny, c, g = _implicit_pair(p, pi, pj, rij, dist, radius, stretch, sliding, kn, kt, mu, dt,
                                                    scaled, L)
        if c != 0.0:  # the block c b_t b_t^T: a tangential dashpot (lubrication._block's Y^A, Y^B, Y^C terms)
            if assembled:
                _block_into(0.0, c, c * ai, c * aj, c * ai * ai, c * aj * aj, c * ai * aj, nx, ny, Adiag, Ax, pinv[i],
                            pinv[j], pslot[p], pflip[p])
            else:
                _block(0.0, c, c * ai, c * aj, c * ai * ai, c * aj * aj, c * ai * aj, nx, ny, blocks[p])
        F[i, 0] -= g * ny
        F[i, 1] += g * nx
        F[j, 0] += g * ny
        F[j, 1] -= g * nx
        T[i] += ai * g
        T[j] += aj * g


@njit(cache=True)
def implicit_tangential_blocks(pi, pj, rij, dist, radius, stretch, sliding, kn, kt, mu, dt, scaled, L, blocks, F, T):
    """Add the implicit tangential springs of the pairs in contact (h < 0; the block comment
    above): the sticking contacts' dashpot ``c = k_t dt`` (``k_t abar dt`` when ``scaled``) as
    the pair block ``c b_t b_t^T`` with its affine right-hand side, the sliding contacts'
    Coulomb correction ``(mu k_n |h| sign(s) - k_t s) t`` on i (its opposite on j, torques
    ``a_i g``, ``a_j g``).

    Arguments: pi, pj, rij, dist, radius, stretch as in :func:`contact_springs`; sliding (P,)
    int8 (1: the contact slides in this solve); kn, kt, mu the contact law; dt the dashpot's
    step; L (2, 2); blocks (P, 6, 6), F (N, 2), T (N,) accumulated in place."""
    e = np.empty(0, dtype=np.int64)
    _implicit_tangential(pi, pj, rij, dist, radius, stretch, sliding, kn, kt, mu, dt, scaled, L, blocks, F, T, False,
                         e, e, e, blocks[:0, :3, :3], blocks[:0, :3, :3])


@njit(cache=True)
def implicit_tangential_assembled(pi, pj, rij, dist, radius, stretch, sliding, kn, kt, mu, dt, scaled, L, pinv, pslot,
                                  pflip, Adiag, Ax, F, T):
    """:func:`implicit_tangential_blocks` adding each pair block straight into the permuted
    block matrix (``_kernels.lubrication.lubrication_assembled`` explains the arguments)."""
    _implicit_tangential(pi, pj, rij, dist, radius, stretch, sliding, kn, kt, mu, dt, scaled, L,
                         np.empty((0, 6, 6)), F, T, True, pinv, pslot, pflip, Adiag, Ax)


@njit(cache=True)
def implicit_tangential_pair_forces(pi, pj, rij, dist, radius, stretch, sliding, kn, kt, mu, dt, scaled, L, delta):
    """Per pair the force on i along t of the implicit tangential terms for the solved
    ``delta`` (3N,) and the torques (T_i, T_j): ``c u_t t`` (sticking; u_t the lab-frame slip,
    :func:`_slip_velocity`) or ``g t`` (sliding); zero out of contact. Returns (fij, tij), (P, 2)
    each."""
    P = pi.shape[0]
    fij = np.zeros((P, 2))
    tij = np.zeros((P, 2))
    for p in range(P):
        if dist[p] - radius[pi[p]] - radius[pj[p]] >= 0.0:
            continue
        i, j, ai, aj, nx, ny, c, g = _implicit_pair(p, pi, pj, rij, dist, radius, stretch, sliding, kn, kt, mu, dt,
                                                    scaled, L)
        if c != 0.0:
            _, ut = _slip_velocity(i, j, rij[p, 0], rij[p, 1], nx, ny, ai, aj, delta, L)
            g = c * ut
        fij[p, 0] = -g * ny
        fij[p, 1] = g * nx
        tij[p, 0] = ai * g
        tij[p, 1] = aj * g
    return fij, tij


@njit(cache=True)
def update_sliding(pi, pj, rij, dist, radius, stretch, sliding, delta, L, dt, kn, kt, mu):
    """The lagged Coulomb set after a solve (in place; nothing when ``dt <= 0``): a pair in
    contact that sticks slides from the next solve on if ``k_t |xi + dt u_t t| > mu k_n |h|``
    (the backward-Euler trial stretch of this solve's slip ``u_t``); one that slides goes on
    sliding while ``sign(xi . t) u_t > 0`` (the slip goes the way the bound's force resists);
    a pair out of contact sticks. With an infinite ``mu`` nothing slides."""
    if not dt > 0.0:
        return
    for p in range(pi.shape[0]):
        i = pi[p]
        j = pj[p]
        ai = radius[i]
        aj = radius[j]
        d = dist[p]
        h = d - ai - aj
        if h >= 0.0 or not math.isfinite(mu):
            sliding[p] = 0
            continue
        nx = rij[p, 0] / d
        ny = rij[p, 1] / d
        _, ut = _slip_velocity(i, j, rij[p, 0], rij[p, 1], nx, ny, ai, aj, delta, L)
        if sliding[p] != 0:
            s = -stretch[p, 0] * ny + stretch[p, 1] * nx
            sliding[p] = 1 if (s > 0.0 and ut > 0.0) or (s < 0.0 and ut < 0.0) else 0
        else:
            ex = stretch[p, 0] - dt * ut * ny
            ey = stretch[p, 1] + dt * ut * nx
            sliding[p] = 1 if kt * math.sqrt(ex * ex + ey * ey) > mu * kn * (-h) else 0
