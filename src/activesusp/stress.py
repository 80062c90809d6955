"""The stress tensor and the rheological measures (MODEL.md section 6).

For a configuration and its solved disturbance velocities ``Delta``::

    sigma = 2 eta0 E_inf                                          solvent
          + (1/V) sum_{pairs} r_ij (x) F_ij                      pair virial (each interaction)
          + (1/V) eps . sum_i [T_A - 8 pi eta0 a_i^3 (Omega_i - Omega_inf)]   antisymmetric

with ``r_ij = x_j - x_i`` (minimum image), ``F_ij`` the force on i exerted by j (the pair
forces of every interaction: lubrication, springs, dashpots, plugins), ``V = 2 a A`` the
volume of the monolayer (a = the mean radius), and ``eps . tau = [[0, tau], [-tau, 0]]`` in
2D. The pair virial is Kirkwood's ``-(1/V) sum_pairs (x_i - x_j) (x) F_ij``: MODEL.md writes
it as ``-(1/V) sum r_ij F`` with the force read as the one on j from i; the two agree, and
the sign is fixed by physics: a repulsive pair along the compressional axis of a shear flow
must give a positive shear stress (tested). As in MODEL.md the virial is symmetrized, so the
only antisymmetric part is the active term: it vanishes when the active torque is balanced
by the mean Stokes torque (an isolated rotor: exactly), and for a passive suspension it is
``-(N/V) 8 pi eta0 a^3 (<Omega> - Omega_inf)`` (exactly zero without torque couplings, e.g.
frictionless contacts; a fluctuating mean-spin term with lubrication). The antisymmetric
part of the pair virial that this drops, and the power balance it implies, are measured in
:mod:`activesusp.energy` (docs/energy.md).

Measures (stress in units of eta0 |rate|, i.e. sigma_reported = sigma / (eta0 |rate|))::

    eta     = (sym sigma)_xy / gammadot              shear viscosity / eta0
    N1      = sigma_xx - sigma_yy,  Psi1 = N1 / |gammadot|
    eta_rot = (asym sigma)_xy / (2 (<Omega_z> - Omega_inf))   rotational viscosity / eta0

``eta_rot`` is NaN when no active torque acts (undefined, MODEL.md section 6). In planar
extension ``eta`` is replaced by the extensional viscosity ``(sigma_xx - sigma_yy)/(4 edot)``
... reported as ``eta_ext``; in quiescent flow the stress is reported in force/a^2 units.
"""

from __future__ import annotations

import math

import numpy as np

from .units import ETA0, rotational_drag


def _volume(ctx) -> float:
    return 2.0 * float(np.mean(ctx.radius)) * abs(float(np.linalg.det(ctx.h)))


def virial(rij: np.ndarray, fij: np.ndarray) -> np.ndarray:
    """sum_p r_p (x) F_p (2x2): with r = x_j - x_i and F the force on i from j."""
    return np.einsum("pa,pb->ab", rij, fij) if rij.shape[0] else np.zeros((2, 2))


def stress_contributions(sim, ctx, delta) -> dict[str, np.ndarray]:
    """Every contribution to sigma (dimensional, simulation units), as 2x2 tensors:
    ``solvent``, one entry per pairwise interaction (by name), ``active`` (the
    antisymmetric torque term), and ``total``."""
    V = _volume(ctx)
    out = {"solvent": 2.0 * ETA0 * ctx.E}
    for inter in sim.interactions:
        if not inter.pairwise:
            continue
        total = inter.stress_sum(ctx, delta)
        if total is None:
            f = inter.pair_forces(ctx, delta)
            if f is None:
                continue
            total = virial(ctx.rij, f)
            total = 0.5 * (total + total.T)
        out[inter.name] = total / V
    d = delta.reshape(-1, 3)
    tz = _active_torque_total(sim, ctx)
    tau = (tz - float(np.sum(rotational_drag(ctx.radius) * d[:, 2]))) / V
    out["active"] = np.array([[0.0, tau], [-tau, 0.0]])
    out["total"] = sum(out.values())
    return out


def _active_torque_total(sim, ctx) -> float:
    """sum_i T_A,z over the particles: every interaction's body torque (``torque_z``)."""
    return float(sum(inter.torque_z(ctx) for inter in sim.interactions)) * ctx.n


def measures(sim, ctx, delta, sig: dict | None = None) -> dict[str, float]:
    """The rheology row: stress components (reduced by eta0 |rate|) and the measures."""
    sig = stress_contributions(sim, ctx, delta) if sig is None else sig
    rate = ctx.rate
    scale = ETA0 * abs(rate) if rate != 0.0 else 1.0
    row = {}
    for name, s in sig.items():
        s = s / scale
        row[f"sigma.{name}.xx"], row[f"sigma.{name}.xy"] = s[0, 0], s[0, 1]
        row[f"sigma.{name}.yx"], row[f"sigma.{name}.yy"] = s[1, 0], s[1, 1]
    tot = sig["total"] / scale
    sym = 0.5 * (tot + tot.T)
    asym = 0.5 * (tot - tot.T)
    d = delta.reshape(-1, 3)
    omega_mean = ctx.omega_inf + float(np.mean(d[:, 2]))
    dom = omega_mean - ctx.omega_inf
    grad = ctx.L
    shear = grad[0, 1] if grad[1, 0] == 0.0 and grad[0, 0] == 0.0 else 0.0
    row["eta"] = sym[0, 1] * abs(rate) / shear if shear != 0.0 else math.nan
    row["N1"] = tot[0, 0] - tot[1, 1]
    row["Psi1"] = row["N1"] if rate != 0.0 else math.nan  # N1 / |rate| in units eta0 (stress already / eta0|rate|)
    has_torque = _active_torque_total(sim, ctx) != 0.0
    row["eta_rot"] = asym[0, 1] * abs(rate) / (2.0 * dom) if (has_torque and dom != 0.0) else math.nan
    row["omega_mean"] = omega_mean
    return row
