"""A GIF of a trajectory (matplotlib.animation.PillowWriter; Pillow ships with matplotlib).

Each frame is drawn by :func:`activesusp.plot.snapshot.snapshot` (disks to scale in the
tilted cell, coloured by Omega_z / Omega_0, contacts as bonds) on one reused Figure.
"""

from __future__ import annotations

import os

import numpy as np
from matplotlib.animation import PillowWriter

from .snapshot import snapshot


def write_movie(path, frames, fps: int = 8, dpi: int = 80, stride: int = 1, max_frames: int = 200,
                **snapshot_kwargs) -> int:
    """Write ``frames`` (gsd.hoomd.Frame objects or States; a trajectory opened with
    ``gsd.hoomd.open``) to the GIF ``path``; every ``stride``-th frame, at most ``max_frames``
    (evenly thinned). Returns the number of frames written. ``fps`` must be a positive
    integer (ValueError)."""
    if isinstance(fps, bool) or not isinstance(fps, (int, np.integer)) or fps < 1:
        raise ValueError(f"fps={fps!r}: frames per second must be a positive integer, e.g. 8")
    idx = np.arange(0, len(frames), max(1, int(stride)))
    if idx.size > max_frames:
        idx = idx[np.linspace(0, idx.size - 1, max_frames).round().astype(int)]
    if idx.size == 0:
        raise ValueError(f"{path}: no frames to write")
    first = frames[int(idx[0])]
    ax = snapshot(first, colorbar=False, **snapshot_kwargs)
    fig = ax.figure
    writer = PillowWriter(fps=fps)
    path = os.fspath(path)
    with writer.saving(fig, path, dpi):
        for k in idx:
            fr = frames[int(k)]
            ax.clear()
            snapshot(fr, ax=ax, colorbar=False, **snapshot_kwargs)
            strain = (fr.log or {}).get("simulation/strain", [np.nan]) if hasattr(fr, "log") else [fr.strain]
            ax.set_title(f"strain {float(np.ravel(strain)[0]):.3g}")
            writer.grab_frame()
    return int(idx.size)


__all__ = ["write_movie"]
