"""The rheology table (``rheology.csv``): one row per logged step, plain CSV.

Columns, in order (units: length a, time 1/|gammadot|, force 6 pi eta0 a^2 |gammadot|,
torque force x a, stress eta0 |gammadot| unless a column's source says otherwise):

``step``
    integer step number.
``time``, ``strain``
    time [1/|gammadot|] and accumulated strain |gammadot| t.
``dt``
    the step just taken [1/|gammadot|] (0 on the starting row, where no step was taken).
``<interaction>.<key>``
    every key of each interaction's ``log(ctx)``, prefixed with its name, e.g.
    ``active_torque.torque_z`` (the active torque T_z, force x a).
``<source keys>``
    the keys of the dicts returned by the callables registered with
    :meth:`RheologyTable.add_source` (e.g. stress components), as given.

The columns are fixed by the first row: a key that appears (or disappears) later raises
:class:`TableColumnsError`. Rows are flushed as written; ``mode="a"`` continues an existing
table (restart), checking its header and dropping rows later than the starting step.
Read with ``numpy.genfromtxt(path, delimiter=",", names=True)`` or ``pandas.read_csv``.
"""

from __future__ import annotations

import csv
import os
from typing import Callable

from .common import Schedule, atomic_path, clock


class TableColumnsError(ValueError):
    """The keys logged on a row differ from the columns fixed by the first row."""


def _fmt(v) -> str:
    if isinstance(v, (bool, int)) or (hasattr(v, "dtype") and v.dtype.kind in "iub"):
        return str(int(v))
    return repr(float(v))


class RheologyTable:
    """Observer writing ``rheology.csv`` at start and every ``every`` strain (time if the
    flow is quiescent). See the module docstring for the columns."""

    def __init__(self, path, every: float | None, mode: str = "w"):
        if mode not in ("w", "a"):
            raise ValueError(f"RheologyTable mode={mode!r} must be 'w' or 'a'")
        self.path = os.fspath(path)
        self.schedule = Schedule(every)
        self.mode = mode
        self.sources: list[Callable[[], dict]] = []
        self.columns: list[str] | None = None
        self._existing_header: list[str] | None = None
        self._file = None
        self._writer = None
        self._last_step = None

    def add_source(self, source: Callable[[], dict]) -> None:
        """Register a callable returning a dict of extra columns (called on every row)."""
        if self.columns is not None:
            raise TableColumnsError(
                f"{self.path}: add_source() after the first row was written; register sources "
                "before the run starts"
            )
        self.sources.append(source)

    # ----------------------------------------------------------------------------------------
    def row(self, sim) -> dict:
        """The values of one row for the current state of ``sim``."""
        ctx = sim.ctx if sim.ctx is not None else sim.context()
        st = sim.state
        out = {"step": int(st.step), "time": st.time, "strain": st.strain,
               "dt": float(getattr(ctx, "dt", 0.0)) if sim.ctx is not None else 0.0}
        for inter in sim.interactions:
            for k, v in inter.log(ctx).items():
                out[f"{inter.name}.{k}"] = v
        for src in self.sources:
            for k, v in src().items():
                if k in out:
                    raise TableColumnsError(f"{self.path}: column '{k}' is produced twice")
                out[k] = v
        return out

    def _read_existing(self, step: int) -> None:
        with open(self.path, newline="") as f:
            lines = list(csv.reader(f))
        if not lines:
            return
        header, rows = lines[0], lines[1:]
        i = header.index("step") if "step" in header else None
        if i is None:
            raise TableColumnsError(f"{self.path}: existing table has no 'step' column; cannot append")
        keep = [r for r in rows if r and int(r[i]) <= step]
        if len(keep) != len(rows):  # rows written after the checkpoint we restart from
            with atomic_path(self.path) as tmp, open(tmp, "w", newline="") as f:
                csv.writer(f).writerows([header] + keep)
        self._existing_header = header
        self._last_step = int(keep[-1][i]) if keep else None

    def _check_columns(self, columns) -> None:
        """Fix the columns (first row); they must be those of a table being continued."""
        if self._existing_header is not None and self._existing_header != columns:
            raise TableColumnsError(
                f"{self.path}: the existing header {self._existing_header} differs from "
                f"this run's columns {columns}; write to a new file"
            )
        self.columns = columns

    def start(self, sim) -> None:
        self._last_step = None
        self._existing_header = None
        if self.mode == "a" and os.path.exists(self.path) and os.path.getsize(self.path) > 0:
            self._read_existing(sim.state.step)
        self._file = open(self.path, self.mode, newline="")
        self._writer = csv.writer(self._file)
        appending = self.mode == "a"
        self.mode = "a"  # a later run() of the same simulation continues this table
        self.schedule.reset(clock(sim))
        if not appending:
            self.write(sim)
        elif self._existing_header is not None:  # a continued table keeps its schedule (no off-grid
            self._check_columns(list(self.row(sim)))  # row at the restart); its header is checked now

    def write(self, sim) -> None:
        """Write one row for the current state (once per step)."""
        if self._last_step == sim.state.step:
            return
        row = self.row(sim)
        if self.columns is None:
            self._check_columns(list(row))
            if self._existing_header is None:
                self._writer.writerow(self.columns)
        elif set(row) != set(self.columns):
            new = [k for k in row if k not in self.columns]
            gone = [k for k in self.columns if k not in row]
            raise TableColumnsError(
                f"{self.path}: step {sim.state.step} logs columns that differ from the first "
                f"row (new: {new}, missing: {gone}); columns are fixed by the first row, so "
                "every log(ctx)/source must return the same keys on every step"
            )
        self._writer.writerow([_fmt(row[k]) for k in self.columns])
        self._file.flush()
        self._last_step = sim.state.step

    def next_due(self, sim) -> float:
        """The output clock at which :meth:`observe` next writes (for the fused steps)."""
        return self.schedule.threshold()

    def observe(self, sim) -> None:
        if self.schedule.due(clock(sim)):
            self.write(sim)

    def finish(self, sim, status: str) -> None:
        if self._file is not None:
            self._file.close()
            self._file = None
