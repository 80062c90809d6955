"""A test-only interaction: forces and torques given by a Python callable.

Validation tests drive particles with a prescribed load (a constant push along the line of
centres, a shear load on a contact, ...) and compare the motion with a closed form. This
class is that load, written once::

    ExternalLoad(lambda ctx: (F, T))   # F (N, 2), T (N,) added to the right-hand side

It is not registered as a plugin (it has no serializable parameters): construct it in
Python and pass it to :class:`activesusp.Simulation`.
"""

from __future__ import annotations

from ..interactions import Interaction


class ExternalLoad(Interaction):
    """Adds the forces (N, 2) and torques (N,) that ``load(ctx)`` returns (test only)."""

    name = "external_load"
    rhs = True

    def __init__(self, load):
        super().__init__()
        self.load = load

    def forces(self, ctx, F, T):
        f, tq = self.load(ctx)
        F += f
        T += tq
