"""The batched simulator."""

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
    "Recording",
    "SimConfig",
    "SimResult",
    "VehicleStatus",
    "initial_state_on",
    "simulate",
]
