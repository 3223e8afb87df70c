"""The paper's claims, each checked against a :class:`~flatctl.studies.paper.PaperRun` under every reading.

**Readings.**  Where the paper is ambiguous in a way that changes results, every plausible
reading is checked, and each claim gets one verdict per reading (:class:`Reading`):

* the Mellinger gain convention, :class:`~flatctl.controllers.gains.GainConvention` ``plant`` or
  ``monic`` (the paper does not say whether its gains absorb m and J);
* the Snap law: the derived one (``corrected``, thrust held at the end of the 10 ms step),
  the derived one with the midpoint hold (the paper is silent on the hold), and the printed law
  with only its jerk sign fixed (``paper, jerk sign fixed``: no snap and yaw feedforward, what
  an implementation that fixed only the sign error runs).  The law exactly as printed is not a
  reading: with its jerk sign the linearized lateral error dynamics are
  s^4 - K_1 s^3 + ... , unstable for every positive K_1 (``reports/derivations``), so it cannot be
  what produced the paper's results; it is flown and reported beside the readings.

**Verdicts** (:class:`Verdict`): *reproduced*, *refuted* or *inconclusive* (the run cannot
tell), each with the typed evidence it rests on and a sentence saying which rule decided.  Every
threshold is a field of :class:`Criteria` (one place, documented units and derivations); no
verdict or label is written by hand.

**Realized, not requested, poles.**  A comparison of "complex" and "real" poles tests complex
poles only if the complex configuration *realizes* a complex pole in the loop that differs:
under ``monic`` gains the paper's complex attitude set -0.5 +- 3j realizes the real poles -38.9,
-12.1.  Realized poles are grouped into roots with multiplicities within the eigensolver's error
(:func:`flatctl.linearization.group_roots`), so that a placed -10 x4 is not taken for a complex
pair.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from enum import Enum

import control
import numpy as np

from ..controllers.gains import PAPER_POLES, GainConvention, LoopDesign
from ..controllers.snap import SnapLaw
from ..controllers.specs import MellingerSpec, SnapSpec, pole_label
from ..io import json_number
from ..linearization import group_roots, time_scales
from ..linearization.roots import EPS, ROOT_SAFETY
from .cascade import Matching
from .paper import (
    MELLINGER_COMPLEX_POSITION,
    SNAP_COMPLEX_POSITION,
    SNAP_COMPLEX_YAW,
    HoverLoop,
    PaperConfiguration,
    PaperRun,
)
from .sweep import SweepResult

__all__ = [
    "BreakCause",
    "Claim",
    "ComplexAttitudeEvidence",
    "Criteria",
    "MatchedBandwidth",
    "MatchedTally",
    "Outcome",
    "OscillationEvidence",
    "OscillationRun",
    "PoleTypeEvidence",
    "Reading",
    "ReadingVerdict",
    "RotorBoundEvidence",
    "SameTest",
    "SameTestEvidence",
    "SpeedComparison",
    "Verdict",
    "breaking_causes",
    "check_claims",
    "compare_speeds",
    "growth_exponent",
    "matched_bandwidth",
    "pole_type_responses",
    "readings",
]


class Verdict(Enum):
    """What the run says about a claim under one reading."""

    REPRODUCED = "reproduced"
    REFUTED = "refuted"
    INCONCLUSIVE = "inconclusive"


def _all_of(verdicts: Sequence[Verdict]) -> Verdict:
    """A claim made of parts: refuted if one part is, reproduced if all are, else inconclusive."""
    if Verdict.REFUTED in verdicts:
        return Verdict.REFUTED
    if verdicts and all(v is Verdict.REPRODUCED for v in verdicts):
        return Verdict.REPRODUCED
    return Verdict.INCONCLUSIVE


# ----------------------------------------------------------------------------- criteria
@dataclass(frozen=True)
class Criteria:
    """Every threshold of the verdicts, in one place.

    Attributes
    ----------
    hold_floor_omega : float
        Helix speed [rad/s] at which each configuration's **zero-order-hold floor** is read: its
        delta there.  At w = 0 (the vertical climb) the corrected Snap law and the Mellinger law
        realize the reference exactly in continuous time from the exact initial state, so their
        delta is the error of holding the command for the 10 ms control period (it vanishes
        with the period: to first order for the end hold, second for the midpoint hold; for the
        printed law with the sign fixed it also holds the error of the omitted snap feedforward).
    min_speeds : int
        Fewest helix speeds a comparison must be decided on (a tie or a speed where both broke
        decides nothing).  5: one side winning all of n speeds by chance has probability
        2^-n, below 5 % from n = 5 on.
    win_fraction : float
        Fraction of the decided speeds one side must win to be "better" [-].
    great_ratio : float
        "Greatly improves": median delta ratio over the speeds both fly (w > 0) [-].
    unusable_fraction : float
        A run is unusable when it broke or its delta exceeds this fraction of the helix radius [-].
    required_fraction : float
        "Practically required": the real set is unusable at this fraction of the speeds w > 0 [-].
    same_factor : float
        "Not affected": delta within this factor at every speed both fly (w > 0) [-] ...
    same_breaking_steps : int
        ... and breaking points within this many steps of the sweep.
    negligible_fraction : float
        Negligible oscillation: the whole tracking error, oscillation included, is below this
        fraction of the helix radius at ``figure_omega`` [-].
    figure_omega : float
        The paper's helix speed of Figs. 3d_* / 2d_* [rad/s].
    visible_overshoot : float
        A realized pole pair can oscillate visibly when its step overshoot
        exp(-pi zeta / sqrt(1 - zeta^2)) exceeds this [-]; :attr:`oscillatory_damping` is the
        damping ratio where it equals it.  A configuration whose smallest realized damping ratio
        is above that cannot test the claim that complex poles do not oscillate.
    matched_tolerance : float
        Breaking points of a matched pair within this are equal [rad/s] (below the 0.1 step).
    pole_type_times : tuple of float
        Times [s] at which the cumulative averages of Fig. pole_types are compared.
    root_safety : float
        Realized roots: m computed values within root_safety eps^(1/m) |lambda| of their mean
        are one m-fold root (:func:`flatctl.linearization.root_tolerance`) [-].
    """

    hold_floor_omega: float = 0.0
    min_speeds: int = 5
    win_fraction: float = 0.9
    great_ratio: float = 10.0
    unusable_fraction: float = 0.1
    required_fraction: float = 0.5
    same_factor: float = 2.0
    same_breaking_steps: int = 1
    negligible_fraction: float = 0.01
    figure_omega: float = 0.5
    visible_overshoot: float = 0.01
    matched_tolerance: float = 0.05
    pole_type_times: tuple[float, ...] = (1.0, 2.0, 5.0)
    root_safety: float = ROOT_SAFETY

    def tie_tolerance(self, floor_a: float, floor_b: float) -> float:
        """Largest delta difference [m] that is a tie: the two hold floors added.

        Each delta is its continuous-time law's error moved by at most its own hold error, so
        two deltas that differ by less than the sum of the floors are consistent with equal
        laws; the difference says how the hold was implemented, not which law tracks better.
        (The hold error grows with w, so the floor is a lower bound: fewer ties, not more.)
        NaN when a floor was not measured (then nothing is a tie).
        """
        return float(floor_a) + float(floor_b)

    @property
    def oscillatory_damping(self) -> float:
        """Damping ratio whose step overshoot is :attr:`visible_overshoot` [-] (0.826 for 1 %)."""
        L = -math.log(self.visible_overshoot)
        return L / math.sqrt(math.pi**2 + L**2)

    def describe(self, radius: float, dt_control: float) -> tuple[tuple[str, str, str], ...]:
        """(criterion, value, how it is derived) of every criterion, for reports.

        ``radius``: the helix radius [m]; ``dt_control``: the control period [s].
        """
        hold = f"{dt_control * 1e3:g} ms"
        return (
            (
                "tie tolerance",
                f"delta_floor(Snap) + delta_floor(Mellinger), delta_floor = delta at w = {self.hold_floor_omega:g} rad/s",
                "the zero-order-hold floor of both controllers: at w = 0 the corrected Snap law and the Mellinger law "
                f"realize the climb exactly in continuous time, so their delta there is the error of the {hold} hold "
                "(it vanishes with the period: first order for the end hold, second for the midpoint hold; the "
                "printed law with only the sign fixed adds the error of its omitted snap feedforward); each delta "
                "is its law's error moved by at most its hold error, so a difference below the sum of the two floors "
                "says how the hold was implemented, not which law tracks better",
            ),
            (
                "one side breaks",
                "a win for the side that flies",
                "a run that breaks where the other flies tracks worse (delta of a broken run is not compared); "
                "speeds where both broke decide nothing",
            ),
            (
                "minimum decided speeds",
                f"{self.min_speeds}",
                f"fewer decided speeds (wins of either side) leave the comparison inconclusive; one side winning "
                f"all of n speeds by chance has probability 2^-n, below 5 % from n = {self.min_speeds}",
            ),
            (
                "better",
                f"wins at >= {100 * self.win_fraction:.0f} % of the decided speeds",
                "a blanket claim ('lower tracking error') with at most one exception in ten",
            ),
            (
                "greatly improves, practically required",
                f"better (as above), median delta ratio real/complex >= {self.great_ratio:g} where both fly "
                f"(w > 0), and the real set unusable (broken or delta > {self.unusable_fraction * radius:g} m) at "
                f">= {100 * self.required_fraction:.0f} % of the speeds w > 0",
                f"greatly: an order of magnitude; unusable: {100 * self.unusable_fraction:.0f} % of the "
                f"{radius:g} m radius is no longer tracking",
            ),
            (
                "not affected",
                f"delta within a factor {self.same_factor:g} (or a tie) at every speed both fly (w > 0, at least "
                f"{self.min_speeds} of them) and breaking points within {self.same_breaking_steps} step of the sweep",
                "the paper: 'did not have any impact'",
            ),
            (
                "realized versus requested poles",
                "a comparison tests complex poles only if the complex configuration realizes a complex pole in "
                "the loop that differs",
                f"realized poles: the eigenvalues of the design loops with the gains applied, m values within "
                f"{self.root_safety:g} eps^(1/m) |lambda| of their mean (eps = {EPS:.2g}) counted as one m-fold root "
                f"(an m-fold root computed in double precision spreads by about 2 eps^(1/m) |lambda|)",
            ),
            (
                "matched bandwidth",
                "complex pairs refuted as required when, under one of the matchings (same natural frequency, "
                "settling time or slowest eigenvalue), no complex pair breaks later than its critically damped "
                f"partner; breaking points within {self.matched_tolerance:g} rad/s, or both at or above the "
                "sweep's feasibility limit, are equal",
                "the paper's own explanation (complex poles make the mean attitude converge faster) predicts "
                "complex pairs beat real pairs of the same bandwidth; the comparison is flown with the run (a small "
                "set, a fraction of its cost) rather than read from reports/poles, so the report depends on its "
                "inputs only (same inputs, same bytes) and uses the run's own vehicle and plant",
            ),
            (
                "negligible oscillation",
                f"delta < {self.negligible_fraction * radius:g} m ({100 * self.negligible_fraction:g} % of the "
                f"radius) at w = {self.figure_omega:g} rad/s",
                f"the paper's Figs. 3d/2d (w = {self.figure_omega:g}): the whole tracking error bounds the oscillation",
            ),
            (
                "can oscillate",
                f"smallest realized damping ratio <= {self.oscillatory_damping:.3f}",
                f"step overshoot exp(-pi zeta / sqrt(1 - zeta^2)) >= {100 * self.visible_overshoot:g} %; a "
                "configuration above it (or with real poles only) does not test the claim",
            ),
        )


# ----------------------------------------------------------------------------- readings
@dataclass(frozen=True)
class Reading:
    """One reading of the paper: a Snap law and a Mellinger gain convention.

    Attributes
    ----------
    snap_law : SnapLaw
    convention : GainConvention
    """

    snap_law: SnapLaw
    convention: GainConvention

    @property
    def label(self) -> str:
        """E.g. ``corrected Snap, plant gains``."""
        return f"{self.snap_law.label} Snap, {self.convention.value} gains"

    def to_dict(self) -> dict:
        return {"snap_law": self.snap_law.label, "gain_convention": self.convention.value}


def _is_table_snap(spec: SnapSpec) -> bool:
    return spec.position_poles == PAPER_POLES.snap_position and spec.yaw_poles == PAPER_POLES.snap_yaw


def readings(run: PaperRun) -> tuple[Reading, ...]:
    """The readings the run can check: each Snap law flown with the table poles (except the law
    exactly as printed, see the module docstring) x each Mellinger gain convention flown.

    Parameters
    ----------
    run : PaperRun
        The paper reproduction (:func:`~flatctl.studies.paper.run_paper`); only its
        configurations are read.

    Returns
    -------
    tuple of Reading
        Laws ordered with snap feedforward first and end hold before midpoint hold; for each
        law, the gain conventions in the order of
        :class:`~flatctl.controllers.gains.GainConvention`.  Empty if the run flew no Snap law
        with the table poles or no Mellinger configuration.
    """
    laws: list[SnapLaw] = []
    for c in run.configurations:
        s = c.spec
        if isinstance(s, SnapSpec) and _is_table_snap(s) and not s.law.jerk_sign_as_printed and s.law not in laws:
            laws.append(s.law)
    laws.sort(key=lambda law: (not law.snap_feedforward, law.midpoint_hold))
    convs = sorted({c.spec.convention for c in run.configurations if isinstance(c.spec, MellingerSpec)},
                   key=lambda g: list(GainConvention).index(g))  # fmt: skip
    return tuple(Reading(law, conv) for law in laws for conv in convs)


def _find(run: PaperRun, spec) -> PaperConfiguration | None:
    return next((c for c in run.configurations if c.spec == spec), None)


def _snap(run: PaperRun, reading: Reading, complex_poles: bool = False) -> PaperConfiguration | None:
    for c in run.configurations:
        s = c.spec
        if isinstance(s, SnapSpec) and s.law == reading.snap_law:
            if (not complex_poles and _is_table_snap(s)) or (complex_poles and c.attitude_poles == "complex"):
                return c
    return None


def _mellinger(run: PaperRun, conv: GainConvention, attitude: str, position: str = "real"):
    P = PAPER_POLES
    att = P.mellinger_attitude_real if attitude == "real" else P.mellinger_attitude_complex
    pos = P.mellinger_position if position == "real" else MELLINGER_COMPLEX_POSITION
    return _find(run, MellingerSpec(att, pos, conv))


def _snap_printed(run: PaperRun) -> PaperConfiguration | None:
    return next((c for c in run.configurations if isinstance(c.spec, SnapSpec) and c.spec.law == SnapLaw.PAPER), None)


# ----------------------------------------------------------------------------- evidence
class Outcome(Enum):
    """One helix speed of a :class:`SpeedComparison`."""

    A = "a"
    B = "b"
    TIE = "tie"
    BOTH_BROKE = "both broke"


@dataclass(frozen=True)
class SpeedComparison:
    """Configuration ``a`` against ``b``, speed by speed (the rules of :class:`Criteria`).

    Attributes
    ----------
    a, b : str
        Configuration keys.
    omegas : tuple of float
        Helix speeds [rad/s].
    outcomes : tuple of Outcome
        Per speed: ``a`` better (lower delta beyond the tie tolerance, or ``b`` broke where
        ``a`` flies), ``b`` better, a tie, or both broke.
    delta_a, delta_b : tuple of float
        delta per speed [m] (NaN where the run broke).
    floor_a, floor_b : float
        Hold floors [m] (delta at :attr:`Criteria.hold_floor_omega`; NaN if not flown or broke).
    tie_tolerance : float
        [m] (:meth:`Criteria.tie_tolerance`; NaN: no ties).
    breaking_a, breaking_b : float
        Breaking points [rad/s] (inf: none in the sweep).
    """

    a: str
    b: str
    omegas: tuple[float, ...]
    outcomes: tuple[Outcome, ...]
    delta_a: tuple[float, ...]
    delta_b: tuple[float, ...]
    floor_a: float
    floor_b: float
    tie_tolerance: float
    breaking_a: float
    breaking_b: float

    def at(self, outcome: Outcome) -> tuple[float, ...]:
        """The speeds [rad/s] with this outcome."""
        return tuple(w for w, o in zip(self.omegas, self.outcomes, strict=True) if o is outcome)

    @property
    def wins_a(self) -> int:
        return len(self.at(Outcome.A))

    @property
    def wins_b(self) -> int:
        return len(self.at(Outcome.B))

    @property
    def decided(self) -> int:
        """Speeds one side won."""
        return self.wins_a + self.wins_b

    def a_better(self, criteria: Criteria) -> Verdict:
        """Is ``a`` better: reproduced (wins >= win_fraction of >= min_speeds decided speeds),
        refuted, or inconclusive (too few decided speeds)."""
        if self.decided < criteria.min_speeds:
            return Verdict.INCONCLUSIVE
        return Verdict.REPRODUCED if self.wins_a >= criteria.win_fraction * self.decided else Verdict.REFUTED

    def to_dict(self) -> dict:
        return {
            "a": self.a,
            "b": self.b,
            "a_better_at_rad_s": list(self.at(Outcome.A)),
            "b_better_at_rad_s": list(self.at(Outcome.B)),
            "ties_at_rad_s": list(self.at(Outcome.TIE)),
            "both_broke_at_rad_s": list(self.at(Outcome.BOTH_BROKE)),
            "hold_floor_a_m": json_number(self.floor_a),
            "hold_floor_b_m": json_number(self.floor_b),
            "tie_tolerance_m": json_number(self.tie_tolerance),
            "breaking_point_a_rad_s": _bp(self.breaking_a),
            "breaking_point_b_rad_s": _bp(self.breaking_b),
        }


def _bp(x: float) -> float | None:
    """A breaking point for JSON: None when no run broke (as ``results.json`` has it everywhere) or none was flown."""
    return float(x) if math.isfinite(x) else None


def _floor(sw: SweepResult, criteria: Criteria) -> float:
    k = sw.index(criteria.hold_floor_omega)
    if abs(float(sw.omegas[k]) - criteria.hold_floor_omega) > 1e-9 or not sw.ok[k]:
        return math.nan
    return float(sw.delta[k])


def compare_speeds(run: PaperRun, a: str, b: str, criteria: Criteria = Criteria()) -> SpeedComparison:
    """Configuration ``a`` against ``b`` over the sweep (keys of ``run.bounded``).

    At each helix speed: both broke, the one that flies wins when the other broke, a tie when
    the deltas differ by at most :meth:`Criteria.tie_tolerance` of the two hold floors, else the
    lower delta wins.

    Parameters
    ----------
    run : PaperRun
        The paper reproduction; its rotor-bounded sweeps are compared.
    a, b : str
        Configuration keys (of ``run.bounded``), flown over the same speeds.
    criteria : Criteria, optional
        Thresholds (the hold-floor speed and so the tie tolerance).

    Returns
    -------
    SpeedComparison
        The per-speed outcomes, deltas [m], hold floors [m], tie tolerance [m] and breaking
        points [rad/s] of both.
    """
    sa, sb = run.bounded[a], run.bounded[b]
    fa, fb = _floor(sa, criteria), _floor(sb, criteria)
    tol = criteria.tie_tolerance(fa, fb)
    out = []
    for i in range(len(sa.omegas)):
        oka, okb = bool(sa.ok[i]), bool(sb.ok[i])
        if not (oka or okb):
            out.append(Outcome.BOTH_BROKE)
        elif oka != okb:
            out.append(Outcome.A if oka else Outcome.B)
        elif abs(float(sa.delta[i]) - float(sb.delta[i])) <= tol:  # False when tol is NaN
            out.append(Outcome.TIE)
        else:
            out.append(Outcome.A if sa.delta[i] < sb.delta[i] else Outcome.B)
    return SpeedComparison(
        a,
        b,
        tuple(float(w) for w in sa.omegas),
        tuple(out),
        tuple(float(d) if ok else math.nan for d, ok in zip(sa.delta, sa.ok, strict=True)),
        tuple(float(d) if ok else math.nan for d, ok in zip(sb.delta, sb.ok, strict=True)),
        fa,
        fb,
        tol,
        sa.breaking_point.omega_star,
        sb.breaking_point.omega_star,
    )


def _designs_dict(designs: Sequence[LoopDesign]) -> list[dict]:
    """The realized poles of design loops, raw (as computed) [1/s]."""
    return [{"loop": d.loop, "realized": [[z.real, z.imag] for z in d.realized]} for d in designs]


def _realizes_complex(designs: Sequence[LoopDesign], criteria: Criteria) -> bool:
    return any(not g.is_real for d in designs for g in group_roots(d.realized, criteria.root_safety))


def _min_damping(designs: Sequence[LoopDesign], criteria: Criteria) -> float:
    return min(g.damping_ratio for d in designs for g in group_roots(d.realized, criteria.root_safety))


@dataclass(frozen=True)
class PoleTypeEvidence:
    """Claim 0: |cumulative average| of the two responses of Fig. pole_types at ``times`` [s].

    Attributes
    ----------
    times : tuple of float
        Comparison times [s] (:attr:`Criteria.pole_type_times`).
    real_average, complex_average : tuple of float
        |(1/t) int_0^t x dt| of the unit initial-condition response x [-] with the real and the
        complex Mellinger attitude poles (:func:`pole_type_responses`), at each time.
    """

    times: tuple[float, ...]
    real_average: tuple[float, ...]
    complex_average: tuple[float, ...]

    def to_dict(self) -> dict:
        return {"times_s": list(self.times), "real_abs_average": list(self.real_average),
                "complex_abs_average": list(self.complex_average)}  # fmt: skip


@dataclass(frozen=True)
class MatchedTally:
    """One matching rule of the matched-bandwidth comparison: who breaks later, how often.

    Attributes
    ----------
    matching : Matching
        How each real partner pair is matched to its complex pair.
    complex_later : int
        Comparisons where the complex pair breaks later.
    real_later : int
        Comparisons where the real partner breaks later.
    same : int
        Comparisons with breaking points equal within :attr:`Criteria.matched_tolerance`
        [rad/s] (or both at or above the feasibility limit).
    n : int
        Comparisons under this matching.
    """

    matching: Matching
    complex_later: int
    real_later: int
    same: int
    n: int

    def to_dict(self) -> dict:
        return {"matching": self.matching.value, "complex_later": self.complex_later,
                "real_later": self.real_later, "same": self.same, "n": self.n}  # fmt: skip


@dataclass(frozen=True)
class MatchedBandwidth:
    """The matched-bandwidth comparison of the run (``run.matched``), tallied.

    Attributes
    ----------
    tallies : tuple of MatchedTally
    natural_frequencies, damping_ratios : tuple of float
        Of the complex pairs [rad/s], [-].
    feasibility_limit : float
        Breaking points at or above it count as equal [rad/s].
    """

    tallies: tuple[MatchedTally, ...]
    natural_frequencies: tuple[float, ...]
    damping_ratios: tuple[float, ...]
    feasibility_limit: float

    @property
    def refutes(self) -> bool:
        """Under some matching, no complex pair breaks later than its real partner."""
        return any(t.n > 0 and t.complex_later == 0 for t in self.tallies)

    @property
    def supports(self) -> bool:
        """Under every matching, complex pairs break later more often than their partners."""
        return bool(self.tallies) and all(t.complex_later > t.real_later for t in self.tallies)

    def to_dict(self) -> dict:
        return {
            "controller": "Mellinger, position poles -5, -5, plant gains",
            "complex_natural_frequencies_rad_s": list(self.natural_frequencies),
            "complex_damping_ratios": list(self.damping_ratios),
            "feasibility_limit_rad_s": _bp(self.feasibility_limit),
            "tallies": [t.to_dict() for t in self.tallies],
        }


def matched_bandwidth(run: PaperRun, criteria: Criteria = Criteria()) -> MatchedBandwidth | None:
    """Tally ``run.matched`` (None when the run flew no matched pairs).

    Parameters
    ----------
    run : PaperRun
        The paper reproduction; its ``matched`` hypothesis run is tallied.
    criteria : Criteria, optional
        :attr:`Criteria.matched_tolerance`: breaking points this close count as the same.

    Returns
    -------
    MatchedBandwidth or None
        One :class:`MatchedTally` per matching rule with comparisons, the complex pairs'
        natural frequencies [rad/s] and damping ratios [-], and the sweep's feasibility limit
        [rad/s]; None when ``run.matched`` is None or empty.
    """
    h = run.matched
    if h is None or not h.outcomes:
        return None
    e = run.experiment
    limit = e.sweep.feasibility_limit(e.params, e.config.dt_control)
    tallies = []
    for m in Matching:
        t = h.tally(m, criteria.matched_tolerance, limit)
        if t["n"]:
            tallies.append(MatchedTally(m, t["complex"], t["real"], t["same"], t["n"]))
    pairs = [o.pair for o in h.outcomes]
    return MatchedBandwidth(
        tuple(tallies),
        tuple(sorted({p.complex_wn for p in pairs})),
        tuple(sorted({p.complex_zeta for p in pairs})),
        limit,
    )


@dataclass(frozen=True)
class ComplexAttitudeEvidence:
    """Claim 2 under one gain convention.

    Attributes
    ----------
    real, complex : str
        Keys of the Mellinger configurations with the real and the complex attitude set.
    real_designs, complex_designs : tuple of LoopDesign
        Their attitude design loops (requested and realized poles).
    complex_realizes_complex : bool
        The complex set realizes a complex attitude pole.
    separation_real, separation_complex : float
        Time-scale separation of the realized design loops (slowest attitude rate / fastest
        position rate) [-].
    comparison : SpeedComparison
        Complex (a) against real (b).
    median_ratio : float
        Median delta_real / delta_complex over the speeds both fly with w > 0 [-] (NaN: none).
    real_unusable : float
        Fraction of the speeds w > 0 where the real set broke or exceeded the unusable delta [-].
    observed : bool
        The run shows the paper's observation (complex better and real practically unusable).
    matched : MatchedBandwidth or None
    """

    real: str
    complex: str
    real_designs: tuple[LoopDesign, ...]
    complex_designs: tuple[LoopDesign, ...]
    complex_realizes_complex: bool
    separation_real: float
    separation_complex: float
    comparison: SpeedComparison
    median_ratio: float
    real_unusable: float
    observed: bool
    matched: MatchedBandwidth | None

    def to_dict(self) -> dict:
        return {
            "real": self.real,
            "complex": self.complex,
            "real_attitude_designs": _designs_dict(self.real_designs),
            "complex_attitude_designs": _designs_dict(self.complex_designs),
            "complex_set_realizes_complex_poles": self.complex_realizes_complex,
            "time_scale_separation_real": self.separation_real,
            "time_scale_separation_complex": self.separation_complex,
            "comparison_complex_vs_real": self.comparison.to_dict(),
            "median_delta_ratio_real_over_complex": json_number(self.median_ratio),
            "real_unusable_fraction": self.real_unusable,
            "observed_improvement": self.observed,
            "matched_bandwidth": None if self.matched is None else self.matched.to_dict(),
        }


@dataclass(frozen=True)
class SameTest:
    """Claim 3, one half: is a loop's performance unchanged by requesting complex poles?

    Attributes
    ----------
    part : str
        Which loop (``"Snap position and yaw"``, ``"Mellinger position"``).
    real, complex : str or None
        Configuration keys (None: not flown under this reading).
    complex_designs : tuple of LoopDesign
        The complex configuration's design loops that differ (requested, realized).
    realizes_complex : bool
    shared : tuple of float
        Speeds both fly, w > 0 [rad/s].
    ratio_min, ratio_max : float
        delta_complex / delta_real over ``shared`` [-] (NaN: none).
    breaking_real, breaking_complex : float
        [rad/s].
    same : bool
        The "not affected" test of :class:`Criteria` passes.
    enough_speeds : bool
        Both fly at no fewer than :attr:`Criteria.min_speeds` speeds w > 0.
    verdict : Verdict
    """

    part: str
    real: str | None
    complex: str | None
    complex_designs: tuple[LoopDesign, ...] = ()
    realizes_complex: bool = False
    shared: tuple[float, ...] = ()
    ratio_min: float = math.nan
    ratio_max: float = math.nan
    breaking_real: float = math.nan
    breaking_complex: float = math.nan
    same: bool = False
    enough_speeds: bool = False
    verdict: Verdict = Verdict.INCONCLUSIVE

    def to_dict(self) -> dict:
        return {
            "part": self.part,
            "real": self.real,
            "complex": self.complex,
            "complex_designs": _designs_dict(self.complex_designs),
            "realizes_complex_poles": self.realizes_complex,
            "shared_speeds_rad_s": list(self.shared),
            "delta_ratio_complex_over_real": [json_number(self.ratio_min), json_number(self.ratio_max)],
            "breaking_point_real_rad_s": _bp(self.breaking_real),
            "breaking_point_complex_rad_s": _bp(self.breaking_complex),
            "same_performance": self.same,
            "enough_speeds": self.enough_speeds,
            "verdict": self.verdict.value,
        }


@dataclass(frozen=True)
class SameTestEvidence:
    """Claim 3 under one reading: its two halves.

    Attributes
    ----------
    parts : tuple of SameTest
        The real-against-complex comparison of each half of the claim.
    """

    parts: tuple[SameTest, ...]

    def to_dict(self) -> dict:
        return {"parts": [p.to_dict() for p in self.parts]}


@dataclass(frozen=True)
class OscillationRun:
    """Claim 4, one configuration with requested complex poles.

    Attributes
    ----------
    key : str
    min_damping : float
        Smallest realized damping ratio of its design loops [-].
    tests_claim : bool
        It can oscillate visibly (``min_damping <= Criteria.oscillatory_damping``).
    tracked : bool
        The run at ``Criteria.figure_omega`` ended OK.
    delta : float
        Its delta there [m] (up to the break when it broke).
    status : str
        How the run ended.
    negligible : bool
        Tracked with delta below the negligible fraction of the radius.
    """

    key: str
    min_damping: float
    tests_claim: bool
    tracked: bool
    delta: float
    status: str
    negligible: bool

    def to_dict(self) -> dict:
        return {"key": self.key, "min_realized_damping": self.min_damping, "tests_claim": self.tests_claim,
                "tracked": self.tracked, "delta_m": self.delta, "status": self.status,
                "negligible": self.negligible}  # fmt: skip


@dataclass(frozen=True)
class OscillationEvidence:
    """Claim 4 under one reading.

    Attributes
    ----------
    omega : float
        [rad/s].
    oscillatory_damping : float
        :attr:`Criteria.oscillatory_damping` [-].
    runs : tuple of OscillationRun
    """

    omega: float
    oscillatory_damping: float
    runs: tuple[OscillationRun, ...]

    @property
    def supporting_damping(self) -> float:
        """Smallest realized damping ratio among the runs that track negligibly [-] (NaN: none)."""
        z = [r.min_damping for r in self.runs if r.negligible]
        return min(z) if z else math.nan

    def to_dict(self) -> dict:
        return {
            "omega_rad_s": self.omega,
            "oscillatory_damping": self.oscillatory_damping,
            "supported_only_by_damping_at_least": json_number(self.supporting_damping),
            "runs": [r.to_dict() for r in self.runs],
        }


@dataclass(frozen=True)
class BreakCause:
    """How one configuration's breaking point came about (claim 5 and the breaking-point table).

    Attributes
    ----------
    key : str
    omega_star : float
        Breaking point [rad/s] (inf: none in the sweep).
    t_break : float
        When the run at omega* broke [s] (NaN: none).
    first_saturation : float
        First instant a rotor was on a bound in that run [s] (NaN: never).
    saturated_before_break : bool
    without_bounds_ok : bool
        The same run without rotor bounds (s_max = inf, bidirectional) ended OK.
    without_bounds_status : str
    hover : HoverLoop or None
        The configuration linearized at hover.
    """

    key: str
    omega_star: float
    t_break: float
    first_saturation: float
    saturated_before_break: bool
    without_bounds_ok: bool
    without_bounds_status: str
    hover: HoverLoop | None

    @property
    def broke(self) -> bool:
        return not math.isinf(self.omega_star)

    @property
    def caused_by_bounds(self) -> bool:
        """Broke, rotors saturated at or before the break, and no break without rotor bounds."""
        return self.broke and self.saturated_before_break and self.without_bounds_ok

    @property
    def unstable(self) -> bool:
        """Its sampled loop is linearly unstable at hover."""
        return self.hover is not None and self.hover.unstable

    @property
    def horizon_artefact(self) -> bool:
        """Broke without saturating, its loop linearly unstable: the breaking point is where the
        slow divergence reaches the error threshold within T, a finite-horizon artefact."""
        return self.broke and not self.saturated_before_break and self.unstable

    def to_dict(self) -> dict:
        return {
            "key": self.key,
            "breaking_point_rad_s": _bp(self.omega_star),
            "t_break_s": json_number(self.t_break),
            "first_saturation_s": json_number(self.first_saturation),
            "saturated_before_break": self.saturated_before_break,
            "without_rotor_bounds_ok": self.without_bounds_ok,
            "without_rotor_bounds_status": self.without_bounds_status,
            "hover_max_real_1_s": None if self.hover is None else self.hover.max_real,
            "hover_spectral_radius": None if self.hover is None else self.hover.spectral_radius,
            "linearly_unstable": self.unstable,
            "caused_by_rotor_bounds": self.caused_by_bounds,
            "finite_horizon_artefact": self.horizon_artefact,
        }


def breaking_causes(run: PaperRun) -> dict[str, BreakCause]:
    """The :class:`BreakCause` of every configuration of the run.

    Parameters
    ----------
    run : PaperRun
        The paper reproduction, flown with and without rotor bounds.

    Returns
    -------
    dict of str to BreakCause
        By configuration key: the breaking point [rad/s] and time [s] of the bounded sweep,
        the first rotor saturation of that run [s] (NaN when it did not break or no rotor
        saturated), whether a rotor was on a bound before the break, and how the same run
        fares without rotor bounds.
    """
    out = {}
    for c in run.configurations:
        sw, free = run.bounded[c.key], run.unbounded[c.key]
        bp = sw.breaking_point
        if bp.broke:
            i = sw.index(bp.omega_star)
            ts = float(sw.result.first_saturation[i])
            free_ok, free_status = bool(free.ok[i]), free.result.reason(i)
        else:
            ts, free_ok, free_status = math.nan, True, "ok"
        out[c.key] = BreakCause(c.key, bp.omega_star, bp.t_break, ts, bp.saturated_before_break, free_ok,
                                free_status, run.hover.get(c.key))  # fmt: skip
    return out


@dataclass(frozen=True)
class RotorBoundEvidence:
    """Claim 5 under one reading: the configurations of the reading.

    Attributes
    ----------
    causes : tuple of BreakCause
        What set each configuration's breaking point.
    """

    causes: tuple[BreakCause, ...]

    def to_dict(self) -> dict:
        return {"configurations": [c.to_dict() for c in self.causes]}


# ----------------------------------------------------------------------------- claims
@dataclass(frozen=True)
class ReadingVerdict:
    """A claim under one reading.

    Attributes
    ----------
    reading : Reading
    verdict : Verdict
    why : str
        The rule that decided, with the counts it used.
    evidence : object
        The typed evidence (``to_dict()`` gives the numbers for JSON).
    """

    reading: Reading
    verdict: Verdict
    why: str
    evidence: object

    def to_dict(self) -> dict:
        return {
            "reading": self.reading.to_dict(),
            "verdict": self.verdict.value,
            "why": self.why,
            "numbers": self.evidence.to_dict(),
        }


@dataclass(frozen=True)
class Claim:
    """One claim of the paper and what the run says about it under each reading.

    Attributes
    ----------
    number : int
        0 ... 5, in the order of the paper.
    claim, where : str
        The claim and the paper's sections that make it.
    criterion : str
        The test, with the thresholds of :class:`Criteria`.
    readings : tuple of ReadingVerdict
    notes : tuple of str
        Facts beside the readings (e.g. the printed Snap law's breaking point).
    """

    number: int
    claim: str
    where: str
    criterion: str
    readings: tuple[ReadingVerdict, ...]
    notes: tuple[str, ...] = field(default=())

    def verdict(self, reading: Reading) -> Verdict:
        return next(r.verdict for r in self.readings if r.reading == reading)

    def to_dict(self) -> dict:
        return {
            "number": self.number,
            "claim": self.claim,
            "where": self.where,
            "criterion": self.criterion,
            "readings": [r.to_dict() for r in self.readings],
            "notes": list(self.notes),
        }


def pole_type_responses(t_end: float = 10.0, n: int = 2001):
    """Fig. pole_types: x'' + a x' + b x = 0 from x = 1, x' = 0 with the Mellinger attitude
    pole sets of Table "Used poles", and the cumulative averages (1/t) int_0^t x dt.

    Parameters
    ----------
    t_end : float, optional
        End time [s] (default 10).
    n : int, optional
        Number of uniformly spaced times in [0, t_end] (default 2001).

    Returns
    -------
    t : ndarray, shape (n,)
        Times [s].
    responses : dict
        ``{"real": (x, avg), "complex": (x, avg)}``: the response x [-] (python-control's
        initial response) and its cumulative average avg [-] (trapezoidal rule; 1 at t = 0),
        each of shape (n,).
    """
    t = np.linspace(0.0, t_end, n)
    out = {}
    for name, poles in (
        ("real", PAPER_POLES.mellinger_attitude_real),
        ("complex", PAPER_POLES.mellinger_attitude_complex),
    ):
        a1, a0 = np.real(np.poly(poles))[1:]
        sys = control.ss([[0, 1], [-a0, -a1]], [[0], [1]], [[1, 0]], 0)
        x = np.asarray(control.initial_response(sys, t, [1.0, 0.0]).outputs, dtype=float)
        cum = np.concatenate([[0.0], np.cumsum(0.5 * (x[1:] + x[:-1]) * np.diff(t))])
        avg = np.where(t > 0, cum / np.where(t > 0, t, 1.0), 1.0)
        out[name] = (x, avg)
    return t, out


def growth_exponent(omegas: np.ndarray, delta: np.ndarray, ok: np.ndarray) -> float:
    """Least-squares slope k of log delta = c + k log w over the OK runs with w > 0 below the break.

    Parameters
    ----------
    omegas : ndarray, shape (W,)
        Helix speeds [rad/s], increasing.
    delta : ndarray, shape (W,)
        Tracking error delta at each speed [m].
    ok : ndarray of bool, shape (W,)
        The run at that speed did not break; only speeds before the first break are used.

    Returns
    -------
    float
        The exponent k of delta ~ w^k [-]; NaN with fewer than three usable speeds (w > 0,
        delta > 0).
    """
    om = np.asarray(omegas)
    broken = np.flatnonzero(~ok)
    end = broken[0] if broken.size else len(om)
    sel = np.arange(end)
    sel = sel[(om[sel] > 0) & (delta[sel] > 0)]
    if sel.size < 3:
        return float("nan")
    k, _ = np.polyfit(np.log(om[sel]), np.log(delta[sel]), 1)
    return float(k)


def _claim_pole_types(rs: Sequence[Reading], cr: Criteria) -> Claim:
    t, resp = pole_type_responses()
    idx = [int(np.argmin(np.abs(t - m))) for m in cr.pole_type_times]
    ev = PoleTypeEvidence(
        tuple(float(t[i]) for i in idx),
        tuple(float(abs(resp["real"][1][i])) for i in idx),
        tuple(float(abs(resp["complex"][1][i])) for i in idx),
    )
    faster = all(c < r for c, r in zip(ev.complex_average, ev.real_average, strict=True))
    verdict = Verdict.REPRODUCED if faster else Verdict.REFUTED
    why = (
        f"the complex average is {'smaller' if faster else 'not smaller'} at every time compared; "
        "the same under every reading (the pole sets themselves, x'' + a x' + b x = 0)"
    )
    return Claim(
        0,
        "The cumulative average of a response with complex poles converges significantly faster than "
        "with real poles (Fig. pole_types).",
        "Theoretical Comparison",
        f"|cumulative average| of the complex response smaller than the real one at t = "
        f"{', '.join(f'{x:g}' for x in cr.pole_type_times)} s (poles {pole_label(PAPER_POLES.mellinger_attitude_real)} "
        f"versus {pole_label(PAPER_POLES.mellinger_attitude_complex)} from x(0) = 1).",
        tuple(ReadingVerdict(r, verdict, why, ev) for r in rs),
    )


def _claim_snap_beats_mellinger(run: PaperRun, rs: Sequence[Reading], cr: Criteria) -> Claim:
    out = []
    for r in rs:
        snap, mel = _snap(run, r), _mellinger(run, r.convention, "complex")
        cmp = compare_speeds(run, snap.key, mel.key, cr)
        v = cmp.a_better(cr)
        if v is Verdict.INCONCLUSIVE:
            why = f"decided at {cmp.decided} speeds, fewer than {cr.min_speeds}"
        else:
            why = (
                f"Snap better at {cmp.wins_a} of {cmp.decided} decided speeds "
                f"({'>=' if v is Verdict.REPRODUCED else '<'} {100 * cr.win_fraction:.0f} %)"
            )
        out.append(ReadingVerdict(r, v, why, cmp))
    notes = []
    printed = _snap_printed(run)
    if printed is not None:
        bp = run.bounded[printed.key].breaking_point
        notes.append(
            "The Snap law exactly as printed (not a reading) "
            + (f"breaks at w = {bp.omega_star:g} rad/s." if bp.broke else "does not break in the sweep.")
        )
    return Claim(
        1,
        "The Snap controller has a lower tracking error than the Mellinger controller (complex poles).",
        "Contributions; Conclusion",
        f"Snap better at >= {100 * cr.win_fraction:.0f} % of at least {cr.min_speeds} decided speeds; at each "
        "speed the lower delta wins unless the difference is within the tie tolerance (the two hold floors "
        "added); a run that breaks where the other flies loses; speeds where both broke decide nothing.",
        tuple(out),
        tuple(notes),
    )


def _claim_complex_needed(run: PaperRun, rs: Sequence[Reading], cr: Criteria) -> Claim:
    params = run.experiment.params
    radius = run.experiment.sweep.radius
    matched = matched_bandwidth(run, cr)
    by_conv: dict[GainConvention, tuple[Verdict, str, ComplexAttitudeEvidence]] = {}
    for conv in dict.fromkeys(r.convention for r in rs):
        real, cplx = _mellinger(run, conv, "real"), _mellinger(run, conv, "complex")
        rd, cd = real.spec.gains(params).designs[1:], cplx.spec.gains(params).designs[1:]
        cmp = compare_speeds(run, cplx.key, real.key, cr)
        sr, sc = run.bounded[real.key], run.bounded[cplx.key]
        pos = sr.omegas > 0
        both = sr.ok & sc.ok & pos
        ratio = float(np.median(sr.delta[both] / sc.delta[both])) if both.any() else math.nan
        unusable = float(np.mean((~sr.ok | (sr.delta > cr.unusable_fraction * radius))[pos])) if pos.any() else 0.0
        great = math.isnan(ratio) or ratio >= cr.great_ratio  # NaN: the real set never flies where complex does
        observed = cmp.a_better(cr) is Verdict.REPRODUCED and unusable >= cr.required_fraction and great
        realizes = _realizes_complex(cd, cr)
        ev = ComplexAttitudeEvidence(
            real.key, cplx.key, tuple(rd), tuple(cd), realizes, time_scales(real.spec, params).separation,
            time_scales(cplx.spec, params).separation, cmp, ratio, unusable, observed, matched,
        )  # fmt: skip
        if observed and realizes and matched is not None and matched.supports:
            v, why = (
                Verdict.REPRODUCED,
                (
                    "the complex set realizes complex poles and improves the controller, and at matched bandwidth "
                    "complex pairs break later than their real partners under every matching"
                ),
            )
        elif matched is not None and matched.refutes:
            if not realizes:
                here = (
                    f"this run {'shows' if observed else 'does not show'} the improvement, from a 'complex' set "
                    "that realizes only real poles (a fast inner loop against a slow one)"
                )
            elif observed:
                here = "this run shows the improvement with realized complex poles: bandwidth, by the matched pairs"
            else:
                here = "this run does not show the improvement either, with realized complex poles"
            v, why = (
                Verdict.REFUTED,
                (
                    f"at matched bandwidth no complex pair breaks later than its real partner under "
                    f"{', '.join(t.matching.value for t in matched.tallies if t.complex_later == 0)}; {here}"
                ),
            )
        elif realizes and not observed and cmp.decided >= cr.min_speeds:
            v, why = Verdict.REFUTED, "the complex set realizes complex poles and does not improve the controller"
        else:
            v, why = (
                Verdict.INCONCLUSIVE,
                (
                    "the 'complex' set realizes only real poles and no matched-bandwidth comparison decides"
                    if not realizes
                    else f"decided at {cmp.decided} speeds, fewer than {cr.min_speeds}, and no matched-bandwidth "
                    "comparison decides"
                ),
            )
        by_conv[conv] = (v, why, ev)
    return Claim(
        2,
        "Complex attitude poles greatly improve the Mellinger controller, to the point where they are "
        "practically required.",
        "Contributions; Discussion",
        "Reproduced only if the complex set realizes complex attitude poles, is better (as in claim 1) by a median "
        f"delta ratio >= {cr.great_ratio:g} with the real set unusable at >= {100 * cr.required_fraction:.0f} % of "
        "the speeds w > 0, and complex pairs beat "
        "critically damped pairs of the same bandwidth; refuted when at matched bandwidth (flown with this run; "
        "the full study is reports/poles, `flatctl poles report`) no complex pair breaks later than its partner "
        "under some matching, or when realized complex poles do not improve the controller.",
        tuple(ReadingVerdict(r, *by_conv[r.convention]) for r in rs),
    )


def _same_test(run: PaperRun, part: str, real: PaperConfiguration | None, cplx: PaperConfiguration | None,
               loops: slice, cr: Criteria) -> SameTest:  # fmt: skip
    if real is None or cplx is None:
        return SameTest(part, None if real is None else real.key, None if cplx is None else cplx.key)
    designs = tuple(cplx.spec.gains(run.experiment.params).designs[loops])
    realizes = _realizes_complex(designs, cr)
    a, b = run.bounded[real.key], run.bounded[cplx.key]
    cmp = compare_speeds(run, cplx.key, real.key, cr)
    both = a.ok & b.ok & (a.omegas > 0)
    ratio = b.delta[both] / a.delta[both]
    close = (ratio >= 1 / cr.same_factor) & (ratio <= cr.same_factor)
    tie = np.abs(b.delta[both] - a.delta[both]) <= cmp.tie_tolerance
    bp_a, bp_b = a.breaking_point.omega_star, b.breaking_point.omega_star
    steps = np.diff(np.asarray(a.omegas, dtype=float))
    step = float(np.max(steps)) if steps.size else 0.0
    same_bp = bp_a == bp_b or abs(bp_a - bp_b) <= cr.same_breaking_steps * step + 1e-9
    n = int(both.sum())
    same = bool(n >= cr.min_speeds and np.all(close | tie) and same_bp)
    if not realizes or n < cr.min_speeds:
        verdict = Verdict.INCONCLUSIVE
    else:
        verdict = Verdict.REPRODUCED if same else Verdict.REFUTED
    return SameTest(
        part, real.key, cplx.key, designs, realizes, tuple(float(w) for w in a.omegas[both]),
        float(ratio.min()) if n else math.nan, float(ratio.max()) if n else math.nan, bp_a, bp_b, same,
        n >= cr.min_speeds, verdict,
    )  # fmt: skip


def _same_why(t: SameTest, cr: Criteria) -> str:
    if t.complex is None or t.real is None:
        return f"{t.part}: not flown under this reading"
    if not t.realizes_complex:
        return f"{t.part}: the 'complex' set realizes only real poles (does not test complex poles)"
    if len(t.shared) < cr.min_speeds:
        return f"{t.part}: both fly at {len(t.shared)} speeds w > 0, fewer than {cr.min_speeds}"
    return f"{t.part}: {'same' if t.same else 'not the same'} performance"


def _claim_snap_indifferent(run: PaperRun, rs: Sequence[Reading], cr: Criteria) -> Claim:
    out = []
    for r in rs:
        snap = _same_test(run, "Snap position and yaw", _snap(run, r), _snap(run, r, complex_poles=True),
                          slice(0, 2), cr)  # fmt: skip
        mel = _same_test(run, "Mellinger position", _mellinger(run, r.convention, "complex"),
                         _mellinger(run, r.convention, "complex", "complex"), slice(0, 1), cr)  # fmt: skip
        v = _all_of([snap.verdict, mel.verdict])
        out.append(
            ReadingVerdict(r, v, "; ".join(_same_why(t, cr) for t in (snap, mel)), SameTestEvidence((snap, mel)))
        )
    return Claim(
        3,
        "Complex poles do not affect the Snap controller (nor the Mellinger position controller).",
        "Contributions; Discussion",
        f"Each half (Snap: poles {pole_label(PAPER_POLES.snap_position)} / {pole_label(PAPER_POLES.snap_yaw)} against "
        f"{pole_label(SNAP_COMPLEX_POSITION)} / {pole_label(SNAP_COMPLEX_YAW)}; Mellinger position: "
        f"{pole_label(PAPER_POLES.mellinger_position)} against {pole_label(MELLINGER_COMPLEX_POSITION)}, "
        f"complex attitude poles) is not affected: delta within a factor {cr.same_factor:g} (or a tie) at every "
        f"speed both fly with w > 0, at least {cr.min_speeds} of them, and breaking points within "
        f"{cr.same_breaking_steps} step; a half tests complex poles only if its complex set realizes one.  "
        "The claim is reproduced when both halves are, refuted when a half that tests complex poles is affected.",
        tuple(out),
    )


def _claim_no_oscillation(run: PaperRun, rs: Sequence[Reading], cr: Criteria) -> Claim:
    params = run.experiment.params
    radius = run.experiment.sweep.radius
    out = []
    for r in rs:
        cfgs = [_snap(run, r, complex_poles=True)] + [
            _mellinger(run, r.convention, "complex"),
            _mellinger(run, r.convention, "complex", "complex"),
        ]
        runs = []
        for c in (c for c in cfgs if c is not None):
            sw = run.bounded[c.key]
            i = sw.index(cr.figure_omega)
            zeta = _min_damping(c.spec.gains(params).designs, cr)
            tracked = bool(sw.ok[i])
            delta = float(sw.delta[i])
            runs.append(
                OscillationRun(
                    c.key,
                    zeta,
                    zeta <= cr.oscillatory_damping,
                    tracked,
                    delta,
                    sw.result.reason(i),
                    tracked and delta < cr.negligible_fraction * radius,
                )  # fmt: skip
            )
        om = np.asarray(run.experiment.omegas, dtype=float)
        ev = OscillationEvidence(
            float(om[np.argmin(np.abs(om - cr.figure_omega))]), cr.oscillatory_damping, tuple(runs)
        )
        testing = [x for x in runs if x.tests_claim]
        sup = ev.supporting_damping
        if math.isnan(sup):
            only = ""
        elif sup >= 1.0:
            only = "; supported only by configurations that realize real poles only"
        else:
            only = f"; supported only by configurations whose realized damping ratio is >= {sup:.3g}"
        if not testing:
            v, why = (
                Verdict.INCONCLUSIVE,
                (
                    f"no configuration of this reading realizes a damping ratio <= {cr.oscillatory_damping:.3f} "
                    f"(none can oscillate visibly){only}"
                ),
            )
        elif all(x.negligible for x in testing):
            v, why = (
                Verdict.REPRODUCED,
                (
                    f"{len(testing)} configurations that can oscillate (damping ratio down to "
                    f"{min(x.min_damping for x in testing):.3g}) track negligibly{only}"
                ),
            )
        else:
            bad = [x for x in testing if not x.negligible]
            v, why = (
                Verdict.REFUTED,
                (
                    f"{', '.join(x.key for x in bad)} (realized damping ratio "
                    f"{', '.join(f'{x.min_damping:.3g}' for x in bad)}) "
                    + ("broke" if not any(x.tracked for x in bad) else "do not track negligibly")
                    + f" at w = {ev.omega:g}{only}"
                ),
            )
        out.append(ReadingVerdict(r, v, why, ev))
    return Claim(
        4,
        "Complex poles do not lead to non-negligible oscillations in the simulations.",
        "Contributions; Theoretical Comparison",
        f"Every configuration of the reading with requested complex poles that can oscillate visibly (smallest "
        f"realized damping ratio <= {cr.oscillatory_damping:.3f}: step overshoot >= "
        f"{100 * cr.visible_overshoot:g} %) tracks the w = {cr.figure_omega:g} rad/s helix with delta below "
        f"{100 * cr.negligible_fraction:g} % of the radius; inconclusive when no configuration can oscillate.",
        tuple(out),
    )


def _claim_rotor_bounds(run: PaperRun, rs: Sequence[Reading], cr: Criteria) -> Claim:
    causes = breaking_causes(run)
    out = []
    for r in rs:
        keys = [c.key for c in run.configurations
                if (isinstance(c.spec, SnapSpec) and c.spec.law == r.snap_law)
                or (isinstance(c.spec, MellingerSpec) and c.spec.convention is r.convention)]  # fmt: skip
        cs = tuple(causes[k] for k in keys)
        not_caused = [c for c in cs if c.broke and not c.caused_by_bounds]
        no_break = [c for c in cs if not c.broke]
        if not_caused:
            v = Verdict.REFUTED
            why = (
                f"caused by the bounds in {sum(c.caused_by_bounds for c in cs)} of {len(cs)} configurations; not: "
                + ", ".join(
                    f"{c.key} ({'no saturation before the break' if not c.saturated_before_break else 'breaks without bounds too'}"
                    + ("; linearly unstable at hover" if c.unstable else "")
                    + ")"
                    for c in not_caused
                )
            )
        elif no_break:
            v = Verdict.INCONCLUSIVE
            why = f"{', '.join(c.key for c in no_break)}: no breaking point in the sweep"
        else:
            v, why = Verdict.REPRODUCED, f"caused by the bounds in all {len(cs)} configurations"
        out.append(ReadingVerdict(r, v, why, RotorBoundEvidence(cs)))
    return Claim(
        5,
        "Every configuration has a breaking point, caused by the rotor-speed bounds (clamped rotor "
        "speeds), beyond which it loses stability.",
        "Discussion; Conclusion",
        "Every configuration of the reading (its Snap law, its Mellinger gains) breaks in the sweep, its rotors "
        "saturate at or before the break, and the same run without rotor bounds (s_max = inf, bidirectional "
        "rotors) does not break.",
        tuple(out),
    )


def check_claims(run: PaperRun, criteria: Criteria = Criteria()) -> list[Claim]:
    """Every claim, in the order of the paper, with one verdict per reading (:func:`readings`).

    Parameters
    ----------
    run : PaperRun
        The paper reproduction (:func:`~flatctl.studies.paper.run_paper`).
    criteria : Criteria, optional
        Every threshold of the verdicts (default ``Criteria()``).

    Returns
    -------
    list of Claim
        Claims 0 to 5: complex poles' cumulative average converges faster (Fig. pole_types),
        Snap tracks better than Mellinger, complex attitude poles are practically required by
        Mellinger, complex poles do not affect Snap (nor Mellinger's position loop), complex
        poles cause no non-negligible oscillation, and the rotor-speed bounds set every
        breaking point; each with one verdict per reading and its evidence.
    """
    rs = readings(run)
    return [
        _claim_pole_types(rs, criteria),
        _claim_snap_beats_mellinger(run, rs, criteria),
        _claim_complex_needed(run, rs, criteria),
        _claim_snap_indifferent(run, rs, criteria),
        _claim_no_oscillation(run, rs, criteria),
        _claim_rotor_bounds(run, rs, criteria),
    ]
