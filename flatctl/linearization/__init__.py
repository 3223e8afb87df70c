"""Linearized loop analysis: the closed loop on CasADi symbols, linearized into python-control models.

=================  ======================================================================
module             what it does
=================  ======================================================================
``closed_loop``    the closed loop (plant + Mellinger, Lee et al. or Snap law) on CasADi
                   symbols, from the generated kernels; loop-breaking points
``linearize``      exact linearization about hover or a trajectory instant into
                   python-control ``StateSpace`` objects (continuous and 10 ms ZOH),
                   eigenvalues, time-scale separation, gain / phase / delay margins
=================  ======================================================================

Examples
--------
>>> from flatctl.linearization import linearize, BreakPoint
>>> from flatctl.controllers.specs import MellingerSpec
>>> loop = linearize(MellingerSpec(attitude_poles=(-20, -20)))
>>> margins = loop.margins(BreakPoint.TORQUE, 0, sampled=True)   # attitude loop, 10 ms ZOH
"""

from .closed_loop import BreakPoint, ClosedLoopModel, closed_loop_model
from .linearize import (
    ClosedLoop,
    LoopMargins,
    OperatingPoint,
    TimeScales,
    linearize,
    minimal_realization,
    time_scales,
)

__all__ = [
    "BreakPoint",
    "ClosedLoop",
    "ClosedLoopModel",
    "LoopMargins",
    "OperatingPoint",
    "TimeScales",
    "closed_loop_model",
    "linearize",
    "minimal_realization",
    "time_scales",
]
