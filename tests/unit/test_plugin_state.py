"""A stateful third-party plugin written from docs/plugins.md is advanced exactly once per step
under either integrator (the core snapshots and restores its state around the predictor), and
a run never changes the State it was given (issue 15's two bugs)."""

from __future__ import annotations

import numpy as np
import pytest

from activesusp import IntegratorSpec, SimpleShear, Simulation, State, StokesDrag
from activesusp.interactions import ActiveTorque, FrictionalContact, Interaction, Lubrication


class Counter(Interaction):
    """Counts its advances in an attribute and in state.extra, as a plugin author would."""

    name = "counter"
    stateful = True

    def attach(self, sim):
        super().attach(sim)
        self.count = 0
        sim.state.extra.setdefault("counter.n", np.zeros(1))

    def advance(self, ctx, ctx_new, delta, dt):
        self.count += 1
        self.sim.state.extra["counter.n"] = self.sim.state.extra["counter.n"] + 1.0


@pytest.mark.parametrize("integrator", ["pc", "euler"])
def test_a_stateful_plugin_is_advanced_once_per_step(integrator):
    c = Counter()
    sim = Simulation(State.random(30, 0.3, seed=1), SimpleShear(rate=1.0), [StokesDrag(), ActiveTorque(torque=5.0), c],
                     integrator=IntegratorSpec(integrator=integrator))
    sim.run(steps=10)
    assert c.count == 10 and sim.state.extra["counter.n"][0] == 10.0


def test_a_run_does_not_change_the_state_it_was_given():
    s0 = State.random(80, 0.5, seed=3)
    before = s0.copy()
    keys = set(s0.extra)

    def run():
        sim = Simulation(s0, SimpleShear(rate=1.0), [StokesDrag(), Lubrication(), FrictionalContact(mu=1.0),
                                                     ActiveTorque(torque=20.0)])
        sim.run(strain=0.2)
        return sim

    a = run()
    assert set(s0.extra) == keys  # no stiffness, histories or neighbour list left behind
    for f in ("pos", "radius", "angle", "vel", "omega", "image"):
        np.testing.assert_array_equal(getattr(s0, f), getattr(before, f))
    assert (s0.step, s0.strain, s0.time) == (0, 0.0, 0.0)
    b = run()  # the second simulation from the same State is the first one again
    np.testing.assert_array_equal(a.state.pos, b.state.pos)
    assert a.state.extra["frictional_contact.k"].tolist() == b.state.extra["frictional_contact.k"].tolist()


@pytest.mark.parametrize("attrs_, method, fix", [
    ({"rhs": False}, "forces", "set rhs = True"),
    ({"pairwise": False}, "pair_forces", "set pairwise = True"),
    ({"stateful": False}, "advance", "set stateful = True"),
    ({}, "resistance", "set one_body_resistance or pair_resistance = True"),
])
def test_a_plugin_that_would_silently_do_nothing_is_refused(attrs_, method, fix):
    from activesusp.plugins import Registry

    body = {"name": "quiet", method: lambda self, *a: None, **attrs_}
    cls = type("Quiet", (Interaction,), body)
    with pytest.raises(TypeError, match=f"Quiet defines {method}\\(\\).*{fix}"):
        Registry("interaction", Interaction).add(cls)
    with pytest.raises(TypeError, match=fix):
        Simulation(State.random(20, 0.3, seed=1), SimpleShear(rate=1.0), [StokesDrag(), cls()])
