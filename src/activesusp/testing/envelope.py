"""The stability envelope's cases (issue 6): compositions, the scene of one case and an
observer of the overlaps, shared by ``benchmarks/stability/run.py`` and
``tests/validation/test_stability.py``."""

from __future__ import annotations

import math

import numpy as np

#: the paper's full model and its ablations (MODEL.md section 4), active torque added per case
COMPOSITIONS = {
    "full": {"stokes_drag": {}, "lubrication": {}, "frictional_contact": {"mu": math.inf}},
    "contact_only": {"stokes_drag": {}, "frictional_contact": {"mu": math.inf}},
    "lubrication_only": {"stokes_drag": {}, "lubrication": {}, "normal_contact": {}},
}
#: the largest overlap a case may reach, relative to the smaller radius of the pair
OVERLAP_LIMIT = 0.05


def envelope_scene(comp, phi, torque, rate, n=500, strain=1.0, seed=1):
    """The Scene of one case: composition ``comp`` with T~_A = ``torque`` in simple shear."""
    from ..scene import Scene

    inter = dict(COMPOSITIONS[comp])
    inter["active_torque"] = {"torque": float(torque)}
    return Scene.from_dict({
        "system": {"n": n, "phi": phi, "seed": seed},
        "flow": {"kind": "simple_shear", "rate": float(rate)},
        "interactions": inter, "run": {"strain": strain},
    })


class GapMonitor:
    """Observer: the smallest surface gap h / min(a_i, a_j) over every step (negative = overlap)."""

    def __init__(self):
        self.min_gap = np.inf
        self.steps = 0

    @property
    def max_overlap(self) -> float:
        return max(0.0, -self.min_gap) if np.isfinite(self.min_gap) else 0.0

    def start(self, sim):
        pass

    def next_due(self, sim):
        # the fused steps report the largest overlap of every step they take
        # (FusedContactSteps.chunk_max_overlap), so this observer need not see each step
        return math.inf if sim.fast_path is not None else -math.inf

    def observe(self, sim):
        self.steps += 1
        fp = sim.fast_path
        if fp is not None and fp.chunk_max_overlap > 0.0:
            self.min_gap = min(self.min_gap, -fp.chunk_max_overlap)
        ctx = sim.ctx
        if ctx is not None and ctx.pi.shape[0]:
            ri, rj = ctx.radius[ctx.pi], ctx.radius[ctx.pj]
            self.min_gap = min(self.min_gap, float(np.min((ctx.dist - ri - rj) / np.minimum(ri, rj))))

    def finish(self, sim, status):
        pass
