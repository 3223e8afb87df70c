"""The report of the saturation study (``reports/saturation/``): ``README.md``, figures, ``saturation.json``.

Run: ``python -m analysis saturation`` (or ``flatctl saturation``).  Every number and every
finding sentence of the README is computed here from a
:class:`~flatctl.studies.saturation.SaturationStudy`; nothing is typed in by hand.
"""

from __future__ import annotations

import json
import math
from collections.abc import Sequence
from pathlib import Path

import click
import numpy as np

from analysis._report import default_out, json_number, report_options, run_command, table, write_report
from flatctl.cli.options import dask_option, make_executor
from flatctl.cli.progress import progress_bar
from flatctl.controllers.gains import GainConvention
from flatctl.controllers.specs import MellingerSpec, SnapSpec
from flatctl.simulation import VehicleStatus
from flatctl.studies.saturation import ControllerCase, SaturationStudy, Sweep
from flatctl.studies.sweep import NO_BREAK, BreakingPoint

__all__ = ["COMMAND", "command", "findings", "render"]

#: The command that regenerates the committed report.
COMMAND = "flatctl saturation"
#: Tracking tolerance [m] of the "tracked up to" figure: the largest omega up to which every run
#: of the sweep is OK with delta <= this (a run can stay OK, |r - r_T| < 2 m, and track poorly).
TRACKING_TOLERANCE = 0.01

_STYLES = ("-", "--")
_COLORS = ("tab:gray", "tab:blue", "tab:green", "tab:orange", "tab:red", "tab:purple", "tab:brown", "tab:pink")


# --------------------------------------------------------------------------- helpers
def _fmt_omega(x: float | None) -> str:
    return "none" if x is None else f"{x:.2f}".rstrip("0").rstrip(".") if x != 0 else "0"


def _bp_cell(bp: BreakingPoint) -> str:
    if not bp.broke:
        return "none"
    return _fmt_omega(bp.omega_star) + ("" if bp.monotone else "*")


def _table(header: Sequence[str], rows: Sequence[Sequence[str]]) -> list[str]:
    """The shared Markdown table, followed by a blank line."""
    return [*table(header, rows), ""]


def _base_cases(study: SaturationStudy) -> list[ControllerCase]:
    return [c for c in study.spec.cases if c.anti_windup.value == "none"]


def _is_plant(case: ControllerCase) -> bool:
    return isinstance(case.spec, MellingerSpec) and case.spec.convention is GainConvention.PLANT


def _key(bp: BreakingPoint) -> float:
    return bp.omega_star


def _unbounded(study: SaturationStudy, case: ControllerCase, allocator_name: str | None) -> Sweep:
    """Unbounded sweep: bidirectional (allocator None) or unidirectional with the named allocator."""
    for s in study.unbounded:
        if s.case != case:
            continue
        if allocator_name is None and s.bidirectional:
            return s
        if allocator_name is not None and not s.bidirectional and s.allocator.name == allocator_name:
            return s
    raise KeyError(f"no unbounded sweep for {case.label}, {allocator_name}")


def _first_fail_within(sweep: Sweep, omega_max: float) -> BreakingPoint:
    bp = sweep.breaking[0]
    if bp.broke and bp.omega_star <= omega_max + 1e-12:
        return bp
    return BreakingPoint(NO_BREAK, VehicleStatus.OK, math.nan, False, True, (), None)


def _delta_last_ok(sweep: Sweep, j: int) -> tuple[float | None, float | None]:
    """(omega, delta [m]) of the largest OK omega below omega* (or of the sweep) at grid row j."""
    bp = sweep.breaking[j]
    ok = np.flatnonzero(sweep.status[j] == VehicleStatus.OK)
    if bp.broke:
        ok = ok[sweep.omegas[ok] < bp.omega_star]
    if ok.size == 0:
        return None, None
    i = int(ok[-1])
    return float(sweep.omegas[i]), float(sweep.delta[j, i])


def _delta_text(sweep: Sweep, j: int) -> str:
    w, d = _delta_last_ok(sweep, j)
    return "-" if w is None else f"{d:.3g} m at {_fmt_omega(w)}"


def _tracked_up_to(study: SaturationStudy, case: ControllerCase, allocator, tol: float = TRACKING_TOLERANCE):
    """Largest omega [rad/s] up to which every run at the default s_max (unidirectional) is OK with
    delta <= tol, on the fine sweep when there is one; None if not even the first."""
    sweep = next((s for s in study.approach if s.case == case and s.allocator == allocator), None)
    j = 0
    if sweep is None:
        sweep, j = study.sweep(case, allocator), study.spec.default_index
    good = (sweep.status[j] == VehicleStatus.OK) & (sweep.delta[j] <= tol)
    bad = np.flatnonzero(~good)
    n = good.size if bad.size == 0 else int(bad[0])
    return None if n == 0 else float(sweep.omegas[n - 1])


def _compare(a: BreakingPoint, b: BreakingPoint) -> int:
    """+1 if a breaks later than b (or not at all), -1 earlier, 0 same."""
    ka, kb = _key(a), _key(b)
    return 0 if ka == kb else (1 if ka > kb else -1)


# --------------------------------------------------------------------------- findings
def findings(study: SaturationStudy) -> list[str]:
    """The findings, as sentences computed from the study (with numbers)."""
    spec = study.spec
    k = spec.default_index
    clamp = spec.allocators[0]
    out: list[str] = []
    s_def = spec.s_max[k]
    tw_def = spec.thrust_to_weight(s_def)
    w_max = spec.omegas[-1]

    # 1. clamp versus best at the default s_max
    parts = []
    for case in _base_cases(study):
        bc = study.sweep(case, clamp).breaking[k]
        best = study.best_allocator(case)
        bb = study.sweep(case, best).breaking[k]
        sc, sb = study.sweep(case, clamp), study.sweep(case, best)
        if best == clamp:
            parts.append(
                f"{case.label}: {_bp_cell(bc)} with {clamp.name} (no strategy does better; delta = "
                f"{_delta_text(sc, k)})"
            )
        else:
            parts.append(
                f"{case.label}: {_bp_cell(bc)} with {clamp.name} (delta = {_delta_text(sc, k)}), "
                f"{_bp_cell(bb)} with {best.name} (delta = {_delta_text(sb, k)})"
            )
    out.append(
        f"At the default s_max = {s_def:g} rad/s (T/W {tw_def:.2f}), unidirectional rotors, the breaking point "
        f"omega* [rad/s] (none: every run up to {w_max:g} rad/s is OK; delta: the tracking error of the largest "
        f"OK omega below omega*) is " + "; ".join(parts) + "."
    )

    # 1b. tracking within tolerance
    parts = []
    for case in _base_cases(study):
        cells = [f"{a.name} {_fmt_omega(_tracked_up_to(study, case, a))}" for a in spec.allocators]
        parts.append(f"{case.label}: " + ", ".join(cells))
    out.append(
        f"Staying OK is not tracking: at the default s_max the largest omega up to which every run tracks within "
        f"{TRACKING_TOLERANCE * 100:g} cm is " + "; ".join(parts) + " (rad/s; none: not even omega = 0)."
    )

    # 2. which allocator helps, over the whole grid (unidirectional, cases without anti-windup)
    finite_grid = range(len(spec.s_max))
    for alloc in spec.allocators[1:]:
        up = down = same = 0
        for case in _base_cases(study):
            a = study.sweep(case, alloc)
            c = study.sweep(case, clamp)
            for j in finite_grid:
                r = _compare(a.breaking[j], c.breaking[j])
                up += r > 0
                down += r < 0
                same += r == 0
        total = up + down + same
        out.append(
            f"{alloc.name} versus {clamp.name} (unidirectional, {len(_base_cases(study))} controllers x "
            f"{len(spec.s_max)} s_max = {total} configurations): omega* higher in {up}, lower in {down}, "
            f"equal in {same}."
        )

    # 3. breaks that removing the rotor bounds does not move
    for case in _base_cases(study):
        ub = _unbounded(study, case, None).breaking[0]
        stars = {
            study.sweep(case, a, bi).breaking[j].omega_star
            for a in spec.allocators
            for bi in spec.rotor_kinds
            for j in finite_grid
        }
        finite = [x for x in stars if x != NO_BREAK]
        at_default = study.sweep(case, clamp).breaking[k]
        if not ub.broke or not at_default.broke or ub.omega_star > at_default.omega_star:
            continue
        sat = [
            study.sweep(case, a).breaking[j].saturated_before_break
            for a in spec.allocators
            for j in finite_grid
            if study.sweep(case, a).breaking[j].broke
        ]
        text = (
            f"{case.label} breaks at omega* in {{{', '.join(_fmt_omega(x) for x in sorted(finite))}}} rad/s over every "
            f"s_max, allocation and rotor kind ({_bp_cell(at_default)} with {clamp.name} at the default s_max), and at "
            f"{_bp_cell(ub)} rad/s with no rotor bound at all (bidirectional, s_max = inf; {ub.status.label}): "
            f"removing the bounds does not move the break, so rotor saturation is not its cause (a rotor was on a "
            f"bound at or before the break in {sum(sat)} of its {len(sat)} unidirectional breaking runs)."
        )
        if isinstance(case.spec, MellingerSpec):
            designs = case.spec.gains(spec.base).designs
            pos = designs[0].realized
            att = designs[1].realized
            text += f" Its realized poles: position {_poles(pos)}, attitude (body x) {_poles(att)} [1/s]."
        out.append(text)

    # 3b. omega* against s_max: non-monotone
    dec = []
    for sw in study.sweeps:
        keys = [b.omega_star for b in sw.breaking]
        drops = [j for j in range(1, len(keys)) if keys[j] < keys[j - 1]]
        if drops:
            dec.append((sw, drops[0]))
    if dec:
        sw, j = dec[0]
        out.append(
            f"A larger s_max does not always help: in {len(dec)} of {len(study.sweeps)} (controller, allocation, rotor "
            f"kind) sweeps omega* drops somewhere as s_max grows (e.g. {sw.case.label}, {sw.allocator.name}, "
            f"{sw.rotors}: omega* = {_bp_cell(sw.breaking[j - 1])} at s_max = {sw.s_max[j - 1]:.4g} rad/s but "
            f"{_bp_cell(sw.breaking[j])} at {sw.s_max[j]:.4g} rad/s)."
        )
    else:
        out.append(f"omega* never decreases as s_max grows, in all {len(study.sweeps)} sweeps.")

    # 4. bidirectional versus unidirectional at equal s_max
    up = down = same = 0
    for case in _base_cases(study):
        for alloc in spec.allocators:
            if True not in spec.rotor_kinds or False not in spec.rotor_kinds:
                continue
            u = study.sweep(case, alloc, False)
            b = study.sweep(case, alloc, True)
            for j in finite_grid:
                r = _compare(b.breaking[j], u.breaking[j])
                up += r > 0
                down += r < 0
                same += r == 0
    if up + down + same:
        out.append(
            f"Bidirectional rotors at the same s_max (all allocations, controllers without anti-windup, "
            f"{up + down + same} configurations): omega* higher in {up}, lower in {down}, equal in {same}."
        )

    # 5. anti-windup
    snap_cases = [c for c in spec.cases if isinstance(c.spec, SnapSpec)]
    base_snap = [c for c in snap_cases if c.anti_windup.value == "none"]
    if base_snap:
        ref = base_snap[0]
        for case in snap_cases:
            if case is ref or case.anti_windup.value == "none":
                continue
            up = down = same = 0
            for alloc in spec.allocators:
                for bi in spec.rotor_kinds:
                    a = study.sweep(case, alloc, bi)
                    c = study.sweep(ref, alloc, bi)
                    for j in finite_grid:
                        r = _compare(a.breaking[j], c.breaking[j])
                        up += r > 0
                        down += r < 0
                        same += r == 0
            out.append(
                f"Snap anti-windup '{case.anti_windup.value}' versus none ({up + down + same} configurations: "
                f"allocations x rotor kinds x s_max): omega* higher in {up}, lower in {down}, equal in {same}."
            )

    # 6. non-monotone breaking
    nm = [(s, j) for s in study.sweeps for j in finite_grid if not s.breaking[j].monotone]
    total = len(study.sweeps) * len(spec.s_max)
    if nm:
        ex = nm[0]
        bp = ex[0].breaking[ex[1]]
        out.append(
            f"Breaking is not monotone in omega in {len(nm)} of {total} sweeps: some run above omega* is OK again "
            f"(e.g. {ex[0].case.label}, {ex[0].allocator.name}, {ex[0].rotors}, s_max = {ex[0].s_max[ex[1]]:.4g} rad/s:"
            f" omega* = {_fmt_omega(bp.omega_star)}, OK again at {', '.join(_fmt_omega(w) for w in bp.recovered)})."
        )
    else:
        out.append(f"Breaking is monotone in omega in all {total} sweeps.")

    # 7. saturation involvement of the breaks (unidirectional, all cases and allocators)
    brk = [s.breaking[j] for s in study.sweeps if not s.bidirectional for j in finite_grid if s.breaking[j].broke]
    satb = sum(b.saturated_before_break for b in brk)
    non_plant = [
        s.breaking[j]
        for s in study.sweeps
        if not s.bidirectional and not _is_plant(s.case)
        for j in finite_grid
        if s.breaking[j].broke
    ]
    out.append(
        f"In {satb} of {len(brk)} unidirectional breaking runs a rotor sat on a bound at or before the break; "
        f"without the plant-scaled Mellinger variants, in {sum(b.saturated_before_break for b in non_plant)} of "
        f"{len(non_plant)}."
    )

    # 8. the paper's claim: no rotor bounds
    parts = []
    for case in _base_cases(study):
        ub = _unbounded(study, case, None)
        within = _first_fail_within(ub, w_max)
        ext = ub.breaking[0]
        txt = (
            f"{case.label}: "
            + ("no breaking point" if not within.broke else f"breaks at {_bp_cell(within)}")
            + f" within omega <= {w_max:g}"
        )
        if not within.broke:
            txt += (
                f" (first failure of the extended sweep to {ub.omegas[-1]:g}: {_bp_cell(ext)})"
                if ext.broke
                else f" (none up to {ub.omegas[-1]:g} either)"
            )
        parts.append(txt)
    out.append("Without rotor bounds (bidirectional, s_max = inf) " + "; ".join(parts) + ".")

    parts = []
    for case in _base_cases(study):
        cells = []
        for alloc in spec.allocators:
            ub = _unbounded(study, case, alloc.name)
            cells.append(f"{alloc.name} {_bp_cell(_first_fail_within(ub, w_max))}")
        parts.append(f"{case.label}: " + ", ".join(cells))
    out.append(
        f"With only the lower bound (unidirectional, s_max = inf) the breaking points within omega <= {w_max:g} are "
        + "; ".join(parts)
        + "."
    )
    return out


def _none_last(x):
    return math.inf if x is None else x


def _poles(values) -> str:
    parts = []
    for z in values:
        z = complex(z)
        parts.append(f"{z.real:.3g}" if abs(z.imag) < 1e-9 else f"{z.real:.3g}{z.imag:+.3g}j")
    return "(" + ", ".join(parts) + ")"


def _pairwise(study: SaturationStudy) -> list[str]:
    """Table: for each ordered pair of allocators, in how many configurations omega* is higher."""
    spec = study.spec
    allocs = spec.allocators
    rows = []
    for a in allocs:
        row = [a.name]
        for b in allocs:
            if a == b:
                row.append("-")
                continue
            n = total = 0
            for case in _base_cases(study):
                for bi in spec.rotor_kinds:
                    sa, sb = study.sweep(case, a, bi), study.sweep(case, b, bi)
                    for j in range(len(spec.s_max)):
                        total += 1
                        n += _compare(sa.breaking[j], sb.breaking[j]) > 0
            row.append(f"{n}/{total}")
        rows.append(row)
    return _table(["row higher than column"] + [a.name for a in allocs], rows)


def _trace_row(tr, params) -> list[str]:
    """Summary of a recorded run: saturation share, bounds violated by the request, role of the yaw torque."""
    from flatctl.vehicle.rotors import unmix

    res = tr.result
    rec = res.recording
    kk = rec.s.shape[0] if math.isnan(res.t_break[0]) else int(np.searchsorted(res.t, res.t_break[0]))
    kk = max(1, min(kk, rec.s.shape[0]))
    p_prm = params.replace(s_max=tr.s_max, bidirectional=tr.bidirectional)
    lo = -(p_prm.s_max**2) if tr.bidirectional else 0.0
    hi = p_prm.s_max**2
    sat = rec.saturated[:kk, 0].any(axis=1)
    p, tau = rec.p_cmd[:kk, 0], rec.tau_cmd[:kk, 0]
    u_req = unmix(p, tau, p_prm)
    no_yaw = tau.copy()
    no_yaw[:, 2] = 0.0
    u_ny = unmix(p, no_yaw, p_prm)
    n_sat = int(sat.sum())

    def share(mask) -> str:
        return "-" if n_sat == 0 else f"{100 * float(np.mean(mask[sat])):.0f} %"

    return [
        tr.case.label,
        tr.allocator.name,
        _fmt_omega(tr.omega),
        res.reason(0),
        f"{100 * res.saturation_fraction[0]:.0f} %",
        "-" if math.isnan(res.first_saturation[0]) else f"{res.first_saturation[0]:.2f}",
        f"{float(rec.s[:kk, 0].min()):.0f} .. {float(rec.s[:kk, 0].max()):.0f}",
        share((u_req > hi).any(axis=1)),
        share((u_req < lo).any(axis=1)),
        share(((u_ny >= lo) & (u_ny <= hi)).all(axis=1)),
    ]


# --------------------------------------------------------------------------- figures
def _drawable(sweeps: Sequence[Sweep]) -> bool:
    """A panel has something to show: some sweep has two OK runs (a line)."""
    return any(int(np.sum(s.status[0] == VehicleStatus.OK)) >= 2 for s in sweeps)


def _not_drawn(cases: Sequence[tuple[ControllerCase, Sequence[Sweep]]]) -> str:
    """Caption text for the cases left out of a figure (no OK run to draw but omega = 0)."""
    parts = []
    for case, sweeps in cases:
        first = min(s.breaking[0].omega_star for s in sweeps)
        parts.append(f"{case.label} (every run from omega = {_fmt_omega(first)} rad/s broke)")
    return "not drawn: " + "; ".join(parts) if parts else ""


def _figures(study: SaturationStudy, out: Path) -> dict[str, str]:
    from flatctl.plots import figure_style

    with figure_style():
        return _draw_figures(study, out)


def _draw_figures(study: SaturationStudy, out: Path) -> dict[str, str]:
    import matplotlib.pyplot as plt

    from flatctl.plots import legend_below, plot_rotor_speeds, save_figure

    spec = study.spec
    files: dict[str, str] = {}
    tw = np.array([spec.thrust_to_weight(s) for s in spec.s_max])
    w_top = spec.omegas[-1] + 0.15
    w_step = spec.omegas[1] - spec.omegas[0] if len(spec.omegas) > 1 else 0.1

    # 1. omega* versus thrust-to-weight
    cases = spec.cases
    ncol = 4 if len(cases) > 4 else len(cases)
    nrow = math.ceil(len(cases) / ncol)
    fig, axes = plt.subplots(nrow, ncol, figsize=(4.2 * ncol, 3.6 * nrow), squeeze=False, sharey=True)
    for ax, case in zip(axes.ravel(), cases, strict=False):
        for ai, alloc in enumerate(spec.allocators):
            for bi in spec.rotor_kinds:
                sw = study.sweep(case, alloc, bi)
                y = np.array([w_top if not b.broke else b.omega_star for b in sw.breaking])
                jitter = (ai - (len(spec.allocators) - 1) / 2) * 0.012 * w_step / 0.1
                ax.plot(
                    tw,
                    y + jitter,
                    _STYLES[int(bi)],
                    color=_COLORS[ai % len(_COLORS)],
                    marker="s" if bi else "o",
                    ms=3,
                    lw=1.2,
                    label=f"{alloc.name}, {sw.rotors}",
                )
                nm = [i for i, b in enumerate(sw.breaking) if not b.monotone]
                if nm:
                    ax.plot(tw[nm], y[nm] + jitter, "x", color=_COLORS[ai % len(_COLORS)], ms=7)
        ax.axvline(spec.thrust_to_weight(spec.base.s_max), color="k", lw=0.6, ls=":")
        ax.axhline(w_top, color="k", lw=0.5, alpha=0.4)
        ax.set_title(case.label)
        ax.set_xlabel("thrust-to-weight 4 k_F s_max^2 / (m g) [-]")
        ax.set_ylim(-0.05, w_top + 0.1)
    for ax in axes[:, 0]:
        ax.set_ylabel("breaking point omega* [rad/s]")
    for ax in axes.ravel()[len(cases) :]:
        ax.axis("off")
    legend_below(fig, axes.ravel()[:1], ncol=5, frameon=False)
    fig.suptitle(
        f"Breaking point versus rotor bound (top line: no break up to {spec.omegas[-1]:g} rad/s; "
        "x: non-monotone; dotted: default s_max)"
    )
    save_figure(fig, out / "breaking_point_vs_s_max")
    files["breaking_point_vs_s_max"] = "breaking_point_vs_s_max.png"

    # 2. rotor speeds at the breaking point
    traces = study.traces
    if traces:
        by_case: dict[int, list] = {}
        for tr in traces:
            by_case.setdefault(spec.cases.index(tr.case), []).append(tr)
        rows = sorted(by_case)
        fig, axes = plt.subplots(len(rows), 2, figsize=(13, 3.2 * len(rows)), squeeze=False)
        for r, ci in enumerate(rows):
            for c in range(2):
                ax = axes[r, c]
                if c >= len(by_case[ci]):
                    ax.axis("off")
                    ax.text(
                        0.5,
                        0.5,
                        f"{by_case[ci][0].allocator.name} is also the best strategy",
                        ha="center",
                        transform=ax.transAxes,
                    )
                    continue
                tr = by_case[ci][c]
                plot_rotor_speeds(ax, tr.result, 0, tr.s_max, tr.bidirectional)
                ax.set_title(f"{tr.case.label}, {tr.allocator.name}\nomega = {tr.omega:g} rad/s: {tr.result.reason(0)}")
        legend_below(fig, ncol=7)
        fig.suptitle(
            f"Rotor speeds at the breaking point, s_max = {spec.base.s_max:g} rad/s (left: clamp; right: best strategy)"
        )
        save_figure(fig, out / "rotor_speeds_at_breaking_point")
        files["rotor_speeds_at_breaking_point"] = "rotor_speeds_at_breaking_point.png"

    # 3. delta approaching omega*
    if study.approach:
        acases = []
        for s in study.approach:
            if s.case not in acases:
                acases.append(s.case)
        by_case = {c: [x for x in study.approach if x.case == c] for c in acases}
        drawn = [c for c in acases if _drawable(by_case[c])]
        note = _not_drawn([(c, by_case[c]) for c in acases if c not in drawn])
        ncol = min(3, len(drawn))
        nrow = math.ceil(len(drawn) / ncol)
        fig, axes = plt.subplots(nrow, ncol, figsize=(4.8 * ncol, 3.8 * nrow + 0.8), squeeze=False, sharex=True)
        for ax, case in zip(axes.ravel(), drawn, strict=False):
            for ai, alloc in enumerate(spec.allocators):
                s = next(x for x in by_case[case] if x.allocator == alloc)
                ok = s.status[0] == VehicleStatus.OK
                d = np.where(ok, s.delta[0], np.nan)
                color = _COLORS[ai % len(_COLORS)]
                ax.semilogy(s.omegas, d, ".-", color=color, lw=1.2, ms=2.5, label=alloc.name)
                bp = s.breaking[0]
                if bp.broke:
                    ax.axvline(bp.omega_star, color=color, lw=0.8, ls=":")
            ax.set_title(case.label)
            ax.set_xlim(spec.approach_omegas[0] - 0.05, spec.approach_omegas[-1] + 0.05)
            ax.set_xlabel("helix omega [rad/s]")
            ax.set_ylabel("delta = max |r - r_T| [m]")
        for ax in axes.ravel()[len(drawn) :]:
            ax.axis("off")
        legend_below(fig, axes.ravel()[:1], ncol=5)
        fig.suptitle(
            f"Tracking error of the runs that stay OK (fine sweep, s_max = {spec.base.s_max:g} rad/s, "
            "unidirectional; dotted: first failure)" + (f"\n{note}" if note else "")
        )
        save_figure(fig, out / "delta_approach")
        files["delta_approach"] = "delta_approach.png"

    # 4. unbounded rotors
    if study.unbounded:
        ucases = _base_cases(study)
        series_of = {}
        for case in ucases:
            series = [(_unbounded(study, case, None), "k", "bidirectional, s_max = inf", 2.0)]
            for ai, alloc in enumerate(spec.allocators):
                series.append(
                    (
                        _unbounded(study, case, alloc.name),
                        _COLORS[ai % len(_COLORS)],
                        f"unidirectional, s_max = inf, {alloc.name}",
                        1.0,
                    )
                )
            series_of[case] = series
        drawn = [c for c in ucases if _drawable([x[0] for x in series_of[c]])]
        note = _not_drawn([(c, [x[0] for x in series_of[c]]) for c in ucases if c not in drawn])
        ncol = min(3, len(drawn))
        nrow = math.ceil(len(drawn) / ncol)
        fig, axes = plt.subplots(nrow, ncol, figsize=(4.8 * ncol, 3.8 * nrow + 1.0), squeeze=False, sharex=True)
        for ax, case in zip(axes.ravel(), drawn, strict=False):
            for s, color, label, lw in series_of[case]:
                ok = s.status[0] == VehicleStatus.OK
                ax.semilogy(s.omegas, np.where(ok, s.delta[0], np.nan), ".-", color=color, lw=lw, ms=3, label=label)
                if s.breaking[0].broke:
                    ax.axvline(s.breaking[0].omega_star, color=color, lw=0.8, ls=":")
            ax.axvline(spec.omegas[-1], color="k", lw=0.5, alpha=0.5)
            ax.set_xlim(spec.unbounded_omegas[0] - 0.1, spec.unbounded_omegas[-1] + 0.1)
            ax.set_title(case.label)
            ax.set_xlabel("helix omega [rad/s]")
            ax.set_ylabel("delta = max |r - r_T| [m]")
        for ax in axes.ravel()[len(drawn) :]:
            ax.axis("off")
        legend_below(fig, axes.ravel()[:1], ncol=3)
        fig.suptitle(
            f"No upper rotor bound: delta of the OK runs (dotted: first failure; grey: end of the "
            f"{spec.omegas[-1]:g} rad/s sweep)" + (f"\n{note}" if note else "")
        )
        save_figure(fig, out / "unbounded_rotors")
        files["unbounded_rotors"] = "unbounded_rotors.png"
    return files


# --------------------------------------------------------------------------- data
def _num(x):
    return json_number(x, digits=6)


def _arr(a: np.ndarray):
    return [[_num(v) for v in row] for row in np.atleast_2d(a)]


def _bp_json(bp: BreakingPoint) -> dict:
    return {
        "omega_star": bp.omega_star if bp.broke else None,
        "status": bp.status.label,
        "t_break": _num(bp.t_break),
        "saturated_before_break": bp.saturated_before_break,
        "monotone": bp.monotone,
        "recovered": list(bp.recovered),
        "last_ok": bp.last_ok,
    }


def _sweep_json(s: Sweep) -> dict:
    return {
        "controller": s.case.label,
        "description": s.case.description,
        "allocator": s.allocator.name,
        "rotors": s.rotors,
        "s_max": [_num(x) for x in s.s_max],
        "omegas": [float(x) for x in s.omegas],
        "status": [[int(v) for v in row] for row in s.status],
        "delta": _arr(s.delta),
        "t_break": _arr(s.t_break),
        "saturation_fraction": _arr(s.saturation_fraction),
        "first_saturation": _arr(s.first_saturation),
        "breaking": [_bp_json(b) for b in s.breaking],
    }


def _data(study: SaturationStudy) -> dict:
    spec = study.spec
    return {
        "format": "flatctl saturation study v1",
        "command": COMMAND,
        "units": {
            "omega": "rad/s",
            "s_max": "rad/s",
            "delta": "m",
            "t_break": "s",
            "first_saturation": "s",
            "saturation_fraction": "-",
        },
        "status_codes": {int(s): s.label for s in VehicleStatus},
        "spec": {
            "omegas": list(spec.omegas),
            "s_max": list(spec.s_max),
            "thrust_to_weight": [round(spec.thrust_to_weight(s), 4) for s in spec.s_max],
            "default_s_max": spec.base.s_max,
            "duration": spec.duration,
            "dt_control": spec.dt_control,
            "dt_physics": spec.dt_physics,
            "max_position_error": spec.divergence.max_position_error,
            "min_k_B_z": spec.divergence.min_k_B_z,
            "cases": [c.description for c in spec.cases],
            "allocators": [a.name for a in spec.allocators],
            "rotor_kinds": list(spec.rotor_kinds),
            "approach_omegas": list(spec.approach_omegas),
            "unbounded_omegas": list(spec.unbounded_omegas),
        },
        "sweeps": [_sweep_json(s) for s in study.sweeps],
        "approach": [_sweep_json(s) for s in study.approach],
        "unbounded": [_sweep_json(s) for s in study.unbounded],
        "traces": [
            {
                "controller": t.case.label,
                "allocator": t.allocator.name,
                "omega": t.omega,
                "s_max": t.s_max,
                "status": t.result.reason(0),
                "delta": _num(t.result.delta[0]),
                "saturation_fraction": _num(t.result.saturation_fraction[0]),
            }
            for t in study.traces
        ],
    }


# --------------------------------------------------------------------------- README
def _readme(study: SaturationStudy, files: dict[str, str]) -> str:
    spec = study.spec
    k = spec.default_index
    s_def = spec.s_max[k]
    clamp = spec.allocators[0]
    n_runs = sum(s.status.size for s in study.sweeps + study.approach + study.unbounded) + len(study.traces)
    L: list[str] = []
    L += ["# Rotor saturation: allocation strategies, bidirectional rotors, Snap anti-windup", ""]
    L += [
        f"Generated by `{COMMAND}` (or `python -m analysis saturation`); do not edit by hand. "
        f"Code: `flatctl/studies/saturation.py` (runs), `analysis/saturation.py` (this report), "
        f"`flatctl/vehicle/allocation.py` (allocators), `flatctl/controllers/snap.py` (anti-windup).  "
        f"{n_runs} simulated flights; wall times are not part of a committed report (none is benchmarked for this study).",
        "",
    ]

    # findings
    L += ["## Findings", ""]
    L += [f"- {f}" for f in findings(study)]
    L += [""]

    # closing note table
    L += ["## Breaking point at the default s_max: clamp versus the best strategy", ""]
    rows = []
    for case in spec.cases:
        best = study.best_allocator(case)
        bc = study.sweep(case, clamp).breaking[k]
        bb = study.sweep(case, best).breaking[k]
        rows.append(
            [
                case.label,
                _bp_cell(bc),
                _delta_text(study.sweep(case, clamp), k),
                _fmt_omega(_tracked_up_to(study, case, clamp)),
                best.name,
                _bp_cell(bb),
                _delta_text(study.sweep(case, best), k),
                _fmt_omega(_tracked_up_to(study, case, best)),
            ]
        )
    L += [
        f"s_max = {s_def:g} rad/s, unidirectional rotors; the best strategy has the largest omega* (ties: the "
        "smallest delta at the largest omega all tied strategies track). omega* in rad/s.",
        "",
    ]
    tol_cm = f"{TRACKING_TOLERANCE * 100:g} cm"
    L += [
        f"'tracked to': the largest omega up to which every run is OK with delta <= {tol_cm} (on the fine "
        f"sweep, step {spec.approach_omegas[1] - spec.approach_omegas[0]:g} rad/s, where it was run; else on the "
        "0.1 grid). A run can stay OK (|r - r_T| <= 2 m) and still track poorly.",
        "",
    ]
    L += _table(
        [
            "controller",
            "omega* clamp",
            "delta clamp (largest OK omega)",
            f"clamp tracked to ({tol_cm})",
            "best strategy",
            "omega* best",
            "delta best (largest OK omega)",
            f"best tracked to ({tol_cm})",
        ],
        rows,
    )

    # against s_max: the figure here, the per-s_max tables in breaking_points.csv
    if "breaking_point_vs_s_max" in files:
        L += [
            "## Breaking point against s_max",
            "",
            f"![omega* versus thrust-to-weight]({files['breaking_point_vs_s_max']})",
            "",
            f"omega* of every controller, allocation and rotor kind at each of the {len(spec.s_max)} s_max: "
            "[`breaking_points.csv`](breaking_points.csv).",
            "",
        ]
    # approach: the figure here, the table in approach.csv
    if study.approach:
        L += ["## How delta grows as omega approaches omega*", ""]
        if "delta_approach" in files:
            L += [f"![delta versus omega]({files['delta_approach']})", ""]
        step = spec.approach_omegas[1] - spec.approach_omegas[0]
        L += [
            f"Fine sweep (step {step:g} rad/s) at s_max = {s_def:g} rad/s, unidirectional: delta [m] at offsets "
            "below each first failure omega*_f, and its growth over the last 0.2 rad/s: "
            "[`approach.csv`](approach.csv).",
            "",
        ]
    # traces
    if study.traces:
        L += ["## Rotor speeds at the breaking point", ""]
        if "rotor_speeds_at_breaking_point" in files:
            L += [f"![rotor speeds]({files['rotor_speeds_at_breaking_point']})", ""]
        rows = [_trace_row(tr, spec.base) for tr in study.traces]
        L += [
            f"Recorded runs at omega* (at {_fmt_omega(spec.omegas[-1])} rad/s when there is none), s_max = {s_def:g} "
            "rad/s, unidirectional, up to the break. Saturated: share of control steps with a rotor on a bound; "
            "s range: realized rotor speeds; the last three columns are shares of the saturated steps in which the "
            "exact inverse of the command asks for a squared speed above s_max^2, below the lower bound, and in "
            "which the command would be feasible if its yaw torque were zero.",
            "",
        ]
        L += _table(
            [
                "controller",
                "allocation",
                "omega [rad/s]",
                "status",
                "saturated",
                "first saturation [s]",
                "s range [rad/s]",
                "above s_max",
                "below bound",
                "feasible without yaw",
            ],
            rows,
        )

    # unbounded
    if study.unbounded:
        L += ["## The paper's claim: rotor bounds removed", ""]
        if "unbounded_rotors" in files:
            L += [f"![unbounded rotors]({files['unbounded_rotors']})", ""]
        w_max = spec.omegas[-1]
        header = [
            "controller",
            f"bidirectional, s_max = inf: omega* <= {w_max:g}?",
            f"first failure up to {spec.unbounded_omegas[-1]:g}",
        ] + [f"unidirectional, s_max = inf, {a.name}" for a in spec.allocators]
        rows = []
        for case in spec.cases:
            ub = _unbounded(study, case, None)
            within = _first_fail_within(ub, w_max)
            rows.append(
                [
                    case.label,
                    "no" if not within.broke else f"yes, {_bp_cell(within)}",
                    f"{_bp_cell(ub.breaking[0])} ({ub.breaking[0].status.label})" if ub.breaking[0].broke else "none",
                ]
                + [_bp_cell(_unbounded(study, case, a.name).breaking[0]) for a in spec.allocators]
            )
        L += [
            f"omega* [rad/s] on the extended sweep {_fmt_omega(spec.unbounded_omegas[0])}, "
            f"{_fmt_omega(spec.unbounded_omegas[1])}, ..., {_fmt_omega(spec.unbounded_omegas[-1])} rad/s. With "
            "bidirectional rotors and s_max = inf every allocation is the exact inverse of eq. (rotors).",
            "",
        ]
        L += _table(header, rows)

    # pairwise
    L += [
        "## Allocation strategies compared pairwise",
        "",
        f"Number of configurations (controllers without anti-windup x rotor kinds x {len(spec.s_max)} s_max) in "
        "which the row's omega* is higher than the column's ('none' counts as higher than any omega*).",
        "",
    ]
    L += _pairwise(study)

    # default s_max, all allocations
    L += ["## All strategies at the default s_max", ""]
    combos = [(a, bi) for a in spec.allocators for bi in spec.rotor_kinds]
    header = ["controller"] + [f"{a.name} ({'bi' if bi else 'uni'})" for a, bi in combos]
    rows = [[c.label] + [_bp_cell(study.sweep(c, a, bi).breaking[k]) for a, bi in combos] for c in spec.cases]
    L += [f"omega* [rad/s] at s_max = {s_def:g} rad/s; uni: [0, s_max], bi: [-s_max, s_max].", ""]
    L += _table(header, rows)

    # non-monotone: the count here, the sweeps in non_monotone.csv
    nm = [(s, j) for s in study.sweeps for j in range(len(spec.s_max)) if not s.breaking[j].monotone]
    L += ["## Non-monotone breaking", ""]
    if nm:
        L += [
            f"{len(nm)} of {len(study.sweeps) * len(spec.s_max)} sweeps have an OK run above omega*: "
            "[`non_monotone.csv`](non_monotone.csv) lists them (controller, allocation, rotors, s_max, omega*, "
            "the omegas where a run is OK again).",
            "",
        ]
    else:
        L += ["None: in every sweep all runs above omega* fail.", ""]
    # setup
    L += ["## Setup", ""]
    L += [
        "- Vehicle: Table I of the paper; rotor bound s_max on the grid "
        + ", ".join(f"{s:.4g}" for s in spec.s_max)
        + " rad/s, i.e. thrust-to-weight "
        + ", ".join(f"{spec.thrust_to_weight(s):.2f}" for s in spec.s_max)
        + f" (default s_max = {spec.base.s_max:g} rad/s, T/W {spec.thrust_to_weight(spec.base.s_max):.2f}).",
        "- Rotor kinds: unidirectional (s in [0, s_max], the paper's) and bidirectional (s in [-s_max, s_max], "
        "the paper's future-work vehicle; thrust and drag torque proportional to s|s|).",
        f"- Reference: the paper's helix (radius 1 m, climb 0.1 m/s, T = {spec.duration:g} s, yaw 0), omega = "
        f"{_fmt_omega(spec.omegas[0])}, {_fmt_omega(spec.omegas[1])}, ..., {_fmt_omega(spec.omegas[-1])} rad/s; "
        f"controller period {spec.dt_control * 1e3:g} ms, RK4 step {spec.dt_physics * 1e3:g} ms.",
        f"- Breaking point omega*: the smallest omega of the sweep whose run is not OK (|r - r_T| > "
        f"{spec.divergence.max_position_error:g} m, k_B . k < {spec.divergence.min_k_B_z:g}, non-finite state, or "
        "controller singular); `none`: every run of the sweep is OK; `*`: some run above omega* is OK again "
        "(non-monotone).",
        "- Allocation strategies (`flatctl.vehicle`):",
        "  - `clamp` (`Clamp`, the paper's): exact inverse of eq. (rotors), each squared speed clipped to its bounds;",
        "  - `torque-priority` (`TorquePriority()`): roll and pitch torque exact whenever any rotor set within the "
        "bounds realizes them (else scaled, direction kept), then yaw torque, then collective thrust "
        "(thrust is given up first, as the issue specifies);",
        "  - `torque-priority-thrust` (`TorquePriority(yaw_over_thrust=False)`): roll/pitch, then thrust, then yaw "
        "(yaw is given up first);",
        "  - `optimal` (`BoundedLeastSquares()`): min sum (w_k e_k / c_k)^2 over the rotor box, errors e in thrust "
        "and torque scaled to accelerations (c = m, J_x, J_y, J_z), weights (1, 1, 1, 1), solved exactly by "
        "active-set enumeration;",
        "  - `optimal (weights 1, 1, 1, 0.1)`: the same with the yaw acceleration error weighted 0.1.",
        "- Controllers: " + "; ".join(f"`{c.label}` = {c.description}" for c in spec.cases) + ".",
        "- Snap anti-windup (`SnapController(anti_windup=...)`, acts only when the delivered thrust differs from "
        "the commanded one): `thrust` sets the stored thrust p to the delivered thrust; `thrust-and-rate` also "
        "sets the thrust rate to the back-calculated p'_cmd + 2 (p_delivered - p_cmd) / dt.",
        "",
    ]

    L += [
        "## Data",
        "",
        "- `saturation.json`: the specification, every sweep (status codes, delta, t_break, saturation fraction, "
        "first saturation per s_max x omega, breaking points), the fine and unbounded sweeps and the traces' "
        "summaries. Status codes: " + ", ".join(f"{int(s)} = {s.label}" for s in VehicleStatus) + ".",
        "- `breaking_points.csv`: omega* [rad/s] per controller, rotor kind and s_max [rad/s] (with T/W), one "
        "column per allocation (`none`: no break; `*`: non-monotone).",
        "- `non_monotone.csv`: the sweeps with an OK run above omega*.",
        "- `approach.csv`: delta [m] approaching the first failure of the fine sweep.",
        "",
    ]
    return "\n".join(L)


def _csv_tables(study: SaturationStudy) -> dict[str, tuple[list[str], list[list[str]]]]:
    """The long tables of the report, as CSV files: name -> (header, rows)."""
    spec = study.spec
    tables: dict[str, tuple[list[str], list[list[str]]]] = {}
    rows = []
    for bi in spec.rotor_kinds:
        for case in spec.cases:
            for j, s_max in enumerate(spec.s_max):
                cells = [_bp_cell(study.sweep(case, a, bi).breaking[j]) for a in spec.allocators]
                rotors = "bidirectional" if bi else "unidirectional"
                rows.append([case.label, rotors, f"{s_max:.4g}", f"{spec.thrust_to_weight(s_max):.2f}", *cells])
    header = ["controller", "rotors", "s_max [rad/s]", "thrust-to-weight [-]"]
    tables["breaking_points"] = (header + [f"omega* {a.name} [rad/s]" for a in spec.allocators], rows)
    nm = [(s, j) for s in study.sweeps for j in range(len(spec.s_max)) if not s.breaking[j].monotone]
    tables["non_monotone"] = (
        ["controller", "allocation", "rotors", "s_max [rad/s]", "omega* [rad/s]", "OK again at [rad/s]"],
        [
            [
                s.case.label,
                s.allocator.name,
                s.rotors,
                f"{s.s_max[j]:.4g}",
                _fmt_omega(s.breaking[j].omega_star),
                " ".join(_fmt_omega(w) for w in s.breaking[j].recovered),
            ]
            for s, j in nm
        ],
    )
    if study.approach:
        step = spec.approach_omegas[1] - spec.approach_omegas[0]
        offsets = [o for o in (0.5, 0.3, 0.2, 0.1, 2 * step, step) if o >= step - 1e-12]
        offsets = sorted(set(round(o, 10) for o in offsets), reverse=True)
        header = ["controller", "allocation", "omega*_f [rad/s]"]
        header += [f"delta at omega*_f - {o:g} [m]" for o in offsets] + ["growth over the last 0.2 rad/s"]
        rows = []
        for s in study.approach:
            bp = s.breaking[0]
            if not bp.broke:
                rows.append(
                    [s.case.label, s.allocator.name, "none"]
                    + ["-"] * len(offsets)
                    + [f"delta({_fmt_omega(s.omegas[-1])}) = {s.delta[0, -1]:.3g}"]
                )
                continue
            cells, vals = [], {}
            for o in offsets:
                idx = np.flatnonzero(np.isclose(s.omegas, bp.omega_star - o, atol=1e-9))
                if idx.size and s.status[0, idx[0]] == VehicleStatus.OK:
                    vals[o] = float(s.delta[0, idx[0]])
                    cells.append(f"{vals[o]:.3g}")
                else:
                    cells.append("-")
            growth = "-"
            if 0.2 in vals and step in vals and vals[0.2] > 0:
                growth = f"x{vals[step] / vals[0.2]:.3g}"
            rows.append([s.case.label, s.allocator.name, _bp_cell(bp)] + cells + [growth])
        tables["approach"] = (header, rows)
    return tables


def render(study: SaturationStudy, folder: Path) -> Path:
    """Write README.md, the figures, saturation.json and the CSV tables into ``folder`` (a staging folder);
    return the README."""
    import csv

    files = _figures(study, folder)
    (folder / "saturation.json").write_text(json.dumps(_data(study), sort_keys=True) + "\n")
    for name, (header, rows) in _csv_tables(study).items():
        with open(folder / f"{name}.csv", "w", newline="", encoding="utf-8") as fh:
            writer = csv.writer(fh, lineterminator="\n")
            writer.writerow(header)
            writer.writerows(rows)
    (folder / "README.md").write_text(_readme(study, files))
    return folder / "README.md"


@click.command("saturation")
@report_options("saturation", "saturation-quick")
@click.option("--quick", is_flag=True, help="A small grid (3 s_max, omega step 0.2, 3 controllers, 3 allocations).")
@dask_option
def command(out, quiet, debug, quick, dask_address, dask_timeout) -> None:
    """Breaking point omega* of Snap and Mellinger against s_max (T/W 1.3 to 5) for the clamp,
    torque-priority and optimal allocations, with and without Snap anti-windup, for unidirectional,
    bidirectional and unbounded rotors; writes README.md, figures and saturation.json.

    The full study simulates about 23 000 ten-second flights (about 2 minutes on one core).
    """
    from flatctl.studies import saturation

    spec = saturation.quick_spec() if quick else saturation.SaturationStudySpec()
    target = out if out is not None else default_out("saturation-quick" if quick else "saturation")
    executor = run_command(debug, lambda: make_executor(dask_address, dask_timeout, debug))
    with write_report(target, "saturation") as staging:
        title = f"{len(spec.cases)} controllers x {len(spec.allocators)} allocations x {len(spec.s_max)} s_max"
        with progress_bar(spec.n_batches, title, quiet) as step:
            study = run_command(debug, lambda: saturation.run(spec, step, executor))
        with staging() as tmp:
            render(study, tmp)
    k = spec.default_index
    clamp = spec.allocators[0]
    click.echo(f"\nbreaking point omega* [rad/s] at s_max = {spec.s_max[k]:g} rad/s, unidirectional rotors:")
    for case in spec.cases:
        best = study.best_allocator(case)
        click.echo(
            f"  {case.label:<30} {clamp.name}: {study.sweep(case, clamp).breaking[k].text:>5}   "
            f"best ({best.name}): {study.sweep(case, best).breaking[k].text:>5}"
        )
    click.echo(f"report: {Path(target) / 'README.md'}")


if __name__ == "__main__":
    command(prog_name="python -m analysis.saturation")
