"""Constant active torque on every particle."""

from __future__ import annotations

import math

import attrs
import numpy as np

from ..protocol import Protocol, to_protocol
from ..units import rotational_drag, torque_from_relative
from .base import Interaction


def _opt_protocol(v):
    return None if v is None else to_protocol(v)


@attrs.frozen
class ActiveTorqueSpec:
    """Parameters of the active torque.

    torque : relative torque T~_A = T_A,z / (6 pi eta0 a^3 gammadot) (signed; positive =
        counter-rotating, MODEL.md section 2), a number or a protocol table of strain/time.
    torque_abs : the torque T_A,z in units of force x a (for quiescent flow, where T~_A is
        undefined). Give exactly one of the two.
    """

    torque: Protocol | None = attrs.field(default=None, converter=_opt_protocol)
    torque_abs: Protocol | None = attrs.field(default=None, converter=_opt_protocol)

    def __attrs_post_init__(self):
        if (self.torque is None) == (self.torque_abs is None):
            raise ValueError(
                "interactions.active_torque: give exactly one of 'torque' (relative T~_A) or "
                "'torque_abs' (absolute, force x a; needed when the flow rate is zero)"
            )


class ActiveTorque(Interaction):
    r"""Active torque ``T_A e_z`` on every particle (MODEL.md section 4)::

        T_A,z = T~_A * 6 pi eta0 a^3 * gammadot     (a = reference radius)

    so that an isolated rotor in shear spins at ``gammadot (-1/2 + 3/4 T~_A)``.
    In quiescent flow give ``torque_abs`` instead.

    Example
    -------
    >>> from activesusp.interactions import ActiveTorque
    >>> ActiveTorque(torque=20.0).spec.torque(0.0, 0.0)
    20.0
    """

    name = "active_torque"
    Spec = ActiveTorqueSpec
    rhs = True

    def attach(self, sim):
        super().attach(sim)
        rate = getattr(sim.flow.spec, "rate", None)
        if self.spec.torque is not None and isinstance(rate, Protocol) and rate.is_constant and rate(0.0, 0.0) == 0.0:
            raise ValueError(
                "interactions.active_torque.torque is relative to the flow rate (T~_A = T_A / (6 pi eta0 a^3 "
                f"gammadot)), which is zero in flow '{sim.flow.name}': give interactions.active_torque.torque_abs "
                "(force x a) instead")

    def torque_z(self, ctx) -> float:
        if self.spec.torque_abs is not None:
            return self.spec.torque_abs(ctx.strain, ctx.time, getattr(ctx, "side", "right"))
        if ctx.rate == 0.0:
            raise ValueError(
                "interactions.active_torque.torque is relative to the flow rate, which is zero; "
                "give interactions.active_torque.torque_abs instead"
            )
        return torque_from_relative(self.spec.torque(ctx.strain, ctx.time, getattr(ctx, "side", "right")), ctx.rate)

    def forces(self, ctx, F, T):
        T += self.torque_z(ctx)

    def fused_kernel(self):
        return "torque" if type(self) is ActiveTorque else None

    def power(self, pk):
        """``P_active = T_A sum_k (Omega_k - Omega_inf)``."""
        return {"P_active": self.torque_z(pk.ctx) * float(np.sum(pk.delta.reshape(-1, 3)[:, 2]))}

    def surface_speed(self, ctx) -> float:
        """|T_A| / (8 pi eta0 a_min^2): the surface speed of the smallest free rotor."""
        a = float(ctx.radius.min()) if ctx.radius.shape[0] else 1.0
        return abs(self.torque_z(ctx)) * a / rotational_drag(a)

    def relative(self, ctx) -> float:
        tz = self.torque_z(ctx)
        return tz / (ctx.rate) if ctx.rate != 0.0 else math.nan

    def log(self, ctx):
        return {"torque_z": self.torque_z(ctx)}
