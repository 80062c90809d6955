"""activesusp: overdamped simulations of dense suspensions of active rotors.

Public API (re-exports only)."""

from ._version import __version__
from .box import Box  # noqa: E402
from .flows import Flow, PlanarExtension, Quiescent, SimpleShear  # noqa: E402
from .integrate import IntegratorSpec  # noqa: E402
from .interactions import (ActiveTorque, FrictionalContact, Interaction, Lubrication, NormalContact,  # noqa: E402
                           StokesDrag)
from .protocol import Protocol  # noqa: E402
from .runner import run_directory_observers, run_scene, stress_row, write_run_metadata  # noqa: E402
from .scene import Scene  # noqa: E402
from .simulation import RunTerminated, Simulation, SimulationError, StepContext  # noqa: E402
from .state import ConfigurationError, State  # noqa: E402

__all__ = [
    "Box", "State", "ConfigurationError", "Flow", "SimpleShear", "PlanarExtension", "Quiescent", "Interaction",
    "StokesDrag", "Lubrication", "NormalContact", "FrictionalContact", "ActiveTorque", "IntegratorSpec", "Protocol",
    "Simulation", "Scene", "run_scene", "run_directory_observers", "write_run_metadata", "stress_row",
    "RunTerminated", "SimulationError", "StepContext", "__version__",
]
