"""Pieces the observers share: the output schedule, Omega_0 and the contact bonds.

Units: length a, time 1/|gammadot|, force 6 pi eta0 a^2 |gammadot| (docs/internals.md).
"""

from __future__ import annotations

import contextlib
import math
import os
import tempfile
from types import SimpleNamespace

import numpy as np

from ..units import rotational_drag

_EPS = 1e-9


def json_safe(obj):
    """JSON-safe copy: NaN/inf -> None, numpy scalars -> Python, keys -> str."""
    import math

    import numpy as np

    if isinstance(obj, dict):
        return {str(k): json_safe(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [json_safe(v) for v in obj]
    if isinstance(obj, (bool, np.bool_)):
        return bool(obj)
    if isinstance(obj, (int, np.integer)):
        return int(obj)
    if isinstance(obj, (float, np.floating)):
        return float(obj) if math.isfinite(obj) else None
    return obj


def write_text_atomic(path, text: str) -> None:
    """Write ``text`` to ``path`` through a temporary file and ``os.replace`` (fsynced), so a
    crash never leaves a half-written file."""
    with atomic_path(path, fsync=True) as tmp:
        with open(tmp, "w") as f:
            f.write(text)


@contextlib.contextmanager
def atomic_path(path, fsync: bool = False):
    """Yield a temporary path in the directory of ``path``; on success it replaces ``path``
    (``os.replace``, after an optional fsync of file and directory), on error it is removed."""
    path = os.fspath(path)
    directory = os.path.dirname(os.path.abspath(path))
    fd, tmp = tempfile.mkstemp(dir=directory, prefix="." + os.path.basename(path) + ".", suffix=".tmp")
    os.close(fd)
    try:
        umask = os.umask(0)
        os.umask(umask)
        os.chmod(tmp, 0o666 & ~umask)  # mkstemp creates 0600; give the file normal permissions
        yield tmp
        if fsync:
            with open(tmp, "rb") as f:
                os.fsync(f.fileno())
        os.replace(tmp, path)
    except BaseException:
        if os.path.exists(tmp):
            os.unlink(tmp)
        raise
    if fsync:
        with contextlib.suppress(OSError):
            dfd = os.open(directory, os.O_RDONLY)
            try:
                os.fsync(dfd)
            finally:
                os.close(dfd)


def quiescent(sim) -> bool:
    """True when the flow accumulates no strain (outputs are then scheduled in time)."""
    return sim.flow.strain_increment(1.0, 1.0) == 0.0


def clock(sim) -> float:
    """The output clock: accumulated strain, or time when the flow is quiescent."""
    return float(sim.state.time if quiescent(sim) else sim.state.strain)


class Schedule:
    """Fires every ``every`` units of the output clock (strain, or time if quiescent).

    The next trigger is computed from the current clock value,
    ``next = (floor(x / every) + 1) * every``, so a run restarted from a checkpoint keeps
    the schedule. ``every=None`` (or 0) never fires.
    """

    def __init__(self, every: float | None):
        if every is not None and (not math.isfinite(every) or every < 0):
            raise ValueError(f"output interval every={every} must be a positive number (or None)")
        self.every = float(every) if every else None
        self.next = math.inf

    def reset(self, x: float) -> None:
        if self.every is not None:
            self.next = (math.floor(x / self.every + _EPS) + 1) * self.every

    def threshold(self) -> float:
        """The clock value from which :meth:`due` fires (inf: never)."""
        return math.inf if self.every is None else self.next - _EPS * self.every

    def due(self, x: float) -> bool:
        """Whether the interval has elapsed at ``x``; if so, schedule the next trigger."""
        if self.every is None or x < self.threshold():
            return False
        self.reset(x)
        return True


def _torque_ctx(sim):
    st = sim.state
    return SimpleNamespace(strain=st.strain, time=st.time, rate=sim.rate, step=st.step)


def omega0(sim) -> float:
    """Spin of an isolated rotor of radius a = 1 at the current torque and rate,
    ``Omega_0 = Omega_inf_z + T_z / (8 pi eta0 a^3)``; NaN without an ``active_torque``
    interaction (or with zero torque)."""
    tz = float(sum(i.torque_z(_torque_ctx(sim)) for i in sim.interactions))
    if tz == 0.0:
        return math.nan
    L = sim.flow.gradient(sim.rate)
    return 0.5 * (L[1, 0] - L[0, 1]) + tz / rotational_drag(1.0)


def omega_scale(sim) -> tuple[float, str]:
    """The spin used to normalise colours: ``(Omega_0, "Omega_z / Omega_0")`` when defined
    and non-zero, else ``(|rate|, "Omega_z / |gammadot|")``, else ``(1, "Omega_z")``."""
    w0 = omega0(sim)
    if math.isfinite(w0) and w0 != 0.0:
        return w0, r"$\Omega_z / \Omega_0$"
    rate = abs(sim.rate)
    if rate > 0.0:
        return rate, r"$\Omega_z / |\dot\gamma|$"
    return 1.0, r"$\Omega_z$"


def collect_bonds(sim):
    """Contacts of every interaction that has ``bonds(sim) -> (pi, pj, fn, ft)``,
    concatenated: int64 (M,), int64 (M,), normal and tangential force magnitudes (M,)."""
    parts = [b for b in (i.bonds(sim) for i in sim.interactions) if b is not None]
    if not parts:
        e = np.zeros(0)
        return np.zeros(0, np.int64), np.zeros(0, np.int64), e, e.copy()
    pi, pj, fn, ft = (np.concatenate([np.asarray(p[k]).ravel() for p in parts]) for k in range(4))
    return pi.astype(np.int64), pj.astype(np.int64), fn.astype(np.float64), ft.astype(np.float64)


def type_names(typeid) -> list[str]:
    """Species names "A", "B", ... (then "T26", "T27", ...), one per species index."""
    n = int(np.max(typeid)) + 1 if len(typeid) else 1
    return [chr(65 + k) if k < 26 else f"T{k}" for k in range(n)]
