"""The paper reproduction's report (``reports/paper/``): renders :mod:`flatctl.studies.paper`.

Run: ``python -m analysis paper`` (or ``flatctl reproduce``).  The folder holds ``README.md``
(the report), ``results.json`` and ``results.csv`` (every number of the report,
machine-readable) and ``figures/`` (PNG and SVG); see :mod:`analysis._report` for how it is
written (never over foreign files, complete or absent).
"""

from __future__ import annotations

import csv
import dataclasses
import io
import json
import math
from collections import Counter
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from functools import singledispatch
from pathlib import Path

import click
import numpy as np

from analysis import paper_figures as figures
from analysis._report import default_out, json_number, pole_text, report_options, run_command, write_report
from flatctl.cli.options import dask_option, make_executor
from flatctl.cli.progress import progress_bar
from flatctl.controllers.base import ControllerStatus
from flatctl.io import ReportFolder
from flatctl.linearization.roots import EPS, ROOT_SAFETY
from flatctl.simulation.simulator import VehicleStatus
from flatctl.studies.claims import (
    BreakCause,
    Claim,
    ComplexAttitudeEvidence,
    Criteria,
    OscillationEvidence,
    Outcome,
    PoleTypeEvidence,
    RotorBoundEvidence,
    SameTestEvidence,
    SpeedComparison,
    breaking_causes,
    check_claims,
    growth_exponent,
    readings,
)
from flatctl.studies.executors import Executor
from flatctl.studies.paper import PaperExperiment, PaperRun, run_paper
from flatctl.studies.sweep import BreakingPoint

__all__ = ["COMMAND", "FIGURE_TIMEOUT", "FigureWorker", "ReproduceSummary", "command", "render_readme", "reproduce"]

#: The command that regenerates the committed report (options that differ from the defaults are appended).
COMMAND = "flatctl reproduce"

FIGURES = {
    "pole_types": "Convergence from 1 to 0 with real and complex poles, with cumulative averages (Fig. pole_types).",
    "tracking_error": "Maximum tracking error delta versus w for every configuration (Fig. tracking).",
    "trajectory_3d": "Real and desired trajectories for w = 0.5 rad/s (Figs. 3d_snap, 3d_mellinger).",
    "components": "Components of real and desired trajectories versus time for w = 0.5 rad/s (Figs. 2d_snap, 2d_mellinger).",
    "rotor_speeds": "Rotor speeds near the breaking point of the Mellinger controller with real poles, 0 and s_max drawn "
    "(Fig. rotor_limit).",
    "dataflow_snap": "Data flow of the Snap controller (Fig. snap_graph), drawn by code.",
    "dataflow_mellinger": "Data flow of the Mellinger controller (Fig. mellinger_graph), drawn by code.",
}


@dataclass(frozen=True)
class ReproduceSummary:
    """What ``reproduce`` wrote."""

    out_dir: Path
    run: PaperRun
    claims: list[Claim]


def _status_text(sw, i: int) -> str:
    st = VehicleStatus(int(sw.result.status[i]))
    if st is VehicleStatus.OK:
        return "ok"
    if st is VehicleStatus.CONTROLLER_SINGULAR:
        return f"controller: {ControllerStatus(int(sw.result.controller_status[i])).reason}"
    return st.label


def _yaw_text(yaw) -> str:
    from flatctl.trajectories.yaw import ConstantYaw

    if isinstance(yaw, ConstantYaw):
        return f"constant, psi_T = {yaw.psi:g} rad"
    return "facing the horizontal direction of travel (psi_T = w sigma_T + pi/2, through +-pi)"


def _bp_json(bp: BreakingPoint) -> float | None:
    """A breaking point for the JSON file: null when no run broke."""
    return bp.omega_star if bp.broke else None


def _fmt_w(bp: BreakingPoint) -> str:
    return f"{bp.omega_star:g}" if bp.broke else "none"


def _results_json(run: PaperRun, claims: list[Claim], command: str, criteria: Criteria | None = None) -> dict:
    criteria = Criteria() if criteria is None else criteria
    e = run.experiment
    p = e.params
    out = {
        "format": "flatctl paper reproduction v2",  # v2: claims[i].readings[j], criteria, readings
        "command": command,
        "experiment": {
            "omegas_rad_s": list(e.omegas),
            "duration_s": e.duration,
            "dt_control_s": e.config.dt_control,
            "plant": e.config.physics.describe(),
            "allocator": e.config.allocator.name,
            "max_position_error_m": e.config.divergence.max_position_error,
            "min_k_B_z": e.config.divergence.min_k_B_z,
            "yaw_reference": _yaw_text(e.yaw),
            "params": {k: getattr(p, k) for k in ("m", "g", "L", "J_x", "J_y", "J_z", "k_F", "k_M", "s_max")},
        },
        "configurations": [],
        "readings": [r.to_dict() for r in readings(run)],
        "criteria": {
            "values": dataclasses.asdict(criteria),
            "oscillatory_damping": criteria.oscillatory_damping,
            "statements": [
                {"criterion": a, "rule": b, "derivation": c}
                for a, b, c in criteria.describe(e.sweep.radius, e.config.dt_control)
            ],
        },
        "claims": [c.to_dict() for c in claims],
        "matched_bandwidth": _matched_json(run),
    }
    causes = breaking_causes(run)
    for c in run.configurations:
        sw, free = run.bounded[c.key], run.unbounded[c.key]
        gains = c.spec.gains(p)
        out["configurations"].append(
            {
                "key": c.key,
                "label": c.label,
                "controller": c.controller,
                "poles": c.attitude_poles,
                "note": c.note,
                "designs": [
                    {
                        "loop": d.loop,
                        "requested": [[z.real, z.imag] for z in d.requested],
                        "realized": [[z.real, z.imag] for z in d.realized],
                        "gains": list(d.gains),
                    }
                    for d in gains.designs
                ],
                "breaking_point_rad_s": _bp_json(sw.breaking_point),
                "breaking_monotone": sw.breaking_point.monotone,
                "breaking_point_without_rotor_bounds_rad_s": _bp_json(free.breaking_point),
                "delta_growth_exponent": json_number(growth_exponent(sw.omegas, sw.delta, sw.ok)),
                "delta_m": sw.delta.tolist(),
                "status": [_status_text(sw, i) for i in range(len(sw.omegas))],
                "t_break_s": [json_number(v) for v in sw.result.t_break],
                "saturation_fraction": sw.result.saturation_fraction.tolist(),
                "first_saturation_s": [json_number(v) for v in sw.result.first_saturation],
                "without_rotor_bounds": {
                    "delta_m": free.delta.tolist(),
                    "status": [_status_text(free, i) for i in range(len(free.omegas))],
                },
                "breaking_cause": causes[c.key].to_dict(),
            }
        )
    return out


def _matched_json(run: PaperRun) -> dict | None:
    """The matched-bandwidth pairs flown with the run (raw breaking points and delta)."""
    h = run.matched
    if h is None:
        return None
    return {
        "controller": h.kind,
        "position_poles": [[z.real, z.imag] for z in h.base.position_poles],
        "gain_convention": h.base.convention.value,
        "pairs": [
            {
                "matching": o.pair.matching.name,
                "complex_wn_rad_s": o.pair.complex_wn,
                "complex_zeta": o.pair.complex_zeta,
                "real_wn_rad_s": o.pair.real_wn,
                "complex_breaking_rad_s": None if math.isinf(o.complex_breaking) else o.complex_breaking,
                "real_breaking_rad_s": None if math.isinf(o.real_breaking) else o.real_breaking,
                "complex_delta_m": [json_number(x) for x in o.complex_delta],
                "real_delta_m": [json_number(x) for x in o.real_delta],
            }
            for o in h.outcomes
        ],
    }


def _results_csv(run: PaperRun) -> str:
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(
        [
            "config",
            "label",
            "omega_rad_s",
            "delta_m",
            "status",
            "t_break_s",
            "saturation_fraction",
            "first_saturation_s",
            "delta_without_rotor_bounds_m",
            "status_without_rotor_bounds",
        ]
    )
    for c in run.configurations:
        sw, free = run.bounded[c.key], run.unbounded[c.key]
        for i, om in enumerate(sw.omegas):
            tb = sw.result.t_break[i]
            fs = sw.result.first_saturation[i]
            w.writerow(
                [
                    c.key,
                    c.label,
                    f"{om:g}",
                    repr(float(sw.delta[i])),
                    _status_text(sw, i),
                    "" if math.isnan(tb) else f"{tb:.2f}",
                    f"{sw.result.saturation_fraction[i]:.4f}",
                    "" if math.isnan(fs) else f"{fs:.2f}",
                    repr(float(free.delta[i])),
                    _status_text(free, i),
                ]
            )
    return buf.getvalue()


def _fmt_delta(sw, i: int) -> str:
    if sw.ok[i]:
        return f"{sw.delta[i]:.2e}"
    return f"✗ {sw.result.t_break[i]:.1f} s"


def _poles(designs) -> str:
    return "<br>".join(
        f"{d.loop}: requested {pole_text(d.requested)}; realized {pole_text(d.realized)}" for d in designs
    )


# ----------------------------------------------------------------------------- claims
def _speeds(ws: Sequence[float], grid: Sequence[float]) -> str:
    """Helix speeds as runs of the sweep grid: ``0.1–1.3, 1.5``; ``none``."""
    if not ws:
        return "none"
    g = np.asarray(grid, dtype=float)
    idx = sorted(int(np.argmin(np.abs(g - w))) for w in ws)
    runs, start, prev = [], idx[0], idx[0]
    for i in idx[1:]:
        if i != prev + 1:
            runs.append((start, prev))
            start = i
        prev = i
    runs.append((start, prev))
    return ", ".join(f"{g[a]:g}" if a == b else f"{g[a]:g}–{g[b]:g}" for a, b in runs)


def _w(x: float) -> str:
    return "none in the sweep" if math.isinf(x) else f"{x:g}"


def _label(run: PaperRun, key: str) -> str:
    return run.config(key).label


def _axes_text(designs) -> str:
    """Realized poles per loop, loops with the same poles merged: ``body x, y: -38.9, -12.1; body z: ...``."""
    groups: dict[str, list[str]] = {}
    for d in designs:
        groups.setdefault(pole_text(d.realized), []).append(d.loop.rsplit(" ", 1)[-1])
    if len(groups) == 1:
        return next(iter(groups))
    return "; ".join(f"body {', '.join(axes)}: {txt}" for txt, axes in groups.items())


@singledispatch
def _evidence(ev, run: PaperRun) -> str:
    raise TypeError(f"no rendering for {type(ev).__name__}")


@_evidence.register
def _(ev: PoleTypeEvidence, run: PaperRun) -> str:
    return "; ".join(
        f"\\|avg(t = {t:g} s)\\| real {r:.3f}, complex {c:.3f}"
        for t, r, c in zip(ev.times, ev.real_average, ev.complex_average, strict=True)
    )


@_evidence.register
def _(ev: SpeedComparison, run: PaperRun) -> str:
    a, b = _label(run, ev.a), _label(run, ev.b)
    grid = ev.omegas
    a_wins, b_wins = ev.at(Outcome.A), ev.at(Outcome.B)
    b_broke = [w for w, d in zip(grid, ev.delta_b, strict=True) if w in a_wins and math.isnan(d)]
    a_broke = [w for w, d in zip(grid, ev.delta_a, strict=True) if w in b_wins and math.isnan(d)]
    tol = (
        f"tie tolerance {ev.tie_tolerance:.3g} m = hold floors {ev.floor_a:.3g} + {ev.floor_b:.3g} m"
        if math.isfinite(ev.tie_tolerance)
        else "no hold floor measured, no ties"
    )
    return (
        f"{a} better at w = {_speeds(a_wins, grid)}"
        + (f" (the other broke at {_speeds(b_broke, grid)})" if b_broke else "")
        + f"; {b} better at w = {_speeds(b_wins, grid)}"
        + (f" (the other broke at {_speeds(a_broke, grid)})" if a_broke else "")
        + f"; ties at w = {_speeds(ev.at(Outcome.TIE), grid)} ({tol}); both broke at w = "
        f"{_speeds(ev.at(Outcome.BOTH_BROKE), grid)}; breaking points {_w(ev.breaking_a)} and {_w(ev.breaking_b)} "
        "rad/s"
    )


@_evidence.register
def _(ev: ComplexAttitudeEvidence, run: PaperRun) -> str:
    rq_c, rq_r = pole_text(ev.complex_designs[0].requested), pole_text(ev.real_designs[0].requested)
    txt = (
        f"the complex set {rq_c} realizes attitude poles {_axes_text(ev.complex_designs)}"
        + ("" if ev.complex_realizes_complex else " (**no complex pole**)")
        + f", the real set {rq_r} realizes {_axes_text(ev.real_designs)}; time-scale separation (slowest attitude "
        f"rate / fastest position rate) {ev.separation_complex:.3g} (complex set) and {ev.separation_real:.3g} "
        f"(real set).  Complex against real: {_evidence(ev.comparison, run)}; median delta ratio real/complex "
        + ("– (no speed w > 0 where both fly)" if math.isnan(ev.median_ratio) else f"{ev.median_ratio:.3g}")
        + f"; the real set unusable at {100 * ev.real_unusable:.0f} % of the speeds w > 0: the paper's "
        f"observation is {'seen' if ev.observed else 'not seen'}."
    )
    m = ev.matched
    if m is None:
        return txt + "  No matched-bandwidth comparison was flown."
    tallies = "; ".join(
        f"{t.matching.value}: complex later {t.complex_later}, real later {t.real_later}, same {t.same} of {t.n}"
        for t in m.tallies
    )
    return txt + (
        f"  Matched bandwidth (flown with this run: complex pairs w_n = "
        f"{', '.join(f'{w:g}' for w in m.natural_frequencies)} rad/s, zeta = "
        f"{', '.join(f'{z:g}' for z in m.damping_ratios)}, each against its critically damped partner; Mellinger "
        f"position poles -5, -5, plant gains; breaking points at or above the feasibility limit "
        f"{_w(m.feasibility_limit)} rad/s equal): {tallies}."
    )


@_evidence.register
def _(ev: SameTestEvidence, run: PaperRun) -> str:
    parts = []
    for t in ev.parts:
        if t.real is None or t.complex is None:
            parts.append(f"{t.part}: not flown under this reading")
            continue
        req = " / ".join(pole_text(d.requested) for d in t.complex_designs)
        rea = " / ".join(pole_text(d.realized) for d in t.complex_designs)
        ratio = f"{t.ratio_min:.3g}–{t.ratio_max:.3g}" if t.shared else "–"
        parts.append(
            f"{t.part} ({t.complex} against {t.real}): requested {req}, realized {rea}"
            + ("" if t.realizes_complex else " (**no complex pole**)")
            + f"; delta ratio complex/real {ratio} over {len(t.shared)} speeds both fly (w > 0); breaking points "
            f"{_w(t.breaking_real)} (real) and {_w(t.breaking_complex)} (complex) rad/s: "
            + (
                ("same performance" if t.same else "not the same performance")
                if t.enough_speeds
                else "too few speeds to compare"
            )
        )
    return "; ".join(parts)


@_evidence.register
def _(ev: OscillationEvidence, run: PaperRun) -> str:
    radius = run.experiment.sweep.radius
    rows = []
    for r in ev.runs:
        what = (
            f"delta = {r.delta:.3g} m ({100 * r.delta / radius:.2g} % of the radius)"
            if r.tracked
            else f"the run broke ({r.status})"
        )
        rows.append(
            f"{r.key}: smallest realized damping ratio {r.min_damping:.3g} "
            f"({'can' if r.tests_claim else 'cannot'} oscillate visibly), {what}"
        )
    return f"at w = {ev.omega:g}: " + ("; ".join(rows) if rows else "no configuration with complex poles")


def _cause_text(c: BreakCause) -> str:
    if not c.broke:
        return f"{c.key}: no breaking point in the sweep"
    sat = "never" if math.isnan(c.first_saturation) else f"first at t = {c.first_saturation:.2f} s"
    hover = (
        ""
        if c.hover is None
        else f"; hover loop max Re {c.hover.max_real:.3g} 1/s, sampled max \\|z\\| {c.hover.spectral_radius:.4g}"
    )
    verdict = (
        "caused by the bounds"
        if c.caused_by_bounds
        else "not caused by the bounds"
        + (" (finite-horizon artefact of an unstable loop)" if c.horizon_artefact else "")
    )
    return (
        f"{c.key}: breaks at {c.omega_star:g} rad/s (t = {c.t_break:.2f} s), rotors saturated {sat}, without "
        f"rotor bounds {c.without_bounds_status}{hover}: {verdict}"
    )


@_evidence.register
def _(ev: RotorBoundEvidence, run: PaperRun) -> str:
    caused = [c.key for c in ev.causes if c.caused_by_bounds]
    rows = [f"caused by the bounds: {', '.join(caused) if caused else 'none'}"]
    rows += [_cause_text(c) for c in ev.causes if not c.caused_by_bounds]
    return "; ".join(rows) + " (every configuration: the breaking-point table below)"


def _claims_lines(run: PaperRun, claims: list[Claim], criteria: Criteria) -> list[str]:
    rs = readings(run)
    radius = run.experiment.sweep.radius
    lines = [
        "## Claims of the paper, checked against this run under every reading",
        "",
        "The paper leaves open choices that change results (see *Readings where the paper is silent or wrong* "
        "below): the Mellinger gain convention and the Snap law (its hold and whether the sign fix alone was "
        "applied).  A *reading* is one combination; each claim gets one verdict per reading: **reproduced**, "
        "**refuted**, or **inconclusive** (this run cannot tell).  The Snap law exactly as printed is not a "
        "reading: its jerk sign makes the linearized lateral error dynamics s^4 - K_1 s^3 + ... unstable for "
        "every positive K_1, so it cannot have produced the paper's results; it is flown and reported below.",
        "",
        "| # | claim (section) | " + " | ".join(r.label for r in rs) + " |",
        "|---|---|" + "---|" * len(rs),
    ]
    for c in claims:
        cells = [f"**{c.verdict(r).value}**" for r in rs]
        lines.append(f"| {c.number} | {c.claim} ({c.where}) | " + " | ".join(cells) + " |")
    lines += [
        "",
        "Verdicts are computed by `flatctl/studies/claims.py` from the data of this run by the criteria below "
        "(`flatctl.studies.claims.Criteria`, every threshold in one place); `results.json` gives each verdict "
        "with the numbers it rests on (`claims[i].readings[j]`).",
        "",
        "### Criteria",
        "",
        "| criterion | rule | derivation |",
        "|---|---|---|",
    ]
    for name, rule, why in criteria.describe(radius, run.experiment.config.dt_control):
        lines.append(f"| {name} | {rule} | {why} |")
    for c in claims:
        lines += ["", f"### Claim {c.number}: {c.claim}", "", f"*Test.* {c.criterion}", ""]
        shown: dict[tuple[str, str, str], list[str]] = {}
        for rv in c.readings:
            key = (rv.verdict.value, rv.why, _evidence(rv.evidence, run))
            shown.setdefault(key, []).append(rv.reading.label)
        for (verdict, why, ev), labels in shown.items():
            which = "every reading" if len(labels) == len(rs) else "; ".join(labels)
            ev = ev.rstrip(".")
            lines.append(f"- *{which}* — **{verdict}**: {why}.  {ev[:1].upper() + ev[1:]}.")
        for note in c.notes:
            lines.append(f"- {note}")
    return lines


def render_readme(run: PaperRun, claims: list[Claim], command: str, criteria: Criteria | None = None) -> str:
    """The report text (figures referenced from ``figures/``)."""
    criteria = Criteria() if criteria is None else criteria
    e = run.experiment
    p = e.params
    cfgs = run.configurations
    lines = [
        "# Reproduction of the paper's experiment",
        "",
        f"Generated by `{command}` — do not edit; rerun the command.  Numbers: `results.json`, `results.csv`.",
        "",
        "El Asslouj and Rastgoftar flew helices of angular speed w = 0 ... 2 rad/s (step 0.1) for T = 10 s in "
        "Gazebo with the Snap and Mellinger controllers at Delta t = 10 ms, with the poles of their Table "
        "'Used poles', and recorded the maximum tracking error delta and the breaking points.  flatctl flies the "
        f"same experiment in simulation (physics: {e.config.physics.name} plant; every configuration's sweep is one "
        "batch of vehicles).",
        "",
    ]
    lines += _claims_lines(run, claims, criteria)
    lines += [
        "",
        "## Set-up",
        "",
        "| quantity | value | source |",
        "|---|---|---|",
    ]
    for sym, val, unit, what in p.describe():
        src = {
            "s_max": "flatctl's choice (the paper gives none)",
            "rotors": "the paper's vehicle",
            "layout": "the paper's '+' formation (section Quadcopter Model)",
            "s_hover": "derived",
            "T/W": "derived",
        }.get(sym, "Table I")
        lines.append(f"| {sym} ({what}) | {val} {unit} | {src} |")
    lines += [
        f"| helix | r = [cos(w sigma_T), sin(w sigma_T), 0.1 sigma_T], T = {e.duration:g} s, w in "
        f"{{{', '.join(f'{w:g}' for w in e.omegas)}}} rad/s | eq. (sigma) |",
        f"| yaw reference | {_yaw_text(e.yaw)} | flatctl's choice (the paper does not state it); `--yaw` |",
        f"| controller period | {e.config.dt_control * 1e3:g} ms, zero-order hold | the paper's Delta t |",
        f"| physics | {e.config.physics.describe()} | `--plant {e.config.physics.name}` (the paper used Gazebo) |",
        f"| rotor allocation | {e.config.allocator.name}: clip each squared rotor speed to [0, s_max^2] | the paper's |",
        "| initial state | hover at r_T(0) with the reference's attitude | |",
        f"| breaking | \\|r - r_T\\| > {e.config.divergence.max_position_error:g} m, k_B . k < "
        f"{e.config.divergence.min_k_B_z:g}, a non-finite state, or a controller singularity | flatctl's choice |",
        "| delta | max over the control instants of \\|r - r_T\\| (up to the break) | |",
        "",
        "### Readings where the paper is silent or wrong",
        "",
        "- **Mellinger gain convention.**  The paper does not say whether its Mellinger gains absorb m and J.  "
        "`plant`: gains scaled so that the linearized loops have exactly the requested poles; `monic`: gains are the "
        "coefficients of the monic polynomial, unscaled (then the realized poles differ, see the table below).  Both "
        "are run.  For the Snap controller both readings give the same gains (its design model has no m or J).",
        "- **Snap law.**  As printed, the law has a sign error in r''' and omits the reference's snap and yaw "
        "acceleration (see `reports/derivations/README.md`).  `paper` runs it exactly as printed, "
        "`paper, jerk sign fixed` fixes only the sign, `corrected` is the derived law (flatctl's default).  "
        "`midpoint hold` is flatctl's option to hold the thrust of the middle of each 10 ms step.",
        "- **Complex poles for the Snap controller and the Mellinger position loop**: the paper says it tried them but "
        "tabulates none; flatctl uses -10 ± 3j (Snap) and -5 ± 3j (Mellinger position).",
        "",
        "## Configurations, gains and realized closed-loop poles",
        "",
        "| configuration | note | poles (requested; realized by the linearized loop) |",
        "|---|---|---|",
    ]
    for c in cfgs:
        lines.append(f"| {c.label} | {c.note} | {_poles(c.spec.gains(p).designs)} |")
    lines += [
        "",
        "Realized poles are the eigenvalues of the design loops with the gains applied.  A repeated root is printed "
        f"once with its multiplicity (×m) when its m computed values lie within {ROOT_SAFETY:g} eps^(1/m) "
        f"\\|lambda\\| of their mean (eps = {EPS:.2g}: an m-fold root computed in double precision spreads by about 2 eps^(1/m) "
        "\\|lambda\\|); `results.json` keeps the computed values.",
    ]
    causes = breaking_causes(run)
    lines += [
        "",
        "## Breaking points",
        "",
        "| configuration | breaking point w* [rad/s] | all runs above w* broken | how it broke | rotors saturated first at | "
        "w* without rotor bounds | hover loop: max Re λ [1/s] / sampled max \\|z\\| | "
        "delta growth below w* (delta ~ w^k) | delta just below w* [m] |",
        "|---|---|---|---|---|---|---|---|---|",
    ]
    for c in cfgs:
        sw, free = run.bounded[c.key], run.unbounded[c.key]
        bp, cause = sw.breaking_point, causes[c.key]
        k = growth_exponent(sw.omegas, sw.delta, sw.ok)
        hover = "-" if cause.hover is None else (
            f"{cause.hover.max_real:.3g} / {cause.hover.spectral_radius:.4g}"
            + (" (**unstable**)" if cause.unstable else "")
        )  # fmt: skip
        if not bp.broke:
            lines.append(
                f"| {c.label} | none up to {sw.omegas.max():g} | - | - | - | {_fmt_w(free.breaking_point)} | {hover} | "
                f"k = {k:.2f} | - |"
            )
            continue
        i = sw.index(bp.omega_star)
        fs = sw.result.first_saturation[i]
        below = sw.delta[i - 1] if i > 0 and sw.ok[i - 1] else float("nan")
        lines.append(
            f"| {c.label} | {bp.omega_star:g}{' †' if cause.horizon_artefact else ''} | "
            f"{'yes' if bp.monotone else 'no'} | {sw.result.reason(i)} | "
            f"{'never' if math.isnan(fs) else f't = {fs:.2f} s'} | {_fmt_w(free.breaking_point)} | {hover} | "
            f"{'-' if math.isnan(k) else f'k = {k:.2f}'} | {'-' if math.isnan(below) else f'{below:.2e}'} |"
        )
    artefacts = [causes[c.key] for c in cfgs if causes[c.key].horizon_artefact]
    unstable = [causes[c.key] for c in cfgs if causes[c.key].unstable]
    div = e.config.divergence.max_position_error
    lines += [
        "",
        f"Hover loop: the configuration linearized at hover (`flatctl.linearization.linearize`, the controller's "
        f"vehicle model, rotor limits inactive), continuous and sampled at {e.config.dt_control * 1e3:g} ms "
        f"(zero-order hold); unstable when the sampled loop, the one flown, has an eigenvalue \\|z\\| >= 1.  "
        f"{len(unstable)} of {len(cfgs)} configurations are linearly unstable at hover.",
    ]
    if artefacts:
        lines += [
            "",
            f"† **Finite-horizon artefact**: the run at w* broke without any rotor saturating, and the loop is "
            f"linearly unstable at hover.  Such a loop drifts from the start and 'breaks' when the error reaches "
            f"the {div:g} m threshold within T = {e.duration:g} s, so w* here depends on T and the threshold, not "
            "on the rotor bounds; a longer helix or a larger threshold moves it.  "
            + "; ".join(f"{run.config(a.key).label}: broke at t = {a.t_break:.2f} s" for a in artefacts)
            + ".",
        ]
    lines += [
        "",
        "## Maximum tracking error delta [m] for every w and configuration",
        "",
        "✗ t: the run broke at time t (see `results.csv` for how).",
        "",
        "| w [rad/s] | " + " | ".join(c.key for c in cfgs) + " |",
        "|---|" + "---|" * len(cfgs),
    ]
    for i, om in enumerate(e.omegas):
        lines.append(f"| {om:g} | " + " | ".join(_fmt_delta(run.bounded[c.key], i) for c in cfgs) + " |")
    lines += ["", "## Figures", ""]
    for name, caption in FIGURES.items():
        lines += [f"### {caption}", "", f"![{name}](figures/{name}.png)", ""]
    return "\n".join(lines).rstrip() + "\n"


def _figures_without_run(fig_dir: Path) -> list[Callable[[], object]]:
    """The figures that need no run (drawn while the sweeps fly)."""
    return [
        lambda: figures.pole_types(fig_dir / "pole_types.png"),
        lambda: figures.dataflow_snap(fig_dir / "dataflow_snap.png"),
        lambda: figures.dataflow_mellinger(fig_dir / "dataflow_mellinger.png"),
    ]


def _figures_of_run(run: PaperRun, fig_dir: Path) -> tuple[list[Callable[[], object]], list[Callable[[], object]]]:
    """The figures of the run (they need its sweeps only), in two shares of about equal drawing time."""
    keys = ["snap-corrected", "mellinger-complex-monic", "mellinger-complex-plant"]
    near_break = ["mellinger-real-plant", "mellinger-real-monic"]
    return (
        [
            lambda: figures.trajectory_3d(run, 0.5, keys, fig_dir / "trajectory_3d.png"),
            lambda: figures.rotor_speeds_near_break(run, near_break, fig_dir / "rotor_speeds.png"),
        ],
        [
            lambda: figures.trajectory_components(run, 0.5, keys, fig_dir / "components.png"),
            lambda: figures.tracking_error(run, fig_dir / "tracking_error.png"),
        ],
    )


def _draw_all(jobs: Sequence[Callable[[], object]], report) -> None:
    """Draw ``jobs`` in a forked process; send None, or the traceback of the failure."""
    import sys

    # the parent's progress bar may have replaced the streams (and hold their lock at the fork)
    sys.stdout, sys.stderr = sys.__stdout__, sys.__stderr__
    try:
        for job in jobs:
            job()
        report.send(None)
    except BaseException:  # noqa: BLE001 - the parent raises it (one line, or the traceback with --debug)
        import traceback

        report.send(traceback.format_exc())
    finally:
        report.close()


#: Longest wait for a figure worker [s] (its figures take seconds; then it is stopped and the report fails).
FIGURE_TIMEOUT = 600.0


class FigureWorker:
    """Figure jobs drawn in a forked copy of this process (the run inherited, not pickled), or here.

    matplotlib draws one figure on one core and savefig is most of a report's wall time; the paper's
    figures are independent, so they are drawn beside the main work: the figures that need no run
    while the sweeps fly, then the run's figures in two shares while this process linearizes the
    configurations, flies the matched pairs and checks the claims.  Each figure's bytes do not depend on the
    process that draws it (fixed metadata, the same rc settings).  Without ``fork`` (not Linux) or
    with one core the jobs run here, one after the other.

    Parameters
    ----------
    jobs : sequence of callable
        Called without arguments, in order (each draws and saves figures).
    """

    def __init__(self, jobs: Sequence[Callable[[], object]]) -> None:
        import multiprocessing
        import os
        import sys

        self._proc = self._recv = None
        if not (sys.platform.startswith("linux") and len(os.sched_getaffinity(0)) > 1):
            for job in jobs:
                job()
            return
        ctx = multiprocessing.get_context("fork")
        self._recv, send = ctx.Pipe(duplex=False)
        self._proc = ctx.Process(target=_draw_all, args=(jobs, send), daemon=True)
        self._proc.start()
        send.close()

    def wait(self) -> None:
        """Wait for the figures; raise RuntimeError with the worker's traceback if one failed."""
        if self._proc is None:
            return
        try:
            failure = self._recv.recv() if self._recv.poll(FIGURE_TIMEOUT) else f"no answer in {FIGURE_TIMEOUT:g} s"
        except EOFError:
            failure = "the figure process ended without a word"
        if failure is not None:
            self.cancel()
            raise RuntimeError(f"drawing a figure failed:\n{failure}")
        self._proc.join()
        self._proc = None

    def cancel(self) -> None:
        """Stop the worker (the report failed elsewhere)."""
        if self._proc is not None:
            self._proc.terminate()
            self._proc.join()
            self._proc = None


def reproduce(
    out_dir: Path,
    experiment: PaperExperiment = PaperExperiment(),
    command: str = COMMAND,
    progress: Callable[[str], None] | None = None,
    executor: Executor | None = None,
) -> ReproduceSummary:
    """Run the experiment and write the report folder ``out_dir`` (claimed before the run starts).

    ``executor``: where the batches fly (default this process; a Dask cluster gives the same bytes).
    """
    out_dir = Path(out_dir)
    with write_report(out_dir, "paper") as staging, staging() as tmp:
        fig_dir = tmp / "figures"
        fig_dir.mkdir()
        drawing = [FigureWorker(_figures_without_run(fig_dir))]  # forked before any numba thread starts

        def draw_sweeps(sweeps: PaperRun) -> None:  # while this process linearizes and checks the claims
            drawing.extend(FigureWorker(share) for share in _figures_of_run(sweeps, fig_dir))

        try:
            run = run_paper(experiment, progress=progress, executor=executor, on_sweeps=draw_sweeps)
            criteria = Criteria()
            claims = check_claims(run, criteria)
            for d in drawing:
                d.wait()
        finally:
            for d in drawing:
                d.cancel()
        if progress:
            progress("figures")
        (tmp / "results.json").write_text(
            json.dumps(_results_json(run, claims, command, criteria), indent=1, allow_nan=False) + "\n"
        )
        (tmp / "results.csv").write_text(_results_csv(run))
        (tmp / "README.md").write_text(render_readme(run, claims, command, criteria))
    return ReproduceSummary(out_dir, run, claims)


@click.command("paper")
@report_options("paper", "paper-quick")
@click.option("--quick", is_flag=True, help="A few helix speeds (0, 0.5, 1, 1.5) instead of the paper's 21.")
@click.option(
    "--yaw",
    type=click.Choice(["constant", "tangent"]),
    default="constant",
    show_default=True,
    help="Helix yaw reference: psi_T = 0, or facing the direction of travel.",
)
@click.option(
    "--max-error",
    type=click.FloatRange(min=0, min_open=True),
    default=2.0,
    show_default=True,
    help="Divergence threshold on |r - r_T| [m] (a run beyond it has broken).",
)
@click.option(
    "--plant",
    "plant_name",
    type=click.Choice(["builtin", "mujoco"]),
    default="builtin",
    show_default=True,
    help="Physics engine: flatctl's RK4 (builtin) or MuJoCo (the mujoco extra).",
)
@dask_option
def command(out, quiet, debug, quick, yaw, max_error, plant_name, dask_address, dask_timeout) -> None:
    """Reproduce the paper: helix sweep, breaking points, figures and the claims table."""
    import dataclasses

    from flatctl.simulation import DivergenceCriteria, SimConfig
    from flatctl.studies.paper import paper_configurations
    from flatctl.trajectories import ConstantYaw, TangentYaw

    def build():
        from flatctl.cli.options import make_plant

        base = PaperExperiment.quick() if quick else PaperExperiment()
        config = SimConfig(
            plant=make_plant(plant_name), divergence=DivergenceCriteria(max_position_error=max_error), record=True
        )
        return dataclasses.replace(base, config=config, yaw=TangentYaw() if yaw == "tangent" else ConstantYaw())

    experiment = run_command(debug, build)
    target = out if out is not None else default_out("paper-quick" if quick else "paper")
    run_command(debug, lambda: ReportFolder.check(target, "paper"))  # before the progress bar and the Dask client
    executor = run_command(debug, lambda: make_executor(dask_address, dask_timeout, debug))
    cmd = COMMAND + (" --quick" if quick else "")
    if out is not None and Path(out).resolve() != default_out("paper-quick" if quick else "paper").resolve():
        cmd += f" --out {out}"
    cmd += f" --plant {plant_name}" if plant_name != "builtin" else ""
    cmd += f" --yaw {yaw}" if yaw != "constant" else ""
    cmd += f" --max-error {max_error:g}" if max_error != 2.0 else ""
    n_steps = 2 * len(paper_configurations()) + 3  # sweeps, linearizations, matched bandwidth, figures
    with progress_bar(
        n_steps, f"{len(experiment.omegas)} helix speeds x {len(paper_configurations())} configurations", quiet
    ) as step:
        summary = run_command(
            debug, lambda: reproduce(target, experiment, command=cmd, progress=step, executor=executor)
        )
    for c in summary.claims:
        counts = Counter(r.verdict.value for r in c.readings)
        tally = ", ".join(f"{v} {n}" for v, n in sorted(counts.items()))
        click.echo(f"claim {c.number}: {tally} of {len(c.readings)} readings — {c.claim}")
    click.echo(f"report: {summary.out_dir / 'README.md'}")


if __name__ == "__main__":
    command(prog_name="python -m analysis.paper")
