"""GSD trajectory writer (HOOMD schema, readable by gsd.hoomd, OVITO, freud).

Each frame holds (units: length a, time 1/|gammadot|, force 6 pi eta0 a^2 |gammadot|):

configuration
    ``box`` = ``[Lx, Ly, 0, xy, 0, 0]`` from :meth:`Box.to_gsd` (xy = Lees-Edwards offset / Ly),
    ``dimensions`` = 2, ``step``.
particles
    ``position`` (N,3) float32, z = 0: the position about the *lab origin* (the flow's
    zero-velocity line of simple shear, the stagnation point of planar extension), rotated by
    R and shifted by a lattice vector into the HOOMD box centred at the origin (fractional
    coordinates in [-1/2, 1/2)); ``image`` (N,3) counts that shift too, so
    ``position + image_x a1 + image_y a2`` is the simulation's unwrapped position (times R):
    continuous from frame to frame through every Lees-Edwards lattice reduction, and through
    every Kraynik-Reinelt remap once rotated back by R^T (``log/box/rotation``; R is the
    identity for Lees-Edwards cells). ``velocity`` (N,3), z = 0: the lab-frame velocity of
    the particle *at the written position* (an image displaced by h m moves at L h m more:
    under Lees-Edwards a particle written one box below moves gammadot Ly slower), in
    a |gammadot|. ``orientation`` the quaternion ``(cos(phi/2), 0, 0, sin(phi/2))`` of the
    angle phi about z (plus R's angle); the spin is ``log/particles/omega_z`` (the dynamics
    are overdamped: no ``angmom`` or ``moment_inertia`` is written, they would be zero or
    meaningless); ``diameter`` = 2 radius; ``typeid``/``types`` ("A", "B", ... per species).
bonds
    the current contacts from every interaction with ``bonds(sim)``: ``N``, ``group`` (M,2),
    ``types`` = ["contact"].
log
    ``particles/omega_z`` (N,) Omega_z [|gammadot|], ``particles/velocity`` (N,2) the first
    two components of ``particles/velocity`` [a |gammadot|], ``particles/omega_over_omega0``
    (N,) Omega_z / Omega_0 (NaN when Omega_0 is undefined, e.g. no active torque),
    ``bonds/normal_force``,
    ``bonds/tangential_force`` (M,) force magnitudes, ``box/rotation`` (2,2) the rotation R
    applied to positions/velocities/angles (identity for Lees-Edwards cells),
    ``simulation/velocity_gradient`` (2,2) the imposed L in the frame of the positions
    (R L R^T) [|gammadot|], ``simulation/strain``, ``simulation/time``, ``simulation/step``,
    ``simulation/rate``, ``simulation/omega0``. Every field with its units: docs/trajectory.md.

R maps a general (Kraynik-Reinelt) cell to the upper-triangular form GSD needs; multiply
by R^T to get back to lab coordinates.
"""

from __future__ import annotations

import math
import os

import gsd.fl
import gsd.hoomd
import numpy as np

from .common import Schedule, atomic_path, clock, collect_bonds, omega0, type_names


def make_frame(sim) -> gsd.hoomd.Frame:
    """The HOOMD-schema frame of the simulation's current state (see module docstring)."""
    st = sim.state
    box, R = st.box.to_gsd()
    n = st.n
    f = gsd.hoomd.Frame()
    f.configuration.step = int(st.step)
    f.configuration.dimensions = 2
    f.configuration.box = box
    # HOOMD boxes are centred at the origin: each particle is written at the lattice image of
    # its position in the centred cell (fractional coordinates in [-1/2, 1/2)) about the
    # *lab* origin, and its image flags count that shift, so position + image . (a1, a2) is
    # the simulation's unwrapped position, continuous through every lattice reduction
    h = st.box.h
    m = (st.box.fractional(st.pos) >= 0.5).astype(np.int64)
    xc = st.pos - m @ h.T
    # the velocity of that image (an image displaced by h m moves at L h m more)
    L = np.asarray(sim.flow.gradient(sim.rate), dtype=np.float64)
    vc = np.asarray(st.vel, dtype=np.float64) - m @ (L @ h).T
    pos = np.zeros((n, 3))
    pos[:, :2] = xc @ R.T
    vel3 = np.zeros((n, 3))
    vel3[:, :2] = vc @ R.T
    phi = np.asarray(st.angle, dtype=np.float64) + math.atan2(R[1, 0], R[0, 0])
    quat = np.zeros((n, 4))
    quat[:, 0], quat[:, 3] = np.cos(0.5 * phi), np.sin(0.5 * phi)
    img = np.zeros((n, 3), dtype=np.int32)
    img[:, :2] = st.image + m
    f.particles.N = n
    f.particles.position = pos
    f.particles.orientation = quat
    f.particles.diameter = 2.0 * st.radius
    f.particles.typeid = np.asarray(st.typeid, dtype=np.uint32)
    f.particles.types = type_names(st.typeid)
    f.particles.image = img
    f.particles.velocity = vel3
    pi, pj, fn, ft = collect_bonds(sim)
    f.bonds.N = int(pi.shape[0])
    f.bonds.types = ["contact"]
    f.bonds.typeid = np.zeros(pi.shape[0], dtype=np.uint32)
    f.bonds.group = np.stack([pi, pj], axis=1).astype(np.uint32).reshape(-1, 2)
    w0 = omega0(sim)
    omega = np.asarray(st.omega, dtype=np.float64)
    f.log = {
        "particles/omega_z": omega.copy(),
        "particles/velocity": vel3[:, :2].copy(),
        "particles/omega_over_omega0": omega / w0 if w0 != 0.0 else np.full(n, np.nan),
        "bonds/normal_force": fn,
        "bonds/tangential_force": ft,
        "box/rotation": np.ascontiguousarray(R, dtype=np.float64),
        "simulation/velocity_gradient": np.ascontiguousarray(R @ L @ R.T, dtype=np.float64),
        "simulation/strain": np.array([st.strain], dtype=np.float64),
        "simulation/time": np.array([st.time], dtype=np.float64),
        "simulation/step": np.array([st.step], dtype=np.int64),
        "simulation/rate": np.array([sim.rate], dtype=np.float64),
        "simulation/omega0": np.array([w0], dtype=np.float64),
    }
    return f


def _frame_steps(path: str) -> list[int]:
    """configuration/step of every frame (read chunk by chunk, not whole frames)."""
    steps = []
    with gsd.fl.open(path, "r") as f:
        for k in range(f.nframes):
            if f.chunk_exists(k, "configuration/step"):
                steps.append(int(f.read_chunk(k, "configuration/step")[0]))
            else:  # gsd: an absent chunk takes frame 0's value (or the default 0)
                steps.append(steps[0] if steps else 0)
    return steps


def _drop_frames_after(path: str, step: int) -> int | None:
    """Restart support: remove frames later than ``step`` (written after the checkpoint the
    run restarts from) by an atomic rewrite; return the step of the last frame kept."""
    steps = _frame_steps(path)
    if not steps or steps[-1] <= step:
        return steps[-1] if steps else None
    with gsd.hoomd.open(path, "r") as traj, atomic_path(path) as tmp, gsd.hoomd.open(tmp, "w") as out:
        for k, s in enumerate(steps):
            if s <= step:
                out.append(traj[k])
    kept = [s for s in steps if s <= step]
    return kept[-1] if kept else None


class GSDTrajectory:
    """Observer writing a frame at start, every ``every`` strain (time if quiescent) and at
    finish. Each frame is flushed, so the file stays valid if the process dies.

    ``mode="a"`` appends to an existing file (restart): frames later than the starting step
    are dropped first, and the starting state is not written twice.
    """

    def __init__(self, path, every: float | None, mode: str = "w"):
        if mode not in ("w", "a"):
            raise ValueError(f"GSDTrajectory mode={mode!r} must be 'w' or 'a'")
        self.path = os.fspath(path)
        self.schedule = Schedule(every)
        self.mode = mode
        self._file = None
        self._last_step = None
        self.frames_written = 0

    def start(self, sim) -> None:
        self._last_step = None
        if self.mode == "a" and os.path.exists(self.path) and os.path.getsize(self.path) > 0:
            self._last_step = _drop_frames_after(self.path, sim.state.step)
        self._file = gsd.hoomd.open(self.path, self.mode)
        appending = self.mode == "a"
        self.mode = "a"  # a later run() of the same simulation continues this file
        self.schedule.reset(clock(sim))
        if not appending:  # a continued trajectory keeps its schedule: no off-grid frame at the restart
            self.write(sim)

    def write(self, sim) -> None:
        """Append the current state (unless this step is already the last frame)."""
        if self._last_step == sim.state.step:
            return
        self._file.append(make_frame(sim))
        self._file.flush()
        self._last_step = sim.state.step
        self.frames_written += 1

    def next_due(self, sim) -> float:
        """The output clock at which :meth:`observe` next writes (for the fused steps)."""
        return self.schedule.threshold()

    def observe(self, sim) -> None:
        if self.schedule.due(clock(sim)):
            self.write(sim)

    def finish(self, sim, status: str) -> None:
        if self._file is None:
            return
        try:
            if status != "interrupted":  # the end of the run, or the last good state of a failed one;
                self.write(sim)          # an interrupted run resumes on the same schedule (checkpoint only)
        finally:
            self._file.close()
            self._file = None
