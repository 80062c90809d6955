"""The ``electrostatic`` interaction and its pluggy registration (entry-point group
``activesusp``: ``electrostatic = "activesusp_electrostatic.plugin"``)."""

from __future__ import annotations

import math

import attrs
import numpy as np

from activesusp.hookspecs import hookimpl
from activesusp.interactions import Interaction

from . import kernels as K


def _finite(instance, attribute, value):
    if not math.isfinite(value):
        raise ValueError(f"interactions.electrostatic.{attribute.name} must be finite, got {value}")


@attrs.frozen
class ElectrostaticSpec:
    """Parameters of the screened electrostatic repulsion.

    amplitude : F_R >= 0, the force at contact between two reference spheres (a_i = a_j = a),
        in units of 6 pi eta0 a^2 |gammadot| (the ratio of F_R to the viscous force sets
        the onset stress of shear thickening in Mari et al. 2014).
    debye_length : lambda > 0, the screening (Debye) length, in units of a.
    cutoff_lengths : > 0, the cutoff gap in Debye lengths, h_cut = cutoff_lengths * lambda
        (default 5: the unshifted force has decayed to exp(-5) = 0.7 % of its contact value).
    """

    amplitude: float = attrs.field(converter=float, validator=[_finite, attrs.validators.ge(0.0)])
    debye_length: float = attrs.field(converter=float, validator=[_finite, attrs.validators.gt(0.0)])
    cutoff_lengths: float = attrs.field(
        default=5.0, converter=float, validator=[_finite, attrs.validators.gt(0.0)]
    )

    @property
    def cutoff_gap(self) -> float:
        """h_cut = cutoff_lengths * debye_length (units of a)."""
        return self.cutoff_lengths * self.debye_length


class Electrostatic(Interaction):
    r"""Screened (Debye-Hueckel) electric double-layer repulsion between charged spheres.

    With gap ``h = r - a_i - a_j``, ``n_ij`` the unit vector from i to j, the reduced radius
    ``abar = 2 a_i a_j / (a_i + a_j)`` (= a for equal spheres) and ``h_c`` the cutoff gap::

        F_ij = -F_R abar [exp(-h / lambda) - exp(-h_c / lambda)] n_ij      0 < h < h_c
        F_ij = -F_R abar [1 - exp(-h_c / lambda)] n_ij                     h <= 0
        F_ij = 0                                                           h >= h_c

    (force on i exerted by j; ``F_ji = -F_ij``). This is the repulsion ``F_R exp(-h/lambda)``
    used for dense non-Brownian suspensions by Mari, Seto, Morris & Denn, J. Rheol. 58, 1693
    (2014), with the size dependence of the Derjaguin approximation for unequal spheres:
    the force between two spheres is ``2 pi R_eff`` times the interaction energy per unit
    area of two flat plates, ``R_eff = a_i a_j / (a_i + a_j)`` (B. V. Derjaguin, Kolloid-Z.
    69, 155 (1934)); for weakly overlapping double layers that energy decays as
    ``exp(-h / lambda)`` (J. N. Israelachvili, *Intermolecular and Surface Forces*, 3rd ed.,
    Academic Press (2011), ch. 14). The amplitude is normalised so that for ``a_i = a_j = 1``
    the contact force is ``F_R``.

    Cutoff: the force is shifted by its value at ``h_c = cutoff_lengths * lambda`` so that it
    vanishes continuously there (the shift changes the force by ``exp(-cutoff_lengths)``
    relative to contact, 0.7 % for the default 5). Overlap (``h <= 0``) is the business of
    the contact plugins; there the force is held at its contact value (continuous, bounded).
    The potential energy ``U = int_h^{h_c} |F| dh'`` is exact for this force
    (:mod:`activesusp_electrostatic.kernels`); the force is central, so it exerts no torque.

    Units: F_R in ``6 pi eta0 a^2 |gammadot|``, lambda in a, energies in
    ``6 pi eta0 a^3 |gammadot|``. ``log`` reports ``pairs`` (pairs with ``h < h_c``) and
    ``energy``.

    Example
    -------
    >>> from activesusp_electrostatic import Electrostatic
    >>> es = Electrostatic(amplitude=1.0, debye_length=0.02)
    >>> round(es.cutoff(np.array([1.0, 1.4])), 6)
    2.9
    """

    name = "electrostatic"
    Spec = ElectrostaticSpec
    rhs = True
    pairwise = True
    conservative = True  # a pair potential: its absorbed power is the rate of energy()

    def _params(self):
        s = self.spec
        return s.amplitude, s.debye_length, s.cutoff_gap

    def cutoff(self, radius):
        return 2.0 * float(np.max(radius)) + self.spec.cutoff_gap

    def forces(self, ctx, F, T):
        K.electrostatic_forces(ctx.pi, ctx.pj, ctx.rij, ctx.dist, ctx.radius, *self._params(), F)

    def pair_forces(self, ctx, delta=None):
        """Force on i exerted by j for every listed pair, (P, 2) (zero beyond the cutoff)."""
        return K.electrostatic_pair_forces(ctx.pi, ctx.pj, ctx.rij, ctx.dist, ctx.radius, *self._params())

    def potential_energy(self, ctx) -> float:
        """Total potential energy of the listed pairs (units 6 pi eta0 a^3 |gammadot|)."""
        return K.electrostatic_energy(ctx.pi, ctx.pj, ctx.dist, ctx.radius, *self._params())[0]

    def energy(self, ctx) -> float:
        """The stored energy for the power balance (:meth:`potential_energy`)."""
        return self.potential_energy(ctx)

    def log(self, ctx):
        energy, count = K.electrostatic_energy(ctx.pi, ctx.pj, ctx.dist, ctx.radius, *self._params())
        return {"pairs": float(count), "energy": energy}


@hookimpl
def activesusp_register_interactions(registry):
    registry.add(Electrostatic)
