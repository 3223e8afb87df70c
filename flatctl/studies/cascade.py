"""The paper's cascade hypothesis: do complex attitude poles matter, or only the inner loop's speed?

The paper (section "Discussion") finds the Mellinger controller "practically requires"
complex attitude poles and guesses why: in a cascade, the *average* attitude converges
faster when the attitude loop oscillates.  It leaves the test as future work ("verifying
if the same behavior can be observed with other cascaded controllers").

The test here: each complex attitude pair (zeta < 1) is compared with a real pair
(zeta = 1, critically damped) of matched bandwidth, three ways (:class:`Matching`), under the
same protocol (the paper's helix sweep, 10 ms control, rotor clamp), for the Mellinger
controller and a second cascaded controller (Lee et al., :mod:`flatctl.controllers.lee`).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from enum import Enum
from functools import cache

import control
import numpy as np

from ..controllers.specs import LeeSpec, Loop, MellingerSpec
from ..simulation import SimConfig
from ..vehicle.params import QuadParams
from .executors import Executor
from .poles import pole_pair
from .sweep import HelixSweep, run_sweep

__all__ = [
    "Matching",
    "MatchedPair",
    "PairOutcome",
    "HypothesisResult",
    "matched_pairs",
    "run_hypothesis",
    "settling_time",
]


class Matching(Enum):
    """How a real partner pair is matched to a complex pair (w_n, zeta < 1)."""

    #: The same natural frequency w_n (the same proportional gain K_R = J w_n^2), zeta = 1.
    NATURAL_FREQUENCY = "same natural frequency"
    #: The same 2 % settling time of the attitude design loop's step response, zeta = 1.
    SETTLING_TIME = "same settling time"
    #: The same slowest eigenvalue: the repeated real pole at the pair's real part -zeta w_n.
    SLOWEST_EIGENVALUE = "same slowest eigenvalue"


@cache
def _unit_settling(zeta: float) -> float:
    """2 % settling time of w_n^2 / (s^2 + 2 zeta w_n s + w_n^2) at w_n = 1 [s] (python-control)."""
    sys = control.tf([1.0], [1.0, 2.0 * zeta, 1.0])
    return float(control.step_info(sys, SettlingTimeThreshold=0.02)["SettlingTime"])


def settling_time(natural_frequency: float, damping_ratio: float) -> float:
    """2 % settling time [s] of the attitude design loop J theta'' + K_w theta' + K_R theta = K_R theta_des.

    Its step response is that of w_n^2 / (s^2 + 2 zeta w_n s + w_n^2) (plant convention), so the
    settling time is T_s(zeta) / w_n with T_s computed once per zeta by ``control.step_info``.
    """
    pole_pair(natural_frequency, damping_ratio)  # validates
    return _unit_settling(round(float(damping_ratio), 12)) / float(natural_frequency)


@dataclass(frozen=True)
class MatchedPair:
    """A complex attitude pair and its real partner.

    Attributes
    ----------
    matching : Matching
    complex_wn, complex_zeta : float
        The complex pair's natural frequency [rad/s] and damping ratio (< 1).
    real_wn, real_zeta : float
        The partner's (zeta = 1).
    """

    matching: Matching
    complex_wn: float
    complex_zeta: float
    real_wn: float
    real_zeta: float = 1.0

    @property
    def complex_poles(self) -> tuple[complex, complex]:
        return pole_pair(self.complex_wn, self.complex_zeta)

    @property
    def real_poles(self) -> tuple[complex, complex]:
        return pole_pair(self.real_wn, self.real_zeta)

    @property
    def complex_slowest(self) -> float:
        """Slowest decay rate of the complex pair, zeta w_n [1/s]."""
        return self.complex_zeta * self.complex_wn

    @property
    def real_slowest(self) -> float:
        return float(min(abs(p.real) for p in self.real_poles))

    @property
    def complex_settling(self) -> float:
        return settling_time(self.complex_wn, self.complex_zeta)

    @property
    def real_settling(self) -> float:
        return settling_time(self.real_wn, self.real_zeta)


def real_partner(natural_frequency: float, damping_ratio: float, matching: Matching) -> MatchedPair:
    """The critically damped partner of a complex pair under one matching rule."""
    wn, z = float(natural_frequency), float(damping_ratio)
    if not (0 < z < 1):
        raise ValueError(f"damping_ratio of the complex pair must lie in (0, 1), got {z!r}")
    pole_pair(wn, z)
    if matching is Matching.NATURAL_FREQUENCY:
        partner = wn
    elif matching is Matching.SETTLING_TIME:
        partner = wn * _unit_settling(1.0) / _unit_settling(round(z, 12))
    elif matching is Matching.SLOWEST_EIGENVALUE:
        partner = z * wn
    else:
        raise TypeError(f"matching must be a Matching, got {matching!r}")
    return MatchedPair(matching, wn, z, float(partner), 1.0)


def matched_pairs(
    natural_frequencies: Sequence[float],
    damping_ratios: Sequence[float],
    matchings: Sequence[Matching] = tuple(Matching),
) -> tuple[MatchedPair, ...]:
    """Every (w_n, zeta < 1) x matching rule."""
    return tuple(real_partner(wn, z, m) for m in matchings for wn in natural_frequencies for z in damping_ratios)


@dataclass(frozen=True)
class PairOutcome:
    """How one complex pair fared against its real partner over the sweep.

    Attributes
    ----------
    pair : MatchedPair
    complex_breaking, real_breaking : float
        Breaking points [rad/s] (inf: no run of the sweep broke).
    complex_delta, real_delta : tuple of float
        delta(w) over the sweep [m] (NaN where the run broke).
    """

    pair: MatchedPair
    complex_breaking: float
    real_breaking: float
    complex_delta: tuple[float, ...]
    real_delta: tuple[float, ...]

    def verdict(self, tol: float = 0.05, limit: float = math.inf) -> int:
        """+1: complex breaks later (by more than ``tol`` rad/s); -1: real does; 0: same.

        Breaking points at or above ``limit`` [rad/s] count as ``limit`` (e.g. the sweep's
        feasibility limit, :meth:`HelixSweep.feasibility_limit`: both track every feasible reference).
        """
        c, r = min(self.complex_breaking, limit), min(self.real_breaking, limit)
        if c == r or (math.isfinite(c) and math.isfinite(r) and abs(c - r) <= tol):
            return 0
        return 1 if c > r else -1


@dataclass(frozen=True, eq=False)
class HypothesisResult:
    """Matched comparisons for one cascaded controller kind.

    Attributes
    ----------
    base : MellingerSpec or LeeSpec
        Position poles and gain convention of every configuration.
    sweep : HelixSweep
    outcomes : tuple of PairOutcome
    """

    base: MellingerSpec | LeeSpec
    sweep: HelixSweep
    outcomes: tuple[PairOutcome, ...] = field(default_factory=tuple)

    @property
    def kind(self) -> str:
        return "Lee" if isinstance(self.base, LeeSpec) else "Mellinger"

    def by_matching(self, matching: Matching) -> tuple[PairOutcome, ...]:
        return tuple(o for o in self.outcomes if o.pair.matching is matching)

    def tally(self, matching: Matching, tol: float = 0.05, limit: float = math.inf) -> dict[str, int]:
        """Counts of comparisons where complex / neither / real breaks later (:meth:`PairOutcome.verdict`)."""
        v = [o.verdict(tol, limit) for o in self.by_matching(matching)]
        return {"complex": v.count(1), "same": v.count(0), "real": v.count(-1), "n": len(v)}

    def delta_ratio(self, matching: Matching, omega: float) -> tuple[float, int]:
        """Geometric mean of delta_complex / delta_real at the sweep value nearest ``omega``.

        Over the pairs where neither run broke; returns (ratio, number of such pairs).
        """
        k = int(np.argmin(np.abs(np.asarray(self.sweep.omegas) - omega)))
        ratios = [
            o.complex_delta[k] / o.real_delta[k]
            for o in self.by_matching(matching)
            if np.isfinite(o.complex_delta[k]) and np.isfinite(o.real_delta[k]) and o.real_delta[k] > 0
        ]
        if not ratios:
            return math.nan, 0
        return float(np.exp(np.mean(np.log(ratios)))), len(ratios)


def run_hypothesis(
    base: MellingerSpec | LeeSpec,
    pairs: Sequence[MatchedPair],
    sweep: HelixSweep = HelixSweep(),
    params: QuadParams = QuadParams(),
    executor: Executor | None = None,
    chunk_size: int = 2048,
    config: SimConfig = SimConfig(record=False),
) -> HypothesisResult:
    """Fly the sweep with every pair's complex and real attitude poles (one kind, batched).

    The runs go through :func:`~flatctl.studies.sweep.run_sweep` (``config``: control period,
    physics, divergence criteria).
    """
    if not isinstance(base, (MellingerSpec, LeeSpec)):
        raise TypeError(f"run_hypothesis: base must be a MellingerSpec or LeeSpec, got {type(base).__name__}")
    poles: dict[tuple[complex, complex], int] = {}
    for p in pairs:
        for pp in (p.complex_poles, p.real_poles):
            poles.setdefault(pp, len(poles))
    specs = [base.with_poles(Loop.ATTITUDE, pp) for pp in poles]
    out = run_sweep(specs, sweep, params, config, executor=executor, chunk_size=chunk_size)
    delta = np.where(out.ok, out.delta, np.nan)
    bps = out.breaking_points
    outcomes = []
    for p in pairs:
        c, r = poles[p.complex_poles], poles[p.real_poles]
        outcomes.append(
            PairOutcome(
                p,
                float(bps[c]),
                float(bps[r]),
                tuple(float(x) for x in delta[c]),
                tuple(float(x) for x in delta[r]),
            )
        )
    return HypothesisResult(base, sweep, tuple(outcomes))
