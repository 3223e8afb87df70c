"""Plants: what advances the vehicles between control instants.

The simulator holds the realized thrust and body torque over one control period and asks
its plant to advance the state array ``x`` (N, 18) = [r, r_dot, R row-major, omega_B].
:class:`RK4Plant` is flatctl's own integrator; other physics engines (e.g. MuJoCo) plug in
by implementing :meth:`Plant.advance` on the same state layout.
"""

from __future__ import annotations

import math
from abc import ABC, abstractmethod
from dataclasses import dataclass

import numpy as np

from ..vehicle import dynamics
from ..vehicle.params import ParamArrays

__all__ = ["Plant", "RK4Plant"]


class Plant(ABC):
    """Advances N vehicles under a held wrench (zero-order hold)."""

    name: str = "plant"

    @abstractmethod
    def advance(
        self, x: np.ndarray, p: np.ndarray, tau: np.ndarray, params: ParamArrays, duration: float, active: np.ndarray
    ) -> None:
        """In place: advance the active rows of ``x`` (N, 18) by ``duration`` [s].

        ``p`` (N,) [N] and ``tau`` (N, 3) [N m, body axes] are held over the interval.
        """

    @abstractmethod
    def describe(self) -> str:
        """One line: integrator, step and its error order, for reports."""


@dataclass(frozen=True)
class RK4Plant(Plant):
    """flatctl's plant: classical RK4 at step ``dt`` with a Newton-Schulz SO(3) projection.

    Attributes
    ----------
    dt : float
        RK4 step [s] (default 1 ms); must divide the control period.
    """

    dt: float = 0.001
    name: str = "builtin"

    def __post_init__(self) -> None:
        if not (math.isfinite(self.dt) and self.dt > 0):
            raise ValueError(f"RK4Plant.dt must be finite and > 0 s, got {self.dt!r}")

    def substeps(self, duration: float) -> int:
        n = duration / self.dt
        if abs(n - round(n)) > 1e-9 * max(1.0, n) or round(n) < 1:
            raise ValueError(f"RK4Plant.dt ({self.dt} s) must divide the control period ({duration} s)")
        return int(round(n))

    def advance(self, x, p, tau, params, duration, active) -> None:
        dynamics.advance(x, p, tau, params, self.dt, self.substeps(duration), active)

    def describe(self) -> str:
        return (
            f"flatctl RK4, {self.dt * 1e3:g} ms step (4th order, global error O(h^4)), "
            "R re-projected on SO(3) each step"
        )
