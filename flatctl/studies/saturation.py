"""Rotor saturation study: the breaking point omega* against s_max, allocation, rotors.

The paper's main finding (sections "Stability" and "DISCUSSION") is that both
controllers lose stability because the commanded thrust and torques map to rotor speeds
outside [0, s_max], and that clamping makes it worse; it proposes a vehicle with
reversible thrust as future work.  This study measures it on the paper's helix
experiment (radius 1 m, climb 0.1 m/s, T = 10 s, Delta t = 10 ms, 1 ms RK4):

* **breaking point** omega* of each controller configuration (Snap; Mellinger with
  complex and real attitude poles, ``plant`` and ``monic`` gains; Snap with each
  anti-windup mode) against s_max (thrust-to-weight 1.3 to 5), for each allocation
  strategy and both rotor kinds (unidirectional [0, s_max], bidirectional
  [-s_max, s_max]).  omega* is the smallest omega of the sweep (0, 0.1, ..., 2.0) whose
  run is not :attr:`VehicleStatus.OK` with :class:`DivergenceCriteria` defaults (the
  definition used throughout flatctl); ``None`` when every run is OK.  Whether every run
  above omega* fails is reported too (non-monotone breaking is a finding);
* **approach**: delta (max |r - r_T|) on a fine omega grid (step 0.02) at the default
  s_max, to show how the error grows towards omega*;
* **rotor-speed traces** at the breaking point (clamp, and the best strategy);
* **unbounded rotors**: s_max = inf with bidirectional rotors (no bound at all) and with
  unidirectional ones (only s >= 0), on an extended sweep (default up to 4 rad/s): is
  there a breaking point within omega <= 2 at all?

Each configuration is one batched :func:`~flatctl.simulation.simulate` call over the
whole (s_max x omega) grid (per-vehicle parameters), ``SimConfig(record=False)``;
only the plotted runs are recorded.

Run: ``flatctl saturation`` (or ``python -m analysis.saturation_study``); the report is
written by ``analysis/saturation.py`` (``python -m analysis saturation``).
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from functools import cached_property

import numpy as np

from ..controllers.gains import PAPER_POLES, GainConvention
from ..controllers.snap import SnapAntiWindup
from ..controllers.specs import ControllerSpec, MellingerSpec, SnapSpec
from ..simulation import DivergenceCriteria, SimConfig, SimResult, VehicleStatus
from ..vehicle.allocation import BoundedLeastSquares, TorquePriority
from ..vehicle.params import QuadParams
from ..vehicle.rotors import Allocator, Clamp
from .executors import Executor
from .sweep import BreakingPoint, HelixSweep, SweepResult, fly, run_sweep

__all__ = [
    "APPROACH_OMEGAS",
    "ControllerCase",
    "DEFAULT_ALLOCATORS",
    "DEFAULT_CASES",
    "DEFAULT_THRUST_TO_WEIGHT",
    "OMEGAS",
    "SaturationStudy",
    "SaturationStudySpec",
    "Sweep",
    "Trace",
    "UNBOUNDED_OMEGAS",
    "quick_spec",
    "run",
    "s_max_grid",
]


def _grid(stop: float, step: float) -> tuple[float, ...]:
    n = int(round(stop / step))
    return tuple(round(k * step, 10) for k in range(n + 1))


#: The paper's sweep of helix angular speeds [rad/s]: 0, 0.1, ..., 2.0.
OMEGAS = _grid(2.0, 0.1)
#: Fine sweep for the approach to omega* [rad/s]: 0, 0.02, ..., 2.0.
APPROACH_OMEGAS = _grid(2.0, 0.02)
#: Extended sweep for unbounded rotors [rad/s]: 0, 0.1, ..., 4.0.
UNBOUNDED_OMEGAS = _grid(4.0, 0.1)
#: Thrust-to-weight ratios 4 k_F s_max^2 / (m g) of the s_max grid [-] (the default
#: s_max = 300 rad/s, T/W 2.20, is added by :func:`s_max_grid`).
DEFAULT_THRUST_TO_WEIGHT = (1.3, 1.4, 1.5, 1.6, 1.8, 2.0, 2.5, 3.0, 3.5, 4.0, 4.5, 5.0)


def s_max_grid(thrust_to_weight: Sequence[float], base: QuadParams = QuadParams()) -> tuple[float, ...]:
    """Rotor bounds for the given thrust-to-weight ratios plus ``base.s_max``, ascending.

    Parameters
    ----------
    thrust_to_weight : sequence of float
        Ratios 4 k_F s_max^2 / (m g) [-].
    base : QuadParams
        The vehicle (its own s_max is included).

    Returns
    -------
    tuple of float
        s_max [rad/s], ascending, without duplicates.
    """
    values = {float(base.with_thrust_to_weight(r).s_max) for r in thrust_to_weight}
    values.add(float(base.s_max))
    return tuple(sorted(values))


@dataclass(frozen=True)
class ControllerCase:
    """One controller configuration of the study, with the study's short labels.

    Attributes
    ----------
    spec : ControllerSpec
        Poles, gain convention, law and (Snap) anti-windup.
    """

    spec: ControllerSpec

    def __post_init__(self) -> None:
        if not isinstance(self.spec, ControllerSpec):
            raise TypeError(
                f"ControllerCase.spec must be a ControllerSpec (SnapSpec, MellingerSpec, ...), got {self.spec!r}"
            )

    @property
    def anti_windup(self) -> SnapAntiWindup:
        """The spec's anti-windup mode (NONE for a kind without one: the cascades have no memory)."""
        return getattr(self.spec, "anti_windup", SnapAntiWindup.NONE)

    @property
    def controller(self) -> str:
        """The controller without the anti-windup option (groups cases in tables): the spec's
        :attr:`~flatctl.controllers.ControllerSpec.short_label`."""
        return self.spec.short_label

    @property
    def label(self) -> str:
        """Short label, e.g. ``Snap``, ``Snap + AW thrust``, ``Mellinger complex, monic``."""
        if self.anti_windup is SnapAntiWindup.NONE:
            return self.controller
        return f"{self.controller} + AW {self.anti_windup.value}"

    @property
    def description(self) -> str:
        """Long label: poles, gains, law and anti-windup (the spec's label)."""
        return self.spec.label


#: The study's controllers: Snap (corrected), the four Mellinger variants, Snap with anti-windup.
DEFAULT_CASES: tuple[ControllerCase, ...] = (
    ControllerCase(SnapSpec()),
    ControllerCase(MellingerSpec(PAPER_POLES.mellinger_attitude_complex, convention=GainConvention.PLANT)),
    ControllerCase(MellingerSpec(PAPER_POLES.mellinger_attitude_complex, convention=GainConvention.MONIC)),
    ControllerCase(MellingerSpec(PAPER_POLES.mellinger_attitude_real, convention=GainConvention.PLANT)),
    ControllerCase(MellingerSpec(PAPER_POLES.mellinger_attitude_real, convention=GainConvention.MONIC)),
    ControllerCase(SnapSpec(anti_windup=SnapAntiWindup.THRUST)),
    ControllerCase(SnapSpec(anti_windup=SnapAntiWindup.THRUST_AND_RATE)),
)

#: The study's allocation strategies: the paper's clamp, torque priority in both orders
#: of the secondary axes, bounded least squares with equal and with yaw-light weights.
DEFAULT_ALLOCATORS: tuple[Allocator, ...] = (
    Clamp(),
    TorquePriority(),
    TorquePriority(yaw_over_thrust=False),
    BoundedLeastSquares(),
    BoundedLeastSquares((1.0, 1.0, 1.0, 0.1)),
)


def _check_omegas(values: Sequence[float], name: str) -> tuple[float, ...]:
    arr = np.asarray(values, dtype=float)
    if arr.ndim != 1 or arr.size < 1 or not np.all(np.isfinite(arr)) or np.any(arr < 0):
        raise ValueError(f"SaturationStudySpec.{name} must be a non-empty list of finite omega >= 0 rad/s")
    if np.any(np.diff(arr) <= 0):
        raise ValueError(f"SaturationStudySpec.{name} must be strictly increasing")
    return tuple(float(x) for x in arr)


@dataclass(frozen=True)
class SaturationStudySpec:
    """What the saturation study runs.

    Attributes
    ----------
    omegas : tuple of float
        Helix angular speeds of the breaking-point sweep [rad/s], increasing.
    s_max : tuple of float
        Rotor speed bounds [rad/s], increasing; must contain ``base.s_max``.
    cases : tuple of ControllerCase
    allocators : tuple of Allocator
    rotor_kinds : tuple of bool
        ``bidirectional`` values to run (False: [0, s_max], True: [-s_max, s_max]).
    approach_omegas : tuple of float
        Fine sweep at the default s_max for delta versus omega [rad/s].
    unbounded_omegas : tuple of float
        Sweep with s_max = inf [rad/s].
    base : QuadParams
        Table I; its s_max is the default one.
    duration : float
        Helix duration T [s] (the paper's 10 s); also the simulated time.
    dt_control, dt_physics : float
        Controller period and RK4 step [s].
    divergence : DivergenceCriteria
    """

    omegas: tuple[float, ...] = OMEGAS
    s_max: tuple[float, ...] = field(default_factory=lambda: s_max_grid(DEFAULT_THRUST_TO_WEIGHT))
    cases: tuple[ControllerCase, ...] = DEFAULT_CASES
    allocators: tuple[Allocator, ...] = DEFAULT_ALLOCATORS
    rotor_kinds: tuple[bool, ...] = (False, True)
    approach_omegas: tuple[float, ...] = APPROACH_OMEGAS
    unbounded_omegas: tuple[float, ...] = UNBOUNDED_OMEGAS
    base: QuadParams = field(default_factory=QuadParams)
    duration: float = 10.0
    dt_control: float = 0.01
    dt_physics: float = 0.001
    divergence: DivergenceCriteria = field(default_factory=DivergenceCriteria)

    def __post_init__(self) -> None:
        for name in ("omegas", "approach_omegas", "unbounded_omegas"):
            object.__setattr__(self, name, _check_omegas(getattr(self, name), name))
        s = np.asarray(self.s_max, dtype=float)
        if s.ndim != 1 or s.size < 1 or np.any(np.diff(s) <= 0) or not np.all(np.isfinite(s)):
            raise ValueError("SaturationStudySpec.s_max must be a non-empty, strictly increasing list of finite rad/s")
        if not any(math.isclose(x, self.base.s_max, rel_tol=0, abs_tol=1e-9) for x in s):
            raise ValueError(f"SaturationStudySpec.s_max must contain the default s_max = {self.base.s_max} rad/s")
        for x in s:
            self.base.replace(s_max=float(x))  # validates s_max > s_hover with a clear message
        object.__setattr__(self, "s_max", tuple(float(x) for x in s))
        if not self.cases or not all(isinstance(c, ControllerCase) for c in self.cases):
            raise TypeError("SaturationStudySpec.cases must be a non-empty tuple of ControllerCase")
        if not self.allocators or not all(isinstance(a, Allocator) for a in self.allocators):
            raise TypeError("SaturationStudySpec.allocators must be a non-empty tuple of Allocator")
        if len({a.name for a in self.allocators}) != len(self.allocators):
            raise ValueError("SaturationStudySpec.allocators must have distinct names")
        if not self.rotor_kinds or not all(isinstance(b, bool) for b in self.rotor_kinds):
            raise TypeError("SaturationStudySpec.rotor_kinds must be a non-empty tuple of bool")
        if not (math.isfinite(self.duration) and self.duration > 0):
            raise ValueError(f"SaturationStudySpec.duration must be finite and > 0 s, got {self.duration!r}")
        SimConfig(dt_control=self.dt_control, dt_physics=self.dt_physics)  # validates the steps

    @property
    def default_index(self) -> int:
        """Index of the default s_max in ``s_max``."""
        return int(np.argmin(np.abs(np.asarray(self.s_max) - self.base.s_max)))

    @property
    def n_batches(self) -> int:
        """The batches :func:`~flatctl.studies.saturation.run` reports to its ``progress`` (the
        sweeps, the approach and the unbounded sweeps; the few recorded traces are not counted)."""
        n_alloc = len(self.allocators)
        approach = sum(c.anti_windup is SnapAntiWindup.NONE for c in self.cases) * n_alloc
        return len(self.cases) * (n_alloc * len(self.rotor_kinds) + 1 + n_alloc) + approach

    def thrust_to_weight(self, s_max: float) -> float:
        """Thrust-to-weight ratio of the base vehicle with rotor bound ``s_max`` [-]."""
        return 4.0 * self.base.k_F * s_max**2 / (self.base.m * self.base.g)

    def config(self, allocator: Allocator, record: bool) -> SimConfig:
        return SimConfig(
            duration=self.duration,
            dt_control=self.dt_control,
            dt_physics=self.dt_physics,
            allocator=allocator,
            divergence=self.divergence,
            record=record,
        )


def quick_spec() -> SaturationStudySpec:
    """A small study (3 s_max, omega step 0.2, 3 cases, 3 allocators) for smoke runs.

    Returns
    -------
    SaturationStudySpec
    """
    return SaturationStudySpec(
        omegas=_grid(2.0, 0.2),
        s_max=s_max_grid((1.5, 3.0)),
        cases=DEFAULT_CASES[:1] + DEFAULT_CASES[2:3] + DEFAULT_CASES[5:6],
        allocators=DEFAULT_ALLOCATORS[:2] + DEFAULT_ALLOCATORS[3:4],
        approach_omegas=_grid(2.0, 0.1),
        unbounded_omegas=_grid(3.0, 0.2),
    )


@dataclass(frozen=True, eq=False)
class Sweep:
    """One configuration (controller case, allocator, rotor kind) over an (s_max x omega) grid.

    Attributes
    ----------
    case : ControllerCase
    allocator : Allocator
    bidirectional : bool
    s_max : ndarray, shape (S,)
        Rotor bounds [rad/s] (inf: unbounded).
    result : SweepResult
        The runs, one row per s_max (shape (S, W)).
    wall_time : float
        Wall time of the batched simulation [s] (for benchmarks; reports do not show it).
    """

    case: ControllerCase
    allocator: Allocator
    bidirectional: bool
    s_max: np.ndarray
    result: SweepResult
    wall_time: float

    @property
    def omegas(self) -> np.ndarray:
        """Helix angular speeds [rad/s], shape (W,)."""
        return self.result.omegas

    @property
    def status(self) -> np.ndarray:
        """:class:`VehicleStatus` per run, shape (S, W)."""
        return self.result.status

    @property
    def t_break(self) -> np.ndarray:
        """Time of breaking [s] (nan: did not break), shape (S, W)."""
        return self.result.t_break

    @property
    def delta(self) -> np.ndarray:
        """Maximum tracking error max |r - r_T| [m] (up to the break), shape (S, W)."""
        return self.result.delta

    @property
    def saturation_fraction(self) -> np.ndarray:
        """Fraction of control steps with a rotor on a bound [-], shape (S, W)."""
        return self.result.saturation_fraction

    @property
    def first_saturation(self) -> np.ndarray:
        """First saturated control instant [s] (nan: never), shape (S, W)."""
        return self.result.first_saturation

    @cached_property
    def breaking(self) -> tuple[BreakingPoint, ...]:
        """The breaking point at each s_max (length S)."""
        return tuple(self.result.breaking(k) for k in range(len(self.s_max)))

    @property
    def rotors(self) -> str:
        return "bidirectional" if self.bidirectional else "unidirectional"

    def at(self, s_max: float) -> BreakingPoint:
        """Breaking point at rotor bound ``s_max`` [rad/s] (must be on the grid)."""
        hit = np.flatnonzero(np.isclose(self.s_max, s_max, rtol=0, atol=1e-9) | (self.s_max == s_max))
        if hit.size == 0:
            raise KeyError(f"s_max = {s_max} rad/s is not on this sweep's grid {self.s_max.tolist()}")
        return self.breaking[int(hit[0])]


@dataclass(frozen=True, eq=False)
class Trace:
    """A recorded run (rotor speeds at a breaking point).

    Attributes
    ----------
    case : ControllerCase
    allocator : Allocator
    omega : float
        Helix angular speed [rad/s].
    s_max : float
        Rotor bound [rad/s].
    bidirectional : bool
    result : SimResult
        One vehicle, recorded.
    """

    case: ControllerCase
    allocator: Allocator
    omega: float
    s_max: float
    bidirectional: bool
    result: SimResult


@dataclass(frozen=True, eq=False)
class SaturationStudy:
    """Everything the saturation study measured.

    Attributes
    ----------
    spec : SaturationStudySpec
    sweeps : tuple of Sweep
        The breaking-point grid: every case x allocator x rotor kind over spec.s_max x spec.omegas.
    approach : tuple of Sweep
        Fine sweeps at the default s_max (unidirectional), every case without anti-windup x allocator.
    unbounded : tuple of Sweep
        s_max = inf over spec.unbounded_omegas: every case with bidirectional rotors
        (clamp: nothing to allocate) and with unidirectional rotors for every allocator.
    traces : tuple of Trace
        Recorded runs at the breaking point (default s_max, unidirectional): clamp and
        the best strategy of every case.
    wall_times : dict
        Wall time [s] of each phase (``sweeps``, ``approach``, ``unbounded``, ``traces``)
        and ``total``.
    """

    spec: SaturationStudySpec
    sweeps: tuple[Sweep, ...]
    approach: tuple[Sweep, ...]
    unbounded: tuple[Sweep, ...]
    traces: tuple[Trace, ...]
    wall_times: dict

    def sweep(self, case: ControllerCase, allocator: Allocator, bidirectional: bool = False) -> Sweep:
        for s in self.sweeps:
            if s.case == case and s.allocator == allocator and s.bidirectional == bidirectional:
                return s
        raise KeyError(f"no sweep for {case.label}, {allocator.name}, bidirectional={bidirectional}")

    def best_allocator(self, case: ControllerCase, bidirectional: bool = False) -> Allocator:
        """The allocator with the largest omega* at the default s_max.

        Ties: the smaller delta at the largest omega every tied allocator tracks, then
        the order of ``spec.allocators``.
        """
        k = self.spec.default_index
        sweeps = [self.sweep(case, a, bidirectional) for a in self.spec.allocators]
        top = max(s.breaking[k].omega_star for s in sweeps)
        tied = [s for s in sweeps if s.breaking[k].omega_star == top]
        if len(tied) == 1:
            return tied[0].allocator
        ok = np.all([s.status[k] == VehicleStatus.OK for s in tied], axis=0)
        below = np.flatnonzero(ok)
        if below.size == 0:
            return tied[0].allocator
        j = int(below[-1])
        deltas = [float(s.delta[k, j]) for s in tied]
        return tied[int(np.argmin(deltas))].allocator


def _params_grid(
    spec: SaturationStudySpec, s_max: Sequence[float], bidirectional: bool, n_omega: int
) -> list[QuadParams]:
    out = []
    for s in s_max:
        p = spec.base.replace(s_max=float(s), bidirectional=bidirectional)
        out.extend([p] * n_omega)
    return out


def _run_sweep(
    spec: SaturationStudySpec,
    case: ControllerCase,
    allocator: Allocator,
    bidirectional: bool,
    s_max: Sequence[float],
    omegas: Sequence[float],
    executor: Executor | None,
) -> Sweep:
    """One batched simulation over the (s_max x omega) grid (one row per s_max)."""
    params = [spec.base.replace(s_max=float(s), bidirectional=bidirectional) for s in s_max]
    t0 = time.perf_counter()
    res = run_sweep(
        case.spec,
        HelixSweep(tuple(omegas), duration=spec.duration),
        params,
        spec.config(allocator, record=False),
        model=spec.base,
        executor=executor,
    )
    wall = time.perf_counter() - t0
    return Sweep(case, allocator, bidirectional, np.asarray(s_max, dtype=float), res, wall)


def _record(
    spec: SaturationStudySpec,
    case: ControllerCase,
    allocator: Allocator,
    omega: float,
    s_max: float,
    bidirectional: bool,
    executor: Executor | None,
) -> Trace:
    params = spec.base.replace(s_max=s_max, bidirectional=bidirectional)
    res = fly(
        case.spec,
        (float(omega),),
        HelixSweep(duration=spec.duration),
        params,
        spec.config(allocator, record=True),
        model=spec.base,
        executor=executor,
    )
    return Trace(case, allocator, float(omega), float(s_max), bidirectional, res)


def run(
    spec: SaturationStudySpec | None = None,
    progress: Callable[[str], None] | None = None,
    executor: Executor | None = None,
) -> SaturationStudy:
    """Run the saturation study.

    Parameters
    ----------
    spec : SaturationStudySpec, optional
        Default: the full study (about 25 000 simulated flights).
    progress : callable, optional
        Called with a one-line message after each of the
        :attr:`~flatctl.studies.saturation.SaturationStudySpec.n_batches` batches (e.g. ``print``,
        or the ``advance`` of ``flatctl.cli.progress.progress_bar``).
    executor : Executor, optional
        Where the batches run (default: this process).

    Returns
    -------
    SaturationStudy
    """
    spec = SaturationStudySpec() if spec is None else spec
    say = progress or (lambda message: None)
    t_start = time.perf_counter()
    walls: dict[str, float] = {}

    t0 = time.perf_counter()
    sweeps = []
    for case in spec.cases:
        for allocator in spec.allocators:
            for bi in spec.rotor_kinds:
                sw = _run_sweep(spec, case, allocator, bi, spec.s_max, spec.omegas, executor)
                sweeps.append(sw)
                k = spec.default_index
                say(
                    f"sweep {case.label}, {allocator.name}, {sw.rotors}: omega* {sw.breaking[k].text} at the default s_max"
                )
    walls["sweeps"] = time.perf_counter() - t0

    t0 = time.perf_counter()
    approach = []
    for case in spec.cases:
        if case.anti_windup is not SnapAntiWindup.NONE:
            continue
        for allocator in spec.allocators:
            sw = _run_sweep(spec, case, allocator, False, (spec.base.s_max,), spec.approach_omegas, executor)
            approach.append(sw)
            say(f"approach {case.label}, {allocator.name}: fine omega* {sw.breaking[0].text}")
    walls["approach"] = time.perf_counter() - t0

    t0 = time.perf_counter()
    unbounded = []
    for case in spec.cases:
        sw = _run_sweep(spec, case, Clamp(), True, (math.inf,), spec.unbounded_omegas, executor)
        unbounded.append(sw)
        say(f"unbounded {case.label}, bidirectional: omega* {sw.breaking[0].text}")
        for allocator in spec.allocators:
            sw = _run_sweep(spec, case, allocator, False, (math.inf,), spec.unbounded_omegas, executor)
            unbounded.append(sw)
            say(f"unbounded {case.label}, {allocator.name}, unidirectional: omega* {sw.breaking[0].text}")
    walls["unbounded"] = time.perf_counter() - t0

    partial = SaturationStudy(spec, tuple(sweeps), tuple(approach), tuple(unbounded), (), {})
    t0 = time.perf_counter()
    traces = []
    k = spec.default_index
    s_default = spec.s_max[k]
    for case in spec.cases:
        chosen = [spec.allocators[0]]
        best = partial.best_allocator(case)
        if best != chosen[0]:
            chosen.append(best)
        for allocator in chosen:
            bp = partial.sweep(case, allocator).breaking[k]
            omega = bp.omega_star if bp.broke else spec.omegas[-1]
            traces.append(_record(spec, case, allocator, omega, s_default, False, executor))
    walls["traces"] = time.perf_counter() - t0
    walls["total"] = time.perf_counter() - t_start
    return SaturationStudy(spec, tuple(sweeps), tuple(approach), tuple(unbounded), tuple(traces), walls)
