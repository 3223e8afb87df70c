"""References: flat outputs, the paper's helix, yaw references."""

from .flat_output import FlatOutput, StackedTrajectory, Trajectory, stack
from .helix import Helix
from .yaw import ConstantYaw, TangentYaw, YawReference

# isort: split
# minimum-snap trajectories (issue 7)
from .feasibility import FeasibilityCheck, FeasibilityLimits, check_feasibility
from .minsnap import (  # the subpackage flatctl/trajectories/minsnap/
    Backend,
    Corridor,
    FixedTimes,
    FixedTotalTime,
    InfeasibleProblemError,
    MinimumTime,
    MinSnapProblem,
    MinSnapResult,
    QPSolver,
    SnapTimeTradeoff,
    TimeAllocation,
    YawCost,
    minimum_snap,
)
from .polynomial import PiecewisePolynomial, PolynomialTrajectory
from .waypoints import MAX_WAYPOINTS, WaypointFileError, Waypoints, read_waypoints

__all__ = [
    "ConstantYaw",
    "FlatOutput",
    "Helix",
    "StackedTrajectory",
    "TangentYaw",
    "Trajectory",
    "YawReference",
    "stack",
    # minimum snap
    "Backend",
    "Corridor",
    "FeasibilityCheck",
    "FeasibilityLimits",
    "FixedTimes",
    "FixedTotalTime",
    "MAX_WAYPOINTS",
    "InfeasibleProblemError",
    "MinSnapProblem",
    "MinSnapResult",
    "MinimumTime",
    "PiecewisePolynomial",
    "PolynomialTrajectory",
    "QPSolver",
    "SnapTimeTradeoff",
    "TimeAllocation",
    "WaypointFileError",
    "Waypoints",
    "YawCost",
    "check_feasibility",
    "minimum_snap",
    "read_waypoints",
]
