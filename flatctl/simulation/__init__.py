"""The batched simulator."""

from .plant import Plant, RK4Plant
from .simulator import (
    DivergenceCriteria,
    Recording,
    SimConfig,
    SimResult,
    VehicleStatus,
    initial_state_on,
    simulate,
)

__all__ = [
    "DivergenceCriteria",
    "Plant",
    "RK4Plant",
    "Recording",
    "SimConfig",
    "SimResult",
    "VehicleStatus",
    "initial_state_on",
    "simulate",
]
