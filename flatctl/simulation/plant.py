"""Plants: what advances the vehicles between control instants.

The simulator holds the realized thrust and body torque over one control period and asks
its plant to advance the state array ``x`` (N, 18) = [r, r_dot, R row-major, omega_B].
:class:`RK4Plant` is flatctl's own integrator; other physics engines (e.g. MuJoCo) plug in
by implementing :meth:`Plant.advance` on the same state layout.

Plant effects (:mod:`flatctl.vehicle.effects`): sensing and model error act in the simulator and
work with every plant.  Rotor dynamics, aerodynamics and wind act in the plant: a plant that
carries them lists their types in :meth:`Plant.carries` and implements :meth:`Plant.advance_rotors`
(rotor commands instead of a held wrench, the rotor speeds as a second state array).  The
simulator refuses, before any work, an effect the chosen plant does not carry
(:meth:`Plant.check_effects`).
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

    def carries(self) -> frozenset[type]:
        """The plant-level effect types (RotorDynamics, Aerodynamics, Wind) this plant integrates."""
        return frozenset()

    def why_not(self, kind: type) -> str:
        """Why this plant cannot carry the effect ``kind`` (for the error message)."""
        return "not implemented by this plant"

    def check_effects(self, kinds) -> None:
        """Raise ValueError naming the first effect type in ``kinds`` that this plant cannot carry."""
        for kind in kinds:
            if kind not in self.carries():
                raise ValueError(f"the {self.name} plant cannot carry {kind.__name__}: {self.why_not(kind)}")

    def advance_rotors(
        self,
        x: np.ndarray,
        s: np.ndarray,
        s_cmd: np.ndarray,
        table: np.ndarray,
        positions: np.ndarray,
        signs: np.ndarray,
        wind: np.ndarray,
        duration: float,
        active: np.ndarray,
    ) -> None:
        """In place: advance the active rows of ``x`` (N, 18) and rotor speeds ``s`` (N, 4) by ``duration``.

        ``s_cmd`` (N, 4) [rad/s]: commanded rotor speeds, held; ``table``: per-vehicle constants
        (:data:`flatctl.vehicle.dynamics.PLANT_TABLE_COLUMNS`); ``positions`` (N, 4, 3) [m] and
        ``signs`` (4,): rotor geometry; ``wind`` (N, 3) [m/s, world], held.
        """
        raise NotImplementedError(f"the {self.name} plant does not carry rotor dynamics or aerodynamics")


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

    def carries(self) -> frozenset[type]:
        from ..vehicle.aero import Aerodynamics
        from ..vehicle.motors import RotorDynamics
        from ..wind import Wind

        return frozenset({RotorDynamics, Aerodynamics, Wind})

    def advance_rotors(self, x, s, s_cmd, table, positions, signs, wind, duration, active) -> None:
        dynamics.advance_rotors(x, s, s_cmd, table, positions, signs, wind, self.dt, self.substeps(duration), active)

    def describe(self) -> str:
        return (
            f"flatctl RK4, {self.dt * 1e3:g} ms step (4th order, global error O(h^4)), "
            "R re-projected on SO(3) each step"
        )
