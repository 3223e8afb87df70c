"""Linearized loop analysis: the closed loop on CasADi symbols, linearized into python-control models.

=================  ======================================================================
module             what it does
=================  ======================================================================
``closed_loop``    the closed loop (plant + Mellinger, Lee et al. or Snap law) on CasADi
                   symbols, from the generated kernels; loop-breaking points
``linearize``      exact linearization about hover or a trajectory instant into
                   python-control ``StateSpace`` objects (continuous and 10 ms ZOH),
                   eigenvalues, time-scale separation, gain / phase / delay margins
``roots``          computed eigenvalues as roots with multiplicities, within the
                   eigensolver's error (an m-fold root spreads by ~ eps^(1/m) |lambda|)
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
from .roots import RootGroup, damping_ratios, group_roots, root_tolerance

__all__ = [
    "BreakPoint",
    "ClosedLoop",
    "ClosedLoopModel",
    "LoopMargins",
    "OperatingPoint",
    "RootGroup",
    "TimeScales",
    "closed_loop_model",
    "damping_ratios",
    "group_roots",
    "linearize",
    "minimal_realization",
    "root_tolerance",
    "time_scales",
]
