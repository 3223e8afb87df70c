"""Helix sweeps: one controller configuration flown over a range of helix speeds, batched.

The paper's experiment flies the helix for w = 0, 0.1, ..., 2 rad/s and records the maximum
tracking error delta of each run and the *breaking point*: the smallest w at which the
vehicle diverges.  :func:`run_sweep` runs a configuration's whole sweep as one batch of
vehicles.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from ..controllers.specs import ControllerSpec, build_batch
from ..simulation.simulator import SimConfig, SimResult, VehicleStatus, simulate
from ..trajectories.helix import Helix
from ..trajectories.yaw import ConstantYaw, YawReference
from ..vehicle.params import QuadParams

__all__ = ["SweepResult", "breaking_point", "run_sweep", "PAPER_OMEGAS"]

#: The paper's sweep: w from 0 to 2 rad/s in steps of 0.1.
PAPER_OMEGAS = tuple(round(0.1 * k, 10) for k in range(21))


def breaking_point(omegas: np.ndarray, ok: np.ndarray) -> float:
    """Smallest w whose run did not end OK (nan if every run is OK)."""
    broken = np.flatnonzero(~np.asarray(ok, dtype=bool))
    return float(np.asarray(omegas)[broken[0]]) if broken.size else float("nan")


@dataclass(frozen=True, eq=False)
class SweepResult:
    """A configuration flown over a sweep of helix speeds.

    Attributes
    ----------
    label : str
        The configuration's label.
    omegas : ndarray, shape (W,)
        Helix angular speeds [rad/s].
    result : SimResult
        The batched simulation (vehicle i flew omegas[i]).
    """

    label: str
    omegas: np.ndarray
    result: SimResult

    @property
    def delta(self) -> np.ndarray:
        """Maximum tracking error per w [m] (up to the break for broken runs)."""
        return self.result.delta

    @property
    def ok(self) -> np.ndarray:
        return self.result.status == VehicleStatus.OK

    @property
    def breaking_point(self) -> float:
        """Smallest w that broke [rad/s] (nan: none broke)."""
        return breaking_point(self.omegas, self.ok)

    @property
    def monotone(self) -> bool:
        """True if every w at and above the breaking point broke (no recovery at higher w)."""
        bp = self.breaking_point
        if np.isnan(bp):
            return True
        return bool(np.all(~self.ok[self.omegas >= bp]))

    def index(self, omega: float) -> int:
        """Index of the run nearest to ``omega``."""
        return int(np.argmin(np.abs(self.omegas - omega)))


def run_sweep(
    label: str,
    specs: ControllerSpec | Sequence[ControllerSpec],
    omegas: Sequence[float] = PAPER_OMEGAS,
    params: QuadParams | Sequence[QuadParams] = QuadParams(),
    config: SimConfig = SimConfig(),
    yaw: YawReference = ConstantYaw(),
    duration: float = 10.0,
    model: QuadParams | None = None,
) -> SweepResult:
    """Fly the helix at every ``omegas`` value with one configuration (one batch).

    Parameters
    ----------
    specs : ControllerSpec or one spec per w
        The controller configuration (or per-vehicle configurations of one kind).
    params : QuadParams or one per w
        The plant.
    model : QuadParams, optional
        The controller's vehicle model (default: ``params`` when it is one set, else Table I).
    """
    om = np.asarray(omegas, dtype=float)
    spec_list = [specs] * len(om) if not isinstance(specs, Sequence) else list(specs)
    if len(spec_list) != len(om):
        raise ValueError(f"run_sweep: {len(spec_list)} specs for {len(om)} helix speeds")
    if model is None:
        model = params if isinstance(params, QuadParams) else QuadParams()
    controller = build_batch(spec_list, model, config.dt_control)
    reference = Helix(om, duration=duration, yaw=yaw)
    result = simulate(controller, reference, params, config=config)
    return SweepResult(label, om, result)
