"""References: flat outputs, the paper's helix, yaw references."""

from .flat_output import FlatOutput, StackedTrajectory, Trajectory, stack
from .helix import Helix
from .yaw import ConstantYaw, TangentYaw, YawReference

__all__ = [
    "ConstantYaw",
    "FlatOutput",
    "Helix",
    "StackedTrajectory",
    "TangentYaw",
    "Trajectory",
    "YawReference",
    "stack",
]
