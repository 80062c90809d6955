"""The neighbour-list skin: a performance knob (simulation.default_skin) that must not change
the dynamics."""

from __future__ import annotations

import numpy as np
import pytest

from activesusp.scene import Scene
from activesusp.simulation import default_skin


def _scene(phi, n=120, lubrication=True, skin=None):
    inter = {"stokes_drag": {}, "frictional_contact": {"mu": 1.0}, "active_torque": {"torque": 20.0}}
    if lubrication:
        inter["lubrication"] = {}
    run = {"strain": 1.0, **({"skin": skin} if skin is not None else {})}
    return Scene.from_dict({"system": {"n": n, "phi": phi, "seed": 2}, "flow": {"kind": "simple_shear", "rate": 1.0},
                            "interactions": inter, "run": run})


def test_the_default_skin_shrinks_where_the_factorization_dominates():
    assert default_skin(False, 3000, 0.7) == 0.3  # no pair resistance: no factorization
    assert default_skin(True, 500, 0.5) == 0.2
    assert default_skin(True, 3000, 0.6) == 0.1
    assert default_skin(True, 500, 0.7) == 0.1  # small N: the list builds' ordering weighs more
    assert default_skin(True, 3000, 0.7) == 0.05
    assert _scene(0.6).build_simulation().skin == 0.1  # from the state's area fraction
    assert _scene(0.6, lubrication=False).build_simulation().skin == 0.3
    assert _scene(0.6, skin=0.25).build_simulation().skin == 0.25  # a scene's own skin wins


@pytest.mark.parametrize("fast", [True, False])
def test_the_trajectory_does_not_depend_on_the_skin(fast):
    """Every pair within the interaction range is listed at any skin, so two skins give the
    same trajectory up to the round-off of another factorization order."""
    a = _scene(0.6, skin=0.3).build_simulation()
    b = _scene(0.6, skin=0.05).build_simulation()
    for s in (a, b):
        if not fast:
            s.fast_path = None
        s.run(strain=0.05)
    assert a.state.step == b.state.step > 20
    assert a.neighbors.n_builds < b.neighbors.n_builds  # the small skin rebuilt more often
    np.testing.assert_allclose(a.state.pos, b.state.pos, rtol=0, atol=1e-9)
    np.testing.assert_allclose(a.state.omega, b.state.omega, rtol=0, atol=1e-7)
