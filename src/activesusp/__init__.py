"""activesusp: overdamped simulations of dense suspensions of active rotors.

Public API (re-exports only)."""

from .box import Box
from .flows import Flow, PlanarExtension, Quiescent, SimpleShear
from .integrate import IntegratorSpec
from .interactions import ActiveTorque, Interaction, StokesDrag
from .protocol import Protocol
from .simulation import RunTerminated, Simulation, SimulationError, StepContext
from .state import ConfigurationError, State

__version__ = "0.1.0"

__all__ = [
    "Box", "State", "ConfigurationError", "Flow", "SimpleShear", "PlanarExtension", "Quiescent", "Interaction",
    "StokesDrag", "ActiveTorque", "IntegratorSpec", "Protocol", "Simulation",
    "RunTerminated", "SimulationError", "StepContext", "__version__",
]
