"""``python -m analysis robustness``: the paper's claims in a harsher world (reports/robustness/).

Renders :func:`flatctl.studies.robustness.run_robustness`: matched-bandwidth designs, delta and
breaking points against each effect's strength and at the realistic level, for the paper's vehicle
and the Crazyflie, the verdicts on the paper's claims and the motor-lag analysis.  Every number and
verdict comes from the study's data; the report carries no timings.
"""

from __future__ import annotations

import json
import math
from pathlib import Path

import click
import numpy as np

from analysis._report import default_out, json_number, report_options, run_command, table, write_report
from flatctl.cli.options import dask_option, make_executor
from flatctl.studies.robustness import (
    CASCADE_SEPARATION,
    CLAIM_SHARE,
    CONFIDENCE,
    CONTROLLERS,
    FIX_VARIANTS,
    LAG_VARIANTS,
    NOISE_UNIT,
    STUDY_VEHICLES,
    TRACKING_FLOOR,
    Axis,
    RobustnessResult,
    RobustnessSpec,
    clopper_pearson,
    median_ranks,
    run_robustness,
)

__all__ = ["COMMAND", "command", "render"]

COMMAND = "python -m analysis robustness"

NAMES = {
    "snap": "Snap",
    "mellinger-monic": "Mellinger (monic)",
    "mellinger-plant": "Mellinger (plant)",
    "lee": "Lee",
    "snap-aw-thrust": "Snap, anti-windup thrust",
    "snap-aw-thrust-rate": "Snap, anti-windup thrust-and-rate",
    "snap-ma-thrust": "Snap, motor-aware thrust",
    "snap-ma": "Snap, motor-aware",
    "mellinger-monic-ma": "Mellinger (monic), motor-aware",
    "mellinger-plant-ma": "Mellinger (plant), motor-aware",
    "lee-ma": "Lee, motor-aware",
}


def _m(x: float) -> str:
    if not math.isfinite(x):
        return "broken" if x > 0 else "-"
    return f"{x:.2e}"


def _w(x: float) -> str:
    return "none" if math.isinf(x) else f"{x:g}"


def _cell_text(res: RobustnessResult, v: str, axis: Axis, level: float, ctrl: str) -> str:
    if (v, axis, float(level), ctrl) not in res.cells:
        return "not flown"
    c = res.cell(v, axis, level, ctrl)
    med, p95, broken, n = c.stats(res.spec.omega_ref)
    bps = c.breaking_points
    text = _m(med) if n == 1 else f"{_m(med)} / {_m(p95)}"
    if n > 1 and broken > 0:
        text += f" ({100 * broken:.0f} % broke)"
    if c.sweep_rows == 1:
        return f"{text}; w* {_w(bps[0])}"
    lo, hi = float(np.min(bps)), float(np.max(bps))
    spread = f"{_w(lo)}-{_w(hi)}" if lo != hi else _w(lo)
    return f"{text}; w* {_w(c.breaking_median)} ({spread})"


def _range_text(res: RobustnessResult, axis: Axis, span) -> str:
    if span is None:
        return "fails even without the effect"
    levels = sorted(res.spec.levels_of(axis))
    lo, hi = span
    parts = []
    below = [x for x in levels if x < lo]
    above = [x for x in levels if x > hi]
    if lo == hi:
        parts.append(f"holds at {axis.text(lo)} only")
    else:
        parts.append(f"holds over {axis.text(lo)} .. {axis.text(hi)}")
    fails = [axis.text(below[-1])] if below else []
    fails += [axis.text(above[0])] if above else []
    if fails:
        parts.append("fails at " + " and ".join(fails))
    else:
        parts.append("over the whole range")
    return ", ".join(parts)


def _cannot_fly(res: RobustnessResult, v: str, ctrl: str) -> str:
    """'' if the design flies in the ideal plant, else why not (computed)."""
    c = res.ideal(v, ctrl)
    if c.flies:
        return ""
    why = []
    if c.spectral_radius >= 1:
        why.append(f"its sampled hover loop is unstable, |z| = {c.spectral_radius:.3g}")
    if not math.isfinite(c.ideal_delta):
        why.append(f"its ideal-plant flight at w = {res.spec.omega_ref:g} breaks")
    elif c.spectral_radius >= 1:
        why.append(f"its ideal-plant flight at w = {res.spec.omega_ref:g} has delta {_m(c.ideal_delta)} m")
    return f"{NAMES[ctrl]} cannot fly even in the ideal plant ({'; '.join(why)})"


def findings(res: RobustnessResult) -> list[str]:
    """Computed statements (the verdicts of the report)."""
    out = []
    spec = res.spec
    for v in spec.vehicles:
        for other in ("mellinger-monic", "mellinger-plant", "lee"):
            what = "paper claim 1" if other.startswith("mellinger") else "(not a paper claim)"
            bad = _cannot_fly(res, v, "snap") or _cannot_fly(res, v, other)
            if bad:
                out.append(
                    f"**{v}, Snap lower than {NAMES[other]}** {what}: **not judged** at any strength: {bad}, so a "
                    "comparison with it says nothing about the effects."
                )
                continue
            parts = []
            for axis in spec.axes():
                if axis is Axis.REALISTIC:
                    r = res.ranking(v, axis, 0.0, other)
                    parts.append(
                        f"realistic level: {'holds' if r.holds else 'fails'} (Snap lower at {r.lower} of {r.both} "
                        f"speeds; median w* Snap {_w(r.snap_breaking)}, {NAMES[other]} {_w(r.other_breaking)})"
                    )
                    continue
                span = res.holds_over(v, axis, lambda lv, a=axis, v=v, o=other: res.ranking(v, a, lv, o).holds)
                parts.append(f"{axis.value}: {_range_text(res, axis, span)}")
            out.append(f"**{v}, Snap lower than {NAMES[other]}** {what}: " + "; ".join(parts) + ".")
    for v in spec.vehicles:
        for ctrl in CONTROLLERS:
            bad = _cannot_fly(res, v, ctrl)
            if bad:
                out.append(
                    f"**{v}, {NAMES[ctrl]}: breaking point set by the rotor bounds** (paper claim 5): **not judged**: {bad}."
                )
                continue
            parts = []
            for axis in spec.axes():
                if axis is Axis.REALISTIC:
                    b = res.bounds(v, axis, 0.0, ctrl)
                    parts.append(
                        f"realistic: {'holds' if b.holds else 'fails'} ({b.caused}/{b.broke} breaks of {b.seeds} seeds)"
                    )
                    continue
                span = res.holds_over(v, axis, lambda lv, a=axis, v=v, c=ctrl: res.bounds(v, a, lv, c).holds)
                counts = ", ".join(
                    f"{axis.text(lv)} {b.caused}/{b.broke}/{b.seeds}"
                    for lv in sorted(spec.levels_of(axis))
                    for b in (res.bounds(v, axis, lv, ctrl),)
                )
                parts.append(f"{axis.value}: {_range_text(res, axis, span)} (caused/broke/seeds: {counts})")
            out.append(
                f"**{v}, {NAMES[ctrl]}: breaking point set by the rotor bounds** (paper claim 5): "
                + "; ".join(parts)
                + "."
            )
    return out


def _lag_findings(res: RobustnessResult) -> list[str]:
    spec = res.spec
    out = []
    ref = spec.omega_ref
    for v in spec.vehicles:
        lags = sorted(spec.levels_of(Axis.MOTOR_LAG))
        snap = {t: res.cell(v, Axis.MOTOR_LAG, t, "snap") for t in lags}
        first_break = next(
            (t for t in lags if math.isfinite(snap[t].breaking_median) and snap[t].breaking_median <= ref), None
        )
        base = snap[0.0].stats(ref)[0]
        worst_ok = [t for t in lags if math.isfinite(snap[t].stats(ref)[0])]
        if worst_ok:
            t = worst_ok[-1]
            out.append(
                f"**{v}:** Snap's delta at w = {ref:g} grows from {_m(base)} m without lag to {_m(snap[t].stats(ref)[0])} m "
                f"at tau_m = {t * 1e3:g} ms (x{snap[t].stats(ref)[0] / base:.3g})"
                + (
                    f"; from tau_m = {first_break * 1e3:g} ms the flight at w = {ref:g} breaks"
                    if first_break is not None
                    else ""
                )
                + "."
            )
        for m in (x for x in res.lag_mismatch if x.vehicle == v):
            out.append(
                f"{v}, tau_m = {m.tau_m * 1e3:g} ms: the thrust the Snap memory assumes is off the delivered thrust by "
                f"{100 * m.thrust_rms:.3g} % of m g RMS (max {100 * m.thrust_max:.3g} %), its change over a period by "
                f"{100 * m.thrust_rate_rms:.3g} % RMS; the delivered torque is off the commanded by {100 * m.torque_rms:.3g} % RMS"
                + (" (the flight broke: the figures include the loss of control)" if m.broke else "")
                + "."
            )
        plain_break = [t for t in lags[1:] if snap[t].breaking_median < snap[0.0].breaking_median]
        thrust_fix = {t: res.cell(v, Axis.MOTOR_LAG, t, "snap-ma-thrust") for t in lags[1:]}
        full_fix = {t: res.cell(v, Axis.MOTOR_LAG, t, "snap-ma") for t in lags[1:]}
        gains = [snap[t].stats(ref)[0] / thrust_fix[t].stats(ref)[0] for t in lags[1:]
                 if math.isfinite(snap[t].stats(ref)[0]) and math.isfinite(thrust_fix[t].stats(ref)[0])]  # fmt: skip
        thrust_keeps = [t for t in plain_break if thrust_fix[t].breaking_median >= snap[0.0].breaking_median]
        full_keeps = [t for t in plain_break if full_fix[t].breaking_median >= snap[0.0].breaking_median]
        if gains or plain_break:
            out.append(
                f"**{v}, what the data say:** where plain Snap still flies, the memory fix alone (motor-aware thrust: "
                f"the delivered thrust equals the memory's) lowers delta at w = {ref:g} by x{min(gains):.3g} .. x{max(gains):.3g}"
                if gains
                else f"**{v}, what the data say:**"
            )
            out[-1] += (
                f"; plain Snap's breaking point drops at tau_m = {', '.join(f'{t * 1e3:g}' for t in plain_break)} ms, "
                f"where the memory fix alone restores it at {len(thrust_keeps)} and inverting the torque lag too "
                f"(motor-aware) at {len(full_keeps)} of {len(plain_break)} lags: "
                + (
                    "the loss of stability comes from the torque lag (the attitude loop), the loss of precision "
                    "before it from the thrust memory."
                    if len(full_keeps) > len(thrust_keeps)
                    else "the thrust memory explains the loss of stability."
                )
                if plain_break
                else "; plain Snap's breaking point does not drop within the lags flown."
            )
        for key in LAG_VARIANTS:
            if not key.startswith("snap"):
                continue
            better, recovered = 0, 0
            for t in lags[1:]:
                a, b = snap[t], res.cell(v, Axis.MOTOR_LAG, t, key)
                da, db = a.stats(ref)[0], b.stats(ref)[0]
                better += db < da
                recovered += b.breaking_median >= snap[0.0].breaking_median
            free = snap[0.0].breaking_median
            free_text = "no break within the sweep" if math.isinf(free) else f"{free:g} rad/s"
            per = ", ".join(
                f"{t * 1e3:g} ms: {_m(res.cell(v, Axis.MOTOR_LAG, t, key).stats(ref)[0])} / "
                f"{_w(res.cell(v, Axis.MOTOR_LAG, t, key).breaking_median)}"
                for t in lags[1:]
            )
            out.append(
                f"{v}, {NAMES[key]}: delta at w = {ref:g} below plain Snap's at {better} of {len(lags) - 1} lags; "
                f"breaking point back at the lag-free one ({free_text}) at {recovered} of {len(lags) - 1} lags "
                f"(delta [m] / w* [rad/s]: {per})."
            )
    return out


def _case_text(axis: Axis, level: float) -> str:
    if axis is Axis.WIND and level == 0:
        return "drag alone"
    if axis is Axis.REALISTIC:
        return "realistic level"
    return f"{axis.value} {axis.text(level)}"


def _why_findings(res: RobustnessResult) -> list[str]:
    """Drag, mass error and delay: the mechanism, measured, and what the Snap remedies do (computed)."""
    from flatctl.controllers.gains import PAPER_POLES

    spec, ref, out = res.spec, res.spec.omega_ref, []
    c = np.poly(PAPER_POLES.snap_position).real  # s^4 + k3 s^3 + k2 s^2 + k1 s + k0
    k2_k0 = c[2] / c[4]
    for v in spec.vehicles:
        rows = [d for d in res.disturbance if d.vehicle == v]
        if rows:
            C = {d.controller: d.compliance for d in rows}
            fly = [k for k in CONTROLLERS if res.ideal(v, k).flies]
            ratios = ", ".join(
                f"{NAMES[k]} {C[k]:.4g} s^2 (Snap's is x{C['snap'] / C[k]:.3g})" for k in fly if k != "snap"
            )
            ok = [d for d in rows if not d.broke and res.ideal(v, d.controller).flies]
            worst = {
                k: max((abs(d.predicted / d.delta - 1) for d in ok if d.controller == k), default=math.nan) for k in fly
            }
            resid = {k: max((d.residual for d in ok if d.controller == k), default=math.nan) for k in fly}
            meas = "; ".join(
                f"{_case_text(a, lv)}: "
                + ", ".join(
                    f"{NAMES[k]} x{d.delta / s.delta:.3g}"
                    for k in fly
                    if k != "snap"
                    for d in rows
                    if d.controller == k and d.axis is a and d.level == lv
                    for s in rows
                    if s.controller == "snap" and s.axis is a and s.level == lv
                )
                for a, lv in dict.fromkeys((d.axis, d.level) for d in rows)
            )
            out.append(
                f"**{v}, drag alone and mass error — why (measured):** both put an acceleration the controller does not "
                "model on the vehicle (a_d = the vehicle's acceleration minus the one its model assigns to the thrust "
                "command), and neither law has integral action, so the position settles at C a_d, C the loop's static "
                f"compliance (`ClosedLoop.static_compliance`).  Snap's C = {C['snap']:.4g} s^2 = k_2/k_0 of its position "
                f"poles ({k2_k0:.4g}): its r'' and r''' feedback is its memory's (the model's), not the vehicle's, so the loop "
                "holds the model acceleration off the reference by -a_d and the k_2 term balances that with a position "
                f"error; the cascades' 1/k_p (plant gains) or m/k_p (monic): {ratios}.  Measured delta at w = {ref:g} over "
                f"Snap's: {meas}.  The hover loop driven by the measured a_d reproduces each flight's delta to within "
                + ", ".join(f"{NAMES[k]} {100 * worst[k]:.2g} %" for k in fly)
                + " (RMS residual of the error history at most "
                + ", ".join(f"{NAMES[k]} {100 * resid[k]:.2g} %" for k in fly)
                + "): the static compliance, not the thrust memory (without a lag the delivered thrust is the memory's), "
                "sets Snap's loss."
            )
        loops = [d for d in res.delay_loops if d.vehicle == v and res.ideal(v, d.controller).flies]
        if loops:
            unstable = [d for d in loops if d.radius >= 1]
            stable = [d for d in loops if d.radius < 1]
            text = (
                f"**{v}, delay — why (measured):** the sampled hover loop with the controller reading the state d periods "
                "late (`ClosedLoop.delayed`) has |z|max "
                + "; ".join(
                    f"{Axis.DELAY.text(n)}: "
                    + ", ".join(f"{NAMES[d.controller]} {d.radius:.4g}" for d in loops if d.steps == n)
                    for n in sorted({d.steps for d in loops})
                )
                + "."
            )
            if unstable:
                sat_u = [d.saturated_share for d in unstable]
                sat_s = [d.saturated_share for d in stable] or [0.0]
                freq = [d.frequency for d in unstable]
                att = min(d.attitude_share for d in unstable)
                share = "over 99.99 %" if att > 0.9999 else f"at least {100 * att:.4g} %"
                text += (
                    f"  Where it exceeds 1 the unstable mode is the attitude loop ({min(freq):.3g}-{max(freq):.3g} Hz, "
                    f"its attitude and rate errors {share} of its state; the table's smaller shares are of stable "
                    f"loops), and the flight at w = {ref:g} has a rotor on a "
                    f"bound {100 * min(sat_u):.3g}-{100 * max(sat_u):.3g} % of the periods (where the loop is stable: "
                    f"at most {100 * max(sat_s):.3g} %): the rotor bounds hold a linearly unstable loop on a limit cycle, so "
                    "such a run also breaks without bounds and claim 5's test (break caused by the bounds) cannot hold there."
                )
                top = max(d.steps for d in loops)
                at_top = sorted((d for d in loops if d.steps == top), key=lambda d: -d.radius)
                bps = {d.controller: res.cell(v, Axis.DELAY, float(top), d.controller).breaking_median for d in at_top}
                text += (
                    f"  At {Axis.DELAY.text(top)}: |z|max "
                    + ", ".join(f"{NAMES[d.controller]} {d.radius:.4g}" for d in at_top)
                    + "; breaking points "
                    + ", ".join(f"{NAMES[d.controller]} {_w(bps[d.controller])}" for d in at_top)
                    + " rad/s"
                    + (
                        f" (the fastest-growing mode, {NAMES[at_top[0].controller]}'s, breaks first)."
                        if at_top[0].radius >= 1
                        and all(bps[at_top[0].controller] < bps[d.controller] for d in at_top[1:])
                        else "."
                    )
                )
            out.append(text)
        cases = [(Axis.WIND, 0.0)] if (v, Axis.WIND, 0.0, "snap-ma") in res.cells else []
        cases += [(a, lv) for a in (Axis.MASS_ERROR, Axis.DELAY) for lv in spec.levels.get(a, ()) if lv != a.neutral]
        for key in FIX_VARIANTS:
            per, lower, higher = [], 0, 0
            for a, lv in cases:
                s, f = res.cell(v, a, lv, "snap"), res.cell(v, a, lv, key)
                ds, df = s.stats(ref)[0], f.stats(ref)[0]
                r = df / ds if math.isfinite(ds) and math.isfinite(df) and ds > 0 else math.nan
                lower += bool(math.isfinite(r) and r < 0.99) or (not math.isfinite(ds) and math.isfinite(df))
                higher += f.breaking_median > s.breaking_median
                per.append(
                    f"{_case_text(a, lv)} {'-' if not math.isfinite(r) else f'x{r:.3g}'} / {_w(f.breaking_median)}"
                )
            if cases:
                out.append(
                    f"{v}, {NAMES[key]}: delta at w = {ref:g} more than 1 % below plain Snap's in {lower} of {len(cases)} "
                    f"cases, breaking point later in {higher} (delta over Snap's / w* [rad/s]: {'; '.join(per)})."
                )
    return out


def _seed_bound(res: RobustnessResult) -> str:
    """Whether the sweep seeds suffice, computed per stochastic cell (distribution-free bounds)."""
    spec = res.spec
    n = spec.sweep_seeds
    cells = [c for c in res.cells.values() if c.axis.stochastic and c.sweep_rows > 1]
    if not cells:
        return ""
    ranks = median_ranks(n)
    pinned = [c for c in cells if (lambda iv: iv[0] == iv[1])(c.breaking_interval())]
    loose = [c for c in cells if c not in pinned]
    checks = [(c, res.bounds(c.vehicle, c.axis, c.level, c.controller)) for c in cells if c.controller in CONTROLLERS]
    open_ = [(c, b) for c, b in checks if not b.settled]
    extra = len(cells) * (spec.seeds - n) * (len(spec.omegas) - 1)
    lo_all = clopper_pearson(n, n)[0]
    text = (
        f"  **How well do the {n} sweep seeds pin the verdicts? (computed)** The distribution-free {100 * CONFIDENCE:g} % interval of a median "
        + (f"from {n} seeds is the {ranks[0]}th to {ranks[1]}th order statistic" if ranks else "does not exist")
        + f": it is one speed of the grid in {len(pinned)} of {len(cells)} stochastic cells (the median breaking point is "
        f"pinned at the grid's resolution; more seeds cannot move it at that confidence)"
        + (
            "; wider in "
            + ", ".join(
                f"{c.vehicle} {_case_text(c.axis, c.level)} {NAMES[c.controller]} "
                f"({_w(c.breaking_interval()[0])}-{_w(c.breaking_interval()[1])})"
                for c in loose
            )
            if loose
            else ""
        )
        + f".  Claim 5's shares: with {n} of {n} the Clopper-Pearson lower end is {lo_all:.3g} "
        f"({'>=' if lo_all >= CLAIM_SHARE else '<'} {CLAIM_SHARE:g}); the verdict cannot flip at {100 * CONFIDENCE:g} % in "
        f"{len(checks) - len(open_)} of {len(checks)} stochastic cells"
        + (
            ", not settled in "
            + ", ".join(
                f"{c.vehicle} {_case_text(c.axis, c.level)} {NAMES[c.controller]} ({b.caused}/{b.broke}/{b.seeds})"
                for c, b in open_
            )
            if open_
            else ""
        )
        + "."
        + (f"  Flying all {spec.seeds} seeds over every speed would add {extra} flights." if extra else "")
    )
    return text


def _why_tables(res: RobustnessResult) -> list[str]:
    L: list[str] = []
    if res.disturbance:
        rows = [[d.vehicle, _case_text(d.axis, d.level), NAMES[d.controller], f"{d.compliance:.4g}", f"{d.accel_rms:.3g}",
                 _m(d.delta) + (" (broke)" if d.broke else ""), _m(d.predicted), f"{100 * d.residual:.2g} %"]
                for d in res.disturbance]  # fmt: skip
        L += table(["vehicle", "case", "controller", "static compliance C [s^2]", "RMS a_d [m/s^2]", "delta [m]",
                    "linear loop driven by a_d: max |e| [m]", "RMS residual"], rows)  # fmt: skip
        L += [""]
    if res.delay_loops:
        rows = [[d.vehicle, Axis.DELAY.text(d.steps), NAMES[d.controller], f"{d.radius:.4g}", f"{d.frequency:.3g}",
                 f"{100 * d.attitude_share:.3g} %", f"{100 * d.saturated_share:.3g} %", _m(d.delta),
                 _w(res.cell(d.vehicle, Axis.DELAY, float(d.steps), d.controller).breaking_median)]
                for d in res.delay_loops]  # fmt: skip
        L += table(["vehicle", "delay", "controller", "delayed sampled hover loop |z|max", "its frequency [Hz]",
                    "attitude share of the mode", "periods with a rotor on a bound", "delta [m]", "w* [rad/s]"], rows)  # fmt: skip
        L += [""]
    return L


#: The claim checker's verdicts in the per-effect tables (the legend above them).
_VERDICT_LETTER = {"reproduced": "R", "refuted": "F", "inconclusive": "I"}


def _claims_section(res: RobustnessResult) -> list[str]:
    """The paper's claim checker at every strength of every effect, per vehicle (computed tallies)."""
    spec = res.spec
    if not res.paper_claims:
        return []
    L = [
        "",
        f"**The paper's own claim checker** (`flatctl/studies/claims.py`, its criteria and its readings: each Snap law "
        f"with plant and monic gains) on the paper reproduction (its configurations, Table poles, {len(spec.claim_omegas)} "
        f"speeds, T = {spec.claim_duration:g} s, on each vehicle's parameters) flown at every strength of every effect "
        f"(seed 0) and at the realistic level ({spec.claim_seeds} seed{'s' if spec.claim_seeds != 1 else ''}); the reproduction's matched-bandwidth pairs are "
        "not flown (they fly the ideal plant; this study's matched comparison is above).  Cell: the readings' verdicts "
        "(R reproduced, F refuted, I inconclusive; at the realistic level summed over the seeds).",
        "",
    ]
    claims = sorted({c.number: c.claim for *_, cl in res.paper_claims for c in cl}.items())
    for v in spec.vehicles:
        header = ["#", "claim", *(a.value for a in spec.axes())]
        rows = []
        for n, text in claims:
            row = [str(n), text]
            for axis in spec.axes():
                parts = []
                for lv in spec.levels_of(axis):
                    counts = {}
                    for (num, _reading), (_t, k) in res.paper_claim_counts(v, axis, lv).items():
                        if num == n:
                            for verdict, x in k.items():
                                counts[verdict] = counts.get(verdict, 0) + x
                    tally = " ".join(f"{x}{_VERDICT_LETTER[verdict]}" for verdict, x in counts.items() if x)
                    parts.append(tally if axis is Axis.REALISTIC else f"{axis.text(lv)}: {tally}")
                row.append("; ".join(parts))
            rows.append(row)
        L += [f"*{v}*", ""] + table(header, rows) + [""]
    # which claims this study can and cannot judge per effect (computed where it can be)
    zero = {tuple(rv.verdict.value for c in cl if c.number == 0 for rv in c.readings) for *_, cl in res.paper_claims}
    L += [
        "What can be judged per effect and vehicle: claims 1 and 5 by the matched-bandwidth comparison (verdicts above) "
        "and by the checker on the reproduction (this table); claims 2, 3 and 4 compare real with complex pole sets, "
        "which the matched study does not vary (one pole pattern per controller), so only the checker on the "
        "reproduction judges them; claim 0 is a property of the linear error dynamics' responses (Theoretical "
        "Comparison), not of a flight, so no effect can move it: "
        + (
            "its verdicts are the same at every strength on every vehicle (computed)."
            if len(zero) == 1
            else "yet its verdicts differ between strengths (see the table)."
        ),
        "",
    ]
    for v in spec.vehicles:
        counts = res.paper_claim_counts(v)
        if counts:
            rows, seen = [], set()
            for (n, reading), (text, k) in sorted(counts.items()):
                rows.append(
                    [
                        n,
                        "" if n in seen else text,
                        reading,
                        ", ".join(f"{verdict} {x}" for verdict, x in k.items() if x),
                    ]
                )
                seen.add(n)
            L += [
                f"*{v}, realistic level, per reading ({spec.claim_seeds} seed{'s' if spec.claim_seeds != 1 else ''}):*",
                "",
            ]
            L += table(["#", "claim", "reading", "verdicts over the seeds"], rows) + [""]
    return L


def _axis_table(res: RobustnessResult, v: str, axis: Axis) -> list[str]:
    ctrls = res.spec.controllers_of(axis)
    header = [axis.label, *(NAMES[c] for c in ctrls)]
    rows = []
    for level in res.spec.levels_of(axis):
        rows.append([axis.text(level), *(_cell_text(res, v, axis, level, c) for c in ctrls)])
    return table(header, rows)


def _designs_table(res: RobustnessResult, v: str) -> list[str]:
    rows = []
    for d in res.designs[v]:
        stable = "stable" if d.spectral_radius < 1 else f"**unstable** (|z| = {d.spectral_radius:.3g})"
        rows.append(
            [NAMES[d.key], d.spec.label, d.rule, f"{d.scale:.6g}", f"{d.bandwidth:.6g}", f"{d.max_real:.4g}", stable]
        )
    return table(
        [
            "controller",
            "configuration",
            "pole pattern",
            "scale",
            "w_B [rad/s]",
            "max Re (continuous) [1/s]",
            "sampled hover loop",
        ],
        rows,
    )


#: The x-axis of each effect's panel, with its unit.
_X_LABELS = {
    Axis.MOTOR_LAG: "motor time constant tau_m [ms]",
    Axis.DELAY: "measurement delay [control periods of 10 ms]",
    Axis.NOISE: "sensor noise [x RotorPy's motion-capture noise]",
    Axis.WIND: "mean wind speed, with Dryden turbulence [m/s]",
    Axis.MASS_ERROR: "controller's mass / true mass [-]",
    Axis.INERTIA_ERROR: "controller's inertia / true inertia [-]",
}


def _figure(res: RobustnessResult, v: str, path: Path) -> None:
    import matplotlib.pyplot as plt
    from matplotlib.transforms import blended_transform_factory

    from flatctl.plots import figure_style, legend_below, save_figure

    axes = [a for a in res.spec.axes() if a is not Axis.REALISTIC]
    with figure_style():
        fig, grid = plt.subplots(2, 3, figsize=(13, 7.5))
        for ax, axis in zip(grid.ravel(), axes, strict=False):
            levels = sorted(res.spec.levels_of(axis))
            x = [lv * 1e3 if axis is Axis.MOTOR_LAG else lv for lv in levels]
            top = blended_transform_factory(ax.transData, ax.transAxes)  # x in data, y at the panel's top
            for c in CONTROLLERS + (("snap-ma",) if axis is Axis.MOTOR_LAG else ()):
                med = [res.cell(v, axis, lv, c).stats(res.spec.omega_ref)[0] for lv in levels]
                y = [m if math.isfinite(m) else np.nan for m in med]
                line = ax.semilogy(x, y, marker="o", label=NAMES[c], ls="--" if c.endswith("-ma") else "-")[0]
                broke = [xx for xx, m in zip(x, med, strict=True) if not math.isfinite(m)]
                if broke:  # inside the panel, at its top edge (not clipped, not on a data scale)
                    ax.plot(broke, [0.96] * len(broke), "x", color=line.get_color(), ms=9, transform=top)
            ax.set_xlabel(_X_LABELS[axis])
            ax.set_ylabel(f"median delta at w = {res.spec.omega_ref:g} [m]")
            ax.grid(True, which="both", alpha=0.3)
        legend_below(fig, grid.ravel()[:1], ncol=len(CONTROLLERS) + 1)
        fig.suptitle(f"{v}: median tracking error against each effect's strength (x at the top: the median run broke)")
        save_figure(fig, path)


def _plain(obj) -> dict:
    """A result dataclass as strict-JSON values (floats through json_number, enums by value)."""
    return {k: json_number(x) if isinstance(x, float) else (x.value if isinstance(x, Axis) else x)
            for k, x in obj.__dict__.items()}  # fmt: skip


def _data(res: RobustnessResult) -> dict:
    spec = res.spec
    cells = []
    for (v, axis, level, ctrl), c in res.cells.items():
        med, p95, broken, n = c.stats(spec.omega_ref)
        per_omega = []
        for w in c.omegas:
            m, p, b, k = c.stats(w)
            per_omega.append({"omega": float(w), "median_delta_m": json_number(m), "p95_delta_m": json_number(p),
                              "broken_share": json_number(b), "seeds": k})  # fmt: skip
        cells.append(
            {
                "vehicle": v,
                "axis": axis.value,
                "level": level,
                "controller": ctrl,
                "configuration": c.label,
                "delta_ref": {
                    "median_m": json_number(med),
                    "p95_m": json_number(p95),
                    "broken_share": json_number(broken),
                    "seeds": n,
                },
                "breaking_points_rad_s": [json_number(x) for x in c.breaking_points],
                "unbounded_ok": c.unbounded_ok.tolist(),
                "per_omega": per_omega,
            }
        )
    return {
        "format": "flatctl robustness study v1",
        "command": COMMAND,
        "spec": {
            "vehicles": list(spec.vehicles),
            "levels": {a.value: list(lv) for a, lv in spec.levels.items()},
            "omegas": list(spec.omegas),
            "omega_ref": spec.omega_ref,
            "seeds": spec.seeds,
            "sweep_seeds": spec.sweep_seeds,
            "claim_seeds": spec.claim_seeds,
            "claim_omegas": list(spec.claim_omegas),
            "duration_s": spec.duration,
        },
        "runs": res.runs,
        "designs": {
            v: [
                {
                    "key": d.key,
                    "configuration": d.spec.label,
                    "spec": d.spec.to_dict(),
                    "scale": d.scale,
                    "bandwidth_rad_s": d.bandwidth,
                    "max_real": d.max_real,
                    "spectral_radius": d.spectral_radius,
                }
                for d in ds
            ]
            for v, ds in res.designs.items()
        },  # fmt: skip
        "cells": cells,
        "paper_claims": [
            {"vehicle": v, "axis": a.value, "level": lv, "seed": sd, "claims": [c.to_dict() for c in cl]}
            for v, a, lv, sd, cl in res.paper_claims
        ],
        "lag_mismatch": [m.__dict__ for m in res.lag_mismatch],
        "ideal": [_plain(res.ideal(v, k)) for v in spec.vehicles for k in CONTROLLERS],
        "disturbance": [_plain(d) for d in res.disturbance],
        "delay_loops": [_plain(d) for d in res.delay_loops],
    }


def render(res: RobustnessResult, folder: Path, command: str = COMMAND) -> None:
    """Write README.md, robustness.json and the figures of ``res`` into ``folder``."""
    spec = res.spec
    for v in spec.vehicles:
        _figure(res, v, folder / f"delta_{v}")
    (folder / "robustness.json").write_text(json.dumps(_data(res), indent=1, allow_nan=False) + "\n")
    L: list[str] = [
        "# Robustness: the paper's claims with motor lag, delay, noise, wind and model error",
        "",
        f"Generated by `{command}` — do not edit; rerun the command.  Numbers: `robustness.json`.",
        "",
        "The paper's plant is ideal.  This study flies the derived Snap law, the Mellinger controller under both "
        "readings of its gains (`monic`, `plant`) and the Lee controller **at matched closed-loop bandwidth** over "
        f"the paper's helix (T = {spec.duration:g} s, w = {', '.join(f'{w:g}' for w in spec.omegas)} rad/s) with each plant effect "
        "alone over a range of strengths and with all of them at a stated realistic level, for the paper's vehicle "
        "and a Crazyflie 2.x ('x' rotor layout).  Library: `flatctl/studies/robustness.py`; every run goes "
        f"through the one runner (`flatctl.studies.sweep.fly_all`), {res.runs} flights.",
        "",
        "## Verdicts (computed from the data)",
        "",
        f"Rules (`flatctl/studies/robustness.py`): **claim 1** (Snap's tracking error lower) holds in a cell when, of the "
        f"speeds where both controllers' median delta is finite (the median run flies) and above {TRACKING_FLOOR:g} m, Snap's "
        f"median is lower at >= {100 * CLAIM_SHARE:g} % and its median breaking point is not earlier (the paper report's rule); "
        f"**claim 5** (breaking points set by the rotor bounds) holds when >= {100 * CLAIM_SHARE:g} % of the sweep seeds break "
        f"within the sweep and >= {100 * CLAIM_SHARE:g} % of those breaks had a rotor on a bound before the break and do not "
        "break when the same run is flown without rotor bounds (s_max = inf, reversible rotors).  'holds over a .. b' is "
        "the contiguous range of strengths around the effect-free one where it holds.",
        "",
    ]
    L += [f"- {f}" for f in findings(res)]
    L += _claims_section(res)
    L += ["", "## Where Snap degrades: motor lag", ""]
    L += [
        "Snap feeds back r'' and r''' computed from its memory (p, p'), the thrust it commanded; with a rotor lag the "
        "delivered thrust trails it, so the law's acceleration and jerk are the commanded ones, not the vehicle's, and "
        "the torque, like every controller's, reaches the body late.  Measured on Snap's flight at "
        f"w = {spec.omega_ref:g} (recorded rotor state), and the remedies flown on the motor-lag axis: the anti-windup "
        "options (`flatctl.controllers.snap.SnapAntiWindup`: they re-synchronize the memory with the *allocated* "
        "thrust, which under a lag without saturation equals the command, so they can only act once rotors saturate) "
        "and the motor-aware variants (`flatctl.controllers.motor`: the rotor lag inverted on the commanded wrench "
        "with a first-order lag model of the true tau_m; 'thrust' inverts only the thrust, which makes the delivered "
        "thrust the Snap memory's at every control instant: the memory propagated through the lag model).",
        "",
    ]
    L += [f"- {f}" for f in _lag_findings(res)]
    L += ["", "## Where Snap degrades without a motor lag: drag, mass error, delay", ""]
    L += [
        "Each mechanism measured on recorded flights at "
        f"w = {spec.omega_ref:g} of every compared controller (`RobustnessResult.disturbance`, `.delay_loops`) and the "
        "hover linearization (`flatctl.linearization`), and the Snap remedies (both anti-windup options and the "
        "motor-aware wrapper, here with tau_m = 0: no lag to invert) flown on the same cells (tables below).",
        "",
    ]
    L += [f"- {f}" for f in _why_findings(res)]
    L += [""] + _why_tables(res)
    L += ["", "## Set-up", ""]
    L += [
        f"- **Matched bandwidth.** w_B: the -3 dB frequency of the reference-position-to-position response of the hover "
        "linearization with every loop closed (`ClosedLoop.position_bandwidth`, continuous loop).  Snap keeps the "
        f"paper's poles; each cascade's pole pattern is scaled (Brent) to Snap's w_B.  The plant-reading cascades use "
        f"attitude poles {CASCADE_SEPARATION:g} times the position poles: the paper's own sets are linearly unstable "
        "under that reading for every scaling (their attitude loop is slower than their position loop; "
        "`reports/poles/`).",
        "",
    ]
    for v in spec.vehicles:
        sv = STUDY_VEHICLES[v]
        p = sv.params
        L += [
            f"**{v}** ({sv.description}): m = {p.m:g} kg, L = {p.L:g} m, J = ({p.J_x:g}, {p.J_y:g}, {p.J_z:g}) kg m^2, "
            f"k_F = {p.k_F:g}, k_M = {p.k_M:g}, s_max = {p.s_max:g} rad/s (T/W {p.thrust_to_weight:.3g}), '{p.layout}' layout; "
            f"aerodynamics {sv.aero.describe()} ({sv.aero_source}).",
            "",
        ]
        L += _designs_table(res, v)
        L += ["", f"Realistic level: {sv.realistic.describe()} — {sv.realistic.source}.", ""]
    n = NOISE_UNIT
    L += [
        "- **Effects** (`flatctl.vehicle.effects`), each alone: motor lag = first-order rotor lag tau_m; delay = whole "
        "control periods of measurement delay; noise x k = k times RotorPy's default motion capture at 100 Hz "
        f"(sigma = density sqrt(f/2): position {n.position_std * 1e3:.3g} mm, velocity {n.velocity_std * 1e3:.3g} mm/s, "
        f"attitude {n.attitude_std * 1e3:.3g} mrad, body rates {n.rate_std * 1e3:.3g} mrad/s); wind W = mean W m/s along "
        "world x with the MIL-F-8785C low-altitude Dryden turbulence of a 20 ft wind W (with the vehicle's aerodynamics, "
        "also at W = 0: the wind axis isolates the wind from the drag); mass / inertia error x f = the controller's "
        "(gains and allocation) model f times the true value.",
        f"- **Seeds.** A stochastic level (noise, wind, realistic) is flown with {spec.seeds} seeds at w = {spec.omega_ref:g} "
        "(median / 95th percentile of delta; a broken run counts as worse than any flight) and "
        + (
            f"all {spec.sweep_seeds} of them"
            if spec.sweep_seeds == spec.seeds
            else f"its first {spec.sweep_seeds} seeds"
        )
        + " over every speed (their breaking points: median and range); a deterministic level is one run per speed.  "
        "Seed i is the same noise and turbulence for every controller." + _seed_bound(res),
        "- Control 10 ms (zero-order hold), physics RK4 1 ms with the rotor state integrated exactly, clamp allocation, "
        "a run breaks at |r - r_T| > 2 m, k_B . k < 0, a non-finite state or a controller singularity.",
        "",
        f"## Tables: delta at w = {spec.omega_ref:g} rad/s [m] (median / 95th percentile) and breaking point w* [rad/s]",
        "",
        "Cell: delta median / p95 (share of seeds that broke at that speed); `w*` median breaking point of the sweep "
        "seeds (their range); 'none': no break within the sweep; a deterministic cell shows its one run.",
        "",
    ]
    for v in spec.vehicles:
        L += [f"### {v}", "", f"![delta against strength](delta_{v}.png)", ""]
        for axis in spec.axes():
            L += [f"**{axis.label}**", ""]
            L += _axis_table(res, v, axis)
            L += [""]
    L += [
        "## Reproduce",
        "",
        "```bash",
        f"{COMMAND}            # the full study ({res.runs} flights)",
        f"{COMMAND} --quick    # a tiny study (reports/robustness-quick)",
        f"{COMMAND} --dask tcp://HOST:8786   # on a Dask cluster: the same numbers",
        "```",
        "",
    ]
    (folder / "README.md").write_text("\n".join(L))


@click.command("robustness")
@report_options("robustness", "robustness-quick")
@click.option("--quick", is_flag=True, help="A tiny study (two levels per effect, 4 seeds, a 4 s helix).")
@dask_option
def command(out, quiet, debug, quick, dask_address, dask_timeout) -> None:
    """The paper's claims with motor lag, delay, noise, wind and model error (reports/robustness/)."""
    spec = RobustnessSpec.quick() if quick else RobustnessSpec()
    executor = run_command(debug, lambda: make_executor(dask_address, dask_timeout))
    target = out if out is not None else default_out("robustness-quick" if quick else "robustness")
    cmd = COMMAND + (" --quick" if quick else "")
    if out is not None and Path(out).resolve() != default_out("robustness-quick" if quick else "robustness").resolve():
        cmd += f" --out {out}"
    last = [0]

    def progress(done: int, total: int) -> None:
        if not quiet and (10 * done // total > last[0] or done == total):
            last[0] = 10 * done // total
            click.echo(f"  {done}/{total} batches", err=True)

    with write_report(target, "robustness") as staging:
        res = run_command(debug, lambda: run_robustness(spec, executor, progress))
        with staging() as tmp:
            render(res, tmp, cmd)
    for f in findings(res)[:3]:
        click.echo(f)
    click.echo(f"report: {Path(target) / 'README.md'}")


if __name__ == "__main__":
    command(prog_name="python -m analysis.robustness")
