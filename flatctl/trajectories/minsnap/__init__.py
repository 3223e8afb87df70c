"""Minimum-snap reference trajectories through waypoints (CasADi and a closed-form KKT solver).

The problem (Mellinger and Kumar [1]_; yaw as a fourth flat output): piecewise
polynomials of degree n >= 7 in x, y, z and psi through waypoints at times
t_0 < t_1 < ... < t_M, minimizing

    J = sum_{d in x,y,z} integral (d^4 r_d / dt^4)^2 dt  +  mu_psi integral (d^k psi / dt^k)^2 dt

(k = 3, yaw jerk, by default; k = 2, yaw acceleration, as in [1]_), subject to

* the waypoints: every segment starts and ends at its waypoints;
* continuity of the derivatives up to ``continuity`` (default 4: snap) at every
  interior waypoint, for position and yaw;
* boundary conditions: rest at both ends (velocity, acceleration and jerk zero; yaw
  rate and acceleration zero) unless the waypoints give other values;
* optionally, derivatives fixed at waypoints (velocity, acceleration, jerk, yaw rate,
  yaw acceleration);
* optionally, corridor boxes sampled along each segment (:class:`Corridor`);
* optionally, rotor feasibility at sample points (:class:`FeasibilityLimits`): the
  rotor speeds of the flat-output map (eqs. i_b, proj_1, om_k, proj_2, rotational,
  rotors of the paper, the generated kernel ``flat_output_map`` on CasADi symbols) stay
  in [0, s_max] with a margin, and optionally thrust, tilt and body-rate limits.  The
  paper's main finding is that both controllers break when the rotor bounds are hit:
  such a reference respects them by construction.

Segment times are fixed (:class:`FixedTimes`), or optimized as a CasADi NLP: with the
total kept (:class:`FixedTotalTime`), trading snap against time (J + rho sum T_j,
:class:`SnapTimeTradeoff`), or the shortest total time within the limits
(:class:`MinimumTime`).

Backends (:class:`Backend`): the equality-constrained QP (fixed times, no corridor, no
limits) is solved in closed form by the sparse KKT system, banded in the segment order
(:attr:`Backend.KKT`, the default for that case), or as a CasADi QP with a solver that
ships in the CasADi wheel (:attr:`Backend.CASADI_QP`, :class:`QPSolver`, also for
corridors); everything nonlinear (time allocation, feasibility) is a CasADi NLP solved
by IPOPT (:attr:`Backend.CASADI_NLP`).  The KKT and CasADi solutions agree to 1e-8
(``tests/test_minsnap.py``).

Each segment is a Bernstein form in normalized time (:mod:`..polynomial`); the
unknowns are its control points.  The result is a :class:`PolynomialTrajectory`: flat
outputs and their derivatives up to snap at any times, like the helix, so every
controller and the simulator accept it.

Modules
-------
:mod:`.problem`
    The problem and its result: options, time allocations, corridor, :class:`MinSnapProblem`,
    :class:`MinSnapResult`, the cost and the equality residual.
:mod:`.constraints`
    The equality constraints of one channel (:class:`~.constraints.ChannelConstraints`) on a
    shared, cached :class:`~.constraints.ConstraintPattern`; :class:`InfeasibleProblemError`.
:mod:`.kkt`
    The closed-form banded KKT solve.
:mod:`.qp`
    The CasADi QP.
:mod:`.nlp`
    The CasADi NLP (IPOPT): time allocation and rotor feasibility.
:mod:`.solver`
    :func:`solve` (the dispatch) and :func:`minimum_snap`.

References
----------
.. [1] D. Mellinger and V. Kumar, "Minimum snap trajectory generation and control for
   quadrotors", ICRA 2011.
"""

from .constraints import CHANNELS, InfeasibleProblemError
from .problem import (
    Backend,
    Corridor,
    FixedTimes,
    FixedTotalTime,
    MinimumTime,
    MinSnapProblem,
    MinSnapResult,
    QPSolver,
    SnapTimeTradeoff,
    TimeAllocation,
    YawCost,
    costs,
)
from .solver import minimum_snap, solve

__all__ = [
    "CHANNELS",
    "Backend",
    "Corridor",
    "FixedTimes",
    "FixedTotalTime",
    "InfeasibleProblemError",
    "MinSnapProblem",
    "MinSnapResult",
    "MinimumTime",
    "QPSolver",
    "SnapTimeTradeoff",
    "TimeAllocation",
    "YawCost",
    "costs",
    "minimum_snap",
    "solve",
]
