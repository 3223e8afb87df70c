"""Linearized loop analysis, pole-placement studies and the paper's cascade hypothesis.

=====================  ======================================================================
module                 what it does
=====================  ======================================================================
``symbolic``           the closed loop (plant + Mellinger, Lee et al. or Snap law) on CasADi
                       symbols, from the generated kernels; loop-breaking points
``linearize``          exact linearization about hover or a trajectory instant into
                       python-control ``StateSpace`` objects (continuous and 10 ms ZOH),
                       eigenvalues, time-scale separation, gain / phase / delay margins
``study``              pole grids (natural frequency x damping ratio) x the helix sweep,
                       chunked batched simulations, breaking points
``executors``          where chunks run: this process (all cores) or a Dask cluster
``hypothesis``         complex vs real attitude poles at matched bandwidth
``report``             ``reports/poles/`` (``flatctl poles report``)
=====================  ======================================================================

Examples
--------
>>> from flatctl.analysis import linearize, BreakPoint
>>> from flatctl.controllers.specs import MellingerSpec
>>> loop = linearize(MellingerSpec(attitude_poles=(-20, -20)))
>>> margins = loop.margins(BreakPoint.TORQUE, 0, sampled=True)   # attitude loop, 10 ms ZOH
"""

from .executors import DaskExecutor, Executor, LocalExecutor
from .hypothesis import HypothesisResult, MatchedPair, Matching, matched_pairs, run_hypothesis, settling_time
from .linearize import (
    ClosedLoop,
    LoopMargins,
    OperatingPoint,
    TimeScales,
    linearize,
    minimal_realization,
    time_scales,
)
from .study import (
    HelixSweep,
    PoleGrid,
    PoleStudy,
    StudyLoop,
    StudyResult,
    pole_pair,
    run_study,
    sweep_specs,
)
from .symbolic import BreakPoint, ClosedLoopModel, closed_loop_model

__all__ = [
    "BreakPoint",
    "ClosedLoop",
    "ClosedLoopModel",
    "DaskExecutor",
    "Executor",
    "HelixSweep",
    "HypothesisResult",
    "LocalExecutor",
    "LoopMargins",
    "MatchedPair",
    "Matching",
    "OperatingPoint",
    "PoleGrid",
    "PoleStudy",
    "StudyLoop",
    "StudyResult",
    "TimeScales",
    "closed_loop_model",
    "linearize",
    "matched_pairs",
    "minimal_realization",
    "pole_pair",
    "run_hypothesis",
    "run_study",
    "settling_time",
    "sweep_specs",
    "time_scales",
]
