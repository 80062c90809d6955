"""Frames for analysis: one plain container for a State, a ``gsd.hoomd.Frame`` or a run's
trajectory, plus the geometry every analysis shares (periodic pairs, block averages).

A :class:`Frame` holds lab-frame arrays (units: length a, time 1/|gammadot|):

    box : Box (Lees-Edwards h = [[Lx, xy Ly], [0, Ly]])
    pos (N,2) wrapped centres (fractional coordinates in [0, 1)), radius (N,), typeid (N,)
    vel (N,2) lab velocity, omega (N,) Omega_z, omega0 (Omega_0, NaN if undefined)
    bonds (M,2) int contacts or None when unknown, fn/ft (M,) force magnitudes
    strain, time, step, rate

Only the files of a run directory are needed (``trajectory.gsd``), so runs made before the
analysis existed can be analysed.
"""

from __future__ import annotations

import math
from contextlib import contextmanager
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ..box import Box


@dataclass
class Frame:
    box: Box
    pos: np.ndarray
    radius: np.ndarray
    typeid: np.ndarray = None
    vel: np.ndarray = None
    omega: np.ndarray = None
    omega0: float = math.nan
    bonds: np.ndarray | None = None
    fn: np.ndarray | None = None
    ft: np.ndarray | None = None
    strain: float = 0.0
    time: float = 0.0
    step: int = 0
    rate: float = 0.0
    extra: dict = field(default_factory=dict)

    def __post_init__(self):
        self.pos, _ = self.box.wrap(np.asarray(self.pos, dtype=np.float64))
        self.radius = np.asarray(self.radius, dtype=np.float64)
        n = self.radius.shape[0]
        self.typeid = np.zeros(n, np.int32) if self.typeid is None else np.asarray(self.typeid)
        self.vel = np.zeros((n, 2)) if self.vel is None else np.asarray(self.vel, dtype=np.float64)
        self.omega = np.zeros(n) if self.omega is None else np.asarray(self.omega, dtype=np.float64)

    @property
    def n(self) -> int:
        return int(self.radius.shape[0])

    @property
    def area_fraction(self) -> float:
        return float(np.pi * np.sum(self.radius**2) / self.box.area)

    @property
    def y(self) -> np.ndarray:
        """Height of each wrapped centre in [0, Ly) (invariant under the Lees-Edwards tilt)."""
        return self.box.fractional(self.pos)[:, 1] * self.box.ly

    # constructors ------------------------------------------------------------------------
    @classmethod
    def from_state(cls, state, bonds=None, rate: float = 0.0, omega0: float = math.nan) -> "Frame":
        """From an :class:`activesusp.State`; ``bonds`` = (pi, pj[, fn, ft]) if known."""
        b = fn = ft = None
        if bonds is not None:
            b = np.stack([np.asarray(bonds[0]), np.asarray(bonds[1])], 1).astype(np.int64).reshape(-1, 2)
            fn = np.asarray(bonds[2], dtype=np.float64) if len(bonds) > 2 else np.zeros(len(b))
            ft = np.asarray(bonds[3], dtype=np.float64) if len(bonds) > 3 else np.zeros(len(b))
        return cls(box=state.box.copy(), pos=state.pos, radius=state.radius, typeid=state.typeid,
                   vel=state.vel, omega=state.omega, omega0=omega0, bonds=b, fn=fn, ft=ft,
                   strain=state.strain, time=state.time, step=state.step, rate=rate)

    @classmethod
    def from_simulation(cls, sim) -> "Frame":
        from ..observe.common import collect_bonds, omega0

        return cls.from_state(sim.state, collect_bonds(sim), rate=sim.rate, omega0=omega0(sim))

    @classmethod
    def from_gsd(cls, f) -> "Frame":
        """From a ``gsd.hoomd.Frame`` written by :class:`activesusp.observe.GSDTrajectory`.

        GSD positions are about the lab origin in the box centred there, rotated by R
        (``log/box/rotation``, identity for Lees-Edwards): lab = R^T position, wrapped back
        into the cell [0, 1)^2, and the velocity of that image shifted back by L (the
        ``simulation/velocity_gradient`` of the frame). Files written before that key existed
        held positions about the cell centre: lab = R^T (position + (a1 + a2)/2)."""
        lx, ly, _, xy = (float(v) for v in f.configuration.box[:4])
        log = f.log or {}
        R = np.asarray(log.get("box/rotation", np.eye(2)), dtype=np.float64).reshape(2, 2)
        gbox = Box.rectangle(lx, ly, xy)
        n = int(f.particles.N)
        box = Box(R.T @ gbox.h)
        p = np.asarray(f.particles.position, dtype=np.float64)[:, :2]
        grad = log.get("simulation/velocity_gradient")
        if grad is None:  # the convention before: about the cell centre, inside the cell
            x = (p + gbox.h @ [0.5, 0.5]) @ R
            shift_v = np.zeros((n, 2))
        else:
            xl = p @ R
            x, _ = box.wrap(xl)
            Lg = np.asarray(grad, dtype=np.float64).reshape(2, 2)
            shift_v = (x - xl) @ (R.T @ Lg @ R).T  # the image written moved at L (x_l - x) less

        def scalar(key, default):
            v = log.get(key)
            return float(np.ravel(v)[0]) if v is not None and np.size(v) else default

        vel = log.get("particles/velocity")
        vel = np.zeros((n, 2)) if vel is None else np.asarray(vel, dtype=np.float64).reshape(n, 2) @ R + shift_v
        omega = np.asarray(log.get("particles/omega_z", np.zeros(n)), dtype=np.float64)
        bonds = fn = ft = None
        m = int(f.bonds.N)
        fnl = log.get("bonds/normal_force")
        # a frame whose bond chunks are missing falls back to frame 0's in gsd: check lengths
        if fnl is not None and len(np.ravel(fnl)) == m:
            bonds = np.asarray(f.bonds.group, dtype=np.int64).reshape(m, 2)
            fn = np.asarray(fnl, dtype=np.float64).ravel()
            ft = np.asarray(log.get("bonds/tangential_force", np.zeros(m)), dtype=np.float64).ravel()
        return cls(box=box, pos=x, radius=np.asarray(f.particles.diameter, dtype=np.float64) / 2,
                   typeid=np.asarray(f.particles.typeid), vel=vel, omega=omega,
                   omega0=scalar("simulation/omega0", math.nan), bonds=bonds, fn=fn, ft=ft,
                   strain=scalar("simulation/strain", 0.0), time=scalar("simulation/time", 0.0),
                   step=int(f.configuration.step), rate=scalar("simulation/rate", 0.0))


def as_frame(obj) -> Frame:
    """A :class:`Frame` from a Frame, a State, a Simulation or a ``gsd.hoomd.Frame``."""
    if isinstance(obj, Frame):
        return obj
    if hasattr(obj, "particles") and hasattr(obj, "configuration"):
        return Frame.from_gsd(obj)
    if hasattr(obj, "state") and hasattr(obj, "interactions"):
        return Frame.from_simulation(obj)
    if hasattr(obj, "pos") and hasattr(obj, "box"):
        return Frame.from_state(obj)
    raise TypeError(f"cannot analyse a {type(obj).__name__}; give a State, Simulation, gsd frame or Frame")


class TrajectoryError(ValueError):
    """A trajectory file that cannot be read (truncated or corrupt)."""


def _unreadable(p, e) -> TrajectoryError:
    why = str(e).replace(f": {p}", "").strip() or type(e).__name__
    return TrajectoryError(f"{p}: cannot read the trajectory ({why}); the file is truncated or corrupt "
                           "(was the run killed while writing it?): rerun, or remove it to analyze rheology.csv only")


@contextmanager
def open_trajectory(path):
    """``gsd.hoomd.open(path, "r")`` (``path`` a GSD file or a run directory) as a context
    manager; a truncated or corrupt file raises :class:`TrajectoryError` (a ValueError)
    naming it, also when a frame fails to read inside the ``with`` block."""
    import gsd.hoomd

    p = Path(path)
    if p.is_dir():
        p = p / "trajectory.gsd"
    if not p.is_file():
        raise FileNotFoundError(f"{p}: no trajectory; run with output.trajectory_every > 0")
    try:
        traj = gsd.hoomd.open(str(p), "r")
    except (RuntimeError, OSError, EOFError) as e:
        raise _unreadable(p, e) from None
    try:
        with traj:
            yield traj
    except (RuntimeError, OSError, EOFError) as e:
        if not _from_gsd(e):  # the caller's own error: not the file's fault
            raise
        raise _unreadable(p, e) from None


def _from_gsd(e: BaseException) -> bool:
    tb = e.__traceback__
    while tb is not None and tb.tb_next is not None:
        tb = tb.tb_next
    return tb is not None and Path(tb.tb_frame.f_code.co_filename).parent.name == "gsd"  # gsd/fl.pyx, gsd/hoomd.py


def read_trajectory(path, start: float | None = None) -> list[Frame]:
    """All frames of a GSD file (or of ``DIR/trajectory.gsd``) with strain >= ``start``.
    Raises FileNotFoundError (no file) or :class:`TrajectoryError` (a truncated or corrupt
    file)."""
    with open_trajectory(path) as traj:
        frames = [Frame.from_gsd(f) for f in traj]
    if start is not None:
        frames = [f for f in frames if f.strain >= start - 1e-9]
    return frames


def steady_frames(frames: list[Frame], start: float | None = None) -> list[Frame]:
    """Frames of the steady window: strain >= ``start``, default the second half of the run
    (strain >= final strain / 2)."""
    if not frames:
        return []
    if start is None:
        start = 0.5 * frames[-1].strain
    return [f for f in frames if f.strain >= start - 1e-9]


def periodic_pairs(box: Box, pos: np.ndarray, rcut: float):
    """All pairs closer than ``rcut`` under the (tilted) minimum image.

    Returns ``i, j`` (P,) int with i < j, ``rij`` (P,2) = x_j - x_i (nearest image) and
    ``dist`` (P,). Valid for rcut below half the smallest face distance of the cell."""
    from scipy.spatial import cKDTree

    hmin = min(box.perpendicular_heights())
    if rcut >= 0.5 * hmin:
        raise ValueError(f"pair cutoff {rcut:.3g} must be below half the cell height {hmin:.3g}; use a larger box")
    pos = np.asarray(pos, dtype=np.float64)
    tree = cKDTree(pos)
    out_i, out_j, out_r = [], [], []
    for n1 in (-1, 0, 1):
        for n2 in (-1, 0, 1):
            off = box.h @ np.array([n1, n2], dtype=np.float64)
            m = tree.sparse_distance_matrix(cKDTree(pos + off), rcut, output_type="ndarray")
            i, j = m["i"].astype(np.int64), m["j"].astype(np.int64)
            keep = i < j
            out_i.append(i[keep])
            out_j.append(j[keep])
            out_r.append(pos[j[keep]] + off - pos[i[keep]])
    i, j = np.concatenate(out_i), np.concatenate(out_j)
    rij = np.concatenate(out_r).reshape(-1, 2)
    return i, j, rij, np.hypot(rij[:, 0], rij[:, 1])
