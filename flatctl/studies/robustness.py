"""Robustness: do the paper's claims survive motor lag, delay, noise, wind and a wrong model?

The paper's plant is ideal (rotors at their commanded speed at once, no air, exact state, exact
model).  This study flies the derived Snap law, the Mellinger controller under both readings of
its gains and the Lee controller, **at matched closed-loop bandwidth**, over the paper's helix
sweep in a harsher world (:mod:`flatctl.vehicle.effects`), each effect alone over a range of
strengths and all of them combined at a stated "realistic" level, for the paper's vehicle and
for a Crazyflie 2.x (its published parameters, "x" rotor layout), and reports

* the maximum tracking error delta at the reference speed ``omega_ref``: median and 95th
  percentile over ``seeds`` seeds (stochastic effects; a deterministic effect is one run);
* the breaking point (:func:`~flatctl.studies.sweep.breaking_point`, the one definition) of every
  seed flown over the whole sweep (``sweep_seeds``), with its distribution-free confidence interval
  and whether the seeds settle each claim-5 verdict (:func:`median_ranks`, :func:`clopper_pearson`);
* claim by claim, whether the paper's claims survive (:meth:`RobustnessResult.ranking`,
  :meth:`RobustnessResult.bounds`, not judged against a design that cannot fly even in the ideal
  plant, :meth:`RobustnessResult.ideal`; the paper's own claim checker on the reproduction flown
  at every strength of every effect on each vehicle, :attr:`RobustnessResult.paper_claims`),
  computed from the data;
* where Snap degrades, why, measured: under motor lag the thrust its memory assumes against the
  thrust the lagging rotors deliver, and the torque lag (:attr:`RobustnessResult.lag_mismatch`);
  under drag and a wrong mass the unmodelled acceleration through each loop's static compliance
  (:attr:`RobustnessResult.disturbance`); under delay the delayed sampled loop and the rotor
  bounds (:attr:`RobustnessResult.delay_loops`); and whether the anti-windup options or
  motor-aware variants (:mod:`flatctl.controllers.motor`) recover it.

**Matched bandwidth** (:func:`matched_designs`).  The closed-loop position bandwidth w_B is the
-3 dB frequency of the reference-position-to-position response of the hover linearization with
every loop closed (:meth:`~flatctl.linearization.linearize.ClosedLoop.position_bandwidth`).  Snap
keeps the paper's poles (-10 x4 position, -10 x2 yaw: w_B = 10 sqrt(2^(1/4) - 1) = 4.35 rad/s);
each cascade's poles are one pattern scaled by the factor that gives the same w_B (Brent):

* Mellinger, ``monic`` reading: the paper's complex column (position -5, -5; attitude
  -0.5 +- 3j) times c — the set under which the paper's Mellinger works;
* Mellinger, ``plant`` reading, and Lee: position (-a, -a), attitude (-4a, -4a).  The paper's own
  sets are linearly unstable at hover under this reading for every scaling (its attitude loop is
  slower than its position loop: the poles report), so the pattern is a critically damped cascade
  with the attitude loop CASCADE_SEPARATION = 4 times faster, the usual design rule.

All runs: the helix of eq. (sigma) over ``omegas``, 10 ms control, 1 ms RK4, the clamp allocation,
breaking as in the paper reproduction (2 m).  Seeds are the effects' seeds (noise and turbulence
streams, :mod:`flatctl.noise`); seed i of one effect level is the same stream for every controller.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field
from enum import Enum
from functools import cache

import numpy as np
from scipy.optimize import brentq

from ..controllers.gains import PAPER_POLES, GainConvention
from ..controllers.motor import MotorAwareSpec
from ..controllers.snap import SnapAntiWindup
from ..controllers.specs import ControllerSpec, LeeSpec, MellingerSpec, SnapSpec
from ..linearization.linearize import linearize
from ..simulation.simulator import DivergenceCriteria, SimConfig, SimResult, VehicleStatus
from ..vehicle.aero import Aerodynamics
from ..vehicle.effects import Effects, ModelError
from ..vehicle.motors import RotorDynamics
from ..vehicle.params import QuadParams
from ..vehicle.presets import CRAZYFLIE_2X, HUMMINGBIRD, PAPER_VEHICLE
from ..vehicle.sensing import Sensing
from ..wind import Dryden, Wind
from .claims import Verdict, check_claims
from .executors import Executor
from .paper import PaperExperiment, paper_flights, paper_run
from .sweep import PAPER_OMEGAS, BreakingPoint, Flights, HelixSweep, breaking_point, fly_all

__all__ = [
    "CASCADE_SEPARATION",
    "CLAIM_SHARE",
    "CONFIDENCE",
    "TRACKING_FLOOR",
    "CONTROLLERS",
    "FIX_VARIANTS",
    "LAG_VARIANTS",
    "NOISE_UNIT",
    "STUDY_VEHICLES",
    "Axis",
    "BoundsCheck",
    "Cell",
    "DelayLoop",
    "DisturbanceResponse",
    "IdealCheck",
    "LagMismatch",
    "MatchedDesign",
    "RankingCheck",
    "RealisticLevel",
    "RobustnessResult",
    "RobustnessSpec",
    "StudyVehicle",
    "level_effects",
    "matched_designs",
    "noise_sensing",
    "clopper_pearson",
    "median_ranks",
    "run_robustness",
]

#: Attitude poles / position poles of the plant-reading cascades (Mellinger plant, Lee) [-].
CASCADE_SEPARATION = 4.0
#: Share of speeds (ranking) or seeds (breaking) a claim must hold at to hold in a cell [-]: the
#: paper report's rule for claim 1 ("Snap lower at >= 90 % of the speeds both fly").
CLAIM_SHARE = 0.9
#: Tracking errors below this are rounding (hover at w = 0): such a speed does not rank [m].
TRACKING_FLOOR = 1e-9
#: Confidence of the seed-count bounds (median breaking point, claim-5 shares) [-].
CONFIDENCE = 0.95


def median_ranks(n: int, confidence: float = CONFIDENCE) -> tuple[int, int] | None:
    """Ranks (l, u), 1-based, of the order statistics that bracket the median of any continuous or
    discrete distribution with probability >= ``confidence`` from ``n`` independent samples
    (distribution-free: P(x_(l) <= median <= x_(u)) >= 1 - 2 P(B <= l - 1), B ~ Bin(n, 1/2)).

    Parameters
    ----------
    n : int
        Number of samples.
    confidence : float, optional
        Coverage wanted [-] (default CONFIDENCE).

    Returns
    -------
    tuple of int or None
        (l, u) with u = n + 1 - l, l the largest that keeps the coverage; None when ``n`` is too
        small for any such pair.
    """
    from scipy.stats import binom

    alpha = 1.0 - confidence
    ok = [k for k in range(1, n // 2 + 1) if binom.cdf(k - 1, n, 0.5) <= alpha / 2]
    if not ok:
        return None
    lo = max(ok)
    return lo, n + 1 - lo


def clopper_pearson(k: int, n: int, confidence: float = CONFIDENCE) -> tuple[float, float]:
    """Exact (Clopper-Pearson) two-sided ``confidence`` interval of a share from k successes in n.

    Parameters
    ----------
    k, n : int
        Successes and trials (n = 0: the whole of [0, 1]).
    confidence : float, optional
        Coverage [-] (default CONFIDENCE).

    Returns
    -------
    tuple of float
        (lower, upper) ends of the share's interval [-].
    """
    from scipy.stats import beta

    if n <= 0:
        return 0.0, 1.0
    a = 1.0 - confidence
    lo = 0.0 if k == 0 else float(beta.ppf(a / 2, k, n - k + 1))
    hi = 1.0 if k == n else float(beta.ppf(1 - a / 2, k + 1, n - k))
    return lo, hi


#: Sensor noise of level 1 (:func:`noise_sensing`): RotorPy's default motion capture
#: (``rotorpy/environments.py``: noise densities 0.0005 m, 0.001 m/s, 0.0005 rad, 0.0005 rad/s per
#: sqrt(Hz)) sampled at the 100 Hz control rate, sigma = density sqrt(f / 2) (its
#: ``sensors/external_mocap.py``): 3.5 mm, 7.1 mm/s, 3.5 mrad, 3.5 mrad/s.
NOISE_UNIT = Sensing(
    position_std=0.0005 * math.sqrt(50.0),
    velocity_std=0.0010 * math.sqrt(50.0),
    attitude_std=0.0005 * math.sqrt(50.0),
    rate_std=0.0005 * math.sqrt(50.0),
)


def noise_sensing(level: float) -> Sensing:
    """Sensor noise ``level`` times :data:`NOISE_UNIT` (every channel, no delay).

    Parameters
    ----------
    level : float
        Multiple of RotorPy's default motion-capture noise [-] (0: no noise).

    Returns
    -------
    Sensing
        Standard deviations ``level`` x (3.5 mm, 7.1 mm/s, 3.5 mrad, 3.5 mrad/s), i.e. [m],
        [m/s], [rad], [rad/s]; ``delay_steps`` 0.
    """
    return Sensing(*(level * v for v in (NOISE_UNIT.position_std, NOISE_UNIT.velocity_std,
                                        NOISE_UNIT.attitude_std, NOISE_UNIT.rate_std)))  # fmt: skip


class Axis(Enum):
    """An effect whose strength the study varies (alone), or the realistic combination."""

    MOTOR_LAG = "motor-lag"
    DELAY = "delay"
    NOISE = "noise"
    WIND = "wind"
    MASS_ERROR = "mass-error"
    INERTIA_ERROR = "inertia-error"
    REALISTIC = "realistic"

    @property
    def label(self) -> str:
        return {
            "motor-lag": "motor time constant tau_m",
            "delay": "measurement delay",
            "noise": "sensor noise (x RotorPy's motion capture)",
            "wind": "mean wind with Dryden turbulence",
            "mass-error": "controller's mass / true mass",
            "inertia-error": "controller's inertia / true inertia",
            "realistic": "every effect at the realistic level",
        }[self.value]

    @property
    def stochastic(self) -> bool:
        """Seeds matter (noise or turbulence)."""
        return self in (Axis.NOISE, Axis.WIND, Axis.REALISTIC)

    @property
    def neutral(self) -> float:
        """The level without the effect (mass and inertia errors: factor 1)."""
        return 1.0 if self in (Axis.MASS_ERROR, Axis.INERTIA_ERROR) else 0.0

    def text(self, level: float) -> str:
        """A level with its unit, e.g. ``40 ms``, ``2 periods``, ``x1.3``."""
        if self is Axis.MOTOR_LAG:
            return f"{level * 1e3:g} ms"
        if self is Axis.DELAY:
            return f"{level:g} period{'s' if level != 1 else ''}"
        if self is Axis.NOISE:
            return f"x{level:g}"
        if self is Axis.WIND:
            return f"{level:g} m/s"
        if self is Axis.REALISTIC:
            return "realistic"
        return f"x{level:g}"


@dataclass(frozen=True)
class RealisticLevel:
    """The stated "realistic" combination of every effect for one vehicle.

    Attributes
    ----------
    tau_m : float
        Motor time constant [s].
    delay_steps : int
        Measurement delay [control periods].
    noise : float
        Sensor noise level [-] (a multiple of :data:`NOISE_UNIT`).
    wind : float
        Mean wind along world x [m/s], with MIL-F-8785C low-altitude Dryden turbulence of a
        20 ft wind of the same speed.
    mass_error, inertia_error : float
        Controller's mass and inertia as factors of the true ones [-].
    source : str
        Where each value comes from.
    """

    tau_m: float
    delay_steps: int
    noise: float
    wind: float
    mass_error: float
    inertia_error: float
    source: str

    def effects(self, vehicle: StudyVehicle, seed: int) -> Effects:
        return Effects(
            rotor=RotorDynamics(tau_m=self.tau_m),
            aero=vehicle.aero,
            wind=_wind(self.wind),
            sensing=Sensing(
                *(
                    self.noise * v
                    for v in (
                        NOISE_UNIT.position_std,
                        NOISE_UNIT.velocity_std,
                        NOISE_UNIT.attitude_std,
                        NOISE_UNIT.rate_std,
                    )
                ),
                delay_steps=self.delay_steps,
            ),  # fmt: skip
            model_error=ModelError(m=self.mass_error, J=self.inertia_error),
            seed=int(seed),
        )

    def describe(self) -> str:
        return (
            f"tau_m = {self.tau_m * 1e3:g} ms, delay {self.delay_steps} period(s), noise x{self.noise:g}, "
            f"wind {self.wind:g} m/s + Dryden, mass x{self.mass_error:g}, inertia x{self.inertia_error:g}"
        )


@dataclass(frozen=True)
class StudyVehicle:
    """A vehicle of the study: its parameters, its aerodynamic coefficients and its realistic level.

    Attributes
    ----------
    name : str
        Its key in :data:`STUDY_VEHICLES` (``"paper"``, ``"crazyflie"``).
    description : str
        One line for reports.
    params : QuadParams
        The vehicle model (m [kg], J [kg m^2], k_F, k_M, L [m], s_max [rad/s], layout).
    aero : Aerodynamics
        Its aerodynamic coefficients (used on the wind axis and at the realistic level).
    aero_source : str
        Where the coefficients come from.
    realistic : RealisticLevel
        The stated realistic combination of effects for this vehicle.
    """

    name: str
    description: str
    params: QuadParams
    aero: Aerodynamics
    aero_source: str
    realistic: RealisticLevel


_SOURCES = (
    "motor lag: {lag}; delay: one 10 ms period (a motion-capture and estimator latency); noise: RotorPy's "
    "default motion capture; wind: 2 m/s with turbulence (a light breeze); model: mass 5 % and inertia 10 % "
    "too high in the controller (weighing and CAD errors)"
)

#: The two vehicles of the study, by name.
STUDY_VEHICLES = {
    "paper": StudyVehicle(
        "paper",
        PAPER_VEHICLE.description,
        PAPER_VEHICLE.params,
        HUMMINGBIRD.aero,
        "the AscTec Hummingbird's (RotorPy; a 0.5 kg vehicle like Table I's, which has none)",
        RealisticLevel(
            0.025,
            1,
            1.0,
            2.0,
            1.05,
            1.10,
            _SOURCES.format(
                lag="25 ms, the spin-down constant of the RotorS/Gazebo motor model the paper's Gazebo "
                "vehicles use (kDefaultTimeConstantDown = 1/40 s; spin-up 1/80 s), symmetric"
            ),
        ),
    ),
    "crazyflie": StudyVehicle(
        "crazyflie",
        CRAZYFLIE_2X.description,
        CRAZYFLIE_2X.params,
        CRAZYFLIE_2X.aero,
        "published (RotorPy's crazyflie_params.py)",
        RealisticLevel(
            CRAZYFLIE_2X.tau_m,
            1,
            1.0,
            2.0,
            1.05,
            1.10,
            _SOURCES.format(
                lag=f"{CRAZYFLIE_2X.tau_m * 1e3:g} ms, the published value (RotorPy, Eschmann et al. 2024)"
            ),
        ),
    ),
}


def _wind(speed: float) -> Wind | None:
    if speed <= 0:
        return None
    return Wind((float(speed), 0.0, 0.0), Dryden.low_altitude(float(speed)))


def level_effects(axis: Axis, level: float, vehicle: StudyVehicle, seed: int = 0) -> Effects:
    """The effects of one strength of one axis (``Effects()`` when nothing is on; seed only where it matters).

    Parameters
    ----------
    axis : Axis
        The effect varied (or :attr:`Axis.REALISTIC`: the vehicle's realistic level).
    level : float
        Its strength, in the axis's unit: motor time constant tau_m [s], delay [control
        periods], noise [-] (x :data:`NOISE_UNIT`), mean wind along world x [m/s], or the
        controller's mass or inertia factor [-].  Ignored for :attr:`Axis.REALISTIC`.
    vehicle : StudyVehicle
        Supplies the aerodynamics (wind axis, realistic level) and the realistic level.
    seed : int, optional
        Seed of the noise and turbulence streams; kept only on the noise axis, on the wind
        axis with wind, and at the realistic level (elsewhere 0).

    Returns
    -------
    Effects
        The plant effects; on the wind axis they include the vehicle's aerodynamics even at
        zero wind (the axis isolates the wind), on the other axes ``Effects()`` when the level
        is the neutral one.
    """
    if axis is Axis.REALISTIC:
        return vehicle.realistic.effects(vehicle, seed)
    if axis is Axis.WIND:  # the vehicle's aerodynamics even without wind: the axis isolates the wind
        return Effects(aero=vehicle.aero, wind=_wind(level), seed=int(seed) if level > 0 else 0)
    if axis is Axis.MOTOR_LAG:
        e = Effects(rotor=RotorDynamics(tau_m=float(level)))
    elif axis is Axis.DELAY:
        e = Effects(sensing=Sensing(delay_steps=int(level)))
    elif axis is Axis.NOISE:
        e = Effects(sensing=noise_sensing(level), seed=int(seed))
    elif axis is Axis.MASS_ERROR:
        e = Effects(model_error=ModelError(m=float(level)))
    else:
        e = Effects(model_error=ModelError(J=float(level)))
    return e if e.active else Effects()


# ----------------------------------------------------------------------------- matched designs
#: The compared controllers (matched bandwidth), in report order.
CONTROLLERS = ("snap", "mellinger-monic", "mellinger-plant", "lee")
#: The variants flown on the motor-lag axis and at the realistic level: key -> (base, how).
LAG_VARIANTS = {
    "snap-aw-thrust": ("snap", "anti-windup thrust"),
    "snap-aw-thrust-rate": ("snap", "anti-windup thrust-and-rate"),
    "snap-ma-thrust": ("snap", "motor-aware, thrust only (the Snap memory through the lag model)"),
    "snap-ma": ("snap", "motor-aware (thrust and torque)"),
    "mellinger-monic-ma": ("mellinger-monic", "motor-aware (thrust and torque)"),
    "mellinger-plant-ma": ("mellinger-plant", "motor-aware (thrust and torque)"),
    "lee-ma": ("lee", "motor-aware (thrust and torque)"),
}
#: The Snap remedies also flown where Snap degrades without a motor lag (drag alone: the wind axis at
#: 0 m/s; mass error; delay), on those deterministic cells: both anti-windup options and the
#: motor-aware wrapper (tau_m = 0 there: the plant has no lag to invert).
FIX_VARIANTS = ("snap-aw-thrust", "snap-aw-thrust-rate", "snap-ma")


@dataclass(frozen=True)
class MatchedDesign:
    """One controller at the matched bandwidth.

    Attributes
    ----------
    key : str
        One of :data:`CONTROLLERS`.
    spec : ControllerSpec
        The controller at the matched bandwidth.
    rule : str
        The pole pattern and what was scaled.
    scale : float
        The factor found [-] (1 for Snap, the reference).
    bandwidth : float
        Its closed-loop position bandwidth w_B at hover [rad/s].
    max_real : float
        Largest real part of the continuous hover loop's eigenvalues [1/s].
    spectral_radius : float
        Largest |z| of the sampled (10 ms) hover loop [-] (> 1: the sampled loop is unstable).
    """

    key: str
    spec: ControllerSpec
    rule: str
    scale: float
    bandwidth: float
    max_real: float
    spectral_radius: float


def _families() -> dict[str, tuple[str, Callable[[float], ControllerSpec]]]:
    att, pos = PAPER_POLES.mellinger_attitude_complex, PAPER_POLES.mellinger_position
    k = CASCADE_SEPARATION

    def monic(c):
        return MellingerSpec(tuple(c * p for p in att), tuple(c * p for p in pos), GainConvention.MONIC)

    def plant(cls):
        return lambda a: cls((-k * a, -k * a), (-a, -a), GainConvention.PLANT)

    return {
        "mellinger-monic": ("the paper's complex column (position -5, -5; attitude -0.5 +- 3j) times c", monic),
        "mellinger-plant": (f"position (-a, -a), attitude (-{k:g} a, -{k:g} a)", plant(MellingerSpec)),
        "lee": (f"position (-a, -a), attitude (-{k:g} a, -{k:g} a)", plant(LeeSpec)),
    }


def matched_designs(params: QuadParams = QuadParams(), dt: float = 0.01) -> tuple[MatchedDesign, ...]:
    """Snap at the paper's poles and each cascade scaled to Snap's closed-loop position bandwidth.

    w_B grows with the scale of a pattern (a faster loop), so the factor is bracketed by doubling or
    halving from 1 and found by Brent's method to a relative 1e-10.

    Parameters
    ----------
    params : QuadParams, optional
        The vehicle the hover loops are linearized for (default the paper's Table I).
    dt : float, optional
        Control period [s] of the sampled loops (default 0.01).

    Returns
    -------
    tuple of MatchedDesign
        In the order of :data:`CONTROLLERS`: Snap at the paper's poles, then each cascade scaled
        to Snap's bandwidth w_B [rad/s] (cached per ``(params, dt)``).

    Raises
    ------
    ValueError
        No scaling within 2^12 either way of a pattern reaches the bandwidth.
    """
    return _matched(params, float(dt))


@cache
def _matched(params: QuadParams, dt: float) -> tuple[MatchedDesign, ...]:
    def design(key, spec, rule, scale):
        loop = linearize(spec, params, dt=dt)
        return MatchedDesign(key, spec, rule, float(scale), loop.position_bandwidth(), loop.max_real,
                             loop.spectral_radius)  # fmt: skip

    snap = design("snap", SnapSpec(), "the paper's poles (-10 x4 position, -10 x2 yaw)", 1.0)
    target = snap.bandwidth
    out = [snap]
    for key, (rule, family) in _families().items():

        def miss(log_c, family=family):
            bw = linearize(family(math.exp(log_c)), params, dt=dt).position_bandwidth()
            return (bw if math.isfinite(bw) else 0.0) - target

        lo = hi = 0.0
        f_lo = f_hi = miss(0.0)
        for _ in range(12):
            if f_lo < 0 <= f_hi:
                break
            if f_hi < 0:
                lo, f_lo = hi, f_hi
                hi += math.log(2.0)
                f_hi = miss(hi)
            else:
                hi, f_hi = lo, f_lo
                lo -= math.log(2.0)
                f_lo = miss(lo)
        if not f_lo < 0 <= f_hi:
            raise ValueError(f"matched_designs: no scaling of the {key} pattern reaches w_B = {target:.4g} rad/s")
        c = math.exp(brentq(miss, lo, hi, xtol=1e-10, rtol=1e-10)) if f_hi != 0 else math.exp(hi)
        out.append(design(key, family(c), rule, c))
    return tuple(out)


def _variant(key: str, designs: dict[str, MatchedDesign], tau: float) -> ControllerSpec:
    base, _ = LAG_VARIANTS[key]
    spec = designs[base].spec
    if key == "snap-aw-thrust":
        return SnapSpec(anti_windup=SnapAntiWindup.THRUST)
    if key == "snap-aw-thrust-rate":
        return SnapSpec(anti_windup=SnapAntiWindup.THRUST_AND_RATE)
    return MotorAwareSpec(spec, tau, torque=key != "snap-ma-thrust")


# ----------------------------------------------------------------------------- the study spec
def _grid(stop: float, step: float) -> tuple[float, ...]:
    return tuple(round(step * k, 10) for k in range(int(round(stop / step)) + 1))


@dataclass(frozen=True)
class RobustnessSpec:
    """What the study flies.

    Attributes
    ----------
    vehicles : tuple of str
        Keys of :data:`STUDY_VEHICLES`.
    levels : dict of Axis -> tuple of float
        The strengths of each effect alone, each including its neutral, in the axis's unit
        ([s] motor lag, [control periods] delay, [-] noise (x :data:`NOISE_UNIT`), [m/s] wind,
        [-] mass and inertia factors; :meth:`Axis.text`).
    omegas : tuple of float
        Helix speeds [rad/s] of the sweeps (breaking points).
    omega_ref : float
        The speed of the delta statistics [rad/s] (one of ``omegas``).
    seeds : int
        Seeds of a stochastic level at ``omega_ref`` (>= 200 in the full study).
    sweep_seeds : int
        The first ``sweep_seeds`` of them are flown over every speed (breaking points; all 200 in
        the full study; how well they pin each median breaking point and each claim-5 verdict is
        computed per cell, :meth:`Cell.breaking_interval`, :attr:`BoundsCheck.settled`).
    claim_seeds : int
        Seeds of the paper reproduction (the claim checker) flown at the realistic level of each
        vehicle; every other strength of every effect is flown once (seed 0).  0: no claim checks.
    claim_omegas : tuple of float
        Helix speeds of that reproduction [rad/s] (default the paper's 0, 0.1, ..., 2).
    claim_duration : float
        Its helix duration T [s] (default the paper's 10 s).
    duration : float
        Helix duration T [s].
    chunk_size : int
        Runs per batched simulation.
    """

    vehicles: tuple[str, ...] = ("paper", "crazyflie")
    levels: dict = field(
        default_factory=lambda: {
            Axis.MOTOR_LAG: (0.0, 0.01, 0.02, 0.04, 0.06, 0.08),
            Axis.DELAY: (0.0, 1.0, 2.0, 3.0),
            Axis.NOISE: (0.0, 0.5, 1.0, 2.0, 4.0),
            Axis.WIND: (0.0, 2.0, 4.0, 6.0, 8.0),
            Axis.MASS_ERROR: (0.7, 0.85, 1.0, 1.15, 1.3),
            Axis.INERTIA_ERROR: (0.7, 0.85, 1.0, 1.15, 1.3),
        }
    )
    omegas: tuple[float, ...] = _grid(2.0, 0.2)
    omega_ref: float = 0.6
    seeds: int = 200
    sweep_seeds: int = 200
    claim_seeds: int = 5
    claim_omegas: tuple[float, ...] = PAPER_OMEGAS
    claim_duration: float = 10.0
    duration: float = 10.0
    chunk_size: int = 256

    def __post_init__(self) -> None:
        unknown = [v for v in self.vehicles if v not in STUDY_VEHICLES]
        if unknown or not self.vehicles:
            raise ValueError(f"RobustnessSpec.vehicles must be among {sorted(STUDY_VEHICLES)}, got {self.vehicles!r}")
        for axis, levels in self.levels.items():
            if not isinstance(axis, Axis) or axis is Axis.REALISTIC:
                raise ValueError(f"RobustnessSpec.levels: {axis!r} is not an effect axis")
            if axis.neutral not in levels:
                raise ValueError(f"RobustnessSpec.levels[{axis.value}] must include the neutral level {axis.neutral:g}")
        if self.omega_ref not in self.omegas:
            raise ValueError(f"RobustnessSpec.omega_ref = {self.omega_ref!r} must be one of omegas {self.omegas}")
        if not (1 <= self.sweep_seeds <= self.seeds):
            raise ValueError(f"RobustnessSpec: need 1 <= sweep_seeds <= seeds, got {self.sweep_seeds}, {self.seeds}")
        if self.claim_seeds < 0 or self.chunk_size < 1:
            raise ValueError("RobustnessSpec: claim_seeds >= 0 and chunk_size >= 1 are required")

    @classmethod
    def quick(cls) -> RobustnessSpec:
        """A tiny study for tests and previews (two levels per axis, a few seeds, a 4 s helix)."""
        return cls(
            levels={
                Axis.MOTOR_LAG: (0.0, 0.06),
                Axis.DELAY: (0.0, 2.0),
                Axis.NOISE: (0.0, 2.0),
                Axis.WIND: (0.0, 4.0),
                Axis.MASS_ERROR: (1.0, 1.3),
                Axis.INERTIA_ERROR: (0.7, 1.0),
            },
            omegas=(0.0, 0.8, 1.6),
            omega_ref=0.8,
            seeds=4,
            sweep_seeds=2,
            claim_seeds=1,
            claim_omegas=(0.0, 0.5, 1.0, 1.5),
            duration=4.0,
        )

    @property
    def sweep(self) -> HelixSweep:
        return HelixSweep(self.omegas, duration=self.duration)

    @property
    def config(self) -> SimConfig:
        return SimConfig(record=False, divergence=DivergenceCriteria())

    def axes(self) -> tuple[Axis, ...]:
        return (*self.levels, Axis.REALISTIC)

    def levels_of(self, axis: Axis) -> tuple[float, ...]:
        return (0.0,) if axis is Axis.REALISTIC else tuple(self.levels[axis])

    def controllers_of(self, axis: Axis, level: float | None = None) -> tuple[str, ...]:
        """The controllers flown on an axis (at ``level``; None: every column of the axis): the motor-lag
        variants on motor lag and realistic, the Snap remedies :data:`FIX_VARIANTS` on delay, mass
        error and the wind axis at 0 m/s (drag alone)."""
        if axis in (Axis.MOTOR_LAG, Axis.REALISTIC):
            return CONTROLLERS + tuple(LAG_VARIANTS)
        if axis in (Axis.DELAY, Axis.MASS_ERROR) or (axis is Axis.WIND and (level is None or level == 0)):
            return CONTROLLERS + FIX_VARIANTS
        return CONTROLLERS

    def seeds_of(self, axis: Axis) -> tuple[int, ...]:
        return tuple(range(self.seeds)) if axis.stochastic else (0,)


# ----------------------------------------------------------------------------- results
@dataclass(frozen=True, eq=False)
class Cell:
    """The runs of one controller at one strength of one effect on one vehicle.

    Arrays are (S, W): seed s (``seeds[s]``) at helix speed ``omegas[w]``; entries not flown
    (a seed beyond the sweep seeds away from ``omega_ref``) hold NaN (status -1).

    Attributes
    ----------
    vehicle, axis, level, controller : the cell's coordinates
        Vehicle key, :class:`Axis`, strength (the axis's unit, :func:`level_effects`) and
        controller key.
    label : str
        The controller configuration.
    seeds : ndarray of int, (S,)
        The effects' seeds of the rows.
    omegas : ndarray, (W,)
        Helix speeds [rad/s].
    sweep_rows : int
        The first ``sweep_rows`` seeds were flown over every speed.
    delta, t_break, first_saturation : ndarray (S, W) [m, s, s]
    status : ndarray of int8, (S, W)
    unbounded_ok : ndarray of int8, (sweep_rows,)
        1 / 0: the seed's run at its breaking point survives / breaks without rotor bounds
        (s_max = inf, bidirectional); -1: the seed did not break within the sweep.
    """

    vehicle: str
    axis: Axis
    level: float
    controller: str
    label: str
    seeds: np.ndarray
    omegas: np.ndarray
    sweep_rows: int
    delta: np.ndarray
    status: np.ndarray
    t_break: np.ndarray
    first_saturation: np.ndarray
    unbounded_ok: np.ndarray

    def flown(self, omega: float) -> np.ndarray:
        """Rows flown at ``omega``."""
        return np.flatnonzero(self.status[:, self._col(omega)] >= 0)

    def _col(self, omega: float) -> int:
        return int(np.argmin(np.abs(self.omegas - omega)))

    def deltas(self, omega: float) -> np.ndarray:
        """delta of every seed flown at ``omega`` [m]; +inf for a run that broke (worse than any flight)."""
        k = self._col(omega)
        rows = self.flown(omega)
        ok = self.status[rows, k] == VehicleStatus.OK
        return np.where(ok, self.delta[rows, k], math.inf)

    def stats(self, omega: float) -> tuple[float, float, float, int]:
        """(median, 95th percentile, share broken, seeds) of delta at ``omega`` (broken runs count as inf)."""
        d = self.deltas(omega)
        if d.size == 0:
            return math.nan, math.nan, math.nan, 0
        med, p95 = (float(np.quantile(d, q, method="inverted_cdf")) for q in (0.5, 0.95))
        return med, p95, float(np.mean(~np.isfinite(d))), int(d.size)

    def breaking(self, row: int) -> BreakingPoint:
        """The breaking point of sweep seed ``row``."""
        return breaking_point(self.omegas, self.status[row], self.t_break[row], self.first_saturation[row])

    @property
    def breaking_points(self) -> np.ndarray:
        """omega* of every sweep seed [rad/s] (NO_BREAK = inf where none broke)."""
        return np.array([self.breaking(i).omega_star for i in range(self.sweep_rows)])

    @property
    def breaking_median(self) -> float:
        return float(np.quantile(self.breaking_points, 0.5, method="inverted_cdf"))

    def breaking_interval(self, confidence: float = CONFIDENCE) -> tuple[float, float]:
        """Distribution-free ``confidence`` interval of the median breaking point over the seeds
        (:func:`median_ranks`) [rad/s]; a deterministic cell (one row) is exact; (nan, nan) when
        there are too few seeds.  Equal ends: the seeds pin the median to one speed of the grid."""
        bp = np.sort(self.breaking_points)
        if self.sweep_rows == 1 or not self.axis.stochastic:
            return float(bp[0]), float(bp[0])
        ranks = median_ranks(bp.size, confidence)
        if ranks is None:
            return math.nan, math.nan
        return float(bp[ranks[0] - 1]), float(bp[ranks[1] - 1])


@dataclass(frozen=True)
class RankingCheck:
    """Claim 1 in one cell: is Snap's tracking error lower than another controller's?

    ``lower`` of ``both`` speeds where both medians are finite (both fly in most seeds) and one
    exceeds TRACKING_FLOOR (not rounding) have Snap's median delta lower; the rule is met iff
    ``both`` > 0, ``lower`` >= CLAIM_SHARE ``both`` and Snap's median breaking point is not
    earlier; the claim holds iff the rule is met and the comparison is judged (both designs fly in
    the ideal plant, :meth:`RobustnessResult.ideal`).

    Attributes
    ----------
    other : str
        The controller compared with Snap.
    lower : int
        Speeds where Snap's median delta is the lower.
    both : int
        Speeds that rank (both medians finite, one above TRACKING_FLOOR).
    snap_breaking, other_breaking : float
        Median breaking point omega* over the sweep seeds [rad/s] (inf: no break).
    holds : bool
        Claim 1 holds in the cell (judged and the rule met).
    rule : bool
        The rule is met (whether or not the comparison is judged).
    judged : bool
        Both designs fly in the ideal plant; False: the comparison is against a design that cannot
        fly even there, and says nothing about the effect.
    """

    other: str
    lower: int
    both: int
    snap_breaking: float
    other_breaking: float
    holds: bool
    rule: bool = False
    judged: bool = True


@dataclass(frozen=True)
class BoundsCheck:
    """Claim 5 in one cell: are the breaking points set by the rotor bounds?

    Of the sweep seeds, ``broke`` broke within the sweep; of those, ``caused`` had a rotor on a bound
    before the break and survive the same run without rotor bounds.  Holds iff at least CLAIM_SHARE
    of the seeds broke and CLAIM_SHARE of those breaks are caused by the bounds.

    Attributes
    ----------
    seeds : int
        Sweep seeds of the cell.
    broke : int
        Seeds that broke within the sweep.
    caused : int
        Breaks with a rotor on a bound before the break whose run survives without bounds.
    holds : bool
        Claim 5 holds in the cell (judged and the rule met).
    rule : bool
        The rule is met.
    judged : bool
        The design flies in the ideal plant (:meth:`RobustnessResult.ideal`).
    settled : bool
        More seeds would not change whether the rule is met, at CONFIDENCE: the Clopper-Pearson
        intervals of both shares (broke / seeds, caused / broke) lie on the rule's side of
        CLAIM_SHARE (met: both lower ends >= it; not met: an upper end below it).  Deterministic
        cells are settled.
    """

    seeds: int
    broke: int
    caused: int
    holds: bool
    rule: bool = False
    judged: bool = True
    settled: bool = True


@dataclass(frozen=True)
class LagMismatch:
    """Thrust memory against delivered thrust, and torque lag, of Snap at ``omega_ref`` under motor lag.

    Over the control instants up to the end (or the break): ``thrust_rms`` = RMS of (the thrust the
    Snap memory holds at t_k+1, i.e. the held command) - (k_F sum s_i(t_k+1)^2 the rotors deliver),
    over m g [-]; ``thrust_rate_rms`` = RMS of the difference between the change of the memory's
    thrust and of the delivered thrust over each period (what the memory's p' stands for), over the
    RMS change of the memory's thrust [-]; ``torque_rms`` = RMS |commanded - delivered body torque| over
    the RMS |commanded| [-]; ``broke``: the flight broke (the figures then include the loss of control).

    Attributes
    ----------
    vehicle : str
        Key of :data:`STUDY_VEHICLES`.
    tau_m : float
        Motor time constant of the flight [s].
    thrust_rms : float
        RMS of (held thrust - delivered thrust) / (m g) [-].
    thrust_max : float
        Largest |held thrust - delivered thrust| / (m g) [-].
    thrust_rate_rms : float
        RMS of the per-period change of held minus delivered thrust, over the RMS change of the
        held thrust [-].
    torque_rms : float
        RMS |commanded - delivered torque| over the RMS |commanded torque| [-].
    broke : bool
        The flight broke.
    """

    vehicle: str
    tau_m: float
    thrust_rms: float
    thrust_max: float
    thrust_rate_rms: float
    torque_rms: float
    broke: bool


@dataclass(frozen=True)
class IdealCheck:
    """Can a design fly at all?  Its sampled hover loop and its flight in the ideal plant.

    Attributes
    ----------
    vehicle, controller : str
    spectral_radius : float
        Largest |z| of its sampled (10 ms) hover loop [-] (> 1: unstable even at hover).
    ideal_delta : float
        Its delta at ``omega_ref`` in the ideal plant (no effect) [m]; inf: the flight broke.
    ideal_breaking : float
        Its breaking point in the ideal plant [rad/s] (inf: none within the sweep).
    flies : bool
        The sampled hover loop is stable and the ideal-plant flight at ``omega_ref`` does not break.
    """

    vehicle: str
    controller: str
    spectral_radius: float
    ideal_delta: float
    ideal_breaking: float
    flies: bool


@dataclass(frozen=True)
class DisturbanceResponse:
    """Drag or a wrong mass seen as an unmodelled acceleration through the loop (one recorded flight).

    The unmodelled acceleration is a_d = a - a_model over each control period: a the vehicle's
    (its velocity change over the period / dt), a_model = p_cmd b3 / m_ctrl - g e3 the one the
    controller's model assigns to its thrust command (b3 averaged over the period, m_ctrl the
    controller's mass).  ``predicted``: the largest |e| of the hover linearization's continuous loop
    driven by the measured a_d (zero-order hold, every axis); ``residual``: RMS |e - e_lin| over RMS
    |e| of the flight; ``compliance``: its static position error per unit a_d
    (:meth:`~flatctl.linearization.linearize.ClosedLoop.static_compliance`).

    Attributes
    ----------
    vehicle, controller : str
    axis : Axis
        :attr:`Axis.WIND` (at 0 m/s: the vehicle's drag alone) or :attr:`Axis.MASS_ERROR`.
    level : float
        The axis's strength (m/s, or the controller's mass factor [-]).
    compliance : float
        Static position error per unit unmodelled acceleration, world x [s^2].
    accel_rms : float
        RMS |a_d| over the flight [m/s^2].
    delta : float
        The flight's delta at ``omega_ref`` [m].
    predicted : float
        Largest |e_lin| [m].
    residual : float
        RMS |e - e_lin| / RMS |e| [-].
    broke : bool
        The flight broke (the figures then include the loss of control).
    """

    vehicle: str
    controller: str
    axis: Axis
    level: float
    compliance: float
    accel_rms: float
    delta: float
    predicted: float
    residual: float
    broke: bool


@dataclass(frozen=True)
class DelayLoop:
    """A controller's sampled hover loop with a measurement delay, and its recorded flight at ``omega_ref``.

    Attributes
    ----------
    vehicle, controller : str
    steps : int
        Delay [control periods].
    radius : float
        Largest |z| of the delayed sampled hover loop
        (:meth:`~flatctl.linearization.linearize.ClosedLoop.delayed_spectral_radius`) [-]; > 1: the
        linear loop is unstable, a flight survives only on a cycle the rotor bounds hold.
    frequency : float
        Frequency of that mode [Hz].
    attitude_share : float
        Share of the mode's current-state eigenvector in the attitude and body-rate errors [-].
    saturated_share : float
        Share of the flight's control periods with a rotor on a bound [-].
    delta : float
        The flight's delta [m] (inf: it broke).
    """

    vehicle: str
    controller: str
    steps: int
    radius: float
    frequency: float
    attitude_share: float
    saturated_share: float
    delta: float


@dataclass(frozen=True, eq=False)
class RobustnessResult:
    """Everything the study measured (see the module docstring).

    Attributes
    ----------
    spec : RobustnessSpec
    designs : dict of vehicle -> tuple of MatchedDesign
    cells : dict of (vehicle, Axis, level, controller) -> Cell
    paper_claims : tuple of (vehicle, Axis, level, seed, tuple of Claim)
        The paper's claims checked (:func:`~flatctl.studies.claims.check_claims`, every reading) on
        its reproduction (its configurations, on the vehicle's parameters) flown at every strength
        of every effect (seed 0) and at the realistic level (``claim_seeds`` seeds), without the
        reproduction's matched-bandwidth pairs (they fly the ideal plant).  The effect-free
        strengths of the axes are one flight, listed under each.
    lag_mismatch : tuple of LagMismatch
    disturbance : tuple of DisturbanceResponse
        Drag alone and each mass error, every compared controller.
    delay_loops : tuple of DelayLoop
        Every delay flown, every compared controller.
    runs : int
        Simulated flights.
    executor : str
    """

    spec: RobustnessSpec
    designs: dict
    cells: dict
    paper_claims: tuple
    lag_mismatch: tuple
    runs: int
    executor: str
    disturbance: tuple = ()
    delay_loops: tuple = ()

    def cell(self, vehicle: str, axis: Axis, level: float, controller: str) -> Cell:
        return self.cells[vehicle, axis, float(level), controller]

    def ideal(self, vehicle: str, controller: str) -> IdealCheck:
        """Whether ``controller``'s design flies at all on ``vehicle``: its sampled hover loop, and its
        flight in the ideal plant (the effect-free level of an axis other than wind)."""
        d = next(x for x in self.designs[vehicle] if x.key == controller)
        axis = next((a for a in self.spec.levels if a is not Axis.WIND), None)
        if axis is None:
            delta, bp = math.nan, math.nan
        else:
            c = self.cell(vehicle, axis, axis.neutral, controller)
            delta, bp = c.stats(self.spec.omega_ref)[0], c.breaking_median
        flies = d.spectral_radius < 1.0 and (axis is None or math.isfinite(delta))
        return IdealCheck(vehicle, controller, d.spectral_radius, delta, bp, bool(flies))

    def ranking(self, vehicle: str, axis: Axis, level: float, other: str, snap: str = "snap") -> RankingCheck:
        """Claim 1 in a cell: Snap (``snap``) against ``other`` (module docstring, :class:`RankingCheck`)."""
        a, b = self.cell(vehicle, axis, level, snap), self.cell(vehicle, axis, level, other)
        lower = both = 0
        for w in a.omegas:
            ma, mb = a.stats(w)[0], b.stats(w)[0]
            if math.isfinite(ma) and math.isfinite(mb) and max(ma, mb) > TRACKING_FLOOR:
                both += 1
                lower += ma < mb
        sa, sb = a.breaking_median, b.breaking_median
        rule = both > 0 and lower >= CLAIM_SHARE * both and sa >= sb
        judged = self.ideal(vehicle, snap).flies and self.ideal(vehicle, other).flies
        return RankingCheck(other, lower, both, sa, sb, bool(rule and judged), bool(rule), bool(judged))

    def bounds(self, vehicle: str, axis: Axis, level: float, controller: str) -> BoundsCheck:
        """Claim 5 in a cell (:class:`BoundsCheck`)."""
        c = self.cell(vehicle, axis, level, controller)
        broke = caused = 0
        for i in range(c.sweep_rows):
            bp = c.breaking(i)
            if bp.broke:
                broke += 1
                caused += bool(bp.saturated_before_break and c.unbounded_ok[i] == 1)
        n = c.sweep_rows
        rule = broke >= CLAIM_SHARE * n and caused >= CLAIM_SHARE * broke and broke > 0
        judged = self.ideal(vehicle, controller).flies
        settled = True
        if axis.stochastic and n > 1:
            (b_lo, b_hi), (c_lo, c_hi) = clopper_pearson(broke, n), clopper_pearson(caused, broke)
            settled = (
                (b_lo >= CLAIM_SHARE and c_lo >= CLAIM_SHARE) if rule else (b_hi < CLAIM_SHARE or c_hi < CLAIM_SHARE)
            )
        return BoundsCheck(n, broke, caused, bool(rule and judged), bool(rule), bool(judged), bool(settled))

    def holds_over(self, vehicle: str, axis: Axis, test: Callable[[float], bool]) -> tuple[float, float] | None:
        """The contiguous range of levels around the neutral one where ``test(level)`` holds (None: not
        even at the neutral level); the levels just beyond, if any, are where it first fails."""
        levels = sorted(self.spec.levels_of(axis))
        i0 = levels.index(axis.neutral) if axis is not Axis.REALISTIC else 0
        if not test(levels[i0]):
            return None
        lo = hi = i0
        while lo > 0 and test(levels[lo - 1]):
            lo -= 1
        while hi < len(levels) - 1 and test(levels[hi + 1]):
            hi += 1
        return levels[lo], levels[hi]

    def paper_claim_counts(
        self, vehicle: str = "paper", axis: Axis = Axis.REALISTIC, level: float = 0.0
    ) -> dict[tuple[int, str], tuple[str, dict[str, int]]]:
        """Per (claim number, reading label): (claim text, {verdict: number of seeds}) over the seeds of
        :attr:`paper_claims` at one strength of one effect on one vehicle (default the paper
        vehicle's realistic level; verdicts ``reproduced``, ``refuted``, ``inconclusive``)."""
        out: dict[tuple[int, str], tuple[str, dict[str, int]]] = {}
        for v, a, lv, _seed, claims in self.paper_claims:
            if (v, a, lv) != (vehicle, axis, float(level)):
                continue
            for c in claims:
                for rv in c.readings:
                    key = (c.number, rv.reading.label)
                    text, counts = out.setdefault(key, (c.claim, {v.value: 0 for v in Verdict}))
                    counts[rv.verdict.value] += 1
        return out


# ----------------------------------------------------------------------------- running it
@dataclass
class _Group:
    """Runs of one vehicle and one controller kind (one Flights)."""

    vehicle: str
    specs: list = field(default_factory=list)
    omegas: list = field(default_factory=list)
    effects: list = field(default_factory=list)
    index: dict = field(default_factory=dict)  # (spec, effects, omega) -> run index (deduplicated)


def _add(groups: dict, vehicle: str, spec: ControllerSpec, effects: Effects, omega: float) -> tuple:
    key = (vehicle, spec.batch_key)
    g = groups.setdefault(key, _Group(vehicle))
    run = (spec, effects, float(omega))
    if run not in g.index:
        g.index[run] = len(g.specs)
        g.specs.append(spec)
        g.effects.append(effects)
        g.omegas.append(float(omega))
    return key, g.index[run]


def run_robustness(
    spec: RobustnessSpec | None = None,
    executor: Executor | None = None,
    progress: Callable[[int, int], None] | None = None,
) -> RobustnessResult:
    """Fly the study (two executor maps: the study, then the breaking runs without rotor bounds).

    Every flight goes through the one runner (:func:`~flatctl.studies.sweep.fly_all`, per-run
    effects in one batch per chunk), so the result is the same bit for bit on any executor.

    Parameters
    ----------
    spec : RobustnessSpec, optional
        What to fly (default: the full study, ``RobustnessSpec()``).
    executor : Executor, optional
        Where the batches run (default: this process).
    progress : callable(done, total), optional
        Called after each batch.

    Returns
    -------
    RobustnessResult
        Every cell of the study, the matched designs and the verdicts' inputs.
    """
    spec = RobustnessSpec() if spec is None else spec
    vehicles = {v: STUDY_VEHICLES[v] for v in spec.vehicles}
    designs = {v: matched_designs(sv.params) for v, sv in vehicles.items()}
    sweep, config = spec.sweep, spec.config
    groups: dict = {}
    plan = {}  # cell key -> (label, seeds, [(row, col, group key, run index)])
    for v, sv in vehicles.items():
        by_key = {d.key: d for d in designs[v]}
        for axis in spec.axes():
            seeds = spec.seeds_of(axis)
            for level in spec.levels_of(axis):
                tau = sv.realistic.tau_m if axis is Axis.REALISTIC else (level if axis is Axis.MOTOR_LAG else 0.0)
                for ctrl in spec.controllers_of(axis, level):
                    cspec = by_key[ctrl].spec if ctrl in by_key else _variant(ctrl, by_key, tau)
                    entries = []
                    for row, seed in enumerate(seeds):
                        eff = level_effects(axis, level, sv, seed)
                        cols = (
                            range(len(spec.omegas)) if row < spec.sweep_seeds else [spec.omegas.index(spec.omega_ref)]
                        )
                        for col in cols:
                            entries.append((row, col, *_add(groups, v, cspec, eff, spec.omegas[col])))
                    plan[v, axis, float(level), ctrl] = (cspec.label, seeds, entries)
    keys = list(groups)
    flights = [
        Flights.of(g.specs, g.omegas, sweep, vehicles[g.vehicle].params, config, vehicles[g.vehicle].params, g.effects)
        for g in (groups[k] for k in keys)
    ]
    # the paper's reproduction at every strength of every effect (claims; one flight per distinct effects),
    # Snap's recorded lag flights (mismatch), the recorded drag / mass-error and delay flights (why)
    claim_runs, claim_index = [], {}
    for v, sv in vehicles.items():
        if spec.claim_seeds <= 0:
            break
        for axis in spec.axes():
            for level in spec.levels_of(axis):
                for seed in range(spec.claim_seeds) if axis is Axis.REALISTIC else (0,):
                    eff = level_effects(axis, level, sv, seed)
                    if (v, eff) not in claim_index:
                        exp = PaperExperiment(
                            omegas=spec.claim_omegas,
                            duration=spec.claim_duration,
                            params=sv.params,
                            config=SimConfig(record=False),
                            matched_pairs=(),
                            effects=eff,
                        )
                        pf = paper_flights(exp)
                        claim_index[v, eff] = (exp, len(flights), len(pf))
                        flights += [f for _, _, f in pf]
                    claim_runs.append((v, axis, float(level), seed, (v, eff)))
    rec = SimConfig(record=True)
    why_runs = []  # (kind, vehicle, axis, level, controller, flight index)
    for v, sv in vehicles.items():
        by_key = {d.key: d for d in designs[v]}
        cases = [(Axis.WIND, 0.0)] if 0.0 in spec.levels.get(Axis.WIND, ()) else []
        cases += [(Axis.MASS_ERROR, lv) for lv in spec.levels.get(Axis.MASS_ERROR, ()) if lv != 1.0]
        delays = [(Axis.DELAY, lv) for lv in spec.levels.get(Axis.DELAY, ()) if lv > 0]
        for kind, items in (("disturbance", cases), ("delay", delays)):
            for axis, level in items:
                for ctrl in CONTROLLERS:
                    why_runs.append((kind, v, axis, float(level), ctrl, len(flights)))
                    flights.append(
                        Flights.of(
                            by_key[ctrl].spec,
                            [spec.omega_ref],
                            sweep,
                            sv.params,
                            rec,
                            sv.params,
                            level_effects(axis, level, sv, 0),
                        )  # fmt: skip
                    )
    lag_runs = []
    for v, sv in vehicles.items():
        for tau in spec.levels_of(Axis.MOTOR_LAG):
            if tau > 0:
                lag_runs.append((v, tau, len(flights)))
                flights.append(
                    Flights.of(
                        SnapSpec(),
                        [spec.omega_ref],
                        sweep,
                        sv.params,
                        rec,
                        sv.params,
                        Effects(rotor=RotorDynamics(tau)),
                    )
                )
    results = fly_all(flights, executor, spec.chunk_size, progress)
    group_result = dict(zip(keys, results[: len(keys)], strict=True))

    # cells, then the breaking runs again without rotor bounds
    cells: dict = {}
    reruns: dict = {}
    for (v, axis, level, ctrl), (label, seeds, entries) in plan.items():
        S, W = len(seeds), len(spec.omegas)
        arr = {n: np.full((S, W), np.nan) for n in ("delta", "t_break", "first_saturation")}
        status = np.full((S, W), -1, dtype=np.int8)
        for row, col, gk, i in entries:
            r = group_result[gk]
            arr["delta"][row, col] = r.delta[i]
            arr["t_break"][row, col] = r.t_break[i]
            arr["first_saturation"][row, col] = r.first_saturation[i]
            status[row, col] = r.status[i]
        rows = min(spec.sweep_seeds, S)
        cell = Cell(v, axis, float(level), ctrl, label, np.array(seeds), np.array(spec.omegas), rows,
                    arr["delta"], status, arr["t_break"], arr["first_saturation"], np.full(rows, -1, dtype=np.int8))  # fmt: skip
        cells[v, axis, float(level), ctrl] = cell
        where = {(row, col): (gk, i) for row, col, gk, i in entries}
        for row in range(rows):
            bp = cell.breaking(row)
            if bp.broke:
                gk, i = where[row, spec.omegas.index(bp.omega_star)]
                g = groups[gk]
                reruns[v, axis, float(level), ctrl, row] = (gk, g.specs[i], g.effects[i], g.omegas[i])
    unbounded = []
    rerun_keys = list(reruns)
    by_group: dict = {}
    for rk in rerun_keys:
        gk, cspec, eff, om = reruns[rk]
        by_group.setdefault(gk, []).append((rk, cspec, eff, om))
    rerun_flights, rerun_index = [], []
    for gk, items in by_group.items():
        sv = vehicles[groups[gk].vehicle]
        free = sv.params.replace(s_max=math.inf, bidirectional=True)
        rerun_flights.append(
            Flights.of(
                [c for _, c, _, _ in items],
                [o for _, _, _, o in items],
                sweep,
                free,
                config,
                sv.params,
                [e for _, _, e, _ in items],
            )  # fmt: skip
        )
        rerun_index.append([rk for rk, _, _, _ in items])
    if rerun_flights:
        unbounded = fly_all(rerun_flights, executor, spec.chunk_size)
    for res, rks in zip(unbounded, rerun_index, strict=True):
        for j, (v, axis, level, ctrl, row) in enumerate(rks):
            cells[v, axis, level, ctrl].unbounded_ok[row] = int(res.status[j] == VehicleStatus.OK)

    checked = {}
    for key, (exp, start, count) in claim_index.items():
        checked[key] = tuple(check_claims(paper_run(exp, None, results[start : start + count])))
    paper_claims = tuple((v, axis, level, seed, checked[key]) for v, axis, level, seed, key in claim_runs)
    mismatch = tuple(_mismatch(v, tau, vehicles[v].params, results[i]) for v, tau, i in lag_runs)
    disturbance, delay_loops = [], []
    for kind, v, axis, level, ctrl, i in why_runs:
        design = next(d for d in designs[v] if d.key == ctrl)
        eff = level_effects(axis, level, vehicles[v], 0)
        if kind == "disturbance":
            disturbance.append(_disturbance(v, axis, level, design, vehicles[v].params, eff, results[i]))
        else:
            delay_loops.append(_delay_loop(v, int(level), design, vehicles[v].params, results[i]))
    n_runs = sum(f.n for f in flights) + sum(f.n for f in rerun_flights)
    return RobustnessResult(
        spec,
        designs,
        cells,
        paper_claims,
        mismatch,
        n_runs,
        "local" if executor is None else executor.describe(),
        tuple(disturbance),
        tuple(delay_loops),
    )


def _end(result: SimResult) -> int:
    """Control periods flown (up to the break)."""
    K = result.recording.p_cmd.shape[0]
    return K if math.isnan(result.t_break[0]) else max(1, int(round(result.t_break[0] / result.config.dt_control)))


def _disturbance(
    vehicle: str,
    axis: Axis,
    level: float,
    design: MatchedDesign,
    params: QuadParams,
    effects: Effects,
    result: SimResult,
) -> DisturbanceResponse:
    from scipy.linalg import expm

    rec, dt, end = result.recording, result.config.dt_control, _end(result)
    m_ctrl = params.m * (effects.model_error.m if effects.model_error_on else 1.0)
    v = rec.r_dot[: end + 1, 0]
    b3 = 0.5 * (rec.R[:end, 0, :, 2] + rec.R[1 : end + 1, 0, :, 2])
    a_d = np.diff(v, axis=0) / dt - (rec.p_cmd[:end, 0, None] * b3 / m_ctrl - np.array([0.0, 0.0, params.g]))
    e = rec.r[: end + 1, 0] - rec.r_T[: end + 1, 0]
    loop = linearize(design.spec, params, dt=dt)
    A = np.asarray(loop.continuous.A)
    n = A.shape[0]
    e_lin = np.zeros((end + 1, 3))
    for ax in range(3):  # zero-order hold of a_d over each period: the exact discretization
        M = np.zeros((n + 1, n + 1))
        M[:n, :n] = A * dt
        M[loop.state_names.index(f"dv_{'xyz'[ax]}"), n] = dt
        E = expm(M)
        Ad, bd = E[:n, :n], E[:n, n]
        x = np.zeros(n)
        row = loop.state_names.index(f"dr_{'xyz'[ax]}")
        for k in range(end):
            x = Ad @ x + bd * a_d[k, ax]
            e_lin[k + 1, ax] = x[row]
    rms = math.sqrt(np.mean(np.sum(e**2, -1)))
    return DisturbanceResponse(
        vehicle, design.key, axis, float(level), loop.static_compliance(0),
        float(math.sqrt(np.mean(np.sum(a_d**2, -1)))), float(result.delta[0]),
        float(np.max(np.linalg.norm(e_lin, axis=-1))),
        float(math.sqrt(np.mean(np.sum((e - e_lin) ** 2, -1))) / max(rms, 1e-300)),
        bool(not math.isnan(result.t_break[0])),
    )  # fmt: skip


_ATTITUDE_STATES = ("theta_x", "theta_y", "theta_z", "dw_x", "dw_y", "dw_z")


def _delay_loop(vehicle: str, steps: int, design: MatchedDesign, params: QuadParams, result: SimResult) -> DelayLoop:
    loop = linearize(design.spec, params, dt=result.config.dt_control)
    z, V = np.linalg.eig(loop.delayed(steps))
    i = int(np.argmax(np.abs(z)))
    nx = len(loop.state_names) - (2 if "dp" in loop.state_names else 0)
    vec = np.abs(V[:nx, i])
    att = [loop.state_names.index(n) for n in _ATTITUDE_STATES]
    share = float(np.linalg.norm(vec[att]) / max(np.linalg.norm(vec), 1e-300))
    end = _end(result)
    sat = float(np.mean(np.any(result.recording.saturated[:end, 0], axis=-1)))
    delta = float(result.delta[0]) if math.isnan(result.t_break[0]) else math.inf
    freq = abs(float(np.angle(z[i]))) / (2 * math.pi * result.config.dt_control)
    return DelayLoop(vehicle, design.key, int(steps), float(abs(z[i])), freq, share, sat, delta)


def _mismatch(vehicle: str, tau: float, params: QuadParams, result: SimResult) -> LagMismatch:
    rec = result.recording
    K = rec.p_cmd.shape[0]
    end = K if math.isnan(result.t_break[0]) else max(1, int(round(result.t_break[0] / result.config.dt_control)))
    s = rec.s_rotor[1 : end + 1, 0]  # rotor state at t_k+1
    delivered = params.k_F * np.sum(s * np.abs(s), axis=-1)
    held = rec.p_cmd[:end, 0]  # the Snap memory's thrust at t_k+1 (end-of-step hold)
    err = (held - delivered) / (params.m * params.g)
    d_mem, d_del = np.diff(held), np.diff(delivered)
    rate = math.sqrt(np.mean((d_mem - d_del) ** 2) / max(np.mean(d_mem**2), 1e-300)) if d_mem.size else math.nan
    from ..vehicle.rotors import mix

    _, tau_del = mix(s * np.abs(s), params)
    tc = rec.tau_cmd[:end, 0]
    torque = math.sqrt(np.mean(np.sum((tc - tau_del) ** 2, -1)) / max(np.mean(np.sum(tc**2, -1)), 1e-300))
    return LagMismatch(
        vehicle, float(tau), float(np.sqrt(np.mean(err**2))), float(np.max(np.abs(err))), float(rate), float(torque),
        bool(not math.isnan(result.t_break[0])),
    )  # fmt: skip
