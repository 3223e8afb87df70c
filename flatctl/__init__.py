"""flatctl: Euler-angle-free, differential-flatness control of quadcopters.

Rooms
-----
vehicle        parameters (Table I) and presets, state, rotor mixing and allocation, dynamics,
               plant effects (rotor lag, aerodynamics, sensing, model error)
wind           mean wind and Dryden turbulence
so3            rotation matrices, hat/vee, heading and yaw (no Euler angles)
trajectories   flat outputs, the paper's helix, minimum-snap trajectories
controllers    Snap and Mellinger controllers, gains from poles
simulation     batched fixed-step simulator with divergence detection; plants
flatness       the flat-output map of a reference (attitude, rates, torque, rotor speeds)
experiments    helix sweeps and the paper reproduction (flatctl reproduce)
studies        larger studies (rotor saturation: flatctl saturation)
"""

__version__ = "0.1.0"

from .vehicle import QuadParams, VehicleState

__all__ = ["QuadParams", "VehicleState", "__version__"]
