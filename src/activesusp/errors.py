"""Every error activesusp raises on purpose, in one module that imports nothing of the package
(so any module can raise them without an import circle). Each message names the cause and the
fix; the CLI maps them to exit codes (cli.py).

Bad input, before anything runs or is written (exit 2):
    :class:`ConfigurationError` (a state cannot be built as asked), :class:`SceneError` (a scene
    field), :class:`RunDirectoryBusy` (another live process writes the run directory).
A run that stops (exit 3; the run directory holds the diagnostic, a checkpoint, the last frame):
    :class:`SimulationError` (NaN, an overlap beyond the hard bound, a failed solve, a step
    below dt_min, a clock that stopped), :class:`RunFailed` (any other error during a run: I/O,
    a plugin's exception).
A run stopped by a signal after saving its state (exit 130 / 143):
    KeyboardInterrupt (SIGINT) and :class:`RunTerminated` (SIGTERM).
"""

from __future__ import annotations

import signal


class ConfigurationError(ValueError):
    """A configuration cannot be built as asked (the message names the fix)."""


class SceneError(ValueError):
    """Bad scene input; the message names the field and the fix."""


class RunDirectoryBusy(SceneError):
    """Another live process writes this run directory (its lock is held)."""


class SimulationError(RuntimeError):
    """A run that cannot go on: NaN, overlap beyond bound, failed solve, step below dt_min.

    The message names the step, the particles, the likely cause and the parameter to change.
    """

    def __init__(self, message: str, step: int | None = None, particles=(), kind: str = "failure"):
        super().__init__(message)
        self.step = step
        self.particles = tuple(int(p) for p in particles)
        self.kind = kind


class RunFailed(RuntimeError):
    """A run stopped by an error that is not a numerical failure (I/O, a plugin's exception);
    summary.json has status "failed" and the cause."""


class RunTerminated(Exception):
    """SIGTERM ended :meth:`Simulation.run` (after the current step; the observers wrote a
    valid trajectory and a checkpoint). SIGINT raises KeyboardInterrupt the same way. A batch
    script that runs several simulations stops at the first, as it would without the handler."""

    def __init__(self, signum: int = signal.SIGTERM):
        super().__init__(f"terminated by signal {signum} (SIGTERM); the state at the stop is saved")
        self.signum = signum
