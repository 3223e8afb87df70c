"""flatctl: Euler-angle-free, differential-flatness control of quadcopters.

The rooms of the package::

    vehicle        parameters (Table I) and presets, state, rotor mixing and allocation, dynamics,
                   plant effects (rotor lag, aerodynamics, sensing, model error)
    wind           mean wind and Dryden turbulence
    so3            rotation matrices, hat/vee, heading and yaw (no Euler angles)
    trajectories   flat outputs, the paper's helix, minimum-snap trajectories
    flatness       the flat-output map of a reference (attitude, rates, torque, rotor speeds)
    controllers    Snap, Mellinger and Lee controllers, gains from poles, typed specifications
    simulation     batched fixed-step simulator with divergence detection; plants
    plants         the MuJoCo plant (mujoco extra)
    linearization  closed loops on CasADi symbols, python-control models, margins
    studies        the helix sweep and every study on it (paper, poles, saturation, validation)
    export         the generated C controllers
    io, plots      safe output (report folders, atomic files); figures and the figure style

``__version__`` is the version of flatctl, defined here once (``pyproject.toml`` reads it).
"""

__version__ = "0.1.0"

from ._lazy import lazy_exports

__getattr__, __dir__ = lazy_exports(__name__, {".vehicle": ("QuadParams", "VehicleState")})

__all__ = ["QuadParams", "VehicleState", "__version__"]
