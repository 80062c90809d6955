"""activesusp.testing.check_interaction on every built-in interaction, the electrostatic plugin and
a CentralPairLaw, and on plugins that break each property (the check must catch them)."""

from __future__ import annotations

import numpy as np
import pytest

from activesusp.interactions import ActiveTorque, FrictionalContact, Lubrication, NormalContact, StokesDrag
from activesusp.testing import CentralPairLaw, check_interaction

BUILTINS = {
    "stokes_drag": StokesDrag(),
    "active_torque": ActiveTorque(torque=20.0),
    "lubrication": Lubrication(),
    "normal_contact": NormalContact(kn=1000.0, gamma_n=2.0, stiffness="fixed"),
    "frictional_contact": FrictionalContact(kn=1000.0, mu=1.0, stiffness="fixed", gamma_t=1.0),
    "frictional_contact (study's model)": FrictionalContact(kn=1000.0, mu=1.0, stiffness="fixed",
                                                            damping="relaxation_time",
                                                            stiffness_scaling="mean_radius"),
}


@pytest.mark.parametrize("name", list(BUILTINS))
def test_builtin_interactions_pass(name):
    check_interaction(BUILTINS[name], max_examples=6)


def test_the_electrostatic_plugin_passes():
    es = pytest.importorskip("activesusp_electrostatic")
    check_interaction(es.Electrostatic(amplitude=5.0, debye_length=0.1), max_examples=6)


class SoftSpheres(CentralPairLaw):
    """Harmonic soft spheres, f = k (a_i + a_j - r) for r < a_i + a_j, u = k/2 (a_i + a_j - r)^2."""

    name = "soft_spheres"
    k = 30.0

    def law(self, r, ai, aj):
        ov = np.maximum(ai + aj - r, 0.0)
        return self.k * ov, 0.5 * self.k * ov ** 2

    def range(self, radius):
        return 2.0 * float(radius.max())


def test_a_central_pair_law_passes_and_is_a_full_plugin():
    check_interaction(SoftSpheres(), max_examples=6)


class OneSided(SoftSpheres):
    """Pushes i but forgets to push j back (Newton's third law broken)."""

    name = "one_sided"

    def forces(self, ctx, F, T):
        fij, _ = self._pairs(ctx)
        np.add.at(F, ctx.pi, fij)


class WrongEnergy(SoftSpheres):
    name = "wrong_energy"

    def law(self, r, ai, aj):
        f, u = super().law(r, ai, aj)
        return f, 2.0 * u


class LeakyCutoff(SoftSpheres):
    name = "leaky_cutoff"
    conservative = False

    def range(self, radius):
        return 2.0 * float(radius.max()) - 0.5  # declares less than the law's reach

    def _pairs(self, ctx):
        f, _ = self.law(ctx.dist, ctx.radius[ctx.pi], ctx.radius[ctx.pj])
        return -(f / ctx.dist)[:, None] * ctx.rij, None


@pytest.mark.parametrize("bad, match", [(OneSided(), "Newton"), (WrongEnergy(), "energy inconsistent"),
                                        (LeakyCutoff(), "beyond cutoff")])
def test_broken_plugins_are_caught(bad, match):
    with pytest.raises(AssertionError, match=match):
        check_interaction(bad, max_examples=4)
