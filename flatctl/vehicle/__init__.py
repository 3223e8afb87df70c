"""The vehicle: parameters, state, rotor mixing and allocation, dynamics."""

from .allocation import ALLOCATORS, BoundedLeastSquares, TorquePriority
from .params import ParamArrays, QuadParams, stack_params
from .rotors import AllocationResult, Allocator, Clamp, mix, rotor_speeds, unmix
from .state import VehicleState

__all__ = [
    "ALLOCATORS",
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
