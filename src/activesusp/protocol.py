"""Time protocols: a parameter as a function of strain or time (MODEL.md section 3).

A protocol value in a scene is either a number (constant) or a table::

    torque = {of = "strain", kind = "steps", at = [0, 40], values = [140, 25.12]}
    rate   = {of = "time", kind = "ramp", at = [0, 10], values = [1, -1]}

``steps`` holds ``values[k]`` from ``at[k]`` until ``at[k+1]`` (piecewise constant); ``ramp``
interpolates linearly between the points and holds the end values outside them.
"""

from __future__ import annotations

import math
from typing import Any

import attrs
import numpy as np


@attrs.frozen
class Protocol:
    """A scalar as a function of strain or time: constant, piecewise constant, or ramp."""

    values: tuple = attrs.field(converter=lambda v: tuple(float(x) for x in v))
    at: tuple = attrs.field(default=(0.0,), converter=lambda v: tuple(float(x) for x in v))
    kind: str = attrs.field(default="steps", validator=attrs.validators.in_(("steps", "ramp")))
    of: str = attrs.field(default="strain", validator=attrs.validators.in_(("strain", "time")))

    def __attrs_post_init__(self):
        if len(self.values) == 0 or len(self.values) != len(self.at):
            raise ValueError(
                f"protocol 'at' ({len(self.at)} points) and 'values' ({len(self.values)}) must be "
                "non-empty and of equal length"
            )
        if any(b <= a for a, b in zip(self.at, self.at[1:])):
            raise ValueError(f"protocol 'at'={list(self.at)} must be strictly increasing")
        if not all(math.isfinite(v) for v in self.values + self.at):
            raise ValueError("protocol values must be finite")

    @classmethod
    def constant(cls, value: float) -> "Protocol":
        return cls(values=(value,))

    @property
    def is_constant(self) -> bool:
        return len(self.values) == 1

    def __call__(self, strain: float, time: float, side: str = "right") -> float:
        """The value at ``strain`` (or ``time``). At a breakpoint of ``steps`` it is the new
        value (``side="right"``, the default) or the old one (``side="left"``, the limit
        from below: what the corrector of a step that ends on the breakpoint uses)."""
        x = strain if self.of == "strain" else time
        if self.is_constant:
            return self.values[0]
        if self.kind == "ramp":
            return float(np.interp(x, self.at, self.values))
        k = int(np.searchsorted(self.at, x, side=side)) - 1
        return self.values[max(k, 0)]

    def breakpoints(self) -> tuple:
        """The strains (or times) at which the value changes discontinuously."""
        return self.at[1:] if self.kind == "steps" else ()

    def next_breakpoint(self, strain: float, time: float) -> float | None:
        """The first breakpoint strictly ahead of this protocol's clock (``strain`` or
        ``time``), None if none is left."""
        x = strain if self.of == "strain" else time
        return next((b for b in self.breakpoints() if b > x), None)

    def to_toml(self) -> Any:
        if self.is_constant:
            return self.values[0]
        return {"of": self.of, "kind": self.kind, "at": list(self.at), "values": list(self.values)}


def to_protocol(value) -> Protocol:
    """Converter used by specs: a number, a Protocol, or a table as above."""
    if isinstance(value, Protocol):
        return value
    if isinstance(value, bool):
        raise TypeError("expected a number or a protocol table, got a boolean")
    if isinstance(value, (int, float)):
        return Protocol.constant(float(value))
    if isinstance(value, dict):
        unknown = set(value) - {"values", "at", "kind", "of"}
        if unknown:
            raise ValueError(f"unknown protocol key(s) {sorted(unknown)}; allowed: of, kind, at, values")
        if "values" not in value:
            raise ValueError("a protocol table needs 'values' (and 'at')")
        return Protocol(**value)
    raise TypeError(f"expected a number or a protocol table, got {type(value).__name__}")
