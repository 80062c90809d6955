"""The fused step of diagonal contact scenes (activesusp.fastpath, _kernels/fused.py) against
its reference, the generic :meth:`Simulation.step`: the same trajectory to round-off, the
same observer rows, the same failures, and every exceptional step handed over.

The generic path is the NumPy reference here: it calls the same contact kernels through the
plugin interface, one Python step at a time (``Simulation(..., fast_path=False)``).
"""

from __future__ import annotations

import math
import os

import numpy as np
import pytest

from activesusp import fastpath
from activesusp.scene import Scene
from activesusp.simulation import SimulationError

# round-off grows slowly along a contact trajectory (a position difference of one ulp is
# amplified by k_n / drag ~ 2000 in the next velocities); after a few hundred steps the two
# paths differ by ~1e-12 a. A logic difference (a missed term, a stretch not rotated, a
# step taken with another dt) shows at 1e-4 or more after a single step.
ATOL = 1e-8
#: without JIT (CI's kernel run) the sparse solve runs in Python: one lubricated trajectory
#: covers its code; the other lubricated cases run compiled only
NOJIT = os.environ.get("NUMBA_DISABLE_JIT", "0") == "1"
slow_without_jit = pytest.mark.skipif(NOJIT, reason="lubricated scene in pure Python (covered by one case)")


def scene(contact="frictional_contact", n=80, phi=0.5, torque=20.0, rate=1.0, run=None, flow=None, radii=None,
          lubrication=None, **cparams):
    inter = {"stokes_drag": {}, **({"lubrication": lubrication} if lubrication is not None else {}),
             contact: dict(cparams), "active_torque": {"torque": torque}}
    if flow == "quiescent":
        inter["active_torque"] = {"torque_abs": torque}
    return Scene.from_dict({
        "system": {"n": n, "phi": phi, "seed": 3, **({"radii": radii} if radii else {})},
        "flow": {"kind": "quiescent"} if flow == "quiescent" else {"kind": flow or "simple_shear", "rate": rate},
        "interactions": inter, "run": {"time" if flow == "quiescent" else "strain": 1.0, **(run or {})},
    })


def pair(sc, observers=()):
    fused = sc.build_simulation(observers=list(observers))
    generic = sc.build_simulation()
    generic.fast_path = None
    assert fused.fast_path is not None, fused.fast_path_skipped
    return fused, generic


def assert_same_state(a, b, contact):
    sa, sb = a.state, b.state
    assert sa.step == sb.step
    assert sa.time == pytest.approx(sb.time, rel=1e-12, abs=1e-14)
    assert sa.strain == pytest.approx(sb.strain, rel=1e-12, abs=1e-14)
    np.testing.assert_array_equal(sa.image, sb.image)
    np.testing.assert_allclose(sa.pos, sb.pos, rtol=0, atol=ATOL)
    np.testing.assert_allclose(sa.box.h, sb.box.h, rtol=1e-13, atol=1e-13)
    np.testing.assert_allclose(sa.angle, sb.angle, rtol=0, atol=ATOL)
    np.testing.assert_allclose(sa.vel, sb.vel, rtol=0, atol=1e-5)  # = pos-sensitive forces / drag
    np.testing.assert_allclose(sa.omega, sb.omega, rtol=0, atol=1e-5)
    np.testing.assert_allclose(a.delta, b.delta, rtol=0, atol=1e-5)
    np.testing.assert_allclose(sa.extra[f"{contact}.k"], sb.extra[f"{contact}.k"], rtol=1e-10)
    if contact == "frictional_contact":
        ka, kb = sa.extra[f"{contact}.keys"], sb.extra[f"{contact}.keys"]
        np.testing.assert_array_equal(ka, kb)
        np.testing.assert_allclose(sa.extra[f"{contact}.stretch"], sb.extra[f"{contact}.stretch"], rtol=0, atol=ATOL)
        if f"{contact}.sliding" in sb.extra:  # the implicit springs' lagged Coulomb set and dashpot step
            np.testing.assert_array_equal(sa.extra[f"{contact}.sliding"], sb.extra[f"{contact}.sliding"])
            assert sa.extra[f"{contact}.dt"][0] == pytest.approx(sb.extra[f"{contact}.dt"][0], rel=1e-10)


CASES = {
    "friction mu=inf, auto": dict(contact="frictional_contact", mu=math.inf),
    "friction mu=0.3 (sliding)": dict(contact="frictional_contact", mu=0.3),
    "friction, fixed stiffness": dict(contact="frictional_contact", kn=3000.0, stiffness="fixed"),
    "normal contact": dict(contact="normal_contact"),
    "negative rate, torque -60": dict(contact="frictional_contact", rate=-1.0, torque=-60.0),
    "dense phi=0.7": dict(contact="frictional_contact", phi=0.7, mu=1.0),
    "bidisperse 1 : 1.4": dict(contact="frictional_contact", radii=[1.0, 1.4], mu=1.0),
    "springs scaled by the mean radius (unit radii)": dict(contact="frictional_contact", mu=1.0,
                                                            stiffness_scaling="mean_radius"),
}


STUDY = dict(damping="relaxation_time", relaxation_time=1e-3, stiffness_scaling="mean_radius")
#: lubricated scenes: the sparse solve (block LDL^T) inside the compiled loop
LUBRICATED = {
    "lubricated, friction mu=1 (the demo)": dict(contact="frictional_contact", mu=1.0, lubrication={}),
    "lubricated, mu=inf": dict(contact="frictional_contact", mu=math.inf, lubrication={}),
    "lubricated, the study's contact model": dict(contact="frictional_contact", mu=1.0, lubrication={}, **STUDY),
    "lubricated, the study's model with t_n = 0": dict(contact="frictional_contact", mu=1.0, lubrication={},
                                                        damping="relaxation_time", relaxation_time=0.0),
    "lubricated, normal contact, delta 1e-2": dict(contact="normal_contact", lubrication={"delta": 1e-2}),
    "lubricated, bidisperse 1 : 1.4, torque -60": dict(contact="frictional_contact", mu=1.0, lubrication={},
                                                       radii=[1.0, 1.4], torque=-60.0),
    "lubricated, dense phi=0.7": dict(contact="frictional_contact", mu=1.0, lubrication={}, phi=0.7),
    "the study's dashpot without lubrication": dict(contact="frictional_contact", mu=1.0, **STUDY),
    "lubricated, the study's model, no slip bound": dict(contact="frictional_contact", mu=1.0, lubrication={},
                                                         run={"slip_bound": False}, **STUDY),
    # the implicit tangential springs (tangential_springs = "implicit"): the lagged Coulomb set and the
    # dashpot k_t dt in the assembled matrix; phi 0.7 with mu 1 has contacts sliding and sticking again
    "implicit springs, the study's model, dense phi=0.7": dict(contact="frictional_contact", mu=1.0, lubrication={},
                                                              phi=0.7, tangential_springs="implicit", **STUDY),
    "implicit springs, lubricated, mu=0.3, bidisperse": dict(contact="frictional_contact", mu=0.3, lubrication={},
                                                             radii=[1.0, 1.4], tangential_springs="implicit"),
    "implicit springs, the study's model, planar extension": dict(contact="frictional_contact", mu=1.0,
                                                                  lubrication={}, flow="planar_extension",
                                                                  tangential_springs="implicit", **STUDY),
}
CASES["friction mu=0.3, no slip bound"] = dict(contact="frictional_contact", mu=0.3, run={"slip_bound": False})
#: planar extension (Kraynik-Reinelt cells; strain 1 crosses one period, 0.962: a reduction)
EXTENSION = {
    "planar extension, friction mu=1": dict(contact="frictional_contact", mu=1.0, flow="planar_extension"),
    "planar extension, negative rate, torque -60": dict(contact="frictional_contact", mu=1.0, rate=-1.0,
                                                        torque=-60.0, flow="planar_extension"),
    "lubricated, the study's model, planar extension": dict(contact="frictional_contact", mu=1.0, lubrication={},
                                                            flow="planar_extension", **STUDY),
}
LUBRICATED["lubricated, the study's model, planar extension"] = EXTENSION[
    "lubricated, the study's model, planar extension"]
CASES.update(EXTENSION)
CASES.update(LUBRICATED)
COVERED_WITHOUT_JIT = "lubricated, the study's contact model"


@pytest.mark.parametrize("case", [pytest.param(c, marks=slow_without_jit) if c in LUBRICATED and c != COVERED_WITHOUT_JIT
                                  else c for c in CASES])
def test_fused_trajectory_matches_generic(case):
    kw = dict(CASES[case])
    contact = kw["contact"]
    a, b = pair(scene(**kw))
    a.run(strain=0.12)
    b.run(strain=0.12)
    assert a.state.step > 60
    assert_same_state(a, b, contact)
    # the fused loop took the steps (not the generic path throughout)
    assert a.fast_path.steps >= 0.8 * a.state.step, a.fast_path.handed_over


def test_kraynik_reinelt_reduction_is_handed_over():
    """Planar extension through a whole Kraynik-Reinelt period (Hencky strain 0.962): the step
    that reaches it is the generic one (the cell is re-written and the images mapped there),
    the rest compiled, and the trajectory is the generic path's to round-off."""
    from activesusp.flows.planar_extension import PERIOD, cell_strain, is_kr_cell

    a, b = pair(scene(mu=1.0, flow="planar_extension", n=60))
    a.run(strain=1.1 * PERIOD)
    b.run(strain=1.1 * PERIOD)
    assert_same_state(a, b, "frictional_contact")
    over = a.fast_path.handed_over
    assert over.get("Kraynik-Reinelt reduction", 0) >= 1, over
    assert a.fast_path.steps >= 0.9 * a.state.step
    # the cell was reduced: a KR cell again, its strain back below a period
    assert is_kr_cell(a.state.box.h)
    assert abs(cell_strain(a.state.box.h)) < 0.2 * PERIOD


def test_fused_with_fixed_dt_and_quiescent_flow():
    sc = scene(flow="quiescent", torque=15.0, run={"dt": 2e-4})
    a, b = pair(sc)
    a.run(time=0.05)
    b.run(time=0.05)
    assert a.state.step == 250
    assert_same_state(a, b, "frictional_contact")
    assert a.fast_path.steps >= 240


def test_lees_edwards_reduction_is_handed_over_and_rebuilds_stay_compiled():
    """Past strain 1/2 the tilt is reduced (a generic step); the neighbour list is rebuilt
    between two compiled calls by the generic step's rule; the trajectories still agree."""
    a, b = pair(scene(n=60, torque=5.0))
    a.run(strain=0.7)
    b.run(strain=0.7)
    assert_same_state(a, b, "frictional_contact")
    over = a.fast_path.handed_over
    assert over.get("Lees-Edwards reduction", 0) >= 1
    assert a.fast_path.rebuilds >= 1 and over.get("neighbour list rebuild", 0) == 0
    assert over.get("shortened last step", 0) >= 1
    assert abs(a.state.box.h[0, 1]) <= 0.5 * a.state.box.h[0, 0]


@pytest.mark.parametrize("lubrication", [None, pytest.param({}, marks=slow_without_jit)], ids=["contact", "lubricated"])
def test_observer_schedules_and_rows_are_the_same(tmp_path, lubrication):
    from activesusp.observe import Checkpointer, RheologyTable

    sc = scene(n=60, lubrication=lubrication)
    ta, tb = RheologyTable(tmp_path / "a.csv", 0.01), RheologyTable(tmp_path / "b.csv", 0.01)
    a = sc.build_simulation(observers=[ta, Checkpointer(tmp_path / "a.npz", 0.02)])
    b = sc.build_simulation(observers=[tb])
    b.fast_path = None
    a.run(strain=0.1)
    b.run(strain=0.1)
    ra = np.genfromtxt(tmp_path / "a.csv", delimiter=",", names=True)
    rb = np.genfromtxt(tmp_path / "b.csv", delimiter=",", names=True)
    assert ra.dtype.names == rb.dtype.names
    np.testing.assert_array_equal(ra["step"], rb["step"])  # written after the same steps
    assert len(ra) == 11
    for name in ra.dtype.names:
        np.testing.assert_allclose(ra[name], rb[name], rtol=1e-6, atol=1e-9, err_msg=name)
    assert a.fast_path.steps > 0.8 * a.state.step


def test_observer_without_next_due_sees_every_step():
    seen = []

    class EveryStep:
        def start(self, sim):
            pass

        def observe(self, sim):
            seen.append((sim.state.step, sim.ctx.step, sim.ctx.dt))

        def finish(self, sim, status):
            pass

    a, b = pair(scene(n=60), observers=[EveryStep()])
    a.run(steps=40)
    b.run(steps=40)
    assert [s[0] for s in seen] == list(range(1, 41))
    assert [s[1] for s in seen] == list(range(0, 40))  # ctx: the start of the step just taken
    assert all(s[2] > 0 for s in seen)
    assert_same_state(a, b, "frictional_contact")


@pytest.mark.parametrize("lubrication", [None, pytest.param({}, marks=slow_without_jit)], ids=["contact", "lubricated"])
def test_restart_continues_bit_for_bit(tmp_path, lubrication):
    """Chunk boundaries (observers, checkpoints) do not change the arithmetic: a run split
    in two equals the run in one piece exactly."""
    a = scene(n=60, lubrication=lubrication).build_simulation()
    a.run(strain=0.1)
    b = scene(n=60, lubrication=lubrication).build_simulation()
    b.run(steps=37)  # (a run to a strain would end on a shortened step: another sequence)
    b.run(strain=0.1)
    np.testing.assert_array_equal(a.state.pos, b.state.pos)
    np.testing.assert_array_equal(a.state.extra["frictional_contact.stretch"], b.state.extra["frictional_contact.stretch"])
    assert a.state.step == b.state.step


@pytest.mark.parametrize("lubrication", [None, pytest.param({}, marks=slow_without_jit)], ids=["contact", "lubricated"])
def test_hard_overlap_failure_is_the_generic_diagnostic(lubrication):
    """Soft fixed springs under a strong torque: the overlap passes the hard bound; the
    fused loop hands the step over, so the error (kind, step, particles, text) is the
    generic path's."""
    sc = scene(n=60, phi=0.6, torque=140.0, kn=20.0, stiffness="fixed", lubrication=lubrication)
    a, b = pair(sc)
    with pytest.raises(SimulationError) as ea:
        a.run(strain=1.0)
    with pytest.raises(SimulationError) as eb:
        b.run(strain=1.0)
    assert ea.value.kind == eb.value.kind == "overlap"
    assert ea.value.step == eb.value.step
    assert ea.value.particles == eb.value.particles
    assert str(ea.value) == str(eb.value)


def test_a_failed_solve_in_the_compiled_loop_is_the_generic_diagnostic():
    """The compiled loop checks its sparse solve as DirectSolver does (residual under
    check_tol): an impossible tolerance fails the check, the step goes to the generic path,
    and its solver raises the diagnostic, naming the residual and check_tol."""
    a, b = pair(scene(n=60, lubrication={}))
    for s in (a, b):
        s.solver.check_tol = 1e-300
    with pytest.raises(SimulationError) as ea:
        a.run(strain=0.05)
    with pytest.raises(SimulationError) as eb:
        b.run(strain=0.05)
    assert ea.value.kind == eb.value.kind == "solver"
    assert "check_tol" in str(ea.value) and str(ea.value) == str(eb.value)
    assert a.fast_path.steps == 0 and a.fast_path.handed_over.get(
        "non-finite velocities or a failed solve", 0) == 1


def test_gap_monitor_sees_the_fused_steps():
    from activesusp.testing.envelope import GapMonitor

    ma, mb = GapMonitor(), GapMonitor()
    sc = scene(n=60, torque=60.0)
    a = sc.build_simulation(observers=[ma])
    b = sc.build_simulation(observers=[mb])
    b.fast_path = None
    a.run(strain=0.1)
    b.run(strain=0.1)
    assert a.fast_path.steps > 0.8 * a.state.step
    assert mb.max_overlap > 0.002  # in contact
    # the fused loop reports the end of every step; the generic monitor sees every start
    # (a superset of the generic monitor's instants, the same trajectory to round-off)
    assert ma.max_overlap >= mb.max_overlap - 1e-9
    assert ma.max_overlap == pytest.approx(mb.max_overlap, rel=0.05)


@pytest.mark.parametrize("change, reason", [
    ({"interactions": {"stokes_drag": {}, "lubrication": {}, "frictional_contact": {}},
      "run": {"strain": 1.0, "solver": "cg"}}, "iterative"),
    ({"interactions": {"stokes_drag": {}, "frictional_contact": {"gamma_n": 1.0}}}, "contact dashpots"),
    ({"interactions": {"stokes_drag": {}, "lubrication": {}, "frictional_contact": {"gamma_t": 1.0}}},
     "contact dashpots"),
    ({"system": {"n": 60, "phi": 0.5, "seed": 3, "radii": [1.0, 1.4]},
      "interactions": {"stokes_drag": {}, "frictional_contact": {"stiffness_scaling": "mean_radius"}}}, "mean radius"),
    ({"run": {"strain": 1.0, "integrator": "euler"}}, "predictor-corrector"),
    ({"flow": {"kind": "simple_shear", "rate": {"of": "strain", "kind": "ramp", "at": [0, 1], "values": [1.0, -1.0]}}},
     "ramp protocol"),
])
def test_scenes_that_keep_the_generic_step(change, reason):
    d = {"system": {"n": 60, "phi": 0.5, "seed": 3}, "flow": {"kind": "simple_shear", "rate": 1.0},
         "interactions": {"stokes_drag": {}, "frictional_contact": {}, "active_torque": {"torque": 20.0}},
         "run": {"strain": 1.0}}
    d.update(change)
    sim = Scene.from_dict(d).build_simulation()
    assert sim.fast_path is None
    assert reason in sim.fast_path_skipped


PROTOCOLS = {
    # the study's switch: a strong torque weakened at a strain (MODEL.md section 3)
    "torque steps of strain": ({"active_torque": {"torque": {"of": "strain", "kind": "steps", "at": [0, 0.04, 0.09],
                                                             "values": [60.0, 10.0, -20.0]}}}, None, 2),
    # the rate reversed at a time: the relative torque follows the rate
    "rate steps of time, reversed": ({}, {"of": "time", "kind": "steps", "at": [0, 0.05], "values": [1.0, -0.5]}, 1),
}


@pytest.mark.parametrize("lubricated", [False, pytest.param(True, marks=slow_without_jit)])
@pytest.mark.parametrize("case", list(PROTOCOLS))
def test_piecewise_constant_protocols_stay_compiled_and_land_on_their_breakpoints(case, lubricated):
    """Between two breakpoints a steps protocol is constant: the compiled loop runs with its
    values and hands the step that lands on a breakpoint to the generic step (which sets the
    clock on it exactly); the trajectory is the generic path's to round-off."""
    inter, rate, crossed = PROTOCOLS[case]
    data = {"system": {"n": 80, "phi": 0.5, "seed": 3},
            "flow": {"kind": "simple_shear", "rate": rate if rate is not None else 1.0},
            "interactions": {"stokes_drag": {}, **({"lubrication": {}} if lubricated else {}),
                             "frictional_contact": {"mu": 1.0, **(STUDY if lubricated else {})},
                             "active_torque": {"torque": 20.0}, **inter},
            "run": {"strain": 1.0}}
    a, b = pair(Scene.from_dict(data))
    a.run(strain=0.12)
    b.run(strain=0.12)
    assert_same_state(a, b, "frictional_contact")
    assert a.fast_path.handed_over.get("protocol breakpoint") == crossed, a.fast_path.handed_over
    assert a.fast_path.steps >= 0.8 * a.state.step, a.fast_path.handed_over
    # the run did cross them: the values at the end are the last segment's
    for _, p in a.protocols:
        assert p(a.state.strain, a.state.time) == p.values[-1]


def test_fast_path_off_by_argument():
    from activesusp import Simulation

    base = scene(n=60).build_simulation()
    sim = Simulation(base.state, base.flow, base.interactions, fast_path=False)
    assert sim.fast_path is None and sim.fast_path_skipped == "fast_path=False"
    assert fastpath.ineligible(base) is None


def test_a_changed_integrator_takes_the_generic_step():
    from activesusp import IntegratorSpec

    sim = scene(n=60).build_simulation()
    sim.integrator = IntegratorSpec(integrator="euler")
    sim.run(steps=20)
    assert sim.fast_path.steps == 0


@pytest.mark.parametrize("lubrication", [None, pytest.param({}, marks=slow_without_jit)])
def test_the_slip_bound_only_shortens_steps_and_both_paths_drop_it_alike(lubrication):
    """run.slip_bound = false leaves out the contacts' slip speed from the step's speed, so each
    step is at least as long as with it (the same state, the same other bounds) and over a window
    where contacts slide the run takes fewer steps; the compiled and generic steps agree."""
    kw = dict(contact="frictional_contact", mu=1.0, phi=0.6, lubrication=lubrication)
    on = scene(**kw).build_simulation()
    off = scene(**kw, run={"slip_bound": False}).build_simulation()
    assert on.integrator.slip_bound and not off.integrator.slip_bound
    on.run(strain=0.1)
    off.run(strain=0.1)
    assert off.state.step < on.state.step
    # a single step from one state: the bound without slip is the longer one
    a = scene(**kw).build_simulation(state=on.state)
    b = scene(**kw, run={"slip_bound": False}).build_simulation(state=on.state)
    a.fast_path = b.fast_path = None
    a.step()
    b.step()
    assert b.state.time - on.state.time >= (a.state.time - on.state.time) * (1 - 1e-12)


def test_the_kernels_kr_period_is_the_flows():
    """The compiled loop keeps its own copy of the Kraynik-Reinelt period (numba reads module
    constants): it must be the flow's, or the loop would reduce at another strain."""
    from activesusp._kernels.fused import KR_PERIOD
    from activesusp.flows.planar_extension import PERIOD

    assert KR_PERIOD == PERIOD


@slow_without_jit
def test_a_reused_factor_gives_the_same_trajectory_on_both_paths():
    """DirectSolver(reuse=k): the predictor's solve by CG preconditioned with the start's factor.
    The compiled and generic steps take the same solves (reused or fallen back alike) and the
    same trajectory; and it is the trajectory of the direct solves to the CG tolerance."""
    from activesusp.solve import DirectSolver

    sc = scene(**{**LUBRICATED["lubricated, the study's contact model"], "phi": 0.6})
    a, b = pair(sc)
    for s in (a, b):
        s.solver = DirectSolver("blockldl", reuse=8)
    direct = sc.build_simulation()
    direct.solver = DirectSolver("blockldl", reuse="never")
    for s in (a, b, direct):
        s.run(strain=0.05)
    assert a.state.step > 30
    assert a.fast_path.steps >= 0.8 * a.state.step, a.fast_path.handed_over
    assert a.solver.reused > 0.5 * a.state.step  # the predictor's solves reused the factor
    assert (a.solver.reused, a.solver.reuse_fallbacks) == (b.solver.reused, b.solver.reuse_fallbacks)
    assert_same_state(a, b, "frictional_contact")
    assert direct.solver.reused == 0 and direct.state.step == a.state.step
    np.testing.assert_allclose(a.state.pos, direct.state.pos, rtol=0, atol=1e-8)


def test_reuse_auto_keeps_the_factorization_where_it_is_cheap():
    """At phi 0.5 (little fill) the pattern's estimate says a reused factor cannot pay; and the
    default solver does not reuse at all."""
    from activesusp.solve import DirectSolver

    sim = scene(**LUBRICATED["lubricated, the study's contact model"]).build_simulation()
    assert sim.solver.reuse == "never" and not sim.solver.reuses_factor
    sim.solver = DirectSolver("blockldl", reuse="auto")
    sim.run(strain=0.02)
    assert sim.solver.reuse_limit() == 0 and sim.solver.reused == 0 and sim.solver.reuse_fallbacks == 0
