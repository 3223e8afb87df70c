"""The vehicle: parameters and presets, state, rotor mixing and allocation, dynamics."""

from .allocation import ALLOCATORS, BoundedLeastSquares, TorquePriority
from .params import ParamArrays, QuadParams, stack_params
from .presets import CRAZYFLIE_2X, HUMMINGBIRD, PAPER_VEHICLE, VEHICLES, VehiclePreset
from .rotors import AllocationResult, Allocator, Clamp, mix, rotor_speeds, unmix
from .state import VehicleState

__all__ = [
    "ALLOCATORS",
    "CRAZYFLIE_2X",
    "HUMMINGBIRD",
    "PAPER_VEHICLE",
    "VEHICLES",
    "VehiclePreset",
    "AllocationResult",
    "Allocator",
    "BoundedLeastSquares",
    "Clamp",
    "ParamArrays",
    "QuadParams",
    "TorquePriority",
    "VehicleState",
    "mix",
    "rotor_speeds",
    "stack_params",
    "unmix",
]
