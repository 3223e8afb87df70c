"""The paper's claims, each checked against a :class:`~flatctl.studies.paper.PaperRun`.

Every verdict is computed from the data by the functions below (nothing is written by
hand): *reproduced*, *reproduced only under a stated reading*, or *not reproduced*.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import control
import numpy as np

from ..controllers.gains import PAPER_POLES, GainConvention
from .paper import PaperRun
from .sweep import NO_BREAK

__all__ = ["Claim", "REPRODUCED", "NOT_REPRODUCED", "check_claims", "pole_type_responses", "growth_exponent"]

REPRODUCED = "reproduced"
NOT_REPRODUCED = "not reproduced"


def _only_under(readings: Sequence[str]) -> str:
    return "reproduced only under " + " and ".join(readings)


@dataclass(frozen=True)
class Claim:
    """One claim of the paper and what the run says about it."""

    number: int
    claim: str
    where: str
    evidence: str
    verdict: str


def pole_type_responses(t_end: float = 10.0, n: int = 2001):
    """Fig. pole_types: x'' + a x' + b x = 0 from x = 1, x' = 0 with the Mellinger attitude
    pole sets of Table "Used poles", and the cumulative averages (1/t) int_0^t x dt.

    Returns (t, {"real": (x, avg), "complex": (x, avg)}).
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
    """Least-squares slope k of log delta = c + k log w over the OK runs with w > 0 below the break."""
    om = np.asarray(omegas)
    broken = np.flatnonzero(~ok)
    end = broken[0] if broken.size else len(om)
    sel = np.arange(end)
    sel = sel[(om[sel] > 0) & (delta[sel] > 0)]
    if sel.size < 3:
        return float("nan")
    k, _ = np.polyfit(np.log(om[sel]), np.log(delta[sel]), 1)
    return float(k)


def _fmt_bp(bp: float) -> str:
    return "none up to the largest w" if bp == NO_BREAK else f"{bp:g} rad/s"


def _claim_pole_types() -> Claim:
    t, resp = pole_type_responses()
    marks = [1.0, 2.0, 5.0]
    idx = [int(np.argmin(np.abs(t - m))) for m in marks]
    real_avg = [abs(resp["real"][1][i]) for i in idx]
    cplx_avg = [abs(resp["complex"][1][i]) for i in idx]
    faster = all(c < r for c, r in zip(cplx_avg, real_avg, strict=True))
    ev = "; ".join(
        f"|avg(t={m:g})| real {r:.3f}, complex {c:.3f}" for m, r, c in zip(marks, real_avg, cplx_avg, strict=True)
    )
    return Claim(
        0,
        "The cumulative average of a response with complex poles converges significantly faster than "
        "with real poles (Fig. pole_types).",
        "Theoretical Comparison",
        f"poles -1,-1 versus -0.5+-3j from x(0) = 1: {ev}.",
        REPRODUCED if faster else NOT_REPRODUCED,
    )


def _readings(run: PaperRun) -> list[GainConvention]:
    return sorted({c.convention for c in run.configurations if c.convention is not None}, key=lambda g: g.value)


#: Claim 1 holds for a pairing when Snap's delta is lower at this fraction of the speeds
#: both fly, and Snap does not break at a lower speed.
LOWER_FRACTION = 0.9


def _claim_snap_beats_mellinger(run: PaperRun) -> Claim:
    parts, good = [], []
    for snap_key in ("snap-corrected", "snap-corrected-midpoint"):
        if snap_key not in run.bounded:
            continue
        snap = run.bounded[snap_key]
        for conv in _readings(run):
            mel = run.bounded[f"mellinger-complex-{conv.value}"]
            both = snap.ok & mel.ok
            lower = int(np.sum(snap.delta[both] < mel.delta[both]))
            bp_s, bp_m = snap.breaking_point.omega_star, mel.breaking_point.omega_star
            not_earlier = bp_s >= bp_m  # NO_BREAK (inf) is later than any w
            holds = bool(both.any() and lower >= LOWER_FRACTION * both.sum() and not_earlier)
            reading = f"{run.config(snap_key).spec.law.label} Snap with {conv.value} Mellinger gains"
            if holds:
                good.append(reading)
            higher = snap.omegas[both][snap.delta[both] >= mel.delta[both]]
            parts.append(
                f"{reading}: Snap lower at {lower} of {int(both.sum())} speeds both fly"
                + (f" (not at w = {', '.join(f'{w:g}' for w in higher)})" if higher.size else "")
                + f", breaking points Snap {_fmt_bp(bp_s)}, Mellinger complex {_fmt_bp(bp_m)}"
            )
    printed = run.bounded["snap-paper"]
    parts.append(f"the Snap law as printed breaks at {_fmt_bp(printed.breaking_point.omega_star)}")
    total = 2 * len(_readings(run))
    verdict = REPRODUCED if len(good) == total else (_only_under(good) if good else NOT_REPRODUCED)
    return Claim(
        1,
        "The Snap controller has a lower tracking error than the Mellinger controller.",
        "Contributions; Conclusion",
        "; ".join(parts) + f". Holds: Snap lower at >= {100 * LOWER_FRACTION:.0f} % of the speeds both fly "
        "and not breaking earlier.",
        verdict,
    )


def _claim_complex_needed(run: PaperRun) -> Claim:
    parts, good = [], []
    for conv in _readings(run):
        real = run.bounded[f"mellinger-real-{conv.value}"]
        cplx = run.bounded[f"mellinger-complex-{conv.value}"]
        sel = cplx.ok & (cplx.omegas > 0)
        ratio = float(np.median(real.delta[sel] / np.maximum(cplx.delta[sel], 1e-300))) if sel.any() else float("nan")
        bp_r, bp_c = real.breaking_point.omega_star, cplx.breaking_point.omega_star
        real_unusable = float(np.mean((~real.ok | (real.delta > 0.1))[real.omegas > 0]))
        great = sel.any() and ratio >= 10 and bp_c >= bp_r
        required = real_unusable >= 0.5
        if great and required:
            good.append(f"{conv.value} gains")
        parts.append(
            f"{conv.value} gains: complex tracks {int(sel.sum())} of {int((cplx.omegas > 0).sum())} speeds w > 0, "
            f"median delta ratio real/complex {ratio:.3g} where complex tracks; breaking points real "
            f"{_fmt_bp(bp_r)}, complex {_fmt_bp(bp_c)}; real poles broken or delta > 0.1 m at "
            f"{100 * real_unusable:.0f} % of speeds w > 0"
        )
    verdict = REPRODUCED if len(good) == len(_readings(run)) else (_only_under(good) if good else NOT_REPRODUCED)
    return Claim(
        2,
        "Complex attitude poles greatly improve the Mellinger controller, to the point where they are "
        "practically required.",
        "Contributions; Discussion",
        "; ".join(parts) + ".",
        verdict,
    )


def _same_performance(a, b) -> tuple[bool, str]:
    both = a.ok & b.ok & (a.omegas > 0)
    ratio = b.delta[both] / np.maximum(a.delta[both], 1e-300)
    bp_a, bp_b = a.breaking_point.omega_star, b.breaking_point.omega_star
    same_bp = bp_a == bp_b or abs(bp_a - bp_b) <= 0.1 + 1e-9
    ok = bool(both.any() and np.all((ratio > 0.5) & (ratio < 2.0)) and same_bp)
    rng = f"{ratio.min():.3g}..{ratio.max():.3g}" if both.any() else "n/a"
    return ok, (
        f"delta ratio complex/real {rng} over {int(both.sum())} speeds; breaking points "
        f"{_fmt_bp(bp_a)} (real) and {_fmt_bp(bp_b)} (complex)"
    )


def _claim_snap_indifferent(run: PaperRun) -> Claim:
    ok_s, ev_s = _same_performance(run.bounded["snap-corrected"], run.bounded["snap-corrected-complex"])
    parts = [f"Snap (poles -10 x4/-10 x2 versus -10+-3j): {ev_s}"]
    oks = [ok_s]
    for conv in _readings(run):
        ok_m, ev_m = _same_performance(
            run.bounded[f"mellinger-complex-{conv.value}"], run.bounded[f"mellinger-complex-position-{conv.value}"]
        )
        oks.append(ok_m)
        parts.append(f"Mellinger position poles -5,-5 versus -5+-3j ({conv.value} gains): {ev_m}")
    verdict = REPRODUCED if all(oks) else (_only_under(["the Snap controller"]) if ok_s else NOT_REPRODUCED)
    return Claim(
        3,
        "Complex poles do not affect the Snap controller (nor the Mellinger position controller).",
        "Contributions; Discussion",
        "; ".join(parts) + ". 'Same' means within a factor 2 in delta at "
        "every speed both fly and breaking points within one step.",
        verdict,
    )


def _damping(z: complex) -> float:
    return 1.0 if z.imag == 0 else -z.real / abs(z)


def _claim_no_oscillation(run: PaperRun) -> Claim:
    parts, clean = [], []
    om = run.experiment.omegas
    i05 = int(np.argmin(np.abs(np.asarray(om) - 0.5)))
    for c in run.configurations:
        if c.attitude_poles != "complex":
            continue
        sw = run.bounded[c.key]
        gains = c.spec.gains(run.experiment.params)
        zeta = min(_damping(z) for d in gains.designs for z in d.realized)
        tracked = bool(sw.ok[i05])
        rel = sw.delta[i05] / 1.0  # helix radius 1 m
        negligible = tracked and rel < 0.01
        if negligible:
            clean.append(c.key)
        parts.append(
            f"{c.key}: smallest realized damping ratio {zeta:.3g}; at w = {om[i05]:g} "
            + (
                f"delta = {sw.delta[i05]:.2e} m ({100 * rel:.2g} % of the radius)"
                if tracked
                else f"the run broke ({sw.result.reason(i05)})"
            )
        )
    total = sum(1 for c in run.configurations if c.attitude_poles == "complex")
    if len(clean) == total:
        verdict = REPRODUCED
    elif clean:
        verdict = _only_under([", ".join(clean)])
    else:
        verdict = NOT_REPRODUCED
    return Claim(
        4,
        "Complex poles do not lead to non-negligible oscillations in the simulations.",
        "Contributions; Theoretical Comparison",
        "; ".join(parts) + ". Negligible: the whole tracking error, oscillation included, is below 1 % of "
        "the 1 m radius at the paper's w = 0.5 (Figs. 3d/2d).",
        verdict,
    )


def _claim_rotor_bounds(run: PaperRun) -> Claim:
    rows, caused = [], []
    for c in run.configurations:
        sw, free = run.bounded[c.key], run.unbounded[c.key]
        bp = sw.breaking_point.omega_star
        if bp == NO_BREAK:
            rows.append(f"{c.key}: no breaking point up to w = {sw.omegas.max():g}")
            continue
        i = sw.index(bp)
        t_b = sw.result.t_break[i]
        t_s = sw.result.first_saturation[i]
        sat_first = bool(np.isfinite(t_s) and t_s <= t_b)
        free_ok = bool(free.ok[i])
        if sat_first and free_ok:
            caused.append(c.key)
        rows.append(
            f"{c.key}: breaks at {bp:g} rad/s (t = {t_b:.2f} s); rotors saturated "
            + (f"first at t = {t_s:.2f} s" if np.isfinite(t_s) else "never")
            + f"; without rotor bounds the same run is {'ok' if free_ok else free.result.reason(i)}"
        )
    n = len(run.configurations)
    verdict = REPRODUCED if len(caused) == n else (_only_under([", ".join(caused)]) if caused else NOT_REPRODUCED)
    return Claim(
        5,
        "Every configuration has a breaking point, caused by the rotor-speed bounds (clamped rotor "
        "speeds), beyond which it loses stability.",
        "Discussion; Conclusion",
        "; ".join(rows) + f". Caused by the bounds: saturation before the break and no break without "
        f"bounds (s_max = inf, bidirectional): {len(caused)} of {n} configurations.",
        verdict,
    )


def check_claims(run: PaperRun) -> list[Claim]:
    """Every claim, in the order of the paper."""
    return [
        _claim_pole_types(),
        _claim_snap_beats_mellinger(run),
        _claim_complex_needed(run),
        _claim_snap_indifferent(run),
        _claim_no_oscillation(run),
        _claim_rotor_bounds(run),
    ]
