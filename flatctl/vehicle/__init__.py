"""The vehicle: parameters, state, rotor mixing and allocation, dynamics."""

from .params import ParamArrays, QuadParams, stack_params
from .rotors import AllocationResult, Allocator, Clamp, mix, rotor_speeds, unmix
from .state import VehicleState

__all__ = [
    "AllocationResult",
    "Allocator",
    "Clamp",
    "ParamArrays",
    "QuadParams",
    "VehicleState",
    "mix",
    "rotor_speeds",
    "stack_params",
    "unmix",
]
