"""Plain-NumPy reference for :mod:`activesusp._kernels.contact` (MODEL.md section 4).

Written directly from the vector formulas, with 2x2 projectors and explicit 2D cross
products, independently of the kernels' scalar algebra:

    F_ij = k_n h n + gamma_n n n . (U_j - U_i) + k_t xi + gamma_t U^(t)
    U^(t) = (I - n n) [U_j - U_i - (a_i Omega_i + a_j Omega_j) x n]
    T_i = a_i n x F_t,  T_j = a_j n x F_t,  F_t = k_t xi + gamma_t U^(t)

with ``U_j - U_i = Delta_j - Delta_i + L r`` and ``Omega_k = Delta_kw + Omega_inf``.
The dashpot pair block is obtained as the Jacobian of this (affine) force law, column by
column, and its right-hand side as the force at ``Delta = 0``. Unlike the kernels these
functions return new arrays.
"""

from __future__ import annotations

import numpy as np


def _cross_z_vec(omega, v):
    """``omega e_z x v`` for (P,) omega and (P, 2) v."""
    return omega[:, None] * np.stack([-v[:, 1], v[:, 0]], axis=1)


def _cross_vec_vec(u, v):
    """z component of ``u x v`` for (P, 2) arrays."""
    return u[:, 0] * v[:, 1] - u[:, 1] * v[:, 0]


def _geometry(pi, pj, rij, dist, radius):
    ai = radius[pi]
    aj = radius[pj]
    n = rij / dist[:, None]
    h = dist - ai - aj
    return ai, aj, n, h


def relative_velocities(pi, pj, rij, dist, radius, L, delta):
    """Lab-frame ``U_j - U_i`` (P, 2) and the contact slip ``U^(t)`` (P, 2)."""
    ai, aj, n, _ = _geometry(pi, pj, rij, dist, radius)
    D = np.asarray(delta).reshape(-1, 3)
    omega_inf = 0.5 * (L[1, 0] - L[0, 1])
    du = D[pj, :2] - D[pi, :2] + rij @ L.T
    om_i = D[pi, 2] + omega_inf
    om_j = D[pj, 2] + omega_inf
    proj = np.eye(2)[None] - n[:, :, None] * n[:, None, :]
    ut = np.einsum("pab,pb->pa", proj, du - _cross_z_vec(ai * om_i + aj * om_j, n))
    return du, ut


def dashpot_pair_law(pi, pj, rij, dist, radius, gamma_n, gamma_t, L, delta):
    """Dashpot ``(F_i, T_i, F_j, T_j)`` per pair, (P, 6); zero where h >= 0."""
    ai, aj, n, h = _geometry(pi, pj, rij, dist, radius)
    du, ut = relative_velocities(pi, pj, rij, dist, radius, L, delta)
    fn = gamma_n * n * np.sum(n * du, axis=1)[:, None]
    ft = gamma_t * ut
    f = fn + ft
    tq = _cross_vec_vec(n, ft)
    out = np.concatenate([f, (ai * tq)[:, None], -f, (aj * tq)[:, None]], axis=1)
    out[h >= 0] = 0.0
    return out


def _scatter(pi, pj, law, N):
    """Accumulate per-pair (F_i, T_i, F_j, T_j) (P, 6) into F (N, 2), T (N,)."""
    F = np.zeros((N, 2))
    T = np.zeros(N)
    np.add.at(F, pi, law[:, 0:2])
    np.add.at(T, pi, law[:, 2])
    np.add.at(F, pj, law[:, 3:5])
    np.add.at(T, pj, law[:, 5])
    return F, T


def _abar(pi, pj, radius, scaled):
    """The spring scale of each pair: (a_i + a_j)/2 with ``scaled`` (LF_DEM), else 1."""
    return 0.5 * (radius[pi] + radius[pj]) if scaled else np.ones(pi.shape[0])


def contact_springs(pi, pj, rij, dist, radius, stretch, kn, kt, scaled=False):
    """Return ``(F (N,2), T (N,), fn (P,) = k_n h, ft (P,2) = k_t xi)``, zero for h >= 0
    (``scaled``: k_n abar h and k_t abar xi)."""
    ai, aj, n, h = _geometry(pi, pj, rij, dist, radius)
    on = h < 0
    ab = _abar(pi, pj, radius, scaled)
    fn = np.where(on, kn * ab * h, 0.0)
    ft = np.where(on[:, None], kt * ab[:, None] * stretch, 0.0)
    f = fn[:, None] * n + ft
    tq = _cross_vec_vec(n, ft)
    law = np.concatenate([f, (ai * tq)[:, None], -f, (aj * tq)[:, None]], axis=1)
    F, T = _scatter(pi, pj, law, radius.shape[0])
    return F, T, fn, ft


def _jacobian_blocks(law, pi, pj, N):
    """``(blocks (P,6,6), F (N,2), T (N,))`` of an affine pair law ``law(sel, delta) -> (P', 6)``
    (``sel`` a slice of the pairs): the Jacobian ``-d law / d V`` column by column and the affine
    part ``law(Delta = 0)`` scattered to the particles."""
    P = pi.shape[0]
    zero = np.zeros(3 * N)
    rhs = law(slice(None), zero)
    blocks = np.zeros((P, 6, 6))
    for p in range(P):
        for col in range(6):
            delta = zero.copy()
            k = pi[p] if col < 3 else pj[p]
            delta[3 * k + col % 3] = 1.0
            blocks[p, :, col] = -(law(slice(p, p + 1), delta)[0] - rhs[p])
    F, T = _scatter(pi, pj, rhs, N)
    return blocks, F, T


def contact_dashpot_blocks(pi, pj, rij, dist, radius, gamma_n, gamma_t, L):
    """Return ``(blocks (P,6,6), F (N,2), T (N,))``: the Jacobian ``-d law / d V`` and
    the affine part ``law(Delta = 0)``."""
    return _jacobian_blocks(lambda q, d: dashpot_pair_law(pi[q], pj[q], rij[q], dist[q], radius, gamma_n, gamma_t, L, d),
                            pi, pj, radius.shape[0])


def advance_stretch(pi, pj, rij_old, dist_old, rij_new, dist_new, radius, stretch, delta, L,
                    dt, kn, kt, mu):
    """Return the new stretch (P, 2): integrate, rotate with n, project, Coulomb, cut."""
    _, _, n_old, h_old = _geometry(pi, pj, rij_old, dist_old, radius)
    _, _, n_new, h_new = _geometry(pi, pj, rij_new, dist_new, radius)
    _, ut = relative_velocities(pi, pj, rij_old, dist_old, radius, L, delta)
    xi = stretch + ut * dt
    mag = np.linalg.norm(xi, axis=1)
    angle = np.arctan2(n_new[:, 1], n_new[:, 0]) - np.arctan2(n_old[:, 1], n_old[:, 0])
    c, s = np.cos(angle), np.sin(angle)
    R = np.stack([np.stack([c, -s], axis=1), np.stack([s, c], axis=1)], axis=1)
    xi = np.einsum("pab,pb->pa", R, xi)
    proj = np.eye(2)[None] - n_new[:, :, None] * n_new[:, None, :]
    xi = np.einsum("pab,pb->pa", proj, xi)
    norm = np.linalg.norm(xi, axis=1)
    scale = np.divide(mag, norm, out=np.zeros_like(mag), where=norm > 0)
    xi = xi * scale[:, None]
    if np.isfinite(mu) and kt > 0:
        bound = mu * kn * np.abs(h_new) / kt
        mag = np.linalg.norm(xi, axis=1)
        slide = mag > bound
        xi[slide] *= (bound[slide] / mag[slide])[:, None]
    xi[(h_new >= 0) | (h_old >= 0)] = 0.0
    return xi


def heun_stretch(pi, pj, rij, dist, rij_p, dist_p, rij_n, dist_n, radius, xi0, xi_p, delta, delta_p,
                 L, L_p, dt, kn, kt, mu):
    """The Heun stretch: the mean of the start stretch rotated to the new geometry and the
    Euler step from the predicted state; the mean-velocity step for pairs in contact at the
    start and the end but not at the predicted geometry; the Coulomb cap at the end."""
    rot0 = advance_stretch(pi, pj, rij, dist, rij_n, dist_n, radius, xi0, delta, L, 0.0, kn, kt, np.inf)
    eul = advance_stretch(pi, pj, rij_p, dist_p, rij_n, dist_n, radius, xi_p, delta_p, L_p, dt, kn, kt, mu)
    new = 0.5 * (rot0 + eul)
    lo = radius[pi] + radius[pj]
    odd = (dist < lo) & (dist_p >= lo) & (dist_n < lo)
    mean = advance_stretch(pi, pj, rij, dist, rij_n, dist_n, radius, xi0, 0.5 * (delta + delta_p), L, dt, kn, kt, mu)
    new[odd] = mean[odd]
    if np.isfinite(mu):
        new = advance_stretch(pi, pj, rij_n, dist_n, rij_n, dist_n, radius, new, delta, L, 0.0, kn, kt, mu)
    return new


def contact_energy(pi, pj, dist, radius, stretch, kn, kt, scaled=False):
    """``sum_{h<0} k_n h^2 / 2 + k_t |xi|^2 / 2`` (``scaled``: k abar)."""
    h = dist - radius[pi] - radius[pj]
    on = h < 0
    ab = _abar(pi, pj, radius, scaled)[on]
    return float(np.sum(0.5 * kn * ab * h[on] ** 2) + np.sum(0.5 * kt * ab[:, None] * stretch[on] ** 2))


def contact_stats(pi, pj, dist, radius, stretch):
    """``(max -h / min(a_i, a_j), max |xi| / min(a_i, a_j), number of pairs with h < 0)``."""
    amin = np.minimum(radius[pi], radius[pj])
    h = dist - radius[pi] - radius[pj]
    on = h < 0
    if not on.any():
        return 0.0, 0.0, 0
    return (float(np.max(-h[on] / amin[on])),
            float(np.max(np.linalg.norm(stretch[on], axis=1) / amin[on])), int(on.sum()))


def dissipation(pi, pj, rij, dist, radius, gamma_n, gamma_t, L, delta):
    """``sum_{h<0} gamma_n (n . (U_j - U_i))^2 + gamma_t |U^(t)|^2``."""
    _, _, n, h = _geometry(pi, pj, rij, dist, radius)
    du, ut = relative_velocities(pi, pj, rij, dist, radius, L, delta)
    on = h < 0
    w = gamma_n * np.sum(n * du, axis=1) ** 2 + gamma_t * np.sum(ut * ut, axis=1)
    return float(np.sum(w[on]))


def contact_pair_forces(pi, pj, rij, dist, radius, stretch, kn, kt, gamma_n, gamma_t, L, delta, scaled=False):
    """Return ``(F_ij (P, 2), (T_i, T_j) (P, 2))``, springs + dashpots."""
    _, _, fn, ft = contact_springs(pi, pj, rij, dist, radius, stretch, kn, kt, scaled)
    ai, aj, n, h = _geometry(pi, pj, rij, dist, radius)
    dash = dashpot_pair_law(pi, pj, rij, dist, radius, gamma_n, gamma_t, L, delta)
    f = fn[:, None] * n + ft + dash[:, 0:2]
    tq = _cross_vec_vec(n, ft)
    tij = np.stack([ai * tq + dash[:, 2], aj * tq + dash[:, 5]], axis=1)
    return f, tij


def max_slip_speed(pi, pj, rij, dist, radius, delta, L):
    """max |U^(t)| over pairs in contact (0 without contacts)."""
    _, ut = relative_velocities(pi, pj, rij, dist, radius, L, delta)
    on = dist - radius[pi] - radius[pj] < 0.0
    return float(np.max(np.hypot(ut[on, 0], ut[on, 1]))) if np.any(on) else 0.0


def align_stretch(keys, hist, pi, pj, n):
    """The stored stretch of each pair by its key pi * n + pj (a dict lookup), else 0."""
    table = {int(k): hist[m] for m, k in enumerate(keys)}
    return np.array([table.get(int(a) * n + int(b), np.zeros(2)) for a, b in zip(pi, pj)]).reshape(-1, 2)


# --- the study's contact dashpot (LF_DEM ContactDashpot; tests/data/reference_lfdem/README.md) ---

def _g1(lam):
    return 2.0 * lam ** 2 / (1.0 + lam) ** 3


def _g2a(lam):
    return (4.0 / 15.0) * lam * (2.0 + lam + 2.0 * lam ** 2) / (1.0 + lam) ** 3


def _g2b(lam):
    return -(1.0 / 5.0) * lam * (4.0 + lam) / (1.0 + lam) ** 2


def jo_dashpot_law(pi, pj, rij, dist, radius, cn, ct, L, delta):
    """The study's contact dashpot ``(F_i, T_i, F_j, T_j)`` per pair (P, 6), zero where h >= 0,
    written from the reference's coefficients (lambda = a_j / a_i, s = a_i + a_j, pi eta0 = 1/6):

        X^A_11 = a_i g1 c_n,  Y^A_11 = a_i g2A c_t,
        Y^B_11 = (2/3) a_i^2 g2B(lambda) c_t,  Y^B_21 = (s^2/6) (4 lambda^2/(1+lambda)^2) g2B(1/lambda) c_t,
        C_11 = (4/3) a_i^3 Y^C_11(lambda) c_t,  C_22 = (4/3) a_j^3 Y^C_11(1/lambda) c_t,
        C_12 = (s^3/6) Y^C_12(lambda) c_t,  Y^C_11 = 2 lambda/(5 (1+lambda)), Y^C_12 = 4 lambda^2/(5 (1+lambda)^4)

    on the lab-frame velocities: the velocity part resists the disturbance ``u = Delta_j -
    Delta_i`` and the spins, ``F_i = X^A n n . u + Y^A (I - n n) u + (Y^B_11 w_i + Y^B_21 w_j) t``,
    ``T_i = -Y^B_11 t . u - C_11 w_i - C_12 w_j``, ``T_j = -Y^B_21 t . u - C_12 w_i - C_22 w_j``,
    plus the affine part at the actual separation ``F_i^E = X^A (n . L r) n + Y^A (I - n n) L r +
    (Y^B_11 + Y^B_21) Omega_inf t``, ``T_i^E = a_i n x F_i^E``, ``T_j^E = a_j n x F_i^E``."""
    ai, aj, n, h = _geometry(pi, pj, rij, dist, radius)
    lam = aj / ai
    s = ai + aj
    t = np.stack([-n[:, 1], n[:, 0]], axis=1)
    xa = ai * _g1(lam) * cn
    ya = ai * _g2a(lam) * ct
    yb11 = (2.0 / 3.0) * ai ** 2 * _g2b(lam) * ct
    yb21 = (s ** 2 / 6.0) * (4.0 * lam ** 2 / (1.0 + lam) ** 2) * _g2b(1.0 / lam) * ct
    c11 = (4.0 / 3.0) * ai ** 3 * (2.0 * lam / (5.0 * (1.0 + lam))) * ct
    c22 = (4.0 / 3.0) * aj ** 3 * (2.0 / lam / (5.0 * (1.0 + 1.0 / lam))) * ct
    c12 = (s ** 3 / 6.0) * (4.0 * lam ** 2 / (5.0 * (1.0 + lam) ** 4)) * ct
    D = np.asarray(delta).reshape(-1, 3)
    u = D[pj, :2] - D[pi, :2]
    wi, wj = D[pi, 2], D[pj, 2]
    nn = n[:, :, None] * n[:, None, :]
    proj = np.eye(2)[None] - nn
    lr = rij @ L.T
    omega_inf = 0.5 * (L[1, 0] - L[0, 1])

    def resist(v):
        return xa[:, None] * np.einsum("pab,pb->pa", nn, v) + ya[:, None] * np.einsum("pab,pb->pa", proj, v)

    f = resist(u) + (yb11 * wi + yb21 * wj)[:, None] * t
    ti = -yb11 * np.sum(t * u, axis=1) - c11 * wi - c12 * wj
    tj = -yb21 * np.sum(t * u, axis=1) - c12 * wi - c22 * wj
    fe = resist(lr) + ((yb11 + yb21) * omega_inf)[:, None] * t
    tei = ai * _cross_vec_vec(n, fe)
    tej = aj * _cross_vec_vec(n, fe)
    out = np.concatenate([f + fe, (ti + tei)[:, None], -(f + fe), (tj + tej)[:, None]], axis=1)
    out[h >= 0] = 0.0
    return out


def jo_dashpot_blocks(pi, pj, rij, dist, radius, cn, ct, L):
    """Return ``(blocks (P,6,6), F (N,2), T (N,))`` of :func:`jo_dashpot_law`: the Jacobian
    ``-d law / d V`` column by column and the affine part ``law(Delta = 0)``."""
    return _jacobian_blocks(lambda q, d: jo_dashpot_law(pi[q], pj[q], rij[q], dist[q], radius, cn, ct, L, d),
                            pi, pj, radius.shape[0])


# --- implicit tangential springs (activesusp._kernels.contact, FrictionalContactSpec.tangential_springs) ---


def implicit_tangential_law(pi, pj, rij, dist, radius, stretch, sliding, kn, kt, mu, dt, L, delta, scaled=False):
    """The implicit tangential terms ``(F_i, T_i, F_j, T_j)`` per pair (P, 6) for velocities
    ``delta``, from their definition: a sticking contact's backward-Euler spring force less the
    explicit one, ``k_t (xi + dt U^(t)) - k_t xi = k_t dt U^(t)``; a sliding contact's Coulomb
    force ``mu k_n |h| xi_t / |xi_t|`` (xi_t = the stretch along t, whose sign it takes) less
    the explicit ``k_t xi_t``; torques ``a n x F`` on both; zero out of contact."""
    ai, aj, n, h = _geometry(pi, pj, rij, dist, radius)
    _, ut = relative_velocities(pi, pj, rij, dist, radius, L, delta)
    ab = _abar(pi, pj, radius, scaled)
    t = np.stack([-n[:, 1], n[:, 0]], axis=1)
    xit = np.sum(stretch * t, axis=1)[:, None] * t
    slides = np.asarray(sliding) != 0
    coulomb = mu * kn * ab * (-h)
    with np.errstate(invalid="ignore", divide="ignore"):
        direction = np.where(np.linalg.norm(xit, axis=1)[:, None] > 0, xit / np.linalg.norm(xit, axis=1)[:, None], 0.0)
    f_slide = np.where(slides[:, None], coulomb[:, None] * direction - kt * ab[:, None] * xit, 0.0)
    f_stick = np.where(slides[:, None], 0.0, kt * ab[:, None] * dt * ut)
    f = f_slide + f_stick
    tq = _cross_vec_vec(n, f)
    out = np.concatenate([f, (ai * tq)[:, None], -f, (aj * tq)[:, None]], axis=1)
    out[h >= 0] = 0.0
    return out


def implicit_tangential_blocks(pi, pj, rij, dist, radius, stretch, sliding, kn, kt, mu, dt, L, scaled=False):
    """``(blocks (P,6,6), F (N,2), T (N,))`` of :func:`implicit_tangential_law`: its Jacobian and
    its value at Delta = 0."""
    return _jacobian_blocks(
        lambda q, d: implicit_tangential_law(pi[q], pj[q], rij[q], dist[q], radius, stretch[q], np.asarray(sliding)[q],
                                             kn, kt, mu, dt, L, d, scaled), pi, pj, radius.shape[0])


def update_sliding(pi, pj, rij, dist, radius, stretch, sliding, delta, L, dt, kn, kt, mu):
    """The next solve's sliding set (P,) bool: in contact, and either sticking now with the
    trial ``k_t |xi + dt U^(t)| > mu k_n |h|``, or sliding now with the slip along the stretch
    (``xi . U^(t) > 0``); unchanged when ``dt <= 0``."""
    sliding = np.asarray(sliding) != 0
    if not dt > 0.0:
        return sliding
    _, _, n, h = _geometry(pi, pj, rij, dist, radius)
    _, ut = relative_velocities(pi, pj, rij, dist, radius, L, delta)
    trial = kt * np.linalg.norm(stretch + dt * ut, axis=1) > mu * kn * (-h)
    along = np.sum(stretch * ut, axis=1) > 0.0
    return (h < 0) & np.where(sliding, along, trial)
