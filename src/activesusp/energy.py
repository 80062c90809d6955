r"""Instantaneous power balance of the model (issue 5; derivation in docs/energy.md).

Dot every particle's force balance with its translational disturbance velocity
``Delta_U,k = U_k - L x_k`` and its torque balance with ``Delta_w,k = Omega_k - Omega_inf``
(both are the same for every periodic image), and sum::

    P_flow + P_active = D_drag + D_lubrication + D_dashpot + D_slip + dEdt_elastic

    P_active      = T_A sum_k (Omega_k - Omega_inf)
    P_flow        = sum_{contact pairs} [F_ij . (L r_ij) - Omega_inf (T_i + T_j)]
                  + sum_{lubrication pairs} [F_ij . (L rho_ij) - Omega_inf (T_i + T_j)]
                  + sum_{other pair plugins} F_ij . (L r_ij)
    D_drag        = sum_k [6 pi eta0 a_k |Delta_U,k|^2 + 8 pi eta0 a_k^3 Delta_w,k^2]
    D_lubrication = sum_p W_p . R_L,p . W_p         (kernel ``lubrication_dissipation``)
    D_dashpot     = sum_{h<0} gamma_n u_n^2 + gamma_t u_t^2   (kernel ``contact.dissipation``;
                    the study's contact dashpot: minus its lab-frame power, ``dissipation``)
    D_slip        = sum_{sliding} k_t |xi| (sign(xi_t) u_t - v_cap)   (Coulomb slip, >= 0)
    dEdt_elastic  = sum_{h<0} k_n h u_n + k_t xi . (d xi/dt)  (analytic, fixed k_n, k_t)

with ``F_ij`` the force on i exerted by j, ``r_ij = x_j - x_i`` (minimum image),
``rho_ij = (a_i + a_j) n_ij`` the contact lever of the leading-term lubrication (its forces
respond to the motion of the lever points, not of the centres: R'_L : E = -R_L (0,0,E rho,0),
``_kernels/lubrication.py``), ``u_n = n . (U_j - U_i)``, ``u_t`` the contact slip velocity.
``P_flow_virial`` uses ``r`` for every pair (the virial form, the issue's first sketch);
it exceeds ``P_flow`` by ``lubrication_lever = sum_lub (d - a_i - a_j) F_ij . L n``.

The study's stress (``stress.stress_contributions``: MODEL.md section 6, symmetrized pair
virial plus the antisymmetric active term ``(N/V) eps.(T_A - 8 pi eta0 a^3 (<Omega> -
Omega_inf))``) puts the power ``P_study = V tr(sigma_study L) + T_A sum_k Omega_k - 2 eta0
E:E V`` in; with ``sigma_ab = (1/V) sum r_a F_b`` (a = the normal of the plane) the power of
the boundary traction is ``V sigma_ab L_ba = V tr(sigma L)``. Its mismatch with the exact
right side is (docs/energy.md, section 5)::

    P_study - outputs = Omega_inf (3 N T_A - 2 sum_k 8 pi eta0 a_k^3 Delta_w,k)  (torque)
                      - Omega_inf sum_{contacts} h (n x F_ij)                      (overlap)
                      + sum_lub (d - a_i - a_j) F_ij . E n   (lubrication.stress = "virial")
                      + residual

(``study_mismatch_torque``, ``_overlap``, ``_lever``, ``study_mismatch_predicted``; the
residual is round-off, or ``P_other_absorbed``.) The energy-conjugate antisymmetric stress
(zero torque part) is ``-(N/2V) eps . T_A`` plus the overlap couples.

Interactions are recognised by class (``StokesDrag``, ``Lubrication``, ``NormalContact`` and
its subclass ``FrictionalContact``, ``ActiveTorque``) or, failing that, by name. Any other
pairwise plugin enters through ``pair_forces(ctx, delta)`` only: its flow term
``F_ij . L r_ij`` is in ``P_flow``, it is assumed to exert no torques, and its dissipation and
stored energy are unknown; the power it absorbs, ``sum F_ij . (U_j - U_i)``, is reported as
``P_other_absorbed`` (so ``residual = P_other_absorbed`` up to round-off). Other one-body
interactions (neither drag nor active torque) are not accounted for.
"""

from __future__ import annotations

import math

import numpy as np

from ._kernels import contact as KC
from .stress import _volume, stress_contributions
from .units import ETA0, rotational_drag, translational_drag

__all__ = ["power_balance", "elastic_energy", "KEYS"]

KEYS = ("P_flow", "P_active", "D_drag", "D_lubrication", "D_dashpot", "D_slip", "dEdt_elastic",
        "residual", "residual_rel", "P_study", "study_mismatch_rel")

#: a contact is at the Coulomb cap when k_t |xi| >= mu k_n |h| (1 - CAP_RTOL); the stored
#: stretch is rescaled exactly onto the cap (``advance_stretch``), so this only absorbs
#: round-off in |xi|
CAP_RTOL = 1e-9

_TINY = 1e-300


def _kind(inter) -> str:
    from .interactions import ActiveTorque, Lubrication, NormalContact, StokesDrag

    if isinstance(inter, StokesDrag):
        return "stokes_drag"
    if isinstance(inter, Lubrication):
        return "lubrication"
    if isinstance(inter, NormalContact):
        return "contact"
    if isinstance(inter, ActiveTorque):
        return "active_torque"
    name = getattr(inter, "name", "")
    if name in ("normal_contact", "frictional_contact"):
        return "contact"
    if name in ("stokes_drag", "lubrication", "active_torque"):
        return name
    return "other"


def _pair_kinematics(ctx, delta):
    """n, t (P,2), du = U_j - U_i (P,2) for the image of j nearest to i, Omega_i, Omega_j."""
    d = delta.reshape(-1, 3)
    n = ctx.rij / ctx.dist[:, None] if ctx.pi.size else np.zeros((0, 2))
    t = np.stack([-n[:, 1], n[:, 0]], axis=1)
    du = d[ctx.pj, :2] - d[ctx.pi, :2] + ctx.rij @ ctx.L.T
    om = ctx.omega_inf
    return n, t, du, d[ctx.pi, 2] + om, d[ctx.pj, 2] + om


def _flow_terms(L, omega_inf, lever, f, t):
    """F_ij . (L lever) - Omega_inf (T_i + T_j), per pair."""
    return np.einsum("pa,pa->p", f, lever @ L.T) - omega_inf * (t[:, 0] + t[:, 1])


def elastic_energy(sim, ctx) -> float:
    """Energy stored in the contact springs of every contact interaction at ``ctx``."""
    return float(sum(inter.energy(ctx) for inter in sim.interactions if _kind(inter) == "contact"))


def _contact_rates(inter, ctx, delta, n, t, du, om_i, om_j):
    """(dE_el/dt, D_slip, n_sliding, n_at_cap, n_contacts) of one contact interaction.

    Normal spring: d(k_n h^2/2)/dt = k_n h u_n (dh/dt = u_n exactly).
    Tangential spring: the power it absorbs is k_t xi . U_rel with U_rel the relative velocity
    of the contact points (= u_t t + u_n n; xi is kept perpendicular to n, so this is
    k_t xi_t u_t up to round-off). Sticking: d xi/dt = u_t t + xi_t dt/dt, hence
    dE_t/dt = k_t xi_t u_t. At the cap |xi| = mu k_n |h| / k_t, if the sticking rate of |xi|,
    v_stick = sign(xi_t) u_t, exceeds the rate of the cap, v_cap = -mu k_n u_n / k_t, the
    contact slides: dE_t/dt = k_t |xi| v_cap and D_slip = k_t |xi| (v_stick - v_cap) > 0.
    """
    a = ctx.radius
    ai, aj = a[ctx.pi], a[ctx.pj]
    h = ctx.dist - ai - aj
    c = h < 0.0
    kn, kt = inter.kn, inter.kt
    if getattr(inter, "scaled", False):  # the pair constants k abar (stiffness_scaling)
        kn, kt = kn * 0.5 * (ai + aj), kt * 0.5 * (ai + aj)
    un = np.einsum("pa,pa->p", n, du)
    ut = np.einsum("pa,pa->p", t, du) - ai * om_i - aj * om_j
    dedt = float(np.sum((kn * h * un)[c]))
    n_c = int(np.count_nonzero(c))
    if not getattr(inter, "frictional", False) or inter.kt == 0.0:
        return dedt, 0.0, 0, 0, n_c
    xi = inter.stretch(ctx)
    xin = np.einsum("pa,pa->p", xi, n)
    xit = np.einsum("pa,pa->p", xi, t)
    p_t = kt * (xin * un + xit * ut)  # power absorbed by the tangential spring
    slip = np.zeros_like(p_t)
    mu = float(inter.spec.mu)
    n_cap = n_slide = 0
    if math.isfinite(mu):
        mag = np.hypot(xi[:, 0], xi[:, 1])
        cap = mu * kn * (-h)
        at_cap = c & (mag > 0.0) & (kt * mag >= cap * (1.0 - CAP_RTOL))
        sgn = np.where(xit >= 0.0, 1.0, -1.0)
        v_stick = sgn * ut
        v_cap = -mu * kn * un / kt
        sliding = at_cap & (v_stick > v_cap)
        slip[sliding] = (kt * np.abs(xit) * (v_stick - v_cap))[sliding]
        n_cap, n_slide = int(np.count_nonzero(at_cap)), int(np.count_nonzero(sliding))
    d_slip = float(np.sum(slip[c]))
    dedt += float(np.sum(p_t[c])) - d_slip
    return dedt, d_slip, n_slide, n_cap, n_c


def power_balance(sim, ctx, delta, sig: dict | None = None) -> dict:
    """The power balance at one instant (module docstring; docs/energy.md).

    ``ctx, delta`` as returned by ``sim.instantaneous()``; ``sig`` optionally the
    ``stress.stress_contributions`` of the same instant (to avoid computing it twice).
    Returns a dict of floats (power in simulation units, 6 pi eta0 a^3 |gammadot|^2 at
    |gammadot| = 1) with the keys of
    :data:`KEYS` and the diagnostics ``inputs``, ``outputs``, ``D_total``, ``P_flow_virial``,
    ``lubrication_lever``, ``P_other_absorbed``, ``E_elastic``, ``study_mismatch``,
    ``study_mismatch_torque``, ``study_mismatch_overlap``, ``study_mismatch_lever`` (the
    analytic parts of the mismatch), ``study_mismatch_predicted`` (their sum plus the
    residual; module docstring), ``scale`` (the largest absolute term), ``n_contacts``, ``n_at_cap``, ``n_sliding``.

    ``residual = inputs - outputs``; ``residual_rel = residual / max(|inputs|, D_total)``;
    ``study_mismatch_rel = (P_study - outputs) / D_total``.
    """
    d = delta.reshape(-1, 3)
    a = ctx.radius
    L = np.asarray(ctx.L, dtype=np.float64)
    om = ctx.omega_inf
    V = _volume(ctx)
    n, t, du, om_i, om_j = _pair_kinematics(ctx, delta)
    dist_lever = (a[ctx.pi] + a[ctx.pj])[:, None] * n

    out = dict.fromkeys(("P_flow", "P_flow_virial", "P_active", "D_drag", "D_lubrication", "D_dashpot",
                         "D_slip", "dEdt_elastic", "P_other_absorbed", "E_elastic"), 0.0)
    out.update(n_contacts=0, n_at_cap=0, n_sliding=0)
    drag = any(_kind(i) == "stokes_drag" for i in sim.interactions)
    if drag:
        out["D_drag"] = float(np.sum(translational_drag(a) * (d[:, 0] ** 2 + d[:, 1] ** 2)
                                     + rotational_drag(a) * d[:, 2] ** 2))
    t_a = 0.0
    e = 0.5 * (L + L.T)
    lever_e = overlap_couple = 0.0
    for inter in sim.interactions:
        kind = _kind(inter)
        if kind == "active_torque":
            t_a = float(inter.torque_z(ctx))
            out["P_active"] = t_a * float(np.sum(d[:, 2]))
        elif kind == "lubrication":
            f, tq = inter.pair_forces_and_torques(ctx, delta)
            out["P_flow"] += float(np.sum(_flow_terms(L, om, dist_lever, f, tq)))
            out["P_flow_virial"] += float(np.sum(_flow_terms(L, om, ctx.rij, f, tq)))
            out["D_lubrication"] += inter.dissipation(ctx, delta)
            if getattr(inter.spec, "stress", "virial") != "stresslet":
                # the symmetrized virial couples d F.E n; the exact flow term is s F.E n
                lever_e += float(np.sum((ctx.dist - (a[ctx.pi] + a[ctx.pj]))
                                        * np.einsum("pa,pa->p", f, n @ e.T)))
        elif kind == "contact":
            f, tq = inter.pair_forces_and_torques(ctx, delta)
            w = float(np.sum(_flow_terms(L, om, ctx.rij, f, tq)))
            out["P_flow"] += w
            out["P_flow_virial"] += w
            out["D_dashpot"] += inter.dissipation(ctx, delta)
            h = ctx.dist - a[ctx.pi] - a[ctx.pj]
            overlap_couple += float(np.sum(np.where(h < 0.0, h, 0.0) * np.einsum("pa,pa->p", t, f)))
            dedt, dslip, ns, ncap, nc = _contact_rates(inter, ctx, delta, n, t, du, om_i, om_j)
            out["dEdt_elastic"] += dedt
            out["D_slip"] += dslip
            out["n_sliding"] += ns
            out["n_at_cap"] += ncap
            out["n_contacts"] += nc
            out["E_elastic"] += inter.energy(ctx)
        elif kind == "other" and getattr(inter, "pairwise", False):
            f = inter.pair_forces(ctx, delta)
            if f is None:
                continue
            w = float(np.sum(np.einsum("pa,pa->p", f, ctx.rij @ L.T)))
            out["P_flow"] += w
            out["P_flow_virial"] += w
            out["P_other_absorbed"] += float(np.sum(np.einsum("pa,pa->p", f, du)))
    out["lubrication_lever"] = out["P_flow_virial"] - out["P_flow"]

    inputs = out["P_flow"] + out["P_active"]
    d_total = out["D_drag"] + out["D_lubrication"] + out["D_dashpot"] + out["D_slip"]
    outputs = d_total + out["dEdt_elastic"]
    out["inputs"], out["outputs"], out["D_total"] = inputs, outputs, d_total
    out["residual"] = inputs - outputs
    denom = max(abs(inputs), d_total, _TINY)
    out["residual_rel"] = out["residual"] / denom
    out["scale"] = max(abs(out[k]) for k in ("P_flow", "P_flow_virial", "P_active", "D_drag", "D_lubrication",
                                            "D_dashpot", "D_slip", "dEdt_elastic"))

    # the study's stress ------------------------------------------------------------------
    sig = (stress_contributions(sim, ctx, delta) if sig is None else sig)["total"]
    omega = om + d[:, 2]
    out["P_study"] = (V * float(np.trace(sig @ L)) + t_a * float(np.sum(omega))
                      - 2.0 * ETA0 * float(np.sum(e * e)) * V)
    out["study_mismatch"] = out["P_study"] - outputs
    out["study_mismatch_rel"] = out["study_mismatch"] / max(d_total, _TINY)
    out["study_mismatch_torque"] = om * (3.0 * ctx.n * t_a - 2.0 * float(np.sum(rotational_drag(a) * d[:, 2])))
    out["study_mismatch_overlap"] = -om * overlap_couple
    out["study_mismatch_lever"] = lever_e
    out["study_mismatch_predicted"] = (out["study_mismatch_torque"] + out["study_mismatch_overlap"] + lever_e
                                       + out["residual"])
    return out
