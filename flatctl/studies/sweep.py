"""The helix sweep: the one runner, result type and breaking-point definition of every study.

The paper's experiment flies the helix of eq. (sigma) for w = 0, 0.1, ..., 2 rad/s and records
the maximum tracking error delta of each run and the **breaking point**: the smallest w whose
run did not end OK (:func:`breaking_point`).  Every study of flatctl (the paper's, pole grids,
the cascade hypothesis, rotor saturation, plant validation) is a set of such runs:

* :class:`HelixSweep` — the helix (radius, climb rate, duration, yaw) and its speeds w;
* :func:`fly` — the one runner: N runs (a spec, a helix speed, a plant and its effects per run), cut into
  chunks of one batched :func:`~flatctl.simulation.simulate` call each, executed by an
  :class:`~flatctl.studies.executors.Executor` (this process or a Dask cluster), merged into one
  :class:`~flatctl.simulation.SimResult`;
* :func:`fly_shared` — several sets of runs, those that can share a batch (:func:`share_batches`: one
  controller kind, one simulation setting) flown as one: a study of many short sweeps pays the
  per-call overhead once per batch, not per sweep;
* :func:`run_sweep` — a sweep of one or more configurations over the helix speeds, as a
  :class:`SweepResult` with grid-shaped outcomes and breaking points.

The arithmetic per vehicle does not depend on the batch, so a study gives the same numbers bit
for bit whatever its chunking or executor.

**Breaking point.**  ``omega_star`` is the smallest sweep value whose run is not
:attr:`~flatctl.simulation.VehicleStatus.OK`; when every run is OK it is :data:`NO_BREAK`
(``math.inf``: no run up to the sweep's largest w broke).  The breaking point of a sweep whose
loop is linearly unstable is a finite-horizon quantity (the run breaks once the error reaches
the threshold within T), see the claims of :mod:`flatctl.studies.claims`.
"""

from __future__ import annotations

import math
import threading
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field

import numpy as np

from ..controllers.gains import stack_gains
from ..controllers.specs import ControllerSpec, build_batch
from ..simulation.simulator import SimConfig, SimResult, VehicleStatus, prepare_compiled, simulate
from ..trajectories.helix import Helix
from ..trajectories.yaw import ConstantYaw, TangentYaw
from ..vehicle.effects import Effects
from ..vehicle.params import QuadParams
from .executors import Executor, LocalExecutor

__all__ = [
    "NO_BREAK",
    "PAPER_OMEGAS",
    "BreakingPoint",
    "HelixSweep",
    "RunChunk",
    "SharedBatch",
    "SweepResult",
    "breaking_point",
    "breaking_points",
    "Flights",
    "fly",
    "fly_all",
    "fly_chunk",
    "fly_shared",
    "run_sweep",
    "share_batches",
]

#: The paper's sweep: w from 0 to 2 rad/s in steps of 0.1.
PAPER_OMEGAS = tuple(round(0.1 * k, 10) for k in range(21))

#: The breaking point of a sweep in which no run broke [rad/s].
NO_BREAK = math.inf


@dataclass(frozen=True)
class HelixSweep:
    """The paper's helix experiment (section "Simulation Results").

    Attributes
    ----------
    omegas : tuple of float
        Helix angular speeds w [rad/s] (default 0, 0.1, ..., 2).
    radius : float
        [m] (paper: 1).
    climb_rate : float
        Mean climb rate [m/s] (paper: 0.1).
    duration : float
        T [s] (paper: 10).
    yaw : ConstantYaw or TangentYaw
        Yaw reference (paper silent; default psi_T = 0).
    """

    omegas: tuple[float, ...] = PAPER_OMEGAS
    radius: float = 1.0
    climb_rate: float = 0.1
    duration: float = 10.0
    yaw: ConstantYaw | TangentYaw = field(default_factory=ConstantYaw)

    def __post_init__(self) -> None:
        om = tuple(float(w) for w in self.omegas)
        if not om or not all(math.isfinite(w) for w in om):
            raise ValueError(f"HelixSweep.omegas must be a non-empty list of finite rad/s, got {self.omegas!r}")
        object.__setattr__(self, "omegas", om)
        Helix(np.array(om), self.radius, self.climb_rate, self.duration, self.yaw)  # validates

    def helix(self, omegas: Sequence[float] | np.ndarray) -> Helix:
        """The helices of this sweep's geometry at the angular speeds ``omegas`` [rad/s] (a batch)."""
        return Helix(np.asarray(omegas, dtype=float), self.radius, self.climb_rate, self.duration, self.yaw)

    def feasibility_limit(self, params: QuadParams, dt: float = 0.01) -> float:
        """Smallest w of the sweep whose reference needs rotor speeds outside the bounds [rad/s].

        The flat-output map (:func:`flatctl.flatness.reference_inputs`) of each helix, checked at
        every control instant (step ``dt``) against ``params``' rotor range: no controller can
        fly such a reference exactly, so a controller that tracks exactly below it breaks (or
        saturates) from it on.  :data:`NO_BREAK` (inf) when every reference of the sweep is feasible.
        """
        from ..flatness import reference_inputs

        t = np.linspace(0.0, self.duration, int(round(self.duration / dt)) + 1)
        for w in sorted(self.omegas):
            ri = reference_inputs(self.helix(np.array([w])).flat_output(t)[:, 0], params)
            if not np.all(ri.feasible(params)):
                return float(w)
        return NO_BREAK


# ----------------------------------------------------------------------------- breaking points
@dataclass(frozen=True)
class BreakingPoint:
    """The breaking point of one sweep of helix speeds (the one definition; module docstring).

    Attributes
    ----------
    omega_star : float
        Smallest w [rad/s] whose run is not OK; :data:`NO_BREAK` (inf) when every run is OK.
    status : VehicleStatus
        How the run at omega* ended (OK when there is no breaking point).
    t_break : float
        When the run at omega* broke [s] (nan without a breaking point).
    saturated_before_break : bool
        A rotor was on a bound at or before t_break in the run at omega*.
    monotone : bool
        Every run with w >= omega* fails (True without a breaking point).
    recovered : tuple of float
        The w > omega* whose runs are OK [rad/s] (empty when monotone).
    last_ok : float or None
        Largest w < omega* [rad/s] (None if omega* is the first of the sweep or absent).
    """

    omega_star: float
    status: VehicleStatus
    t_break: float
    saturated_before_break: bool
    monotone: bool
    recovered: tuple[float, ...]
    last_ok: float | None

    @property
    def broke(self) -> bool:
        """A run of the sweep broke (``omega_star`` is finite)."""
        return not math.isinf(self.omega_star)

    @property
    def text(self) -> str:
        """``1.4``; ``none`` (no break within the sweep); a trailing ``*`` when non-monotone."""
        if not self.broke:
            return "none"
        return f"{self.omega_star:.2g}" + ("" if self.monotone else "*")


def breaking_points(omegas: Sequence[float], status: np.ndarray) -> np.ndarray:
    """omega* of every sweep of a grid.

    Parameters
    ----------
    omegas : sequence of float, shape (W,)
        Increasing helix angular speeds [rad/s].
    status : ndarray of int, shape (..., W)
        :class:`~flatctl.simulation.VehicleStatus` of every run.

    Returns
    -------
    ndarray, shape (...)
        The first omega whose run is not OK [rad/s]; :data:`NO_BREAK` (inf) where none broke.
    """
    om = np.asarray(omegas, dtype=float)
    broke = np.asarray(status) != VehicleStatus.OK
    if broke.shape[-1:] != om.shape:
        raise ValueError(f"status must end with the sweep's {om.size} helix speeds, got shape {broke.shape}")
    first = np.argmax(broke, axis=-1)
    return np.where(broke.any(axis=-1), om[first], NO_BREAK)


def breaking_point(
    omegas: Sequence[float],
    status: np.ndarray,
    t_break: np.ndarray | None = None,
    first_saturation: np.ndarray | None = None,
) -> BreakingPoint:
    """Breaking point of one sweep (see :class:`BreakingPoint`).

    Parameters
    ----------
    omegas : sequence of float, shape (W,)
        Increasing helix angular speeds [rad/s].
    status : ndarray of int, shape (W,)
        :class:`VehicleStatus` per run.
    t_break, first_saturation : ndarray, shape (W,), optional
        From the :class:`SimResult` (time of breaking, first saturated instant) [s].

    Returns
    -------
    BreakingPoint
        omega* [rad/s] (:data:`NO_BREAK` if no run broke), the status and time of the break, whether
        a rotor saturated before it, and the OK runs above it (non-monotone breaking).
    """
    om = np.asarray(omegas, dtype=float)
    st = np.asarray(status)
    if om.shape != st.shape or om.ndim != 1:
        raise ValueError(f"omegas and status must have the same shape (W,), got {om.shape} and {st.shape}")
    bad = np.flatnonzero(st != VehicleStatus.OK)
    if bad.size == 0:
        return BreakingPoint(NO_BREAK, VehicleStatus.OK, math.nan, False, True, (), None)
    i = int(bad[0])
    above_ok = np.flatnonzero(st[i:] == VehicleStatus.OK) + i
    tb = math.nan if t_break is None else float(t_break[i])
    sat = False
    if first_saturation is not None and math.isfinite(float(first_saturation[i])):
        sat = not math.isfinite(tb) or float(first_saturation[i]) <= tb
    return BreakingPoint(
        omega_star=float(om[i]),
        status=VehicleStatus(int(st[i])),
        t_break=tb,
        saturated_before_break=sat,
        monotone=above_ok.size == 0,
        recovered=tuple(float(om[j]) for j in above_ok),
        last_ok=float(om[i - 1]) if i > 0 else None,
    )


# ----------------------------------------------------------------------------- the runner
@dataclass(frozen=True)
class RunChunk:
    """Runs ``start <= i < stop`` of a set of runs: one batched simulation (picklable, for any executor).

    Attributes
    ----------
    specs : tuple of ControllerSpec
        One per run of the chunk, or one for all (same :attr:`~ControllerSpec.batch_key`).
    omegas : tuple of float
        Helix angular speed of each run [rad/s].
    params : tuple of QuadParams
        The plant of each run, or one for all.
    model : QuadParams
        The controllers' vehicle model.
    sweep : HelixSweep
        The helix geometry (its own ``omegas`` are not used).
    config : SimConfig
    start, stop : int
        Position of the chunk in the whole set.
    effects : tuple of Effects, or None
        The plant effects of each run, or one for all; None: the paper's plant.
    """

    specs: tuple[ControllerSpec, ...]
    omegas: tuple[float, ...]
    params: tuple[QuadParams, ...]
    model: QuadParams
    sweep: HelixSweep
    config: SimConfig
    start: int
    stop: int
    effects: tuple[Effects, ...] | None = None


# numba's default threading layer must not be entered by two threads at once; a Dask worker with
# several threads runs its chunks one at a time (each already uses every core).
_SIM_LOCK = threading.Lock()


def _controller(specs: Sequence[ControllerSpec], models: Sequence[QuadParams], dt: float):
    """One batched controller of N specs on N vehicle models (one model: :func:`build_batch`)."""
    if len(set(models)) == 1:
        return build_batch(list(specs), models[0], dt)
    placed: dict = {}
    gains = []
    for spec, model in zip(specs, models, strict=True):
        key = (spec, model)
        if key not in placed:
            placed[key] = spec.gains(model)
        gains.append(placed[key])
    return specs[0].build_with(stack_gains(gains), list(models), dt)


def fly_chunk(chunk: RunChunk) -> SimResult:
    """Simulate one chunk: one batched controller, one ``simulate`` call.

    With a :class:`~flatctl.vehicle.effects.ModelError` among the effects each run's controller is
    placed on its own model (``effects.model_params(model)``: the gains of a model-based design
    such as Mellinger's plant convention follow the believed m and J).

    Parameters
    ----------
    chunk : RunChunk
        The runs (specs, helix speeds, plants, effects) of one chunk.

    Returns
    -------
    SimResult
        One vehicle per run of the chunk.
    """
    n = chunk.stop - chunk.start
    specs = chunk.specs if len(chunk.specs) == n else chunk.specs * n
    effects = None
    models: Sequence[QuadParams] = (chunk.model,)
    if chunk.effects is not None:
        effects = chunk.effects[0] if len(chunk.effects) == 1 else list(chunk.effects)
        elist = chunk.effects if len(chunk.effects) == n else chunk.effects * n
        if any(e.model_error_on for e in elist):
            models = [e.model_params(chunk.model) for e in elist]
    if len(models) == 1:
        controller = build_batch(specs, models[0], chunk.config.dt_control)
    else:
        controller = _controller(specs, models, chunk.config.dt_control)
    params = chunk.params[0] if len(chunk.params) == 1 else list(chunk.params)
    with _SIM_LOCK:
        return simulate(controller, chunk.sweep.helix(chunk.omegas), params, config=chunk.config, n=n, effects=effects)


def fly(
    specs: ControllerSpec | Sequence[ControllerSpec],
    omegas: Sequence[float],
    sweep: HelixSweep = HelixSweep(),
    params: QuadParams | Sequence[QuadParams] = QuadParams(),
    config: SimConfig = SimConfig(),
    model: QuadParams | None = None,
    executor: Executor | None = None,
    chunk_size: int | None = None,
    progress: Callable[[int, int], None] | None = None,
    effects: Effects | Sequence[Effects] | None = None,
) -> SimResult:
    """Fly N helix runs (run i: ``specs[i]``, speed ``omegas[i]``, plant ``params[i]``, ``effects[i]``) through an executor.

    Parameters
    ----------
    specs : ControllerSpec or sequence of N
        Configurations of one controller kind (equal :attr:`~ControllerSpec.batch_key`).
    omegas : sequence of N float
        Helix angular speeds [rad/s].
    sweep : HelixSweep
        The helix geometry.
    params : QuadParams or sequence of N
        The plant of each run.
    config : SimConfig
    model : QuadParams, optional
        The controllers' vehicle model (default: ``params`` when it is one set, else Table I).
    executor : Executor, optional
        Default :class:`~flatctl.studies.executors.LocalExecutor` (this process, all cores).
    chunk_size : int, optional
        Runs per batched simulation (default: all in one).  Memory per chunk grows with it
        (the reference's flat outputs at every control instant, about 0.35 MB per 10 s run).
    progress : callable(done, total), optional
        Called after each chunk.
    effects : Effects or sequence of N, optional
        The plant effects of each run (:mod:`flatctl.vehicle.effects`; a Monte Carlo over seeds
        or strengths is one call); default none, the paper's plant.  A run's controller is built
        on ``effects[i].model_params(model)`` (its model error, if any).

    Returns
    -------
    SimResult
        The N runs, in order.
    """
    flights = Flights.of(specs, omegas, sweep, params, config, model, effects)
    return fly_all([flights], executor, chunk_size, progress)[0]


@dataclass(frozen=True, eq=False)
class Flights:
    """The runs of one :func:`fly` call, checked and normalized (build with :meth:`Flights.of`).

    ``specs``, ``params`` and ``effects`` hold one item (shared) or one per run; ``effects`` is
    None for the paper's plant.  :func:`fly_all` flies several of them through one executor map,
    :func:`fly_shared` those that can share a batch as one.

    Attributes
    ----------
    specs : tuple of ControllerSpec
        One (every run) or one per run, of one controller kind (equal
        :attr:`~flatctl.controllers.specs.ControllerSpec.batch_key`).
    omegas : tuple of float
        Helix angular speed of each run [rad/s]; their number is the number of runs N.
    sweep : HelixSweep
        The helix geometry: radius [m], climb rate [m/s], duration T [s], yaw (its own ``omegas`` are
        not used).
    params : tuple of QuadParams
        The plant: one or one per run.
    config : SimConfig
        Simulation settings (controller period [s], RK4 step [s], recording), one for all runs.
    model : QuadParams
        The controllers' vehicle model (the gains of a model-based design follow its m [kg], J [kg m^2]).
    effects : tuple of Effects, or None
        The plant effects: one or one per run; None: the paper's plant.
    """

    specs: tuple[ControllerSpec, ...]
    omegas: tuple[float, ...]
    sweep: HelixSweep
    params: tuple[QuadParams, ...]
    config: SimConfig
    model: QuadParams
    effects: tuple[Effects, ...] | None

    @classmethod
    def of(
        cls,
        specs: ControllerSpec | Sequence[ControllerSpec],
        omegas: Sequence[float],
        sweep: HelixSweep = HelixSweep(),
        params: QuadParams | Sequence[QuadParams] = QuadParams(),
        config: SimConfig = SimConfig(),
        model: QuadParams | None = None,
        effects: Effects | Sequence[Effects] | None = None,
    ) -> Flights:
        """The runs of :func:`fly`'s arguments (validated: one item or one per run, one controller kind)."""
        om = tuple(float(w) for w in omegas)
        n = len(om)
        if n < 1:
            raise ValueError("fly: need at least one run (omegas is empty)")
        spec_list = (specs,) if isinstance(specs, ControllerSpec) else tuple(specs)
        param_list = (params,) if isinstance(params, QuadParams) else tuple(params)
        effect_list = None if effects is None else ((effects,) if isinstance(effects, Effects) else tuple(effects))
        for name, items in (("specs", spec_list), ("params", param_list), ("effects", effect_list or (None,))):
            if len(items) not in (1, n):
                raise ValueError(f"fly: {len(items)} {name} for {n} runs (give one, or one per run)")
        if effect_list is not None and not all(isinstance(e, Effects) for e in effect_list):
            raise TypeError("fly: effects must be Effects (one, or one per run)")
        if len({s.batch_key for s in spec_list}) != 1:
            raise TypeError("fly: the specs of one call must be of one controller kind (equal batch_key)")
        if model is None:
            model = params if isinstance(params, QuadParams) else QuadParams()
        return cls(spec_list, om, sweep, param_list, config, model, effect_list)

    @property
    def n(self) -> int:
        """Number of runs."""
        return len(self.omegas)

    def chunks(self, size: int) -> list[RunChunk]:
        """The runs cut into :class:`RunChunk` of at most ``size`` runs."""
        n = self.n

        def part(items: tuple, s: int, e: int) -> tuple:
            return items if len(items) == 1 else items[s:e]

        return [
            RunChunk(part(self.specs, s, min(s + size, n)), self.omegas[s : s + size],
                     part(self.params, s, min(s + size, n)), self.model, self.sweep, self.config, s,
                     min(s + size, n), None if self.effects is None else part(self.effects, s, min(s + size, n)))
            for s in range(0, n, size)
        ]  # fmt: skip


def fly_all(
    flights: Sequence[Flights],
    executor: Executor | None = None,
    chunk_size: int | None = None,
    progress: Callable[[int, int], None] | None = None,
) -> list[SimResult]:
    """Fly several sets of runs (each one :func:`fly` call's) through **one** executor map.

    Every set is cut into chunks of ``chunk_size`` runs (default: one chunk per set), all chunks go
    to the executor at once (so a Dask cluster works on the chunks of every set in parallel), and
    the result of each set is merged in order.  ``fly_all([f])[0]`` is ``fly`` of the same runs.

    Parameters
    ----------
    flights : sequence of Flights
        The sets of runs (each one :func:`fly` call's).
    executor : Executor, optional
        Default :class:`~flatctl.studies.executors.LocalExecutor` (this process, all cores).
    chunk_size : int, optional
        Runs per batched simulation (>= 1; default: one batch per set).
    progress : callable(done, total), optional
        Called after each chunk (``total``: the number of chunks).

    Returns
    -------
    list of SimResult
        One per set, in the order of ``flights``: per run delta [m], t_break [s], statuses (and the
        time series when recorded).
    """
    flights = list(flights)
    if chunk_size is not None and int(chunk_size) < 1:
        raise ValueError(f"chunk_size must be >= 1 run, got {chunk_size!r}")
    chunks: list[RunChunk] = []
    owner: list[int] = []
    for i, f in enumerate(flights):
        if not isinstance(f, Flights):
            raise TypeError(f"fly_all: expected Flights, got {type(f).__name__}")
        part = f.chunks(f.n if chunk_size is None else int(chunk_size))
        chunks += part
        owner += [i] * len(part)
    executor = LocalExecutor() if executor is None else executor
    if isinstance(executor, LocalExecutor):  # a first run compiles every kind's loop at once
        for config, controllers in _one_of_each(flights).items():
            prepare_compiled(controllers, config)
    results = executor.map(fly_chunk, chunks, progress) if chunks else []
    return [
        SimResult.concatenate([r for r, o in zip(results, owner, strict=True) if o == i]) for i in range(len(flights))
    ]


def _one_of_each(flights: Sequence[Flights]) -> dict:
    """One controller per kind and setting among the flights that may run the compiled loop (no
    effects, ``config.compiled``), each built as :func:`fly_chunk` builds it; a spec that cannot be
    built is left to :func:`fly_chunk` (which reports it)."""
    kinds: dict = {}
    for f in flights:
        if f.effects is None and f.config.compiled:
            kinds.setdefault((f.config, f.specs[0].batch_key), (f, f.specs[0]))
    out: dict = {}
    for (config, _), (f, spec) in kinds.items():
        try:
            controller = spec.build(f.model, config.dt_control)
        except Exception:  # noqa: BLE001 - fly_chunk raises it with its context
            continue
        out.setdefault(config, []).append(controller)
    return out


@dataclass(frozen=True, eq=False)
class SharedBatch:
    """Sets of runs that fly as one batch (:func:`share_batches`).

    Attributes
    ----------
    flights : Flights
        The runs of the members, one after the other (specs, plants and effects one per run).
    members : tuple of int
        Positions of the member sets in the list given to :func:`share_batches`, in order.
    offsets : tuple of int
        Start of each member's runs in ``flights``, and the end: member k is runs
        ``offsets[k] <= i < offsets[k + 1]`` (length ``len(members) + 1``).
    """

    flights: Flights
    members: tuple[int, ...]
    offsets: tuple[int, ...]


def _per_run(items: tuple, n: int) -> tuple:
    return items if len(items) == n else items * n


def _share_key(f: Flights) -> tuple:
    """Sets with equal keys may fly in one batch: one controller kind, the same settings, helix geometry,
    controller model, and effects on all runs or none (plants, specs and effects may differ per run)."""
    geometry = (f.sweep.radius, f.sweep.climb_rate, f.sweep.duration, f.sweep.yaw)
    return (f.specs[0].batch_key, f.config, geometry, f.model, f.effects is None)


def share_batches(flights: Sequence[Flights]) -> list[SharedBatch]:
    """Group sets of runs that can share one batched simulation.

    Sets share a batch when their specs have one :attr:`~flatctl.controllers.specs.ControllerSpec.batch_key`
    and they have the same :class:`~flatctl.simulation.SimConfig`, helix geometry, controller model and
    effects-or-none; plants, specs (gains) and effects may differ per run.  Each vehicle's arithmetic does
    not depend on its batch, so flying a group as one batch gives every run's result bit for bit.

    Parameters
    ----------
    flights : sequence of Flights
        The sets (each one :func:`fly` call's runs).

    Returns
    -------
    list of SharedBatch
        One per group, in the order of each group's first set; a group of one set keeps its
        :class:`Flights` unchanged.
    """
    groups: dict[tuple, list[int]] = {}
    for i, f in enumerate(flights):
        if not isinstance(f, Flights):
            raise TypeError(f"share_batches: expected Flights, got {type(f).__name__}")
        groups.setdefault(_share_key(f), []).append(i)
    out = []
    for members in groups.values():
        sets = [flights[i] for i in members]
        offsets = [0]
        for f in sets:
            offsets.append(offsets[-1] + f.n)
        if len(sets) == 1:
            merged = sets[0]
        else:
            first = sets[0]
            merged = Flights(
                tuple(s for f in sets for s in _per_run(f.specs, f.n)),
                tuple(w for f in sets for w in f.omegas),
                first.sweep,
                tuple(p for f in sets for p in _per_run(f.params, f.n)),
                first.config,
                first.model,
                None if first.effects is None else tuple(e for f in sets for e in _per_run(f.effects, f.n)),
            )
        out.append(SharedBatch(merged, tuple(members), tuple(offsets)))
    return out


def fly_shared(
    flights: Sequence[Flights],
    executor: Executor | None = None,
    chunk_size: int | None = None,
    progress: Callable[[int, int], None] | None = None,
) -> list[SimResult]:
    """Fly several sets of runs as :func:`fly_all` does, the sets that can share a batch in one.

    The groups of :func:`share_batches` go through :func:`fly_all` (one chunk per group, or chunks of
    ``chunk_size`` runs) and each set's result is cut back out: the results are those of
    ``fly_all(flights)``, bit for bit, in fewer and larger batches (the paper's 22 sweeps of 21 runs fly
    as 10 batches).

    Parameters
    ----------
    flights : sequence of Flights
        The sets.
    executor : Executor, optional
        Default :class:`~flatctl.studies.executors.LocalExecutor`.
    chunk_size : int, optional
        Runs per batched simulation (default: one batch per group).
    progress : callable(done, total), optional
        Called once per set (``total = len(flights)``): without ``chunk_size`` as its group's batch
        comes back, the sets of a group in their order (the order of ``[m for b in share_batches(flights)
        for m in b.members]``); with ``chunk_size``, for every set once all batches are back.

    Returns
    -------
    list of SimResult
        One per set, in the order of ``flights``.
    """
    flights = list(flights)
    batches = share_batches(flights)
    total, done = len(flights), 0

    def step(k: int, _n: int) -> None:
        nonlocal done
        for _ in batches[k - 1].members:
            done += 1
            if progress is not None:
                progress(done, total)

    merged = fly_all([b.flights for b in batches], executor, chunk_size, step if chunk_size is None else None)
    out: list[SimResult | None] = [None] * total
    for b, result in zip(batches, merged, strict=True):
        for k, i in enumerate(b.members):
            out[i] = result.vehicles(b.offsets[k], b.offsets[k + 1])
    if chunk_size is not None and progress is not None:
        for k in range(total):
            progress(k + 1, total)
    return out  # type: ignore[return-value]


@dataclass(frozen=True, eq=False)
class SweepResult:
    """Configurations flown over a sweep of helix speeds (the result type of every study).

    Attributes
    ----------
    label : str
        The configuration's label (the first one's, for a grid of configurations).
    omegas : ndarray, shape (W,)
        Helix angular speeds [rad/s].
    result : SimResult
        The batched simulation: run ``row * W + k`` flew ``omegas[k]`` (row 0 only for one row).
    rows : int or None
        Number of configurations (rows of the grid), None for a single sweep (shape (W,)).
    """

    label: str
    omegas: np.ndarray
    result: SimResult
    rows: int | None = None

    @property
    def shape(self) -> tuple[int, ...]:
        """(W,) for one configuration, (rows, W) for several."""
        w = self.omegas.shape[0]
        return (w,) if self.rows is None else (self.rows, w)

    def _grid(self, a: np.ndarray) -> np.ndarray:
        return np.asarray(a).reshape(self.shape)

    @property
    def delta(self) -> np.ndarray:
        """Maximum tracking error per run [m] (up to the break for broken runs)."""
        return self._grid(self.result.delta)

    @property
    def status(self) -> np.ndarray:
        """:class:`VehicleStatus` per run."""
        return self._grid(self.result.status)

    @property
    def ok(self) -> np.ndarray:
        """Runs that ended OK."""
        return self.status == VehicleStatus.OK

    @property
    def t_break(self) -> np.ndarray:
        """Time of breaking per run [s] (nan: did not break)."""
        return self._grid(self.result.t_break)

    @property
    def first_saturation(self) -> np.ndarray:
        """First control instant with a rotor on a bound [s] (nan: never)."""
        return self._grid(self.result.first_saturation)

    @property
    def saturation_fraction(self) -> np.ndarray:
        """Fraction of control steps with a rotor on a bound [-]."""
        return self._grid(self.result.saturation_fraction)

    def breaking(self, row: int | None = None) -> BreakingPoint:
        """The breaking point of one configuration (``row``; None for a single sweep)."""
        if (row is None) != (self.rows is None):
            raise ValueError("breaking: give row for a grid of configurations, none for a single sweep")
        sl = slice(None) if row is None else row
        return breaking_point(self.omegas, self.status[sl], self.t_break[sl], self.first_saturation[sl])

    @property
    def breaking_point(self) -> BreakingPoint:
        """The breaking point of a single sweep."""
        return self.breaking()

    @property
    def breaking_points(self) -> np.ndarray:
        """omega* of every configuration [rad/s] (shape () or (rows,)); NO_BREAK where none broke."""
        return breaking_points(self.omegas, self.status)

    def index(self, omega: float) -> int:
        """Index of the helix speed nearest to ``omega``."""
        return int(np.argmin(np.abs(self.omegas - omega)))


def run_sweep(
    specs: ControllerSpec | Sequence[ControllerSpec],
    sweep: HelixSweep = HelixSweep(),
    params: QuadParams | Sequence[QuadParams] = QuadParams(),
    config: SimConfig = SimConfig(),
    model: QuadParams | None = None,
    executor: Executor | None = None,
    chunk_size: int | None = None,
    progress: Callable[[int, int], None] | None = None,
    label: str | None = None,
    effects: Effects | Sequence[Effects] | None = None,
) -> SweepResult:
    """Fly the helix at every speed of ``sweep`` with one configuration, or a grid of them.

    Parameters
    ----------
    specs : ControllerSpec or sequence of M specs
        One configuration, or M rows of one kind.
    sweep : HelixSweep
    params : QuadParams or sequence of M
        The plant (one, or one per row).  The result has shape (W,) when both ``specs`` and
        ``params`` are single objects, else (M, W) (a sequence of one gives M = 1).
    config, model, executor, chunk_size, progress
        As for :func:`fly`.
    label : str, optional
        Default: the (first) spec's label.
    effects : Effects or sequence of M, optional
        The plant effects (one, or one per row: e.g. M seeds of one configuration); a sequence
        makes the result a grid (M, W) like a sequence of specs.

    Returns
    -------
    SweepResult
    """
    one = isinstance(specs, ControllerSpec)
    spec_rows = [specs] if one else list(specs)
    param_rows = [params] if isinstance(params, QuadParams) else list(params)
    effect_rows = None if effects is None else ([effects] if isinstance(effects, Effects) else list(effects))
    if not spec_rows:
        raise ValueError("run_sweep: need at least one spec")
    rows = max(len(spec_rows), len(param_rows), len(effect_rows or ()))
    for name, items in (("specs", spec_rows), ("params", param_rows), ("effects", effect_rows or [None])):
        if len(items) not in (1, rows):
            raise ValueError(f"run_sweep: {len(items)} {name} for {rows} rows")
    if model is None:
        model = param_rows[0] if len(param_rows) == 1 else QuadParams()
    W = len(sweep.omegas)
    run_specs = spec_rows if len(spec_rows) == 1 else [s for s in spec_rows for _ in range(W)]
    run_params = param_rows if len(param_rows) == 1 else [p for p in param_rows for _ in range(W)]
    run_effects = None
    if effect_rows is not None:
        run_effects = effect_rows if len(effect_rows) == 1 else [e for e in effect_rows for _ in range(W)]
    result = fly(
        run_specs, sweep.omegas * rows, sweep, run_params, config, model, executor, chunk_size, progress, run_effects
    )
    single = one and isinstance(params, QuadParams) and (effects is None or isinstance(effects, Effects))
    return SweepResult(
        spec_rows[0].label if label is None else label,
        np.asarray(sweep.omegas, dtype=float),
        result,
        None if single else rows,
    )
