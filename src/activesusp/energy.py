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

Every interaction reports its own terms through the hook ``Interaction.power(pk)`` (``pk`` a
:class:`PowerKinematics` of the instant): drag ``D_drag``, the active torque ``P_active``,
lubrication ``P_flow`` (lever rho), ``D_lubrication`` and its lever mismatch, the contact laws
``P_flow``, ``D_dashpot``, ``D_slip``, ``dEdt_elastic`` and their counts. A third-party pairwise
plugin gets the default: its flow term ``F_ij . L r_ij`` in ``P_flow`` (no torques assumed),
and the power it absorbs, ``sum F_ij . (U_j - U_i)``, in ``dEdt_elastic`` when it declares
``conservative = True`` (a pair potential: that is the rate of its stored ``energy(ctx)``), else
in ``P_other_absorbed`` (so ``residual = P_other_absorbed`` up to round-off). One-body plugins
other than drag and torque report nothing unless they override ``power``.
"""

from __future__ import annotations

import dataclasses

import numpy as np

from .stress import _volume, stress_contributions
from .units import ETA0, rotational_drag, translational_drag

__all__ = ["power_balance", "elastic_energy", "KEYS"]

KEYS = ("P_flow", "P_active", "D_drag", "D_lubrication", "D_dashpot", "D_slip", "dEdt_elastic",
        "residual", "residual_rel", "P_study", "study_mismatch_rel")

_TINY = 1e-300


@dataclasses.dataclass
class PowerKinematics:
    """What every interaction's ``power`` hook needs at one instant: the context and solved
    velocities, L, Omega_inf, E = sym(L), the pair frames ``n``, ``t`` (P, 2), ``du = U_j - U_i``
    (P, 2) for the image of j nearest to i, the spins ``om_i``, ``om_j`` (P,) and the contact
    lever ``rho = (a_i + a_j) n`` (P, 2)."""

    ctx: object
    delta: np.ndarray
    L: np.ndarray
    om: float
    e: np.ndarray
    n: np.ndarray
    t: np.ndarray
    du: np.ndarray
    om_i: np.ndarray
    om_j: np.ndarray
    lever: np.ndarray

    @classmethod
    def of(cls, ctx, delta) -> "PowerKinematics":
        L = np.asarray(ctx.L, dtype=np.float64)
        n, t, du, om_i, om_j = _pair_kinematics(ctx, delta)
        a = ctx.radius
        return cls(ctx=ctx, delta=delta, L=L, om=ctx.omega_inf, e=0.5 * (L + L.T), n=n, t=t, du=du, om_i=om_i,
                   om_j=om_j, lever=(a[ctx.pi] + a[ctx.pj])[:, None] * n)

    def flow_terms(self, lever, f, tq):
        """Per pair ``F_ij . (L lever) - Omega_inf (T_i + T_j)``."""
        return _flow_terms(self.L, self.om, lever, f, tq)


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
    """Energy stored in every interaction that stores energy (``energy(ctx)`` not None) at ``ctx``."""
    return float(sum(e for e in (inter.energy(ctx) for inter in sim.interactions) if e is not None))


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
    pk = PowerKinematics.of(ctx, delta)
    e = pk.e
    out = dict.fromkeys(("P_flow", "P_flow_virial", "P_active", "D_drag", "D_lubrication", "D_dashpot",
                         "D_slip", "dEdt_elastic", "P_other_absorbed", "E_elastic"), 0.0)
    out.update(n_contacts=0, n_at_cap=0, n_sliding=0)
    lever_e = overlap_couple = 0.0
    for inter in sim.interactions:
        for k, v in inter.power(pk).items():
            if k == "lever_mismatch":
                lever_e += v
            elif k == "overlap_couple":
                overlap_couple += v
            else:
                out[k] += v
    t_a = float(sum(inter.torque_z(ctx) for inter in sim.interactions))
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
