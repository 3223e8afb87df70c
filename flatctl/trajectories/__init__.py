"""References: flat outputs, the paper's helix, yaw references."""

from .._lazy import lazy_exports

__getattr__, __dir__ = lazy_exports(
    __name__,
    {
        ".flat_output": ("FlatOutput", "StackedTrajectory", "Trajectory", "stack"),
        ".helix": ("Helix",),
        ".yaw": ("ConstantYaw", "TangentYaw", "YawReference"),
        ".feasibility": ("FeasibilityCheck", "FeasibilityLimits", "check_feasibility"),
        ".minsnap": (
            "Backend",
            "Corridor",
            "FixedTimes",
            "FixedTotalTime",
            "InfeasibleProblemError",
            "MinimumTime",
            "MinSnapProblem",
            "MinSnapResult",
            "QPSolver",
            "SnapTimeTradeoff",
            "TimeAllocation",
            "YawCost",
            "minimum_snap",
        ),
        ".polynomial": ("PiecewisePolynomial", "PolynomialTrajectory"),
        ".waypoints": ("MAX_WAYPOINTS", "WaypointFileError", "Waypoints", "read_waypoints"),
    },
)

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
