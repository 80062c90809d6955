"""Pairwise lubrication: leading singular terms of the two-sphere resistance (numba kernels).

Model (MODEL.md section 4). For a pair p = (i, j) with ``r = rij[p] = x_j - x_i``,
``d = dist[p]``, ``n = r / d``, ``t = e_z x n = (-n_y, n_x)``, radii ``a = a_i``,
``b = a_j``, ``s = a + b``, size ratio ``lambda = b / a`` and reduced gap
``xi = 2 d / s - 2`` (Jeffrey & Onishi's xi = s' - 2), only the leading singular term of
every two-sphere resistance function is kept (Jeffrey & Onishi, J. Fluid Mech. 139, 261
(1984), "JO"; Jeffrey, Phys. Fluids A 4, 16 (1992), "J92"; their errata collected by
Townsend, arXiv:1802.08226 (2018); as used by Ball & Melrose, Adv. Colloid Interface Sci.
59, 19 (1995) / Physica A 247, 444 (1997) and Mari, Seto, Morris & Denn, J. Rheol. 58,
1693 (2014), "LF_DEM"). Regularized (Wilson & Davis 2005 style) with ``delta > 0``::

    squeeze  (X^A, X^G, X^M):        1/xi        -> G_sq  = 1 / (max(xi, 0) + delta)
    shear, pump, spin (Y^A..Y^M):    ln(1/xi)    -> G_log = max(ln G_sq, 0)

so overlapping pairs (xi <= 0) get the contact value, continuously. (The clamp of G_log
at 0 only matters for ``xi_max + delta > 1``; it keeps the block positive semi-definite.)
A pair acts iff ``xi < xi_max``; the terms are not smoothed at the cutoff, so forces jump
from their value at ``xi_max`` to zero there (MODEL.md: "acts for gaps up to a cutoff").

Units (docs/internals.md): eta0 = 1/(6 pi), i.e. ``6 pi eta0 = 1`` and ``pi eta0 = 1/6``.
With JO's dimensional scalings -- A: ``3 pi eta0 (a_al + a_be)``, B, G:
``pi eta0 (a_al + a_be)^2``, C, H: ``pi eta0 (a_al + a_be)^3``, M:
``(5/6) pi eta0 (a_al + a_be)^3`` (so A_11 = 6 pi eta0 a X^A_11, B_11 = 4 pi eta0 a^2
Y^B_11, C_11 = 8 pi eta0 a^3 Y^C_11, M_11 = (20/3) pi eta0 a^3 X^M_11; LF_DEM's
LubricationCoefficients uses the same) -- and the leading terms (JO tables, J92 eqs. 19b,
27b, 35b, 48b, 64b, Townsend eqs. 16-44)::

    X^A_11 = 2 l^2/(1+l)^3 /xi            X^A_12 = -2/(1+l) X^A_11
    Y^A_11 = 4 l (2+l+2l^2)/(15 (1+l)^3) L    Y^A_12 = -2/(1+l) Y^A_11
    Y^B_11 = -l (4+l)/(5 (1+l)^2) L       Y^B_12 = -4/(1+l)^2 Y^B_11
    Y^C_11 = 2 l/(5 (1+l)) L              Y^C_12 = 4 l^2/(5 (1+l)^4) L
    X^G_11 = 3 l^2/(1+l)^3 /xi            X^G_12 = -4/(1+l)^2 X^G_11
    Y^G_11 = l (4 - l + 7 l^2)/(10 (1+l)^3) L   Y^G_12 = -4/(1+l)^2 Y^G_11
    Y^H_11 = l (2 - l)/(10 (1+l)^2) L     Y^H_12 = 8/(1+l)^3 l^2 (1+7l)/(20 (1+l)^2) L
    X^M_11 = 6 l^2/(5 (1+l)^3) /xi        X^M_12 = 8/(1+l)^3 6 l^3/(5 (1+l)^3) /xi
    Y^M_11 = 6 l (1 - l + 4 l^2)/(25 (1+l)^3) L
    Y^M_12 = 8/(1+l)^3 3 l^2 (7 - 10 l + 7 l^2)/(50 (1+l)^3) L

(l = lambda, L = ln(1/xi); X^C and Z^M have no singular term; 21 and 22 entries from
``X_{3-al,3-be}(l) = (+-) X_{al,be}(1/l)``, minus for B and G, which are odd in n.) Written
out dimensionally in a, b, s (this module's formulas; the oracle
``testing/reference_lubrication`` builds the 3D tensors from the lambda forms instead)::

    k_X  = 2 a^2 b^2 / s^3 G_sq                       (A_11 = -A_12 = A_22, along n n)
    k_Y  = (4/15) a b (2a^2 + ab + 2b^2) / s^3 G_log  (same, along t t)
    be_i = (2/15) a^2 b (4a + b) / s^2 G_log          (= -B_11 = B_12)
    be_j = (2/15) a b^2 (a + 4b) / s^2 G_log          (= B_22 = -B_21)
    c_ii = (8/15) a^3 b / s G_log,  c_jj = (8/15) a b^3 / s G_log,  c_ij = (2/15) a^2 b^2 / s G_log

In-plane restriction (exact: e_z is perpendicular to n, so only Y^C couples Omega_z and B
couples U to Omega_z through ``eps . n``). Over ``V = (Delta_i, Delta_j)`` =
(x, y, w of i, then of j) the symmetric pair block is::

    R_L = [[ K,        be_i t,  -K,       be_j t ],
           [ be_i t^T, c_ii,    -be_i t^T, c_ij  ],
           [-K,       -be_i t,   K,       -be_j t],
           [ be_j t^T, c_ij,    -be_j t^T, c_jj  ]],     K = k_X n n^T + k_Y t t^T

and ``(F_i, T_i, F_j, T_j)_H = -R_L . V + R'_L : E`` with E = sym(L) (3D: zero zz). The
strain couplings come from G and H (force ``F_k = G^(be al)_{ijk} E_ij``, torque
``T_k = H^(be al)_{ijk} E_ij``, JO/Kim & Karrila sign conventions)::

    F_i^E = (xg_i - xg_j)(n.E.n - tr E/3) n + 2 (yg_i - yg_j)(t.E.n) t,   F_j^E = -F_i^E
    T_i^E = 2 (yh_ii + yh_ji)(t.E.n),    T_j^E = 2 (yh_jj + yh_ij)(t.E.n)

with the dimensional G, H coefficients in the n-convention of sphere i (the 22 ones
change sign for G): ``xg_i = 2 a^3 b^2/s^3 G_sq``, ``xg_j = -2 a^2 b^3/s^3 G_sq``,
``yg_i = a^2 b (4a^2 - ab + 7b^2)/(15 s^3) G_log``,
``yg_j = -a b^2 (7a^2 - ab + 4b^2)/(15 s^3) G_log``,
``yh_ii = 2 a^3 b (2a - b)/(15 s^2) G_log``, ``yh_jj = 2 a b^3 (2b - a)/(15 s^2) G_log``,
``yh_ij = a^2 b^2 (a + 7b)/(15 s^2) G_log`` (stresslet of i from Omega_j),
``yh_ji = a^2 b^2 (7a + b)/(15 s^2) G_log``.

Identities of these leading terms (checked by the tests): with ``rho = s n`` (the
contact-lever, NOT r), R_L annihilates rigid translations and the rigid rotation
``(0, 1, rho t, 1)``; ``R'_L : E = -R_L . (0, 0, E rho, 0)``; hence pair forces are equal
and opposite, ``T_i + T_j + s n x F_j = 0`` (so ``T_i + T_j + r x F_j = (d - s) n x F_j``,
not zero off contact), and the hydrodynamic force depends on lab-frame motion only:
``-R_L . V + R'_L : E = -R_L . (Delta_i, Delta_iw + Om_inf, Delta_j + L rho, Delta_jw + Om_inf)``.

Stresslet (LF_DEM form, Kim & Karrila / Batchelor sign: the stress gets ``+ sum S / V``):
``S_al = R_SU . V + R_SE : E`` with ``R_SU = -(G, H)`` and ``R_SE = M``; per pair
``S = S_i + S_j``::

    S = (xg_i - xg_j)(n.u)(n n - I/3) + (yg_i - yg_j)(t.u)(n t + t n)
        - [(yh_ii + yh_ji) w_i + (yh_ij + yh_jj) w_j](n t + t n)
        + (3/2) x_m (n.E.n - tr E/3)(n n - I/3) + y_m (t.E.n)(n t + t n)

with ``u = Delta_j - Delta_i``, ``x_m = sum of the four X^M = (4/3) a^2 b^2/s G_sq`` and
``y_m = sum of the four Y^M = (2/15) a b (2a^2 + ab + 2b^2)/s G_log``. The 3D stresslet is
traceless with zero xz, yz, so only its in-plane 2x2 block is returned; the dropped
``S_zz = -(S_xx + S_yy)`` is implied (it affects only the in-plane isotropic part, not
sigma_xy or N1). For these leading terms ``S = s dev3(sym(n (x) F_ij))`` with F_ij the
pair force on i: the LF_DEM-form stress differs from the virial ``sym(r (x) F_ij)``
only by the lever s instead of d and by the 3D trace removal.

Dissipation per pair (power, >= 0): ``Phi = V.R_L.V - 2 V.(R'_L:E) + E:M:E`` =
``W.R_L.W`` with W the lab-frame vector above = ``-(F_H . V) + S : E``.

``L`` must be traceless (incompressible, as every MODEL.md flow): the tensor forms are
those of JO for a traceless E_inf; the ``tr E / 3`` terms above only keep the kernel equal
to the 3D tensors for any input, and the lab-frame identity needs ``tr L = 0``.

Shapes: ``pi, pj`` int64 (P,); ``rij`` (P, 2); ``dist`` (P,); ``radius`` (N,); ``L`` (2, 2)
velocity gradient (L[a, b] = d u_a / d x_b); ``dvec`` (3N,) interleaved Delta. Forces in
``6 pi eta0 a^2 |gd|``, torques and stresslets in ``6 pi eta0 a^3 |gd|``, power in
``6 pi eta0 a^3 |gd|^2``.
"""

from __future__ import annotations

from math import log

import numpy as np
from numba import njit


@njit(cache=True)
def _pair_terms(a, b, d, delta):
    """Reduced gap and the dimensional leading-term coefficients of one pair.

    Returns ``(xi, k_x, k_y, be_i, be_j, c_ii, c_jj, c_ij, xg, yg, th_i, th_j, xm, ym,
    sh_i, sh_j)`` with ``xg = xg_i - xg_j``, ``yg = yg_i - yg_j``, ``th_i = 2 (yh_ii +
    yh_ji)``, ``th_j = 2 (yh_jj + yh_ij)``, ``sh_i = yh_ii + yh_ji``, ``sh_j = yh_ij +
    yh_jj`` (module docstring; pi eta0 = 1/6).
    """
    s = a + b
    xi = 2.0 * d / s - 2.0
    g_sq = 1.0 / (max(xi, 0.0) + delta)
    g_log = max(log(g_sq), 0.0)
    return (xi,) + coefficients(a, b, g_sq, g_log)


@njit(cache=True)
def coefficients(a, b, g_sq, g_log):
    """The dimensional leading-term coefficients of a pair of radii a, b for the squeeze
    factor ``g_sq`` (the 1/xi terms) and the log factor ``g_log`` (the ln(1/xi) terms):
    ``(k_x, k_y, be_i, be_j, c_ii, c_jj, c_ij, xg, yg, th_i, th_j, xm, ym, sh_i, sh_j)`` as
    returned by :func:`_pair_terms` after xi. The contact dashpot of the study's contact model
    (``_kernels.contact.jo_dashpot_blocks``) uses the same forms with its own factors."""
    return scaled_coefficients(radius_factors(a, b), g_sq, g_log)


#: the number of radius factors of one pair (:func:`radius_factors`)
N_FACTORS = 17


@njit(cache=True)
def radius_factors(a, b):
    """The radius-dependent factors of every coefficient of :func:`coefficients` (the
    coefficient at ``g_sq = g_log = 1``): ``(k_x, k_y, be_i, be_j, c_ii, c_jj, c_ij, xg_i,
    xg_j, yg_i, yg_j, yh_ii, yh_jj, yh_ij, yh_ji, xm, ym)``, each the last factor of its
    coefficient's product, so :func:`scaled_coefficients` gives the coefficients bit for bit.
    Constant while the pair list holds (the radii are fixed): the compiled step computes them
    once per list build (:func:`pair_radius_factors`)."""
    s = a + b
    s2 = s * s
    s3 = s2 * s
    ab = a * b
    a2 = a * a
    b2 = b * b
    # A, B, C (JO sections 3-7): 6 pi eta0 a X^A_11, 4 pi eta0 a^2 Y^B_11, 8 pi eta0 a^3 Y^C_11, ...
    k_x = 2.0 * ab * ab / s3
    k_y = (4.0 / 15.0) * ab * (2.0 * a2 + ab + 2.0 * b2) / s3
    be_i = (2.0 / 15.0) * a * ab * (4.0 * a + b) / s2
    be_j = (2.0 / 15.0) * ab * b * (a + 4.0 * b) / s2
    c_ii = (8.0 / 15.0) * a2 * ab / s
    c_jj = (8.0 / 15.0) * ab * b2 / s
    c_ij = (2.0 / 15.0) * ab * ab / s
    # G (J92 eqs. 19b, 27b): pi eta0 (2a)^2 X^G_11 etc., n-convention of sphere i
    xg_i = 2.0 * a * ab * ab / s3
    xg_j = -2.0 * ab * ab * b / s3
    yg_i = a * ab * (4.0 * a2 - ab + 7.0 * b2) / (15.0 * s3)
    yg_j = -ab * b * (7.0 * a2 - ab + 4.0 * b2) / (15.0 * s3)
    # H (J92 eq. 35b): pi eta0 (2a)^3 Y^H_11, pi eta0 s^3 Y^H_12, ...
    yh_ii = 2.0 * a2 * ab * (2.0 * a - b) / (15.0 * s2)
    yh_jj = 2.0 * ab * b2 * (2.0 * b - a) / (15.0 * s2)
    yh_ij = ab * ab * (a + 7.0 * b) / (15.0 * s2)
    yh_ji = ab * ab * (7.0 * a + b) / (15.0 * s2)
    # M (J92 eqs. 48b, 64b): (20/3) pi eta0 a^3 X^M_11 + 2 (5/6) pi eta0 s^3 X^M_12 + ...
    xm = (4.0 / 3.0) * (a2 * a2 * b2 + 2.0 * a2 * ab * b2 + a2 * b2 * b2) / s3
    ym = ((4.0 / 15.0) * a2 * ab * (a2 - ab + 4.0 * b2)
          + (2.0 / 15.0) * ab * ab * (7.0 * a2 - 10.0 * ab + 7.0 * b2)
          + (4.0 / 15.0) * ab * b2 * (4.0 * a2 - ab + b2)) / s3
    return (k_x, k_y, be_i, be_j, c_ii, c_jj, c_ij, xg_i, xg_j, yg_i, yg_j, yh_ii, yh_jj, yh_ij, yh_ji, xm, ym)


@njit(cache=True)
def scaled_coefficients(r, g_sq, g_log):
    """:func:`coefficients` from the radius factors ``r`` (:func:`radius_factors`, a tuple or
    a row of :func:`pair_radius_factors`): the 1/xi terms (k_x, xg, xm) times ``g_sq``, the
    rest times ``g_log``."""
    xg_i = r[7] * g_sq
    xg_j = r[8] * g_sq
    yg_i = r[9] * g_log
    yg_j = r[10] * g_log
    yh_ii = r[11] * g_log
    yh_jj = r[12] * g_log
    yh_ij = r[13] * g_log
    yh_ji = r[14] * g_log
    return (r[0] * g_sq, r[1] * g_log, r[2] * g_log, r[3] * g_log, r[4] * g_log, r[5] * g_log, r[6] * g_log,
            xg_i - xg_j, yg_i - yg_j, 2.0 * (yh_ii + yh_ji), 2.0 * (yh_jj + yh_ij), r[15] * g_sq, r[16] * g_log,
            yh_ii + yh_ji, yh_ij + yh_jj)


@njit(cache=True)
def pair_radius_factors(pi, pj, radius):
    """:func:`radius_factors` of every listed pair: (P, N_FACTORS)."""
    out = np.empty((pi.shape[0], N_FACTORS))
    for p in range(pi.shape[0]):
        r = radius_factors(radius[pi[p]], radius[pj[p]])
        for q in range(N_FACTORS):
            out[p, q] = r[q]
    return out


@njit(cache=True)
def _strain_terms(nx, ny, L, xg, yg, th_i, th_j):
    """R'_L : E for one pair: (Fx_i, Fy_i, T_i, T_j) with F_j = -F_i; plus nEn', tEn."""
    exx = L[0, 0]
    eyy = L[1, 1]
    exy = 0.5 * (L[0, 1] + L[1, 0])
    enx = exx * nx + exy * ny
    eny = exy * nx + eyy * ny
    nen = nx * enx + ny * eny - (exx + eyy) / 3.0  # n.E.n - tr(E)/3 (3D deviator, E_zz = 0)
    ten = -ny * enx + nx * eny
    fn = xg * nen
    ft = 2.0 * yg * ten
    return fn * nx - ft * ny, fn * ny + ft * nx, th_i * ten, th_j * ten, nen, ten


@njit(cache=True)
def _block(k_x, k_y, be_i, be_j, c_ii, c_jj, c_ij, nx, ny, out):
    """Add the in-plane 6x6 pair block R_L (module docstring) into ``out`` (6, 6)."""
    tx = -ny
    ty = nx
    kxx = k_x * nx * nx + k_y * tx * tx
    kxy = k_x * nx * ny + k_y * tx * ty
    kyy = k_x * ny * ny + k_y * ty * ty
    ks = ((0, 0, kxx), (0, 1, kxy), (1, 0, kxy), (1, 1, kyy))
    for q in range(4):
        r, c, v = ks[q]
        out[r, c] += v
        out[3 + r, 3 + c] += v
        out[r, 3 + c] -= v
        out[3 + r, c] -= v
    tv = (tx, ty)
    for r in range(2):
        out[r, 2] += be_i * tv[r]
        out[2, r] += be_i * tv[r]
        out[r, 5] += be_j * tv[r]
        out[5, r] += be_j * tv[r]
        out[3 + r, 2] -= be_i * tv[r]
        out[2, 3 + r] -= be_i * tv[r]
        out[3 + r, 5] -= be_j * tv[r]
        out[5, 3 + r] -= be_j * tv[r]
    out[2, 2] += c_ii
    out[5, 5] += c_jj
    out[2, 5] += c_ij
    out[5, 2] += c_ij


@njit(cache=True)
def _block_into(k_x, k_y, be_i, be_j, c_ii, c_jj, c_ij, nx, ny, Adiag, Ax, qi, qj, s, flip):
    """Add the pair block of :func:`_block` straight into the permuted block matrix of
    ``_kernels.blockldl`` (what ``assemble_blocks`` would make of it): the ii part into
    ``Adiag[qi]``, the jj part into ``Adiag[qj]``, the ij part into ``Ax[s]`` (its transpose
    when ``flip``: the row particle of slot s is j). The parts, from :func:`_block`::

        ii = [[kxx, kxy, be_i t_x], [kxy, kyy, be_i t_y], [be_i t_x, be_i t_y, c_ii]]
        jj = [[kxx, kxy, -be_j t_x], [kxy, kyy, -be_j t_y], [-be_j t_x, -be_j t_y, c_jj]]
        ij = [[-kxx, -kxy, be_j t_x], [-kxy, -kyy, be_j t_y], [-be_i t_x, -be_i t_y, c_ij]]
    """
    tx = -ny
    ty = nx
    kxx = k_x * nx * nx + k_y * tx * tx
    kxy = k_x * nx * ny + k_y * tx * ty
    kyy = k_x * ny * ny + k_y * ty * ty
    bix = be_i * tx
    biy = be_i * ty
    bjx = be_j * tx
    bjy = be_j * ty
    D = Adiag[qi]
    D[0, 0] += kxx
    D[0, 1] += kxy
    D[1, 0] += kxy
    D[1, 1] += kyy
    D[0, 2] += bix
    D[2, 0] += bix
    D[1, 2] += biy
    D[2, 1] += biy
    D[2, 2] += c_ii
    D = Adiag[qj]
    D[0, 0] += kxx
    D[0, 1] += kxy
    D[1, 0] += kxy
    D[1, 1] += kyy
    D[0, 2] -= bjx
    D[2, 0] -= bjx
    D[1, 2] -= bjy
    D[2, 1] -= bjy
    D[2, 2] += c_jj
    X = Ax[s]
    X[0, 0] -= kxx
    X[1, 1] -= kyy
    X[0, 1] -= kxy
    X[1, 0] -= kxy
    X[2, 2] += c_ij
    if flip == 0:
        X[0, 2] += bjx
        X[1, 2] += bjy
        X[2, 0] -= bix
        X[2, 1] -= biy
    else:
        X[2, 0] += bjx
        X[2, 1] += bjy
        X[0, 2] -= bix
        X[1, 2] -= biy


@njit(cache=True)
def _pair_velocity(i, j, dvec, v):
    for c in range(3):
        v[c] = dvec[3 * i + c]
        v[3 + c] = dvec[3 * j + c]


@njit(cache=True)
def lubrication_blocks(pi, pj, rij, dist, radius, delta, xi_max, L, blocks, F, T, skip_contact=False):
    """ADD the pair blocks R_L to ``blocks`` (P, 6, 6) and R'_L : E to ``F`` (N, 2), ``T`` (N,).

    Pairs with ``xi >= xi_max`` are left untouched, and with ``skip_contact`` also the pairs in
    contact (``d < a_i + a_j``), whose dashpot is then the contact law's (the study's contact
    model, LF_DEM: lubrication acts only for ``a_i + a_j < d``). The same flag in the other
    kernels of this module. Returns the number of active pairs.
    """
    e = np.empty(0, dtype=np.int64)
    return _lubrication_blocks(pi, pj, rij, dist, radius, delta, xi_max, L, blocks, F, T, skip_contact,
                               np.empty((0, N_FACTORS)), False, e, e, e, blocks[:0, :3, :3], blocks[:0, :3, :3])


@njit(cache=True)
def lubrication_assembled(pi, pj, rij, dist, radius, factors, delta, xi_max, L, pinv, pslot, pflip, Adiag, Ax, F, T,
                          skip_contact=False):
    """:func:`lubrication_blocks` with the pairs' radius factors given (``factors`` (P,
    N_FACTORS), :func:`pair_radius_factors` of the same list: the ~30 divisions of each pair's
    coefficients done once per list build), adding each pair block straight into the permuted
    block matrix of ``_kernels.blockldl`` (``Adiag`` (N, 3, 3), ``Ax`` (P, 3, 3); ``pinv`` the
    inverse particle order, ``pslot`` / ``pflip`` the slot of each pair in ``Ax`` and whether
    its row is j: ``BlockSymbolic.pslot / pflip``), which is what ``assemble_blocks`` makes of
    the blocks (tested): the compiled step's solve, without the (P, 6, 6) blocks and their
    assembly."""
    return _lubrication_blocks(pi, pj, rij, dist, radius, delta, xi_max, L, np.empty((0, 6, 6)), F, T,
                               skip_contact, factors, True, pinv, pslot, pflip, Adiag, Ax)


@njit(cache=True)
def _lubrication_blocks(pi, pj, rij, dist, radius, delta, xi_max, L, blocks, F, T, skip_contact, factors,
                        assembled, pinv, pslot, pflip, Adiag, Ax):
    given = factors.shape[0] > 0
    n_active = 0
    for p in range(pi.shape[0]):
        i = pi[p]
        j = pj[p]
        a, b = radius[i], radius[j]
        xi = 2.0 * dist[p] / (a + b) - 2.0
        if xi >= xi_max or (skip_contact and dist[p] - a - b < 0.0):
            continue
        g_sq = 1.0 / (max(xi, 0.0) + delta)
        g_log = max(log(g_sq), 0.0)  # as _pair_terms
        if given:
            terms = (xi,) + scaled_coefficients(factors[p], g_sq, g_log)
        else:
            terms = (xi,) + coefficients(a, b, g_sq, g_log)
        n_active += 1
        nx = rij[p, 0] / dist[p]
        ny = rij[p, 1] / dist[p]
        if assembled:
            _block_into(terms[1], terms[2], terms[3], terms[4], terms[5], terms[6], terms[7], nx, ny, Adiag, Ax,
                        pinv[i], pinv[j], pslot[p], pflip[p])
        else:
            _block(terms[1], terms[2], terms[3], terms[4], terms[5], terms[6], terms[7],
                   nx, ny, blocks[p])
        fx, fy, ti, tj, _, _ = _strain_terms(nx, ny, L, terms[8], terms[9], terms[10], terms[11])
        F[i, 0] += fx
        F[i, 1] += fy
        F[j, 0] -= fx
        F[j, 1] -= fy
        T[i] += ti
        T[j] += tj
    return n_active


@njit(cache=True)
def lubrication_pair_forces(pi, pj, rij, dist, radius, delta, xi_max, L, dvec, f_out, t_out, skip_contact=False):
    """Per-pair lubrication force and torques for a solved Delta (``dvec`` (3N,)).

    Overwrites ``f_out`` (P, 2) with the force on i exerted by j (the force on j is its
    negative) and ``t_out`` (P, 2) with the torques (T_i, T_j); both
    ``= -R_L . (Delta_i, Delta_j) + R'_L : E``; zero for inactive pairs.
    """
    blk = np.empty((6, 6))
    v = np.empty(6)
    for p in range(pi.shape[0]):
        f_out[p, 0] = 0.0
        f_out[p, 1] = 0.0
        t_out[p, 0] = 0.0
        t_out[p, 1] = 0.0
        i = pi[p]
        j = pj[p]
        terms = _pair_terms(radius[i], radius[j], dist[p], delta)
        if terms[0] >= xi_max or (skip_contact and dist[p] - radius[i] - radius[j] < 0.0):
            continue
        nx = rij[p, 0] / dist[p]
        ny = rij[p, 1] / dist[p]
        blk[:, :] = 0.0
        _block(terms[1], terms[2], terms[3], terms[4], terms[5], terms[6], terms[7], nx, ny, blk)
        _pair_velocity(i, j, dvec, v)
        fx, fy, ti, tj, _, _ = _strain_terms(nx, ny, L, terms[8], terms[9], terms[10], terms[11])
        f_out[p, 0] = fx
        f_out[p, 1] = fy
        t_out[p, 0] = ti
        t_out[p, 1] = tj
        for c in range(6):
            f_out[p, 0] -= blk[0, c] * v[c]
            f_out[p, 1] -= blk[1, c] * v[c]
            t_out[p, 0] -= blk[2, c] * v[c]
            t_out[p, 1] -= blk[5, c] * v[c]


@njit(cache=True)
def lubrication_stresslets(pi, pj, rij, dist, radius, delta, xi_max, L, dvec, s_out, skip_contact=False):
    """Per-pair stresslet S = S_i + S_j (LF_DEM form ``R_SU . V + R_SE : E``), in-plane.

    Overwrites ``s_out`` (P, 2, 2) (zero for inactive pairs); the lubrication stress in
    this form is ``+ sum_p s_out[p] / V`` (module docstring: zz part, relation to the
    virial).
    """
    for p in range(pi.shape[0]):
        s_out[p, :, :] = 0.0
        i = pi[p]
        j = pj[p]
        terms = _pair_terms(radius[i], radius[j], dist[p], delta)
        if terms[0] >= xi_max or (skip_contact and dist[p] - radius[i] - radius[j] < 0.0):
            continue
        nx = rij[p, 0] / dist[p]
        ny = rij[p, 1] / dist[p]
        tx = -ny
        ty = nx
        ux = dvec[3 * j] - dvec[3 * i]
        uy = dvec[3 * j + 1] - dvec[3 * i + 1]
        _, _, _, _, nen, ten = _strain_terms(nx, ny, L, 0.0, 0.0, 0.0, 0.0)
        c_nn = terms[8] * (nx * ux + ny * uy) + 1.5 * terms[12] * nen
        c_nt = (terms[9] * (tx * ux + ty * uy) + terms[13] * ten
                - terms[14] * dvec[3 * i + 2] - terms[15] * dvec[3 * j + 2])
        nv = (nx, ny)
        tv = (tx, ty)
        for r in range(2):
            for c in range(2):
                iso = 1.0 / 3.0 if r == c else 0.0
                s_out[p, r, c] = c_nn * (nv[r] * nv[c] - iso) + c_nt * (nv[r] * tv[c] + tv[r] * nv[c])


@njit(cache=True)
def lubrication_dissipation(pi, pj, rij, dist, radius, delta, xi_max, L, dvec, skip_contact=False):
    """Power dissipated by lubrication, ``sum_p [V.R_L.V - 2 V.(R'_L:E) + E:M:E]`` (>= 0).

    Equals ``sum_p (-(F_H . V) + S : E)`` and ``sum_p W.R_L.W`` with W the lab-frame pair
    velocity (module docstring), so it is non-negative whenever the blocks are PSD.
    """
    blk = np.empty((6, 6))
    v = np.empty(6)
    total = 0.0
    for p in range(pi.shape[0]):
        i = pi[p]
        j = pj[p]
        terms = _pair_terms(radius[i], radius[j], dist[p], delta)
        if terms[0] >= xi_max or (skip_contact and dist[p] - radius[i] - radius[j] < 0.0):
            continue
        nx = rij[p, 0] / dist[p]
        ny = rij[p, 1] / dist[p]
        blk[:, :] = 0.0
        _block(terms[1], terms[2], terms[3], terms[4], terms[5], terms[6], terms[7], nx, ny, blk)
        _pair_velocity(i, j, dvec, v)
        fx, fy, ti, tj, nen, ten = _strain_terms(nx, ny, L, terms[8], terms[9], terms[10],
                                                 terms[11])
        quad = 0.0
        for r in range(6):
            for c in range(6):
                quad += v[r] * blk[r, c] * v[c]
        work_e = fx * (v[0] - v[3]) + fy * (v[1] - v[4]) + ti * v[2] + tj * v[5]
        # E : M : E = E : S(E) = (3/2) x_m nen^2 + 2 y_m ten^2  (E_zz = 0, (n n - I/3) : E = nen)
        eme = 1.5 * terms[12] * nen * nen + 2.0 * terms[13] * ten * ten
        total += quad - 2.0 * work_e + eme
    return total
