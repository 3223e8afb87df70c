"""Reproduction of the paper's experiment (section "Simulation Results").

The helix of eq. (sigma) with T = 10 s is flown for w = 0, 0.1, ..., 2 rad/s by every
configuration of Table "Used poles", under both readings of the Mellinger gains and for
the Snap controller both as printed and corrected; the maximum tracking error delta and the
breaking point of each configuration are recorded, every figure of the paper is redrawn
and each claim of the paper is checked against the data (:mod:`flatctl.studies.claims`).

The same configurations are also flown by a vehicle without rotor bounds (s_max = inf,
bidirectional rotors) to test the paper's explanation of the breaking points; each is
linearized at hover (:func:`flatctl.linearization.linearize`: is its loop stable at all?), and a
small matched-bandwidth comparison of complex and real attitude pairs
(:func:`flatctl.studies.cascade.run_hypothesis`) is flown on the same vehicle and sweep for the
claim on complex poles.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field

import numpy as np

from ..controllers.gains import PAPER_POLES, GainConvention
from ..controllers.snap import SnapLaw
from ..controllers.specs import ControllerSpec, MellingerSpec, SnapSpec, pole_label
from ..linearization import linearize
from ..simulation.simulator import SimConfig, SimResult
from ..trajectories.yaw import ConstantYaw, TangentYaw
from ..vehicle.effects import Effects
from ..vehicle.params import QuadParams
from .cascade import HypothesisResult, MatchedPair, matched_pairs, run_hypothesis
from .executors import Executor
from .sweep import PAPER_OMEGAS, Flights, HelixSweep, SweepResult, fly_shared, share_batches

__all__ = [
    "HoverLoop",
    "MATCHED_PAIRS",
    "PaperConfiguration",
    "PaperExperiment",
    "PaperRun",
    "SNAP_COMPLEX_POSITION",
    "SNAP_COMPLEX_YAW",
    "MELLINGER_COMPLEX_POSITION",
    "paper_configurations",
    "paper_flights",
    "paper_run",
    "run_paper",
]

#: flatctl's choice for the paper's untabulated "complex poles" of the Snap controller:
#: the real parts of Table "Used poles" with +-3j added (as the Mellinger attitude set adds 3j).
SNAP_COMPLEX_POSITION = (-10 + 3j, -10 - 3j, -10 + 3j, -10 - 3j)
SNAP_COMPLEX_YAW = (-10 + 3j, -10 - 3j)
#: ... and of the Mellinger position controller (the paper: 'did not have any impact').
MELLINGER_COMPLEX_POSITION = (-5 + 3j, -5 - 3j)

#: The matched-bandwidth comparison flown with the experiment (claim 2): complex attitude pairs
#: w_n = 10, 20, 40 rad/s (the usable attitude bandwidths: the paper's sets realize 1 ... 22 rad/s
#: under either gain reading, and only the faster ones track) with zeta = 0.3 and 0.6, each
#: against its critically damped partner under the three matchings of
#: :class:`~flatctl.studies.cascade.Matching`; 18 comparisons.  A small version of the pole
#: study's (``reports/poles``, 32 pairs per matching), flown on the run's own vehicle, plant and
#: sweep so that the report depends on nothing but its inputs.
MATCHED_PAIRS = matched_pairs((10.0, 20.0, 40.0), (0.3, 0.6))


@dataclass(frozen=True)
class PaperConfiguration:
    """One configuration of the experiment.

    Attributes
    ----------
    key : str
        Machine key (file names, JSON).
    spec : ControllerSpec
    controller : str
        "Snap" or "Mellinger".
    attitude_poles : str
        "real" or "complex": the pole column of Table "Used poles" (for the Snap controller:
        its position and yaw poles).
    note : str
        Where the configuration comes from (the paper's table, or a flatctl choice).
    """

    key: str
    spec: ControllerSpec
    controller: str
    attitude_poles: str
    note: str

    @property
    def label(self) -> str:
        return self.spec.label

    @property
    def convention(self) -> GainConvention | None:
        return self.spec.convention if isinstance(self.spec, MellingerSpec) else None


def paper_configurations() -> tuple[PaperConfiguration, ...]:
    """The configurations flown (Table "Used poles" plus the readings and alternatives).

    Returns
    -------
    tuple of PaperConfiguration
        Snap (corrected, as printed, sign fixed, midpoint hold, complex poles) and Mellinger (real
        and complex attitude poles, complex position poles; plant and monic gains).
    """
    P = PAPER_POLES
    out = [
        PaperConfiguration(
            "snap-corrected", SnapSpec(SnapLaw.CORRECTED), "Snap", "real", "Table poles; derived law (flatctl default)"
        ),
        PaperConfiguration(
            "snap-paper", SnapSpec(SnapLaw.PAPER), "Snap", "real", "Table poles; the law exactly as printed"
        ),
        PaperConfiguration(
            "snap-paper-fixed-sign",
            SnapSpec(SnapLaw.PAPER_FIXED_SIGN),
            "Snap",
            "real",
            "Table poles; printed law with the jerk sign fixed, no feedforward",
        ),
        PaperConfiguration(
            "snap-corrected-midpoint",
            SnapSpec(SnapLaw(midpoint_hold=True)),
            "Snap",
            "real",
            "Table poles; derived law, thrust of the middle of the step held (flatctl option)",
        ),
        PaperConfiguration(
            "snap-corrected-complex",
            SnapSpec(SnapLaw.CORRECTED, SNAP_COMPLEX_POSITION, SNAP_COMPLEX_YAW),
            "Snap",
            "complex",
            "complex poles (flatctl's choice; the paper tabulates none)",
        ),
    ]
    for conv in (GainConvention.PLANT, GainConvention.MONIC):
        out += [
            PaperConfiguration(
                f"mellinger-real-{conv.value}",
                MellingerSpec(P.mellinger_attitude_real, P.mellinger_position, conv),
                "Mellinger",
                "real",
                "Table poles, real column",
            ),
            PaperConfiguration(
                f"mellinger-complex-{conv.value}",
                MellingerSpec(P.mellinger_attitude_complex, P.mellinger_position, conv),
                "Mellinger",
                "complex",
                "Table poles, complex column",
            ),
            PaperConfiguration(
                f"mellinger-complex-position-{conv.value}",
                MellingerSpec(P.mellinger_attitude_complex, MELLINGER_COMPLEX_POSITION, conv),
                "Mellinger",
                "complex",
                f"complex attitude and position poles {pole_label(MELLINGER_COMPLEX_POSITION)} (flatctl's choice)",
            ),
        ]
    return tuple(out)


@dataclass(frozen=True)
class PaperExperiment:
    """Settings of the reproduction.

    Attributes
    ----------
    omegas : tuple of float
        Helix speeds [rad/s] (the paper's 0..2 step 0.1; ``--quick`` uses a few).
    params : QuadParams
        The vehicle (Table I, s_max = 300 rad/s).
    config : SimConfig
        Control period, physics, allocation, divergence criteria.
    duration : float
        Helix duration T [s].
    yaw : YawReference
        The helix's yaw reference (the paper does not state it; default psi_T = 0).
    matched_pairs : tuple of MatchedPair
        The matched-bandwidth comparison flown with the experiment (default
        :data:`MATCHED_PAIRS`; empty: none), Mellinger with the paper's position poles,
        ``plant`` gains (the design loops realize the requested poles).
    effects : Effects or None
        Plant effects of every configuration's runs (:mod:`flatctl.vehicle.effects`; default None:
        the paper's plant).  The robustness study flies the reproduction in a harsher world with it
        (and no matched pairs: those fly the ideal plant).
    """

    omegas: tuple[float, ...] = PAPER_OMEGAS
    params: QuadParams = field(default_factory=QuadParams)
    config: SimConfig = field(default_factory=lambda: SimConfig(record=True))
    duration: float = 10.0
    yaw: ConstantYaw | TangentYaw = field(default_factory=ConstantYaw)
    matched_pairs: tuple[MatchedPair, ...] = MATCHED_PAIRS
    effects: Effects | None = None

    @classmethod
    def quick(cls) -> PaperExperiment:
        """A few helix speeds spanning the breaking points (for tests and previews)."""
        return cls(omegas=(0.0, 0.5, 1.0, 1.5))

    @property
    def sweep(self) -> HelixSweep:
        """The helix sweep of the experiment (its speeds, duration and yaw reference)."""
        return HelixSweep(self.omegas, duration=self.duration, yaw=self.yaw)

    @property
    def unbounded_params(self) -> QuadParams:
        """The same vehicle without rotor bounds: s_max = inf, bidirectional rotors."""
        return self.params.replace(s_max=math.inf, bidirectional=True)

    @property
    def unbounded_config(self) -> SimConfig:
        """The experiment's settings without recording (the runs without rotor bounds, the matched pairs)."""
        c = self.config
        return SimConfig(
            duration=c.duration,
            dt_control=c.dt_control,
            dt_physics=c.dt_physics,
            plant=c.plant,
            allocator=c.allocator,
            divergence=c.divergence,
            record=False,
        )


@dataclass(frozen=True)
class HoverLoop:
    """A configuration's closed loop linearized at hover (:func:`flatctl.linearization.linearize`).

    The controller's model of the vehicle (the experiment's ``params``), rotor limits inactive.

    Attributes
    ----------
    max_real : float
        Largest real part of the continuous loop's eigenvalues [1/s] (stable: < 0).
    spectral_radius : float
        Largest |z| of the sampled loop (the controller period, zero-order hold) [-] (stable: < 1).
    """

    max_real: float
    spectral_radius: float

    @property
    def unstable(self) -> bool:
        """The loop as flown (sampled) is linearly unstable at hover: spectral radius >= 1."""
        return self.spectral_radius >= 1.0


@dataclass(frozen=True, eq=False)
class PaperRun:
    """Everything the reproduction measured.

    Attributes
    ----------
    experiment : PaperExperiment
    configurations : tuple of PaperConfiguration
    bounded : dict of str -> SweepResult
        The sweeps on the vehicle of the experiment (recorded).
    unbounded : dict of str -> SweepResult
        The same sweeps without rotor bounds (summaries only).
    hover : dict of str -> HoverLoop
        Each configuration linearized at hover.
    matched : HypothesisResult or None
        The matched-bandwidth comparison (``experiment.matched_pairs``; None when empty).
    """

    experiment: PaperExperiment
    configurations: tuple[PaperConfiguration, ...]
    bounded: dict[str, SweepResult]
    unbounded: dict[str, SweepResult]
    hover: dict[str, HoverLoop] = field(default_factory=dict)
    matched: HypothesisResult | None = None

    def config(self, key: str) -> PaperConfiguration:
        return next(c for c in self.configurations if c.key == key)


def paper_flights(
    experiment: PaperExperiment = PaperExperiment(),
    configurations: Sequence[PaperConfiguration] | None = None,
) -> list[tuple[str, bool, Flights]]:
    """The runs of the reproduction: per configuration, its sweep on the vehicle and without rotor bounds.

    Parameters
    ----------
    experiment : PaperExperiment
        The sweep (helix speeds w [rad/s], radius [m], climb rate [m/s], duration T [s]), the vehicle and
        the simulation settings (controller period [s], RK4 step [s]).
    configurations : sequence of PaperConfiguration, optional
        Default :func:`paper_configurations` (the paper's Table "Used poles").

    Returns
    -------
    list of (str, bool, Flights)
        Per configuration and rotor bound: its key, True for the vehicle's bounds (recorded) or False
        without rotor bounds (summaries only), and its runs (one per helix speed), in the order
        configuration by configuration, bounded first (for :func:`~flatctl.studies.sweep.fly_shared`
        or :func:`~flatctl.studies.sweep.fly_all`).
    """
    configs = tuple(paper_configurations() if configurations is None else configurations)
    sweep = experiment.sweep
    out = []
    for c in configs:
        for bounded in (True, False):
            params = experiment.params if bounded else experiment.unbounded_params
            config = experiment.config if bounded else experiment.unbounded_config
            flights = Flights.of(c.spec, sweep.omegas, sweep, params, config, experiment.params, experiment.effects)
            out.append((c.key, bounded, flights))
    return out


def paper_run(
    experiment: PaperExperiment,
    configurations: Sequence[PaperConfiguration] | None,
    results: Sequence[SimResult],
    progress: Callable[[str], None] | None = None,
    executor: Executor | None = None,
    on_sweeps: Callable[[PaperRun], None] | None = None,
) -> PaperRun:
    """The :class:`PaperRun` of the results of :func:`paper_flights` (same order).

    The sweeps, each configuration linearized at hover, and the matched-bandwidth pairs flown
    (if the experiment has any; progress: ``"linearizations"``, ``"matched bandwidth"``).

    Parameters
    ----------
    experiment : PaperExperiment
        The sweep, vehicle and simulation settings.
    configurations : sequence of PaperConfiguration or None
        Default :func:`paper_configurations`.
    results : sequence of SimResult
        The flights of :func:`paper_flights`, in its order.
    progress : callable(str), optional
        Called with a line of text per stage.
    executor : Executor, optional
        Where the matched-bandwidth runs go (default: this process).
    on_sweeps : callable(PaperRun), optional
        Called with the run of the sweeps alone (no hover linearization, no matched pairs) before the
        linearizations: what needs only the sweeps (the paper's figures) may start.

    Returns
    -------
    PaperRun
        Every configuration's sweep on the vehicle and with unbounded rotors, its hover
        linearization and the matched-bandwidth pairs.
    """
    configs = tuple(paper_configurations() if configurations is None else configurations)
    sweeps = {}
    for (key, bounded, _), result in zip(paper_flights(experiment, configs), results, strict=True):
        label = next(c for c in configs if c.key == key).spec.label
        sweeps[key, bounded] = SweepResult(label, np.asarray(experiment.omegas, dtype=float), result)
    if on_sweeps is not None:
        on_sweeps(
            PaperRun(experiment, configs, {c.key: sweeps[c.key, True] for c in configs},
                     {c.key: sweeps[c.key, False] for c in configs})
        )  # fmt: skip
    hover = {}
    for c in configs:
        lin = linearize(c.spec, experiment.params, dt=experiment.config.dt_control)
        hover[c.key] = HoverLoop(lin.max_real, lin.spectral_radius)
    if progress:
        progress("linearizations")
    matched = None
    if experiment.matched_pairs:
        sweep = experiment.sweep
        matched = run_hypothesis(
            MellingerSpec(PAPER_POLES.mellinger_attitude_complex, PAPER_POLES.mellinger_position, GainConvention.PLANT),
            experiment.matched_pairs,
            sweep,
            experiment.params,
            executor=executor,
            chunk_size=len(sweep.omegas),  # one sweep per batch, as the configurations (5x faster than one batch)
            config=experiment.unbounded_config,
        )
    if progress:
        progress("matched bandwidth")
    return PaperRun(
        experiment,
        configs,
        {c.key: sweeps[c.key, True] for c in configs},
        {c.key: sweeps[c.key, False] for c in configs},
        hover,
        matched,
    )


def run_paper(
    experiment: PaperExperiment = PaperExperiment(),
    configurations: Sequence[PaperConfiguration] | None = None,
    progress: Callable[[str], None] | None = None,
    executor: Executor | None = None,
    on_sweeps: Callable[[PaperRun], None] | None = None,
) -> PaperRun:
    """Fly every configuration over the sweep, on the vehicle and without rotor bounds.

    The sweeps that can share a batch fly as one (:func:`~flatctl.studies.sweep.fly_shared`: one
    controller kind and one setting; the 22 sweeps of the paper's table fly as 10 batches, bit for bit
    the results of one batch per sweep); every batch goes to ``executor`` (default: this process) in
    one map, so a Dask cluster flies them in parallel (``progress(label)`` once per sweep as its batch
    comes back).  Then each configuration is linearized at hover and
    the matched-bandwidth pairs are flown (progress: ``"linearizations"``, ``"matched bandwidth"``).

    Parameters
    ----------
    experiment : PaperExperiment
        The sweep (helix speeds w [rad/s], radius [m], climb rate [m/s], duration T [s]), the vehicle and
        the simulation settings (controller period [s], RK4 step [s], divergence threshold [m]).
    configurations : sequence of PaperConfiguration, optional
        Default :func:`paper_configurations` (the paper's Table "Used poles").
    progress : callable(str), optional
        Called with a line of text per sweep and stage.
    executor : Executor, optional
        Where the batches fly (default :class:`~flatctl.studies.executors.LocalExecutor`: this process;
        a Dask cluster gives the same bytes).
    on_sweeps : callable(PaperRun), optional
        Called with the run of the sweeps alone, before the linearizations (:func:`paper_run`).

    Returns
    -------
    PaperRun
        Every configuration's sweep on the vehicle (recorded: delta [m], statuses, time series) and
        without rotor bounds, its hover linearization and the matched-bandwidth pairs.
    """
    configs = tuple(paper_configurations() if configurations is None else configurations)
    flights = paper_flights(experiment, configs)
    order = [m for b in share_batches([f for _, _, f in flights]) for m in b.members]  # as they come back

    def step(done: int, total: int) -> None:
        if progress:
            key, bounded, _ = flights[order[done - 1]]
            progress(key if bounded else key + " (no rotor bounds)")

    results = fly_shared([f for _, _, f in flights], executor, progress=step)
    return paper_run(experiment, configs, results, progress, executor, on_sweeps)
