"""Snapshot figure: disks to scale in the (tilted) periodic cell, coloured by their spin.

Particles are coloured by ``Omega_z / Omega_0`` (Omega_0 = the isolated rotor's spin,
MODEL.md section 7) on a diverging colour map centred at 1, or, where Omega_0 is undefined
(no active torque), by ``Omega_z / |gammadot|`` (or ``Omega_z`` at zero rate) centred at 0.
Disks that cross a face of the cell are drawn with their periodic images, clipped to the
cell; contacts are drawn as bonds with a line width proportional to the normal force.
Lengths are in units of a.
"""

from __future__ import annotations

import math
import os
import warnings

import numpy as np
from matplotlib.collections import EllipseCollection, LineCollection
from matplotlib.colors import CenteredNorm
from matplotlib.figure import Figure
from matplotlib.patches import Polygon

from ..box import Box
from ..observe.common import atomic_path, collect_bonds, omega0 as _omega0

_TYPE_COLORS = ("#4c72b0", "#dd8452", "#55a868", "#c44e52", "#8172b3", "#937860")


def _unpack(obj):
    """(box, pos, radius, typeid, omega, omega0, rate, bonds) of a State or a gsd Frame."""
    if hasattr(obj, "particles") and hasattr(obj, "configuration"):  # a gsd.hoomd.Frame
        lx, ly, _, xy = (float(v) for v in obj.configuration.box[:4])
        box = Box.rectangle(lx, ly, xy)
        log = obj.log or {}
        p = np.asarray(obj.particles.position, dtype=np.float64)[:, :2]
        # positions about the lab origin (wrapped back into the cell), or, in files written
        # before the key existed, about the cell centre (trajectory.py)
        pos = box.wrap(p)[0] if "simulation/velocity_gradient" in log else p + box.h @ [0.5, 0.5]
        n = pos.shape[0]
        omega = np.asarray(log.get("particles/omega_z", np.zeros(n)), dtype=np.float64)
        w0 = float(np.ravel(log.get("simulation/omega0", [math.nan]))[0])
        rate = float(np.ravel(log.get("simulation/rate", [0.0]))[0])
        bonds = None
        if obj.bonds.N:
            g = np.asarray(obj.bonds.group, dtype=np.int64)
            fn = np.asarray(log.get("bonds/normal_force", np.ones(len(g))), dtype=np.float64)
            bonds = (g[:, 0], g[:, 1], fn)
        return (box, pos, np.asarray(obj.particles.diameter, dtype=np.float64) / 2,
                np.asarray(obj.particles.typeid), omega, w0, rate, bonds)
    return (obj.box, obj.pos, obj.radius, obj.typeid, np.asarray(obj.omega, dtype=np.float64),
            math.nan, 0.0, None)


def _images(box: Box, pos, radius):
    """Centres and indices of every disk copy that overlaps the cell (periodic images)."""
    s = box.fractional(pos)
    area = box.area
    rf = np.stack([radius * np.hypot(*box.h[:, 1]) / area, radius * np.hypot(*box.h[:, 0]) / area], 1)
    xs, idx = [], []
    for i in (-1, 0, 1):
        for j in (-1, 0, 1):
            sp = s + (i, j)
            m = np.all((sp > -rf) & (sp < 1 + rf), axis=1)
            xs.append(box.cartesian(sp[m]))
            idx.append(np.nonzero(m)[0])
    return np.concatenate(xs), np.concatenate(idx)


def _colours(color_by, omega, omega0, rate):
    """(values, centre, label) for the colour map, or None for uniform/species colours."""
    if isinstance(color_by, np.ndarray):
        return color_by, 0.0, ""
    if color_by == "omega_over_omega0":
        if omega0 is not None and math.isfinite(omega0) and omega0 != 0.0:
            return omega / omega0, 1.0, r"$\Omega_z / \Omega_0$"
        if rate:
            return omega / abs(rate), 0.0, r"$\Omega_z / |\dot\gamma|$"
        return omega, 0.0, r"$\Omega_z$"
    if color_by == "omega_z":
        return omega, 0.0, r"$\Omega_z$"
    if color_by in ("typeid", None):
        return None
    raise ValueError(
        f"color_by={color_by!r} must be 'omega_over_omega0', 'omega_z', 'typeid', None or an array"
    )


def snapshot(state_or_frame, ax=None, color_by="omega_over_omega0", omega0=None, bonds=None,
             show_box=True, rate=None, cmap="RdBu_r", colorbar=True):
    """Draw a State or a ``gsd.hoomd.Frame`` (as written by GSDTrajectory) and return the Axes.

    color_by : "omega_over_omega0" (Omega_z / omega0, centred at 1; falls back to
        Omega_z / |rate| or Omega_z, centred at 0, when omega0 is None/NaN/0 -- for a frame
        the logged omega0 and rate are used), "omega_z", "typeid" (one colour per species), None
        (grey) or an (N,) array (centred at 0).
    omega0 : the isolated rotor's spin (``activesusp.observe.omega0(sim)``).
    bonds : ``(pi, pj, fn[, ft])`` contacts; lines of width ~ fn. Frames carry their own.
    rate : the shear rate, only for the fallback colouring of a State.
    """
    box, pos, radius, typeid, omega, w0_log, rate_log, fbonds = _unpack(state_or_frame)
    if omega0 is None and not math.isnan(w0_log):
        omega0 = w0_log
    rate = rate_log if rate is None else rate
    bonds = fbonds if bonds is None else bonds
    corners = box.cartesian(np.array([[0, 0], [1, 0], [1, 1], [0, 1]], dtype=float))
    lo, hi = corners.min(0), corners.max(0)
    if ax is None:
        aspect = (hi[1] - lo[1]) / (hi[0] - lo[0])
        size = (7.0, min(12.0, max(2.5, 6.0 * aspect + 0.8)))
        ax = Figure(figsize=size, layout="constrained").add_subplot()
    cell = Polygon(corners, closed=True, fill=False, edgecolor="k", lw=1.0, zorder=3,
                   transform=ax.transData)
    xs, idx = _images(box, np.asarray(pos), np.asarray(radius))
    d = 2.0 * np.asarray(radius)[idx]
    coll = EllipseCollection(d, d, np.zeros_like(d), units="xy", offsets=xs,
                             offset_transform=ax.transData, edgecolors="0.2", linewidths=0.3)
    col = _colours(color_by, omega, omega0, rate)
    if col is not None:
        values, centre, label = col
        values = np.asarray(values, dtype=np.float64)
        dev = np.abs(values[np.isfinite(values)] - centre)
        half = float(np.percentile(dev, 99)) if dev.size else 0.0
        coll.set_array(values[idx])
        coll.set_cmap(cmap)
        coll.set_norm(CenteredNorm(vcenter=centre, halfrange=half if half > 0 else 1.0))
    elif color_by == "typeid":
        coll.set_facecolor([_TYPE_COLORS[int(t) % len(_TYPE_COLORS)] for t in np.asarray(typeid)[idx]])
    else:
        coll.set_facecolor("0.7")
    ax.add_collection(coll)
    coll.set_clip_path(cell)
    if bonds is not None and len(bonds[0]):
        pi, pj = np.asarray(bonds[0], dtype=np.int64), np.asarray(bonds[1], dtype=np.int64)
        fn = np.abs(np.asarray(bonds[2], dtype=np.float64))
        rij = box.min_image(pos[pj] - pos[pi])
        segs = np.concatenate([np.stack([pos[pi], pos[pi] + rij], 1), np.stack([pos[pj], pos[pj] - rij], 1)])
        fmax = fn.max() if fn.size and fn.max() > 0 else 1.0
        lines = LineCollection(segs, linewidths=np.tile(0.3 + 2.7 * fn / fmax, 2), colors="k", zorder=2)
        ax.add_collection(lines)
        lines.set_clip_path(cell)
    if show_box:
        ax.add_patch(cell)
    pad = 0.02 * (hi - lo).max()
    ax.set_xlim(lo[0] - pad, hi[0] + pad)
    ax.set_ylim(lo[1] - pad, hi[1] + pad)
    ax.set_aspect("equal")
    ax.set_xlabel(r"$x / a$")
    ax.set_ylabel(r"$y / a$")
    if col is not None and colorbar:
        ax.figure.colorbar(coll, ax=ax, label=col[2], shrink=0.8)
    return ax


def save_snapshot(path, sim, dpi: int = 120, **kwargs) -> None:
    """Write the snapshot of ``sim`` (spin colours, contacts) to ``path`` (PNG) atomically."""
    path = os.fspath(path)
    pi, pj, fn, ft = collect_bonds(sim)
    st = sim.state
    kwargs.setdefault("omega0", _omega0(sim))
    kwargs.setdefault("rate", sim.rate)
    ax = snapshot(st, bonds=(pi, pj, fn, ft), **kwargs)
    ax.set_title(f"strain {st.strain:.4g}, time {st.time:.4g}, step {st.step}")
    with atomic_path(path) as tmp:
        ax.figure.savefig(tmp, format="png", dpi=dpi)


class SnapshotAtEnd:
    """Observer writing :func:`save_snapshot` to ``path`` when the run finishes (any status;
    after a failure a plotting error is only warned about, so the original error shows)."""

    def __init__(self, path):
        self.path = os.fspath(path)

    def start(self, sim) -> None:
        pass

    def next_due(self, sim) -> float:
        return math.inf  # writes only at the end

    def observe(self, sim) -> None:
        pass

    def finish(self, sim, status: str) -> None:
        if status != "failed":
            save_snapshot(self.path, sim)
            return
        try:
            save_snapshot(self.path, sim)
        except Exception as err:  # noqa: BLE001 - keep the simulation's error in front
            warnings.warn(f"snapshot {self.path} after a failed run could not be written: {err}",
                          stacklevel=2)
