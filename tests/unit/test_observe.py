"""Observers (GSD trajectory, rheology table, checkpoints, progress bar) and the snapshot."""

from __future__ import annotations

import io
import math
import os
import sys
from types import SimpleNamespace

import gsd.hoomd
import numpy as np
import pytest

from activesusp import ActiveTorque, Box, Quiescent, SimpleShear, State
from activesusp.interactions import Interaction
from activesusp.observe import (
    Checkpointer, GSDTrajectory, ProgressBar, RheologyTable, Schedule, TableColumnsError,
    load_checkpoint, omega0, omega_scale, save_checkpoint,
)


class LogInter(Interaction):
    """A stand-in interaction with a log and (optionally) contacts (the other hooks: the
    Interaction defaults)."""

    def __init__(self, name, logs=None, bonds=None):
        super().__init__()
        self.name = name
        self._logs = logs or {}
        if bonds is not None:
            self.bonds = lambda sim: bonds

    def log(self, ctx):
        return dict(self._logs)


class FakeSim:
    """The attributes observers read from a Simulation; ``advance`` fakes a step."""

    def __init__(self, state, flow=None, interactions=()):
        self.state = state
        self.flow = flow if flow is not None else SimpleShear(rate=1.0)
        self.interactions = list(interactions)
        self.ctx = None
        self.wall_time = 0.0
        self.steps_run = 0
        self.delta = np.zeros(3 * state.n)

    @property
    def rate(self):
        return self.flow.rate(self.state.strain, self.state.time)

    def context(self):
        st = self.state
        return SimpleNamespace(dt=0.0, strain=st.strain, time=st.time, rate=self.rate, step=st.step)

    def advance(self, dt, rng):
        st = self.state
        ctx = self.context()
        ctx.dt = dt
        inc = self.flow.strain_increment(self.rate, dt)
        h = st.box.h.copy()
        h[0, 1] += self.rate * dt * h[1, 1]
        new = State(pos=st.box.cartesian(st.box.fractional(st.pos)), radius=st.radius,
                    box=Box(h), typeid=st.typeid, angle=st.angle + rng.normal(size=st.n),
                    vel=rng.normal(size=(st.n, 2)), omega=rng.normal(size=st.n), image=st.image,
                    time=st.time + dt, strain=st.strain + inc, step=st.step + 1, extra=st.extra)
        self.state, self.ctx = new, ctx
        self.steps_run += 1


def make_state(n=24, seed=0, xy=0.3, extra=True):
    rng = np.random.default_rng(seed)
    box = Box.rectangle(20.0, 16.0, xy)
    st = State(pos=box.cartesian(rng.random((n, 2))), radius=rng.choice([1.0, 1.4], n), box=box,
               typeid=rng.integers(0, 2, n).astype(np.int32), angle=rng.uniform(-3, 3, n),
               vel=rng.normal(size=(n, 2)), omega=rng.normal(10.0, 3.0, n),
               image=rng.integers(-3, 4, (n, 2)))
    if extra:
        st.extra = {"contact.xi": rng.normal(size=(7, 2)), "contact.keys": np.arange(7, dtype=np.int64)}
    return st


BONDS = (np.array([0, 3, 5]), np.array([1, 4, 9]), np.array([1.0, 2.5, 0.2]), np.array([0.1, 0.0, 0.3]))


def sheared_sim(**kw):
    inter = [ActiveTorque(torque=20.0), LogInter("contacts", {"z": 2.0}, BONDS)]
    return FakeSim(make_state(**kw), interactions=inter)


def run(sim, observers, steps, dt, seed=1):
    rng = np.random.default_rng(seed)
    history = {sim.state.step: sim.state}
    for o in observers:
        o.start(sim)
    for _ in range(steps):
        sim.advance(dt, rng)
        history[sim.state.step] = sim.state
        for o in observers:
            o.observe(sim)
    for o in observers:
        o.finish(sim, "completed")
    return history


# -- schedule and Omega_0 ------------------------------------------------------------------------
def test_schedule_continues_from_current_clock():
    s = Schedule(0.1)
    s.reset(0.25)
    assert not s.due(0.29)
    assert s.due(0.3 - 1e-13)
    assert s.next == pytest.approx(0.4)
    assert not Schedule(None).due(1e9)


def test_omega0_and_fallbacks():
    sim = sheared_sim()
    assert omega0(sim) == pytest.approx(-0.5 + 20.0 / (4.0 / 3.0))
    plain = FakeSim(make_state(), flow=SimpleShear(rate=-2.0))
    assert math.isnan(omega0(plain))
    assert omega_scale(plain)[0] == 2.0
    assert omega_scale(FakeSim(make_state(), flow=Quiescent()))[0] == 1.0


# -- GSD trajectory --------------------------------------------------------------------------------
def test_gsd_frames_match_state(tmp_path):
    path = tmp_path / "traj.gsd"
    sim = sheared_sim()
    hist = run(sim, [GSDTrajectory(path, every=0.1)], steps=7, dt=0.04)
    w0 = omega0(sim)
    with gsd.hoomd.open(path, "r") as traj:
        steps = [int(f.configuration.step) for f in traj]
        assert steps == [0, 3, 5, 7]  # start, strain 0.12, 0.2, finish at 0.28
        for f in traj:
            st = hist[int(f.configuration.step)]
            assert f.configuration.dimensions == 2
            np.testing.assert_allclose(f.configuration.box[:3], [st.box.lx, st.box.ly, 0.0], rtol=1e-6)
            assert f.configuration.box[3] == pytest.approx(st.box.xy, rel=1e-6)
            pos = f.particles.position
            assert np.all(pos[:, 2] == 0)
            # about the lab origin, in the centred box: the image written is st.pos - h m
            m = (st.box.fractional(st.pos) >= 0.5).astype(np.int64)
            np.testing.assert_allclose(pos[:, :2], st.pos - m @ st.box.h.T, atol=2e-5)
            frac = st.box.fractional(np.asarray(pos[:, :2], dtype=np.float64))
            assert np.all(frac >= -0.5 - 1e-6) and np.all(frac < 0.5 + 1e-6)
            q = f.particles.orientation
            ang = 2 * np.arctan2(q[:, 3], q[:, 0])
            np.testing.assert_allclose(np.angle(np.exp(1j * (ang - st.angle))), 0, atol=1e-6)
            np.testing.assert_allclose(f.particles.diameter, 2 * st.radius)
            assert f.particles.types == ["A", "B"]
            np.testing.assert_array_equal(f.particles.typeid, st.typeid)
            np.testing.assert_array_equal(f.particles.image[:, :2], st.image + m)
            log = f.log
            np.testing.assert_array_equal(log["particles/omega_z"], st.omega)
            # the velocity of the image written (under shear an image one box lower moves
            # gammadot Ly slower), also as the standard 3-vector
            L = sim.flow.gradient(sim.rate)
            vc = st.vel - m @ (L @ st.box.h).T
            np.testing.assert_allclose(log["particles/velocity"], vc, rtol=0, atol=1e-12)
            np.testing.assert_allclose(f.particles.velocity[:, :2], vc, rtol=1e-6, atol=1e-5)
            assert np.all(f.particles.velocity[:, 2] == 0)
            np.testing.assert_array_equal(log["simulation/velocity_gradient"], L)
            np.testing.assert_allclose(log["particles/omega_over_omega0"], st.omega / w0)
            assert log["simulation/strain"][0] == st.strain and log["simulation/time"][0] == st.time
            assert log["simulation/step"][0] == st.step
            np.testing.assert_array_equal(log["box/rotation"], np.eye(2))
            assert f.bonds.N == 3 and f.bonds.types == ["contact"]
            np.testing.assert_array_equal(f.bonds.group, np.stack(BONDS[:2], 1))
            np.testing.assert_array_equal(log["bonds/normal_force"], BONDS[2])
            np.testing.assert_array_equal(log["bonds/tangential_force"], BONDS[3])


def test_gsd_append_continues_and_drops_later_frames(tmp_path):
    path = tmp_path / "traj.gsd"
    sim = sheared_sim()
    hist = run(sim, [GSDTrajectory(path, every=0.1)], steps=7, dt=0.04)
    # restart from the state at step 5 (as if from a checkpoint): frame 7 is dropped, 5 not repeated
    sim.state = hist[5]
    run(sim, [GSDTrajectory(path, every=0.1, mode="a")], steps=4, dt=0.04, seed=2)
    with gsd.hoomd.open(path, "r") as traj:
        steps = [int(f.configuration.step) for f in traj]
        strains = [float(f.log["simulation/strain"][0]) for f in traj]
    assert steps == [0, 3, 5, 8, 9]  # old 7 dropped; next trigger strain 0.3 -> step 8; finish 9
    assert np.all(np.diff(strains) > 0)


def test_gsd_quiescent_schedules_in_time(tmp_path):
    path = tmp_path / "q.gsd"
    sim = FakeSim(make_state(xy=0.0), flow=Quiescent())
    run(sim, [GSDTrajectory(path, every=0.5)], steps=5, dt=0.3)
    with gsd.hoomd.open(path, "r") as traj:
        assert [int(f.configuration.step) for f in traj] == [0, 2, 4, 5]
        assert np.all(np.isnan(traj[0].log["particles/omega_over_omega0"]))
        assert traj[0].bonds.N == 0


# -- checkpoints ----------------------------------------------------------------------------------
def _assert_same_state(a, b):
    for k in ("pos", "radius", "typeid", "angle", "vel", "omega", "image"):
        x, y = getattr(a, k), getattr(b, k)
        assert x.dtype == y.dtype and x.shape == y.shape and x.tobytes() == y.tobytes(), k
    assert a.box.h.tobytes() == b.box.h.tobytes()
    assert (a.time, a.strain, a.step) == (b.time, b.strain, b.step)
    assert a.extra.keys() == b.extra.keys()
    for k in a.extra:
        assert a.extra[k].dtype == b.extra[k].dtype and a.extra[k].tobytes() == b.extra[k].tobytes()


def test_checkpoint_round_trip_is_exact(tmp_path):
    st = make_state()
    st.time, st.strain, st.step = 0.1 + 0.2, 1 / 3, 12345
    meta = {"scene": {"phi": 0.4}, "note": "x"}
    save_checkpoint(tmp_path / "ck.npz", st, meta)
    back, meta2 = load_checkpoint(tmp_path / "ck.npz")
    _assert_same_state(st, back)
    assert meta2 == meta


@pytest.mark.parametrize("where", ["savez", "replace"])
def test_checkpoint_is_atomic(tmp_path, monkeypatch, where):
    path = tmp_path / "ck.npz"
    old = make_state(seed=1)
    save_checkpoint(path, old, {"v": 1})

    def broken_savez(f, **data):
        f.write(b"PK\x03\x04 half a zip")
        raise OSError("disk full")

    def broken_replace(src, dst):
        raise OSError("power cut")

    if where == "savez":
        monkeypatch.setattr(np, "savez", broken_savez)
    else:
        monkeypatch.setattr(os, "replace", broken_replace)
    with pytest.raises(OSError):
        save_checkpoint(path, make_state(seed=2), {"v": 2})
    monkeypatch.undo()
    back, meta = load_checkpoint(path)
    _assert_same_state(old, back)
    assert meta == {"v": 1}
    assert os.listdir(tmp_path) == ["ck.npz"]


def test_checkpointer_writes_at_interval_and_finish(tmp_path):
    path = tmp_path / "ck.npz"
    sim = sheared_sim()
    ck = Checkpointer(path, every=0.1, meta=lambda s: {"target": 1.0})
    ck.start(sim)
    assert load_checkpoint(path)[0].step == 0
    rng = np.random.default_rng(0)
    for _ in range(3):
        sim.advance(0.04, rng)
        ck.observe(sim)
    assert load_checkpoint(path)[0].step == 3
    sim.advance(0.01, rng)
    ck.finish(sim, "interrupted")
    st, meta = load_checkpoint(path)
    _assert_same_state(sim.state, st)
    assert meta["status"] == "interrupted" and meta["target"] == 1.0 and meta["steps_run"] == 4


# -- rheology table -------------------------------------------------------------------------------
def test_table_columns_and_rows(tmp_path):
    path = tmp_path / "rheology.csv"
    sim = sheared_sim()
    table = RheologyTable(path, every=0.1)
    table.add_source(lambda: {"stress.xy": 0.5})
    run(sim, [table], steps=7, dt=0.04)
    text = open(path).read()
    assert not text.startswith("#")
    data = np.genfromtxt(path, delimiter=",", names=True, deletechars="")
    assert list(data.dtype.names) == ["step", "time", "strain", "dt", "active_torque.torque_z",
                                      "contacts.z", "stress.xy"]
    np.testing.assert_array_equal(data["step"], [0, 3, 5])
    np.testing.assert_allclose(data["strain"], [0.0, 0.12, 0.2])
    np.testing.assert_allclose(data["dt"], [0.0, 0.04, 0.04])
    np.testing.assert_allclose(data["active_torque.torque_z"], 20.0)
    assert np.all(data["stress.xy"] == 0.5)


def test_table_late_new_key_is_an_error(tmp_path):
    sim = sheared_sim()
    inter = sim.interactions[1]
    table = RheologyTable(tmp_path / "r.csv", every=0.01)
    table.start(sim)
    inter._logs["late"] = 1.0
    sim.advance(0.04, np.random.default_rng(0))
    with pytest.raises(TableColumnsError, match=r"new: \['contacts.late'\]"):
        table.observe(sim)
    table.finish(sim, "failed")


def test_table_append_checks_header_and_drops_later_rows(tmp_path):
    path = tmp_path / "r.csv"
    sim = sheared_sim()
    hist = run(sim, [RheologyTable(path, every=0.1)], steps=7, dt=0.04)
    sim.state = hist[3]
    run(sim, [RheologyTable(path, every=0.1, mode="a")], steps=4, dt=0.03)
    data = np.genfromtxt(path, delimiter=",", names=True, deletechars="")
    np.testing.assert_array_equal(data["step"], [0, 3, 6])  # old row 5 dropped; new trigger 0.2 at 6
    sim.interactions[1]._logs = {"other": 1.0}
    bad = RheologyTable(path, every=0.1, mode="a")
    with pytest.raises(TableColumnsError, match="existing header"):
        bad.start(sim)
    bad.finish(sim, "failed")


# -- progress bar ---------------------------------------------------------------------------------
def test_progress_bar_disabled_without_tty(monkeypatch):
    monkeypatch.setattr(sys, "stderr", io.StringIO())
    bar = ProgressBar(1.0)
    assert not bar.enabled
    sim = sheared_sim()
    bar(sim)
    bar.close()
    assert sys.stderr.getvalue() == ""
    with ProgressBar(1.0, enabled=True) as on:
        sim.advance(0.5, np.random.default_rng(0))
        on(sim)
    assert "strain" in sys.stderr.getvalue()


# -- snapshot --------------------------------------------------------------------------------------
def test_snapshot_png_and_coloured_pixels(tmp_path):
    from matplotlib.backends.backend_agg import FigureCanvasAgg

    from activesusp.observe import SnapshotAtEnd
    from activesusp.plot import snapshot

    sim = sheared_sim(n=60)
    sim.state.pos[0] = [0.3, 8.0]  # a disk across the left face: drawn with its image
    SnapshotAtEnd(tmp_path / "snapshot.png").finish(sim, "completed")
    png = tmp_path / "snapshot.png"
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and png.stat().st_size > 10_000
    assert os.listdir(tmp_path) == ["snapshot.png"]

    ax = snapshot(sim.state, omega0=omega0(sim), bonds=BONDS)
    canvas = FigureCanvasAgg(ax.figure)
    canvas.draw()
    img = np.asarray(canvas.buffer_rgba())[..., :3].astype(int)
    corners = ax.transData.transform(sim.state.box.cartesian([[0.2, 0.2], [0.8, 0.8]]))
    (x0, y0), (x1, y1) = corners
    H = img.shape[0]
    region = img[int(H - y1):int(H - y0), int(x0):int(x1)]
    saturated = (region.max(-1) - region.min(-1)) > 60
    assert saturated.mean() > 0.05
    assert len(ax.collections[0].get_offsets()) > sim.state.n  # periodic images drawn

    # a frame written by GSDTrajectory draws too (its own omega0, bonds and box)
    run(sim, [GSDTrajectory(tmp_path / "t.gsd", every=None)], steps=1, dt=0.01)
    with gsd.hoomd.open(tmp_path / "t.gsd") as traj:
        axf = snapshot(traj[-1], color_by="typeid")
    assert len(axf.collections) == 2  # disks and bonds


def test_general_cell_positions_are_rotated(tmp_path):
    th = 0.3
    R = np.array([[np.cos(th), -np.sin(th)], [np.sin(th), np.cos(th)]])
    st = make_state(xy=0.2)
    st = State(pos=st.pos @ R.T, radius=st.radius, box=Box(R @ st.box.h), angle=st.angle)
    sim = FakeSim(st)
    run(sim, [GSDTrajectory(tmp_path / "g.gsd", every=None)], steps=0, dt=0.0)
    with gsd.hoomd.open(tmp_path / "g.gsd") as traj:
        f = traj[0]
    Rg = f.log["box/rotation"]
    np.testing.assert_allclose(Rg, R.T, atol=1e-12)
    np.testing.assert_allclose(f.configuration.box[[0, 1, 3]], [20.0, 16.0, 0.2], rtol=1e-6)
    back, _ = st.box.wrap(f.particles.position[:, :2] @ Rg)  # R^T x_gsd, back into the cell
    np.testing.assert_allclose(back, st.pos, atol=5e-5)


def test_observers_with_a_real_simulation_and_restart(tmp_path):
    from activesusp import IntegratorSpec, Simulation, StokesDrag

    def observers(mode):
        return [GSDTrajectory(tmp_path / "t.gsd", 0.01, mode), RheologyTable(tmp_path / "r.csv", 0.005, mode),
                Checkpointer(tmp_path / "ck.npz", 0.01)]

    inter = [StokesDrag(), ActiveTorque(torque=20.0)]
    fixed = IntegratorSpec(dt=0.0025)
    sim = Simulation(State.random(30, 0.3, seed=3), SimpleShear(rate=1.0), inter, fixed,
                     observers=observers("w"))
    sim.run(strain=0.02)
    st, meta = load_checkpoint(tmp_path / "ck.npz")
    assert meta["status"] == "completed" and st.step == sim.state.step
    sim2 = Simulation(st, SimpleShear(rate=1.0), inter, fixed, observers=observers("a"))
    sim2.run(strain=0.04)
    with gsd.hoomd.open(tmp_path / "t.gsd") as traj:
        steps = [int(f.configuration.step) for f in traj]
        strains = [float(f.log["simulation/strain"][0]) for f in traj]
    assert steps == sorted(set(steps)) and steps[0] == 0 and steps[-1] == sim2.state.step
    assert steps == [0, 4, 8, 12, 16] and strains[-1] == pytest.approx(0.04)
    data = np.genfromtxt(tmp_path / "r.csv", delimiter=",", names=True, deletechars="")
    np.testing.assert_array_equal(data["step"], [0, 2, 4, 6, 8, 10, 12, 14, 16])
    np.testing.assert_allclose(data["active_torque.torque_z"], 20.0)


def _drag_only_frames(tmp_path, flow, torque, seed, every, strain):
    """The GSD frames of a drag + torque scene (no relative motion: the particles follow the
    flow exactly) and, per frame, (its box as h, the unwrapped positions in its frame)."""
    from activesusp import Simulation, StokesDrag

    path = tmp_path / "traj.gsd"
    sim = Simulation(State.random(n=60, phi=0.3, seed=seed), flow, [StokesDrag(), torque],
                     observers=[GSDTrajectory(path, every=every)])
    sim.run(strain=strain)
    with gsd.hoomd.open(path, "r") as traj:
        frames = list(traj)
    out = []
    for f in frames:
        lx, ly, _, xy = (float(v) for v in f.configuration.box[:4])
        hg = np.array([[lx, xy * ly], [0.0, ly]])
        u = f.particles.position[:, :2].astype(np.float64) + f.particles.image[:, :2].astype(np.float64) @ hg.T
        out.append((hg, u))
    return sim, frames, out


def test_gsd_unwrapped_positions_are_continuous_through_lattice_reductions(tmp_path):
    """Drag and torque only: no particle moves relative to the flow, so every unwrapped GSD
    position (position + image . (a1, a2) of its frame's box) must follow the affine motion
    x(t) = x(0) + gamma(t) (y(0), 0) exactly (to float32), through the Lees-Edwards lattice
    reductions at strain 0.5, 1.5 and 2.5. The convention before (positions about the cell
    centre) jumped by Lx/2 at every reduction."""
    sim, frames, boxes = _drag_only_frames(tmp_path, SimpleShear(rate=1.0), ActiveTorque(torque=20.0), 4, 0.25, 3.0)
    assert len(frames) == 13
    xys = [hg[0, 1] / hg[1, 1] for hg, _ in boxes]
    unwrapped = [u for _, u in boxes]
    lx = boxes[0][0][0, 0]
    assert sum(b < a for a, b in zip(xys, xys[1:])) == 3  # three lattice reductions (the tilt drops)
    u0 = unwrapped[0]
    for f, u in zip(frames, unwrapped):
        gamma = float(f.log["simulation/strain"][0])
        expected = u0 + gamma * np.stack([u0[:, 1], np.zeros(len(u0))], axis=1)
        np.testing.assert_allclose(u, expected, rtol=0, atol=2e-4 * (1.0 + gamma) * lx)
    # the project's reader gives back the simulation's wrapped state and velocities
    from activesusp.analysis.frames import Frame

    back = Frame.from_gsd(frames[-1])
    np.testing.assert_allclose(back.pos, sim.state.pos, atol=1e-4)
    np.testing.assert_allclose(back.vel, sim.state.vel, atol=1e-9)


def test_gsd_lab_positions_are_continuous_through_kraynik_reinelt_remaps(tmp_path):
    """Planar extension, drag and torque only: R^T (position + image . (a1, a2)) of every frame
    (its own box and rotation) follows the affine motion X(t) = exp(L t) X(0) exactly (to
    float32) through the Kraynik-Reinelt remaps, although the written box and R jump there."""
    from activesusp import PlanarExtension

    sim, frames, boxes = _drag_only_frames(tmp_path, PlanarExtension(rate=1.0), ActiveTorque(torque_abs=5.0), 5,
                                           0.2, 2.4)
    lxs = [hg[0, 0] for hg, _ in boxes]
    lab = [u @ np.asarray(f.log["box/rotation"], dtype=np.float64) for f, (_, u) in zip(frames, boxes)]  # R^T u
    assert sum(b < a - 1e-6 for a, b in zip(lxs, lxs[1:])) >= 2  # the cell was remapped twice on the way
    for f, x in zip(frames, lab):
        t = float(f.log["simulation/time"][0])
        expected = lab[0] * np.exp([t, -t])
        np.testing.assert_allclose(x, expected, rtol=0, atol=2e-4 * np.exp(t) * 30)


def test_freud_msd_of_the_gsd_equals_the_simulations_own_unwrapped_displacements(tmp_path):
    """freud (the community's MSD) unwraps the GSD's positions with its image flags and box;
    its MSD equals the one of the simulation's own unwrapped positions (quiescent flow, a fixed
    box; co-rotating rotors orbit each other through the lubrication films)."""
    freud = pytest.importorskip("freud")
    from activesusp import FrictionalContact, Lubrication, Simulation, StokesDrag

    st = State.random(n=60, phi=0.5, seed=6)
    path = tmp_path / "traj.gsd"
    own = {}

    class Record:
        def start(self, sim):
            own[sim.state.step] = sim.state.unwrapped().copy()

        def observe(self, sim):
            own[sim.state.step] = sim.state.unwrapped().copy()

        def finish(self, sim, status):
            pass

    sim = Simulation(st, Quiescent(), [StokesDrag(), Lubrication(), FrictionalContact(), ActiveTorque(torque_abs=20.0)],
                     observers=[GSDTrajectory(path, every=0.1), Record()])
    sim.run(time=1.0)
    with gsd.hoomd.open(path, "r") as traj:
        frames = list(traj)
    assert len(frames) == 11
    pos = np.stack([f.particles.position for f in frames]).astype(np.float64)
    img = np.stack([f.particles.image for f in frames])
    box = freud.box.Box.from_box(frames[0].configuration.box, dimensions=2)
    msd_freud = freud.msd.MSD(box, mode="direct").compute(pos, img).msd
    mine = np.stack([own[int(f.configuration.step)] for f in frames])
    # freud's "direct" mode: the mean squared displacement from the first frame
    msd_own = np.array([np.mean(np.sum((m - mine[0]) ** 2, axis=1)) for m in mine])
    assert msd_own[-1] > 0.5  # the particles moved (by more than the float32 resolution, by far)
    np.testing.assert_allclose(msd_freud, msd_own, rtol=1e-4, atol=1e-6)
