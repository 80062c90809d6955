"""Checkpoints: the full State in one ``.npz`` file, written atomically.

Keys: ``pos`` (N,2), ``radius`` (N,), ``typeid`` (N,), ``angle`` (N,), ``vel`` (N,2),
``omega`` (N,), ``image`` (N,2), ``box_h`` (2,2), ``time``, ``strain``, ``step`` (0-d),
``extra/<name>`` for each plugin array in ``State.extra`` and ``meta_json`` (a JSON string
of the ``meta`` dict). Arrays are stored with their dtypes, so a round trip is bitwise
exact. Units: length a, time 1/|gammadot|.

The file is written to a temporary file in the same directory, fsynced and moved over the
old one with ``os.replace``, so a crash leaves either the old or the new checkpoint, never
a half-written one.
"""

from __future__ import annotations

import json
import os

import numpy as np

from ..box import Box
from ..state import State
from .common import Schedule, atomic_path, clock

_ARRAYS = ("pos", "radius", "typeid", "angle", "vel", "omega", "image")
_EXTRA = "extra/"


def save_checkpoint(path, state: State, meta: dict | None = None) -> None:
    """Write ``state`` (and the JSON-serialisable ``meta``) to ``path`` atomically."""
    path = os.fspath(path)
    data = {k: np.asarray(getattr(state, k)) for k in _ARRAYS}
    data["box_h"] = np.asarray(state.box.h)
    data["time"] = np.float64(state.time)
    data["strain"] = np.float64(state.strain)
    data["step"] = np.int64(state.step)
    for k, v in state.extra.items():
        data[_EXTRA + k] = np.asarray(v)
    data["meta_json"] = np.array(json.dumps(meta or {}))
    with atomic_path(path, fsync=True) as tmp:
        with open(tmp, "wb") as f:
            np.savez(f, **data)


def load_checkpoint(path) -> tuple[State, dict]:
    """Read a checkpoint written by :func:`save_checkpoint`; returns ``(state, meta)``."""
    with np.load(os.fspath(path), allow_pickle=False) as z:
        arrays = {k: z[k] for k in _ARRAYS}
        extra = {k[len(_EXTRA):]: z[k] for k in z.files if k.startswith(_EXTRA)}
        state = State(
            box=Box(z["box_h"]), time=float(z["time"]), strain=float(z["strain"]),
            step=int(z["step"]), extra=extra, **arrays,
        )
        meta = json.loads(str(z["meta_json"]))
    return state, meta


class Checkpointer:
    """Observer saving a checkpoint at start, every ``every`` strain (time if quiescent)
    and at finish (whatever the status). ``meta`` (a dict, or a callable ``meta(sim)``
    returning one) is stored alongside; the observer adds ``status``, ``wall_time`` and
    ``steps_run``."""

    def __init__(self, path, every: float | None, meta=None, after_write=None):
        self.path = os.fspath(path)
        self.schedule = Schedule(every)
        self.meta = meta
        self.after_write = after_write  # callable(sim) after every checkpoint (the runner's summary)

    def write(self, sim, status: str = "running") -> None:
        meta = dict(self.meta(sim) if callable(self.meta) else (self.meta or {}))
        meta.update(status=status, wall_time=float(sim.wall_time), steps_run=int(sim.steps_run))
        state = sim.saved_state() if hasattr(sim, "saved_state") else sim.state
        save_checkpoint(self.path, state, meta)
        if self.after_write is not None and status == "running":
            self.after_write(sim)

    def start(self, sim) -> None:
        self.schedule.reset(clock(sim))
        self.write(sim)

    def next_due(self, sim) -> float:
        """The output clock at which :meth:`observe` next writes (for the fused steps)."""
        return self.schedule.threshold()

    def observe(self, sim) -> None:
        if self.schedule.due(clock(sim)):
            self.write(sim)

    def finish(self, sim, status: str) -> None:
        self.write(sim, status)
