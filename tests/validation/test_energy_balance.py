r"""The instantaneous power balance (issue 5; docs/energy.md; activesusp.energy).

Dotting every particle's force and torque balance with its disturbance velocity and summing
gives an exact identity (docs/energy.md, section 2)::

    P_flow + P_active = D_drag + D_lubrication + D_dashpot + D_slip + dEdt_elastic

It is algebra on the solved velocities, so it holds to round-off at every instant. What it
checks: that the per-pair force/torque kernels (contact_pair_forces,
lubrication_pair_forces) are the forces the solve used (blocks + right-hand side), that the
dissipation kernels are the quadratic forms of those forces, that the elastic rate and the
Coulomb slip split are right, and that the solve balances every particle.

Tolerance of the residual: ``RES_TOL * eps * scale`` with ``scale`` the largest term of the
balance and ``RES_TOL = 1000``. Justification: each term is a sum of M ~ 3N + 6P <= ~1500
products (N <= 100 particles, P <= ~400 listed pairs) whose magnitudes are bounded by the
largest term, so the worst-case summation error is ~M eps scale; the residual also holds
``Delta . (b - A Delta)``, the work of the solve's residual, which for the backward-stable
LDL^T factorization (measured relative residual ~1e-15) is of the same order. We observe
|residual| <= ~50 eps scale (printed by the tests, ``-s``). A wrong sign or factor in any
one pair's force, torque or dissipation, or a missed slip term, gives residuals of 1e-4 ..
1e-1 of the scale, ten orders of magnitude above the tolerance.

The elastic rate is checked independently against a forward finite difference of the stored
energy over one Euler step of length dt (first-order agreement: the error shrinks by ~10
per decade of dt); steps in which a contact opens or closes are avoided (with mu = inf an
opening contact drops its tangential energy k_t |xi|^2 / 2 at once: a breakage loss that no
instantaneous rate can hold, docs/energy.md section 4).
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from activesusp import ActiveTorque, SimpleShear, Simulation, State, StokesDrag
from activesusp.energy import KEYS, PowerKinematics, elastic_energy, power_balance
from activesusp.integrate import IntegratorSpec
from activesusp.interactions import FrictionalContact, Interaction, Lubrication, NormalContact

EPS = np.finfo(np.float64).eps
RES_TOL = 1000.0
#: a term counts as resolved (the check is not vacuous) when it exceeds the tolerance 100-fold
RESOLVED = 100.0
#: (n, phi) of the three random configurations
CONFIGS = {1: (40, 0.6), 2: (64, 0.5), 3: (100, 0.4)}
SCENES = ("contact_normal_dashpot", "contact_friction_dashpot", "lub_normal", "lub_friction_inf",
          "lub_friction_mu1", "study_dashpot_mu1", "study_implicit_mu1")
KN = 1000.0


def build(scene, seed, rate, torque, stress="virial"):
    n, phi = CONFIGS[seed]
    state = State.random(n, phi, radii=(1.0, 1.4), seed=seed)
    inter = [StokesDrag()]
    if scene == "contact_normal_dashpot":
        inter.append(NormalContact(kn=KN, gamma_n=2.0, stiffness="fixed"))
    elif scene == "contact_friction_dashpot":
        inter.append(FrictionalContact(kn=KN, gamma_n=1.0, gamma_t=1.0, mu=math.inf, stiffness="fixed"))
    elif scene == "lub_normal":
        inter += [Lubrication(stress=stress), NormalContact(kn=KN, stiffness="fixed")]
    elif scene == "lub_friction_inf":
        inter += [Lubrication(stress=stress), FrictionalContact(kn=KN, mu=math.inf, stiffness="fixed")]
    elif scene == "lub_friction_mu1":
        inter += [Lubrication(stress=stress), FrictionalContact(kn=KN, mu=1.0, stiffness="fixed")]
    elif scene == "study_dashpot_mu1":  # the study's contact model (LF_DEM), radii 1 and 1.4
        inter += [Lubrication(stress=stress),
                  FrictionalContact(kn=KN, mu=1.0, stiffness="fixed", damping="relaxation_time",
                                    relaxation_time=1e-2, stiffness_scaling="mean_radius")]
    elif scene == "study_implicit_mu1":  # the same with the implicit tangential springs (their terms in D_dashpot)
        inter += [Lubrication(stress=stress),
                  FrictionalContact(kn=KN, mu=1.0, stiffness="fixed", damping="relaxation_time",
                                    relaxation_time=1e-2, stiffness_scaling="mean_radius",
                                    tangential_springs="implicit")]
    else:
        raise ValueError(scene)
    if torque != 0.0:
        inter.append(ActiveTorque(torque=torque))
    # the states these tests sample come from a warm-up with this step control
    return Simulation(state, SimpleShear(rate=rate), inter,
                      integrator=IntegratorSpec(integrator="euler", max_displacement=2e-3))


def clone(sim, dt):
    """An independent copy of ``sim`` (state, histories, stiffnesses) with a fixed step."""
    return Simulation(sim.state.copy(), sim.flow, [type(i)(i.spec) for i in sim.interactions],
                      integrator=IntegratorSpec(integrator="euler", dt=dt))


def contact_interaction(sim):
    return next(i for i in sim.interactions if isinstance(i, NormalContact))


def coulomb_cap_count(sim, ctx):
    """Contacts whose stored stretch sits on the Coulomb cap k_t |xi| = mu k_n |h| (independent
    of activesusp.energy: 1e-12 relative)."""
    c = contact_interaction(sim)
    if not c.frictional or not math.isfinite(c.spec.mu):
        return 0
    h = ctx.dist - ctx.radius[ctx.pi] - ctx.radius[ctx.pj]
    xi = np.hypot(*c.stretch(ctx).T)
    m = h < 0
    return int(np.count_nonzero(np.abs(c.kt * xi[m] - c.spec.mu * c.kn * (-h[m])) <= 1e-12 * c.kn * (-h[m])))


CASES = [(scene, torque, rate) for scene in SCENES for torque in (0.0, 20.0, -20.0) for rate in (1.0, -1.0)]


@pytest.mark.parametrize("scene,torque,rate", CASES)
def test_power_balance_holds_to_round_off_at_every_logged_step(scene, torque, rate):
    seed = 1 + CASES.index((scene, torque, rate)) % 3
    sim = build(scene, seed, rate, torque)
    sim.run(steps=300)  # develop contacts, stretches and (mu = 1) sliding first
    worst = 0.0
    for _ in range(20):
        sim.run(steps=5)
        ctx, delta = sim.instantaneous()
        pb = power_balance(sim, ctx, delta)
        assert set(KEYS) <= set(pb)
        tol = RES_TOL * EPS * pb["scale"]
        assert abs(pb["residual"]) <= tol, (pb["residual"], tol, pb)
        worst = max(worst, abs(pb["residual"]) / (EPS * pb["scale"]))
        # dissipations are non-negative; the balance is not trivially zero
        for k in ("D_drag", "D_lubrication", "D_dashpot", "D_slip"):
            assert pb[k] >= -tol, (k, pb[k])
        assert pb["D_drag"] > RESOLVED * tol
        assert pb["n_contacts"] > 0
        if "dashpot" in scene:
            assert pb["D_dashpot"] > RESOLVED * tol
        if scene.startswith("lub"):
            assert pb["D_lubrication"] > RESOLVED * tol
            # the first sketch (virial lever r for lubrication too) misses the lever term
            lever = pb["P_flow_virial"] + pb["P_active"] - pb["outputs"]
            assert lever == pytest.approx(pb["lubrication_lever"], abs=tol)
            assert abs(lever) > RESOLVED * tol
        if scene in ("lub_friction_mu1", "study_dashpot_mu1", "study_implicit_mu1"):
            assert coulomb_cap_count(sim, ctx) > 0
            assert pb["n_at_cap"] >= coulomb_cap_count(sim, ctx)
            assert pb["n_sliding"] > 0 and pb["D_slip"] > RESOLVED * tol
        else:
            assert pb["D_slip"] == 0.0
    print(f"\n{scene} T={torque} rate={rate} seed={seed}: max |residual| = {worst:.1f} eps * scale")


FD_CASES = [("contact_friction_dashpot", 20.0, 1.0), ("lub_friction_mu1", 20.0, 1.0),
            ("lub_friction_mu1", -20.0, -1.0), ("lub_friction_inf", 0.0, 1.0), ("lub_normal", -20.0, 1.0),
            ("contact_normal_dashpot", 0.0, -1.0), ("study_dashpot_mu1", 20.0, 1.0)]


def _contact_keys(ctx):
    h = ctx.dist - ctx.radius[ctx.pi] - ctx.radius[ctx.pj]
    m = h < 0
    return set((ctx.pi[m].astype(np.int64) * ctx.n + ctx.pj[m]).tolist())


@pytest.mark.parametrize("scene,torque,rate", FD_CASES)
def test_elastic_rate_matches_a_finite_difference(scene, torque, rate):
    dts = (1e-4, 1e-5, 1e-6)
    sim = build(scene, 2, rate, torque)
    sim.run(steps=300)
    for _ in range(100):  # a state where no contact opens or closes within the largest dt
        probe = clone(sim, dts[0])
        keys0 = _contact_keys(probe.context())
        probe.step()
        if _contact_keys(probe.context()) == keys0:
            break
        sim.step()
    else:
        pytest.fail("no step without a contact event found")
    ctx, delta = sim.instantaneous()
    pb = power_balance(sim, ctx, delta)
    e0 = elastic_energy(sim, ctx)
    if scene == "lub_friction_mu1":
        assert pb["n_sliding"] > 0  # the slip split is exercised
    errs = []
    for dt in dts:
        s2 = clone(sim, dt)
        c2, d2 = s2.instantaneous()
        assert _contact_keys(c2) == _contact_keys(ctx)
        np.testing.assert_allclose(d2, delta, rtol=0, atol=1e-12 * np.abs(delta).max())
        s2.step()
        c3 = s2.context()
        assert _contact_keys(c3) == _contact_keys(ctx)
        fd = (elastic_energy(s2, c3) - e0) / dt
        errs.append(abs(fd - pb["dEdt_elastic"]))
    floor = 1e3 * EPS * max(e0, 1.0) / dts[-1]  # round-off of the difference quotient
    print(f"\n{scene} T={torque}: dE/dt = {pb['dEdt_elastic']:.6g} (D_slip {pb['D_slip']:.4g}), "
          f"FD errors {['%.3g' % e for e in errs]}")
    assert errs[1] <= 0.2 * errs[0] + floor
    assert errs[2] <= 0.2 * errs[1] + floor
    assert errs[2] <= 1e-5 * pb["scale"] + floor


@pytest.mark.parametrize("stress", ["virial", "stresslet"])
@pytest.mark.parametrize("scene,torque,rate", [("contact_friction_dashpot", 20.0, 1.0), ("lub_friction_mu1", 20.0, 1.0),
                                               ("lub_friction_inf", -20.0, -1.0), ("lub_normal", 0.0, 1.0)])
def test_study_stress_mismatch_is_the_derived_one(scene, torque, rate, stress):
    """P_study - outputs = Omega_inf (3 N T_A - 2 sum 8 pi eta0 a^3 Dw)
    - Omega_inf sum_contacts h (n x F) + sum_lub (d - s) F.E n (virial form only): docs/energy.md
    section 5, for the study's stress as stress.py computes it (symmetrized pair virial)."""
    if stress == "stresslet" and not scene.startswith("lub"):
        pytest.skip("no lubrication")
    sim = build(scene, 3, rate, torque, stress=stress)
    sim.run(steps=300)
    ctx, delta = sim.instantaneous()
    pb = power_balance(sim, ctx, delta)
    tol = RES_TOL * EPS * max(pb["scale"], abs(pb["P_study"]))
    assert pb["study_mismatch"] == pytest.approx(pb["study_mismatch_predicted"], abs=tol)
    if torque != 0.0:
        assert abs(pb["study_mismatch"]) > RESOLVED * tol
    print(f"\n{scene} T={torque} rate={rate} stress={stress}: study mismatch {pb['study_mismatch_rel']:.4f} "
          f"of the dissipation (torque {pb['study_mismatch_torque'] / pb['D_total']:.4f}, overlap "
          f"{pb['study_mismatch_overlap'] / pb['D_total']:.2e}, lever {pb['study_mismatch_lever'] / pb['D_total']:.4f})")


def test_pair_plugin_without_torques_enters_through_its_absorbed_power():
    """A pair plugin that does not declare itself conservative (here the screened electrostatics
    with the declaration taken away): its flow term is in P_flow, its power is not in the
    outputs, so residual = P_other_absorbed; declared conservative (as it ships), its power is
    the rate of its energy and the balance closes."""
    es = pytest.importorskip("activesusp_electrostatic")
    state = State.random(64, 0.5, radii=(1.0, 1.4), seed=2)
    sim = Simulation(state, SimpleShear(rate=1.0),
                     [StokesDrag(), Lubrication(), FrictionalContact(kn=KN, mu=1.0, stiffness="fixed"),
                      es.Electrostatic(amplitude=5.0, debye_length=0.05), ActiveTorque(torque=20.0)])
    sim.run(steps=200)
    ctx, delta = sim.instantaneous()
    pb = power_balance(sim, ctx, delta)
    tol = RES_TOL * EPS * pb["scale"]
    assert pb["P_other_absorbed"] == 0.0 and abs(pb["residual"]) <= tol
    plugin = next(i for i in sim.interactions if i.name == "electrostatic")
    plugin.conservative = False
    pb = power_balance(sim, ctx, delta)
    assert abs(pb["P_other_absorbed"]) > RESOLVED * tol
    assert pb["residual"] == pytest.approx(pb["P_other_absorbed"], abs=tol)


class _SoftRepulsion(Interaction):
    """A conservative pair potential written from docs/plugins.md: E = k/2 sum (s - d)^2 for d < s
    (s = a_i + a_j + 0.2), F_ij = -k (s - d) n on i, declared ``conservative`` with its ``energy``."""

    name = "soft_repulsion"
    pairwise = True
    rhs = True
    conservative = True
    k = 50.0

    def cutoff(self, radius):
        return 2.0 * float(radius.max()) + 0.2

    def _f(self, ctx):
        a = ctx.radius
        s = a[ctx.pi] + a[ctx.pj] + 0.2
        ov = np.maximum(s - ctx.dist, 0.0)
        return -(self.k * ov)[:, None] * ctx.rij / ctx.dist[:, None], ov

    def forces(self, ctx, F, T):
        f, _ = self._f(ctx)
        np.add.at(F, ctx.pi, f)
        np.add.at(F, ctx.pj, -f)

    def pair_forces(self, ctx, delta):
        return self._f(ctx)[0]

    def energy(self, ctx):
        return 0.5 * self.k * float(np.sum(self._f(ctx)[1] ** 2))


def test_a_conservative_plugin_closes_the_balance_through_its_energy():
    """Declared conservative, a pair potential's absorbed power is the rate of its energy: the
    balance closes to round-off with the plugin in dEdt_elastic, and that rate matches a finite
    difference of its energy along the trajectory."""
    soft = _SoftRepulsion()
    sim = Simulation(State.random(64, 0.5, seed=2), SimpleShear(rate=1.0),
                     [StokesDrag(), Lubrication(), soft, ActiveTorque(torque=20.0)],
                     integrator=IntegratorSpec(integrator="euler", dt=1e-6))
    sim.run(steps=50)
    ctx, delta = sim.instantaneous()
    pb = power_balance(sim, ctx, delta)
    tol = RES_TOL * EPS * pb["scale"]
    assert pb["P_other_absorbed"] == 0.0
    assert abs(pb["residual"]) <= tol
    rate = soft.power(PowerKinematics.of(ctx, delta))["dEdt_elastic"]
    assert abs(rate) > RESOLVED * tol
    e0 = soft.energy(ctx)
    sim.run(steps=1)
    fd = (soft.energy(sim.context(refresh_pairs=False)) - e0) / 1e-6
    assert fd == pytest.approx(rate, rel=1e-3)
