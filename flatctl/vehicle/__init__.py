"""The vehicle: parameters and presets, state, rotor mixing and allocation, dynamics, plant effects."""

from .._lazy import lazy_exports

__getattr__, __dir__ = lazy_exports(
    __name__,
    {
        ".aero": ("Aerodynamics",),
        ".allocation": ("ALLOCATORS", "BoundedLeastSquares", "TorquePriority"),
        ".effects": ("Effects", "ModelError", "model_params"),
        ".motors": ("RotorDynamics",),
        ".params": ("ParamArrays", "QuadParams", "stack_params"),
        ".presets": ("CRAZYFLIE_2X", "HUMMINGBIRD", "PAPER_VEHICLE", "VEHICLES", "VehiclePreset"),
        ".rotors": ("AllocationResult", "Allocator", "Clamp", "mix", "rotor_speeds", "unmix"),
        ".sensing": ("Sensing",),
        ".state": ("VehicleState",),
    },
)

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
