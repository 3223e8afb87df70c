"""The batched simulator.

* :mod:`~flatctl.simulation.simulator`: :func:`~flatctl.simulation.simulator.simulate`, its configuration and results, and the
  Python loop (any controller, allocator, plant, effects);
* :mod:`~flatctl.simulation.compiled`: the compiled loop that :func:`~flatctl.simulation.simulator.simulate` runs when every part
  of the flight is compiled (built-in controllers and allocators, the RK4 plant, no effects);
* :mod:`~flatctl.simulation.plant`: the plants (:class:`~flatctl.simulation.plant.RK4Plant`, the interface of others);
* :mod:`~flatctl.simulation.effects`: the runtime of the plant effects.
"""

from .plant import Plant, RK4Plant
from .simulator import (
    DivergenceCriteria,
    Recording,
    SimConfig,
    SimResult,
    VehicleStatus,
    initial_state_on,
    prepare_compiled,
    simulate,
)

__all__ = [
    "DivergenceCriteria",
    "Plant",
    "RK4Plant",
    "Recording",
    "SimConfig",
    "SimResult",
    "VehicleStatus",
    "initial_state_on",
    "prepare_compiled",
    "simulate",
]
