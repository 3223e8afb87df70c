"""The vehicle: parameters and presets, state, rotor mixing and allocation, dynamics, plant effects."""

from .aero import Aerodynamics
from .allocation import ALLOCATORS, BoundedLeastSquares, TorquePriority
from .effects import Effects, ModelError, model_params
from .motors import RotorDynamics
from .params import ParamArrays, QuadParams, stack_params
from .presets import CRAZYFLIE_2X, HUMMINGBIRD, PAPER_VEHICLE, VEHICLES, VehiclePreset
from .rotors import AllocationResult, Allocator, Clamp, mix, rotor_speeds, unmix
from .sensing import Sensing
from .state import VehicleState

__all__ = [
    "ALLOCATORS",
    "CRAZYFLIE_2X",
    "HUMMINGBIRD",
    "PAPER_VEHICLE",
    "VEHICLES",
    "Aerodynamics",
    "Effects",
    "ModelError",
    "RotorDynamics",
    "Sensing",
    "VehiclePreset",
    "model_params",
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
