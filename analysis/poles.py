"""``reports/poles/``: linearized loops, pole-placement studies and the cascade hypothesis.

Run: ``python -m analysis poles`` (or ``flatctl poles report``): every number and sentence of
the README, verdict included, is computed from the runs and linearizations this module asks
of :mod:`flatctl.studies.poles`, :mod:`flatctl.studies.cascade` and
:mod:`flatctl.linearization`.  A failed run leaves the previous report intact.
"""

from __future__ import annotations

import json
import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path

import click
import numpy as np

from analysis._report import default_out, pole_text, report_options, run_command, write_report
from flatctl.cli.options import dask_option, make_executor
from flatctl.cli.progress import progress_bar
from flatctl.controllers import PAPER_POLES, GainConvention
from flatctl.controllers.specs import LeeSpec, Loop, MellingerSpec, SnapSpec, pole_label
from flatctl.io import ReportFolder, atomic_write_text
from flatctl.linearization.closed_loop import BreakPoint
from flatctl.linearization.linearize import OperatingPoint, linearize, time_scales
from flatctl.simulation import SimConfig, simulate
from flatctl.studies.cascade import HypothesisResult, Matching, matched_pairs, run_hypothesis
from flatctl.studies.claims import Criteria
from flatctl.studies.executors import Executor, LocalExecutor
from flatctl.studies.poles import (
    DEFAULT_DAMPING,
    PoleGrid,
    PoleStudy,
    StudyResult,
    pole_pair,
    run_study,
    study_to_dict,
)
from flatctl.studies.sweep import HelixSweep, breaking_points, run_sweep
from flatctl.trajectories import Helix
from flatctl.vehicle.params import QuadParams
from flatctl.vehicle.state import VehicleState

__all__ = ["ReportConfig", "build_report", "n_steps"]

COMMAND = "flatctl poles report"


@dataclass(frozen=True)
class ReportConfig:
    """What the report computes (the full report, or the tiny one of ``--quick``).

    Attributes
    ----------
    attitude_grid : PoleGrid
        Mellinger / Lee attitude poles (position poles -5, -5).
    position_grid : PoleGrid
        Mellinger position poles (at the paper's real and complex attitude poles).
    snap_position_grid, snap_yaw_grid : PoleGrid
        Snap position (the pair twice) and yaw poles.
    sweep : HelixSweep
    hypothesis_wn, hypothesis_zeta : tuple of float
        Complex attitude pairs (w_n [rad/s], zeta < 1) of the matched comparisons.
    params : QuadParams
    chunk_size : int
    quick : bool
        The ``--quick`` report (tiny grids, a test of the pipeline), marked as such in its README.
    """

    attitude_grid: PoleGrid = PoleGrid.geometric(1.0, 300.0, 20, DEFAULT_DAMPING)
    position_grid: PoleGrid = PoleGrid.geometric(0.1, 30.0, 20, DEFAULT_DAMPING)
    snap_position_grid: PoleGrid = PoleGrid.geometric(0.5, 100.0, 20, DEFAULT_DAMPING)
    snap_yaw_grid: PoleGrid = PoleGrid.geometric(0.5, 300.0, 20, DEFAULT_DAMPING)
    sweep: HelixSweep = field(default_factory=HelixSweep)
    hypothesis_wn: tuple[float, ...] = (6.0, 8.0, 10.0, 15.0, 20.0, 30.0, 50.0, 80.0)
    hypothesis_zeta: tuple[float, ...] = (0.2, 0.4, 0.6, 0.8)
    params: QuadParams = field(default_factory=QuadParams)
    chunk_size: int = 2048
    quick: bool = False

    @classmethod
    def quick_config(cls) -> ReportConfig:
        """The ``--quick`` report: 3 x 3 grids, 4 sweep values, 3 s helix (tests, CI)."""
        z = (0.5, 1.0, 2.0)
        return cls(
            PoleGrid((8.0, 20.0, 60.0), z),
            PoleGrid((0.3, 2.0, 5.0), z),
            PoleGrid((2.0, 10.0, 40.0), z),
            PoleGrid((2.0, 10.0, 40.0), z),
            HelixSweep(omegas=(0.0, 0.5, 1.0, 1.5), duration=3.0),
            (10.0, 20.0),
            (0.4,),
            chunk_size=64,
            quick=True,
        )

    def studies(self) -> dict[str, PoleStudy]:
        kw = dict(sweep=self.sweep, params=self.params)
        P = PAPER_POLES
        return {
            "mellinger_attitude": PoleStudy(MellingerSpec(), Loop.ATTITUDE, self.attitude_grid, **kw),
            "lee_attitude": PoleStudy(LeeSpec(), Loop.ATTITUDE, self.attitude_grid, **kw),
            "mellinger_position_real": PoleStudy(
                MellingerSpec(P.mellinger_attitude_real), Loop.POSITION, self.position_grid, **kw
            ),
            "mellinger_position_complex": PoleStudy(
                MellingerSpec(P.mellinger_attitude_complex), Loop.POSITION, self.position_grid, **kw
            ),
            "snap_position": PoleStudy(SnapSpec(), Loop.POSITION, self.snap_position_grid, **kw),
            "snap_yaw": PoleStudy(SnapSpec(), Loop.YAW, self.snap_yaw_grid, **kw),
        }


STUDY_TITLES = {
    "mellinger_attitude": "Mellinger attitude poles (position poles -5, -5)",
    "lee_attitude": "Lee et al. attitude poles (position poles -5, -5)",
    "mellinger_position_real": "Mellinger position poles at the paper's real attitude poles -1, -1",
    "mellinger_position_complex": "Mellinger position poles at the paper's complex attitude poles -0.5 ± 3j",
    "snap_position": "Snap position poles (the pair twice; yaw poles -10, -10)",
    "snap_yaw": "Snap yaw poles (position poles -10 x4)",
}


def _paper_specs() -> dict[str, object]:
    P = PAPER_POLES
    out = {}
    for kind, cls in (("Mellinger", MellingerSpec), ("Lee", LeeSpec)):
        for conv in (GainConvention.PLANT, GainConvention.MONIC):
            for name, att in (("real", P.mellinger_attitude_real), ("complex", P.mellinger_attitude_complex)):
                out[f"{kind}, paper {name}, {conv.value}"] = cls(att, P.mellinger_position, conv)
    return out


def _example_specs() -> dict[str, object]:
    return {
        "Mellinger, w_n 20 zeta 1 (real), plant": MellingerSpec(pole_pair(20.0, 1.0)),
        "Mellinger, w_n 20 zeta 0.5 (complex), plant": MellingerSpec(pole_pair(20.0, 0.5)),
        "Snap (corrected), paper poles": SnapSpec(),
    }


# ----------------------------------------------------------------------------- formatting


def _fmt(x: float, digits: int = 3) -> str:
    if x is None or (isinstance(x, float) and math.isnan(x)):
        return "–"
    if math.isinf(x):
        return "∞" if x > 0 else "-∞"
    return f"{x:.{digits}g}"


# ----------------------------------------------------------------------------- computation


@dataclass
class _Data:
    config: ReportConfig
    studies: dict[str, StudyResult]
    reused: dict[str, bool]
    paper: dict[str, dict]
    hypothesis: dict[str, HypothesisResult]
    linear: dict[str, dict]
    feasible_limit: float
    lee_equals_mellinger_at_hover: float


def _linear_summary(spec, params: QuadParams, sweep: HelixSweep) -> dict:
    lin = linearize(spec, params)
    d: dict = {
        "eigenvalues": [[z.real, z.imag] for z in lin.eigenvalues],
        "sampled_s": [[z.real, z.imag] for z in lin.sampled_eigenvalues_s],
        "max_real": lin.max_real,
        "spectral_radius": lin.spectral_radius,
    }
    gains = spec.gains(params)
    d["designs"] = [
        {
            "loop": g.loop,
            "requested": [[z.real, z.imag] for z in g.requested],
            "realized": [[z.real, z.imag] for z in g.realized],
        }
        for g in gains.designs
    ]
    cascaded = not isinstance(spec, SnapSpec)
    att_bp, pos_bp = (BreakPoint.TORQUE, BreakPoint.FORCE) if cascaded else (BreakPoint.TORQUE, BreakPoint.SNAP)
    for key, bp in (("attitude", att_bp), ("position", pos_bp)):
        for sampled in (False, True):
            m = lin.margins(bp, 0, sampled)
            d[f"{key}_{'sampled' if sampled else 'continuous'}"] = {
                "channel": m.channel,
                "gm_up": m.gain_margin_up,
                "gm_down": m.gain_margin_down,
                "pm": m.phase_margin,
                "wc": m.gain_crossover,
                "dm": m.delay_margin,
                "stable": m.closed_loop_stable,
            }
    if cascaded:
        ts = time_scales(spec, params)
        d["separation"] = ts.separation
        d["attitude_rate"] = ts.attitude_rate
        d["position_rate"] = ts.position_rate
    # frozen-time linearization along the w = 1 helix
    h = Helix(1.0, sweep.radius, sweep.climb_rate, sweep.duration, sweep.yaw)
    mr, forcing = [], []
    for t in np.linspace(0.0, sweep.duration, 21):
        lt = linearize(spec, params, OperatingPoint.on(h, float(t)))
        mr.append(lt.max_real)
        forcing.append(float(np.linalg.norm(lt.forcing)))
    d["helix_max_real"] = float(max(mr))
    d["helix_forcing"] = float(max(forcing))
    return d


def _warn(message: str) -> None:
    click.echo(message, err=True)


def n_steps(config: ReportConfig) -> int:
    """The steps :func:`build_report` reports to its ``progress``: each chunk of each study, then the
    paper pole sets, the matched-bandwidth comparisons, the linearizations and the files."""
    return sum(-(-study.n_runs // config.chunk_size) for study in config.studies().values()) + 4


def _compute(
    config: ReportConfig,
    executor: Executor,
    previous: Path | None,
    step: Callable[[str], None],
    warn: Callable[[str], None] = _warn,
) -> _Data:
    params = config.params
    studies, reused = {}, {}
    for name, study in config.studies().items():
        old = previous / "data" / f"{name}.npz" if previous is not None else None
        if old is not None and old.exists():
            try:
                res = StudyResult.load(old)
                same = study_to_dict(res.study) == study_to_dict(study)
            except (ValueError, KeyError, OSError) as exc:  # load names the file and what is wrong
                why = str(exc) if isinstance(exc, ValueError) else f"{old}: {type(exc).__name__}: {exc}"
                warn(f"Warning: --reuse: {why.splitlines()[0]}; recomputing the {name} study")
            else:
                if same:
                    studies[name], reused[name] = res, True
                    for _ in range(-(-study.n_runs // config.chunk_size)):
                        step(f"{name} (reused)")
                    continue
        studies[name] = run_study(
            study, executor, config.chunk_size, progress=lambda d, n, k=name: step(f"{k} {d}/{n}")
        )
        reused[name] = False
    paper = {}
    specs = {**_paper_specs(), **_example_specs()}
    by_kind: dict[tuple, list[str]] = {}
    for label, spec in specs.items():
        by_kind.setdefault(spec.batch_key, []).append(label)
    for labels in by_kind.values():
        out = run_sweep(
            [specs[lab] for lab in labels],
            config.sweep,
            params,
            SimConfig(record=False),
            executor=executor,
            chunk_size=config.chunk_size,
        )
        for k, lab in enumerate(labels):
            paper[lab] = {key: getattr(out, key)[k].tolist() for key in ("delta", "status", "t_break")}
    step("paper pole sets")
    pairs = matched_pairs(config.hypothesis_wn, config.hypothesis_zeta)
    hyp = {
        kind: run_hypothesis(base, pairs, config.sweep, params, executor, config.chunk_size)
        for kind, base in (("Mellinger", MellingerSpec()), ("Lee", LeeSpec()))
    }
    step("matched-bandwidth comparisons")
    linear = {label: _linear_summary(spec, params, config.sweep) for label, spec in specs.items()}
    diffs = []
    for label, spec in _paper_specs().items():
        if label.startswith("Lee"):
            twin = MellingerSpec(spec.attitude_poles, spec.position_poles, spec.convention)
            a, b = linearize(spec, params), linearize(twin, params)
            diffs.append(float(np.max(np.abs(a.continuous.A - b.continuous.A))))
    step("linearizations")
    return _Data(
        config,
        studies,
        reused,
        paper,
        hyp,
        linear,
        config.sweep.feasibility_limit(params),
        max(diffs),
    )


# ----------------------------------------------------------------------------- analysis of the data


def _breaking(status: Sequence[int], omegas: Sequence[float]) -> float:
    return float(breaking_points(omegas, status))


def _clip(bp: float, limit: float) -> float:
    """Breaking points at or beyond the reference's feasibility limit count as the limit."""
    return min(bp, limit)


def _tally(h: HypothesisResult, m: Matching, limit: float) -> dict:
    """Who breaks later (the library's :meth:`HypothesisResult.tally`, the claims' criterion) and the
    paper's mechanism (mean attitude error) per matching."""
    tol = Criteria().matched_tolerance  # [rad/s]
    out = {**h.tally(m, tol, limit), "avg_smaller_but_real_not_worse": 0}
    for o in h.by_matching(m):
        c, r = _clip(o.complex_breaking, limit), _clip(o.real_breaking, limit)
        # the paper's mechanism: the mean attitude error integral(e) = 2 zeta / w_n of the complex pair
        avg_c = 2 * o.pair.complex_zeta / o.pair.complex_wn
        avg_r = 2 * o.pair.real_zeta / o.pair.real_wn
        if avg_c < avg_r and r >= c - tol:
            out["avg_smaller_but_real_not_worse"] += 1
    out["avg_smaller"] = sum(
        1
        for o in h.by_matching(m)
        if 2 * o.pair.complex_zeta / o.pair.complex_wn < 2 * o.pair.real_zeta / o.pair.real_wn
    )
    for w in (0.5, 1.0):
        ratio, n = h.delta_ratio(m, w)
        out[f"delta_ratio_{w:g}"] = ratio
        out[f"delta_pairs_{w:g}"] = n
    return out


def _grid_summary(res: StudyResult, limit: float) -> dict:
    bp = res.breaking_point
    bp = np.minimum(bp, limit)
    z = np.asarray(res.study.grid.damping_ratios)
    wn = np.asarray(res.study.grid.natural_frequencies)
    best = float(bp.max())
    out = {"best": best}
    for name, cols in (("complex", z < 1), ("real", z >= 1)):
        sub = bp[:, cols]
        reach = sub >= best - 1e-9
        out[f"{name}_n"] = int(sub.size)
        out[f"{name}_reach"] = int(reach.sum())
        rows = np.flatnonzero(reach.any(axis=1))
        out[f"{name}_wn_range"] = (float(wn[rows.min()]), float(wn[rows.max()])) if rows.size else None
        out[f"{name}_best"] = float(sub.max())
    return out


# ----------------------------------------------------------------------------- figures


def _heatmaps(res: StudyResult, title: str, path: Path, limit: float, marks: Sequence[tuple[float, float, str]]):
    import matplotlib.pyplot as plt
    from matplotlib import colors

    from flatctl.plots import save_figure

    g = res.study.grid
    wn = np.asarray(g.natural_frequencies)
    z = np.asarray(g.damping_ratios)
    bp = res.breaking_point
    top = float(max(res.study.sweep.omegas))
    panels = [
        ("breaking point w [rad/s]", np.where(np.isinf(bp), top + 1.0, bp), "viridis", top),
        ("log10 delta at w = 0.5 [m]", np.log10(res.delta_at(0.5)), "magma_r", None),
        ("log10 delta at w = 1.0 [m]", np.log10(res.delta_at(1.0)), "magma_r", None),
    ]
    fig, axes = plt.subplots(1, 3, figsize=(16, 5.6))
    for ax, (label, data, cmap, vmax) in zip(axes, panels, strict=True):
        cm = plt.get_cmap(cmap).copy()
        cm.set_bad("0.85")
        cm.set_over("white")
        finite = data[np.isfinite(data)]
        hi = vmax if vmax is not None else (float(finite.max()) if finite.size else 1.0)
        norm = colors.Normalize(vmin=float(finite.min()) if finite.size else 0.0, vmax=hi)
        im = ax.imshow(
            np.ma.masked_invalid(data), origin="lower", aspect="auto", cmap=cm, norm=norm, interpolation="nearest"
        )
        if vmax is not None:
            fig.colorbar(im, ax=ax, extend="max", label=label + " (white: no run of the sweep broke)")
        else:
            fig.colorbar(im, ax=ax, label=label)
        if np.isfinite(res.hover_max_real).all() and len(wn) > 1 and len(z) > 1:
            ax.contour(
                np.arange(len(z)), np.arange(len(wn)), res.hover_max_real, levels=[0.0], colors="k", linewidths=1.4
            )
            ax.contour(
                np.arange(len(z)),
                np.arange(len(wn)),
                res.hover_spectral_radius,
                levels=[1.0],
                colors="c",
                linewidths=1.4,
                linestyles="--",
            )
        ax.axvline(np.searchsorted(z, 1.0) - 0.5, color="k", lw=0.8, ls=":")
        ax.set_xticks(range(len(z)))
        ax.set_xticklabels([f"{v:g}" for v in z], rotation=90, fontsize=8)
        step = max(1, len(wn) // 10)
        ax.set_yticks(range(0, len(wn), step))
        ax.set_yticklabels([f"{v:.3g}" for v in wn[::step]])
        ax.grid(False)
        ax.set_xlabel("damping ratio zeta [-] (right of dotted line: real pair)")
        ax.set_ylabel("natural frequency w_n [rad/s]")
        for mwn, mz, mlabel in marks:
            x = float(np.interp(mz, z, np.arange(len(z))))
            y = float(np.interp(math.log(mwn), np.log(wn), np.arange(len(wn))))
            ax.plot(x, y, "r*", ms=11, mec="k")
            ax.annotate(mlabel, (x, y), textcoords="offset points", xytext=(4, 4), fontsize=8, color="r")
    fig.suptitle(
        f"{title}\ngrey: broke at that w; black line: hover linear stability boundary (continuous); "
        "cyan dashed: the same, sampled (10 ms ZOH)"
    )
    return save_figure(fig, path)


def _fig_paper_sets(data: _Data, path: Path):
    import matplotlib.pyplot as plt

    from flatctl.plots import save_figure

    om = np.asarray(data.config.sweep.omegas)
    fig, axes = plt.subplots(1, 2, figsize=(13, 6.2), sharey=True)
    for ax, kind in zip(axes, ("Mellinger", "Lee"), strict=True):
        for label, d in data.paper.items():
            if not label.startswith(kind) and not label.startswith("Snap"):
                continue
            delta = np.where(np.asarray(d["status"]) == 0, d["delta"], np.nan)
            ls = "-" if "plant" in label else "--"
            ax.semilogy(om, delta, ls, marker="o", ms=3, label=label)
        ax.axvline(data.feasible_limit, color="k", lw=0.8, ls=":", label="reference infeasible from here")
        ax.set_xlabel("helix w [rad/s]")
        ax.set_title(f"{kind} (missing points: broke)")
        ax.legend(loc="upper left", bbox_to_anchor=(0.0, -0.14), ncol=2, frameon=False)
    axes[0].set_ylabel("delta = max |r - r_T| [m]")
    return save_figure(fig, path)


def _fig_eigenvalues(data: _Data, path: Path):
    import matplotlib.pyplot as plt
    from matplotlib.ticker import FuncFormatter, SymmetricalLogLocator

    from flatctl.plots import legend_below, save_figure

    labels = [lab for lab in data.linear if lab.startswith("Mellinger")] + ["Snap (corrected), paper poles"]
    n = len(labels)
    cols = 4
    rows = int(math.ceil(n / cols))
    points = {}
    for lab in labels:
        d = data.linear[lab]
        evs = np.array([complex(*z) for z in d["sampled_s"]])
        points[lab] = (
            np.array([complex(*z) for g in d["designs"] for z in g["requested"]]),
            np.array([complex(*z) for g in d["designs"] for z in g["realized"]]),
            np.array([complex(*z) for z in d["eigenvalues"]]),
            evs[np.isfinite(evs)],
        )
    every = np.concatenate([np.concatenate(p) for p in points.values()])
    # one scale for every panel: symmetric log (linear within |x| < 1 1/s), limits that hold every pole
    re_lo, re_hi = float(every.real.min()), float(every.real.max())
    im_hi = float(np.abs(every.imag).max())

    def _edge(x: float) -> float:
        return (
            float(np.sign(x) * 10 ** (math.log10(max(abs(x), 1.0)) + 0.15)) if abs(x) >= 1 else float(np.sign(x) * 1.5)
        )

    plain = FuncFormatter(lambda v, _pos: f"{v:g}")
    fig, axes = plt.subplots(rows, cols, figsize=(4.0 * cols, 3.9 * rows), squeeze=False, sharex=True, sharey=True)
    for ax, lab in zip(axes.ravel(), labels, strict=False):
        req, des, ev, evs = points[lab]
        ax.plot(req.real, req.imag, "kx", ms=9, label="requested (design loops)")
        ax.plot(des.real, des.imag, "s", mfc="none", mec="tab:green", ms=9, label="realized by the design loops")
        ax.plot(ev.real, ev.imag, "o", mfc="none", mec="tab:blue", ms=6, label="closed loop, continuous")
        ax.plot(evs.real, evs.imag, "+", color="tab:red", ms=7, label="closed loop, sampled (log z / dt)")
        ax.axvline(0, color="k", lw=0.6)
        ax.axhline(0, color="k", lw=0.4)
        ax.set_title(lab)
    for ax in axes.ravel()[:n]:
        ax.set_xscale("symlog", linthresh=1.0, linscale=0.5)
        ax.set_yscale("symlog", linthresh=1.0, linscale=0.5)
        for axis in (ax.xaxis, ax.yaxis):
            axis.set_major_locator(SymmetricalLogLocator(linthresh=1.0, base=10, subs=(1.0,)))
            axis.set_major_formatter(plain)
    axes.ravel()[0].set_xlim(_edge(min(re_lo, -1.0)), _edge(max(re_hi, 1.0)))
    axes.ravel()[0].set_ylim(-_edge(max(im_hi, 1.0)), _edge(max(im_hi, 1.0)))
    for i, ax in enumerate(axes.ravel()):
        if i >= n:
            ax.axis("off")
        elif i + cols >= n:  # no panel below: this one carries the Re axis
            ax.xaxis.set_tick_params(labelbottom=True)
            ax.set_xlabel("Re s [1/s]")
    for ax in axes[:, 0]:
        ax.set_ylabel("Im s [1/s]")
    legend_below(fig, axes.ravel()[:1], ncol=4)
    fig.suptitle(
        "Closed-loop poles at hover (both axes symmetric-log: linear for |s| < 1 1/s, same scale in every panel)"
    )
    return save_figure(fig, path)


def _fig_bode(data: _Data, path: Path):
    import control
    import matplotlib.pyplot as plt

    from flatctl.plots import legend_below, save_figure

    params = data.config.params
    cases = [
        ("Mellinger, w_n 20 zeta 1 (real), plant", MellingerSpec(pole_pair(20.0, 1.0))),
        ("Mellinger, paper complex, monic", MellingerSpec(convention=GainConvention.MONIC)),
        ("Snap (corrected), paper poles", SnapSpec()),
    ]
    fig, axes = plt.subplots(2, len(cases), figsize=(5 * len(cases), 6.5), sharex=True)
    w = np.geomspace(0.1, math.pi / 0.01 * 0.999, 600)
    for c, (label, spec) in enumerate(cases):
        lin = linearize(spec, params)
        cascaded = not isinstance(spec, SnapSpec)
        for bp, color in (
            (BreakPoint.TORQUE, "tab:blue"),
            (BreakPoint.FORCE if cascaded else BreakPoint.SNAP, "tab:orange"),
        ):
            for sampled, ls in ((False, "-"), (True, "--")):
                L = lin.loop(bp, 0, sampled)
                resp = control.frequency_response(L, w)
                mag = np.abs(np.asarray(resp.complex).ravel())
                ph = np.unwrap(np.angle(np.asarray(resp.complex).ravel())) * 180 / math.pi
                name = f"{bp.channel_names[0]} {'sampled' if sampled else 'continuous'}"
                axes[0, c].loglog(w, mag, ls, color=color, label=name)
                axes[1, c].semilogx(w, ph, ls, color=color)
        axes[0, c].axhline(1.0, color="k", lw=0.6)
        axes[1, c].axhline(-180.0, color="k", lw=0.6)
        axes[0, c].set_title(label)
        axes[1, c].set_xlabel("w [rad/s]")
    axes[0, 0].set_ylabel("|L(jw)| [-]")
    axes[1, 0].set_ylabel("phase L(jw) [deg]")
    legend_below(fig, axes[0, :], ncol=3)
    fig.suptitle("Open loops broken at the torque and at the force (or snap) input: continuous and sampled")
    return save_figure(fig, path)


def _nonlinear_response(spec, params: QuadParams, x0: dict[str, float], duration: float):
    """Nonlinear simulation from hover with an initial error (same coordinates as the linear loop)."""
    from flatctl import so3

    ref = Helix(0.0, 1.0, 0.0, duration)
    r0 = np.array([1.0, 0.0, 0.0])
    theta = np.array([x0.get("theta_x", 0.0), x0.get("theta_y", 0.0), x0.get("theta_z", 0.0)])
    dr = np.array([x0.get("dr_x", 0.0), x0.get("dr_y", 0.0), x0.get("dr_z", 0.0)])
    state = VehicleState(r0 + dr, np.zeros(3), so3.exp_map(theta), np.zeros(3))
    ctrl = spec.build(params)
    res = simulate(ctrl, ref, params, initial_state=state, config=SimConfig(duration=duration, record=True))
    R = res.recording.R[:, 0]
    # theta from R = exp(hat theta) (log map via the skew part, small angles)
    th = 0.5 * np.stack([R[:, 2, 1] - R[:, 1, 2], R[:, 0, 2] - R[:, 2, 0], R[:, 1, 0] - R[:, 0, 1]], -1)
    return res.t, res.recording.r[:, 0] - r0, th


def _fig_responses(data: _Data, path: Path):
    import matplotlib.pyplot as plt

    from flatctl.plots import legend_below, save_figure

    params = data.config.params
    cases = [
        ("Mellinger, w_n 20 zeta 1 (real), plant", MellingerSpec(pole_pair(20.0, 1.0))),
        ("Mellinger, w_n 20 zeta 0.5 (complex), plant", MellingerSpec(pole_pair(20.0, 0.5))),
        ("Lee, w_n 20 zeta 0.5 (complex), plant", LeeSpec(pole_pair(20.0, 0.5))),
        ("Mellinger, paper complex, monic", MellingerSpec(convention=GainConvention.MONIC)),
    ]
    inits = [
        ({"dr_x": 0.1}, "dr_x", 0, "x error [m] (0.1 m offset)"),
        ({"theta_x": 0.1}, "theta_x", 0, "roll error [rad] (0.1 rad tilt)"),
    ]
    free = params.replace(s_max=1e4, bidirectional=True)  # rotor limits inactive, as linearized
    fig, axes = plt.subplots(2, len(cases), figsize=(4.3 * len(cases), 7.0))
    T = 3.0
    for c, (label, spec) in enumerate(cases):
        lin = linearize(spec, params)
        for r, (x0, state, comp, ylabel) in enumerate(inits):
            ax = axes[r, c]
            k = lin.state_names.index(state)
            yc = lin.initial_response(x0, T)
            ys = lin.initial_response(x0, T, sampled=True)
            ax.plot(yc.time, np.asarray(yc.outputs)[k], "-", label="linear, continuous")
            ax.plot(ys.time, np.asarray(ys.outputs)[k], "--", label="linear, sampled (10 ms ZOH)")
            t, dr, th = _nonlinear_response(spec, free, x0, T)
            ax.plot(
                t,
                (dr if state.startswith("dr") else th)[:, comp],
                ":",
                lw=2.2,
                label="nonlinear, rotor limits inactive",
            )
            t, dr, th = _nonlinear_response(spec, params, x0, T)
            ax.plot(
                t,
                (dr if state.startswith("dr") else th)[:, comp],
                "-.",
                lw=1.0,
                color="0.4",
                label=f"nonlinear, paper's rotors (s_max = {params.s_max:g}, clamp)",
            )
            ax.set_xlabel("t [s]")
            ax.set_ylabel(ylabel)
            if r == 0:
                ax.set_title(label)
    legend_below(fig, axes[:1, 0], ncol=4)
    return save_figure(fig, path)


def _fig_hypothesis(data: _Data, path: Path):
    import matplotlib.pyplot as plt

    from flatctl.plots import save_figure

    limit = data.feasible_limit
    fig, axes = plt.subplots(2, 3, figsize=(15, 9.5), sharex=True, sharey=True)
    for r, kind in enumerate(("Mellinger", "Lee")):
        h = data.hypothesis[kind]
        for c, m in enumerate(Matching):
            ax = axes[r, c]
            outs = h.by_matching(m)
            cb = np.array([_clip(o.complex_breaking, limit) for o in outs])
            rb = np.array([_clip(o.real_breaking, limit) for o in outs])
            zeta = np.array([o.pair.complex_zeta for o in outs])
            # pairs with the same two breaking points are one marker, sized and numbered by their count
            keys = np.round(np.c_[rb, cb], 6)
            uniq, inverse, counts = np.unique(keys, axis=0, return_inverse=True, return_counts=True)
            single = counts[inverse.ravel()] == 1
            sc = ax.scatter(
                rb[single], cb[single], c=zeta[single], cmap="viridis", vmin=0, vmax=1, s=30, edgecolors="k", zorder=3
            )
            for (x, y), n in zip(uniq, counts, strict=True):
                if n == 1:
                    continue
                ax.scatter([x], [y], s=30 + 14 * n, facecolors="white", edgecolors="k", zorder=2)
                ax.annotate(f"{n}", (x, y), ha="center", va="center", fontsize=8, zorder=4)
            top = max(limit, float(np.max(np.r_[cb, rb]))) + 0.15
            ax.plot([0, top], [0, top], "k:", lw=0.8)
            ax.set_xlim(-0.05, top)
            ax.set_ylim(-0.05, top)
            t = _tally(h, m, limit)
            ax.set_title(f"{kind}, {m.value}\ncomplex later {t['complex']}, same {t['same']}, real later {t['real']}")
        fig.colorbar(sc, ax=axes[r, :], label="zeta of the complex pair [-] (single pairs)")
    for ax in axes[-1, :]:
        ax.set_xlabel("breaking point, real partner (zeta = 1) [rad/s]")
    for ax in axes[:, 0]:
        ax.set_ylabel("breaking point, complex pair [rad/s]")
    fig.suptitle(
        "Matched bandwidth: above the diagonal the complex pair breaks at a faster helix; a white disc with a "
        f"number: that many pairs\nbreak at the same two points (breaking points >= {limit:g} rad/s, where the "
        f"reference itself is infeasible, count as {limit:g})"
    )
    return save_figure(fig, path)


def _fig_separation(data: _Data, path: Path):
    import matplotlib.pyplot as plt

    from flatctl.plots import legend_below, save_figure

    limit = data.feasible_limit
    fig, axes = plt.subplots(2, 2, figsize=(12, 8.5), sharex=True)
    for c, name in enumerate(("mellinger_attitude", "lee_attitude")):
        res = data.studies[name]
        z = np.asarray(res.study.grid.damping_ratios)
        sep = res.separation
        bp = np.minimum(res.breaking_point, limit)
        d1 = res.delta_at(1.0)
        ok = res.hover_spectral_radius < 1.0
        zz = np.broadcast_to(z, sep.shape)
        for sel, mk, color, lab in (
            (ok & (zz < 1), "o", "tab:blue", "complex pair (zeta < 1)"),
            (ok & (zz >= 1), "s", "tab:orange", "real pair (zeta >= 1)"),
            (~ok, "x", "0.55", "sampled hover loop unstable"),
        ):
            axes[0, c].scatter(sep[sel], bp[sel], marker=mk, s=18, alpha=0.7, color=color, label=lab)
            axes[1, c].scatter(sep[sel], d1[sel], marker=mk, s=18, alpha=0.7, color=color, label=lab)
        for ax in axes[:, c]:
            ax.set_xscale("log")
            ax.axvline(1.0, color="k", lw=0.6, ls=":")
        axes[1, c].set_xlabel("time-scale separation [-]\n(slowest attitude rate / fastest position rate)")
        axes[1, c].set_yscale("log")
        axes[0, c].set_ylabel("breaking point [rad/s]")
        axes[1, c].set_ylabel("delta at w = 1 rad/s [m] (tracking runs)")
        axes[0, c].set_title(STUDY_TITLES[name])
    legend_below(fig, axes[:1, 0], ncol=3)
    return save_figure(fig, path)


# ----------------------------------------------------------------------------- README


def _margin_cells(m: dict) -> str:
    if not m["stable"]:
        return "closed loop unstable"
    return (
        f"{_fmt(m['pm'], 3)}° @ {_fmt(m['wc'], 3)} rad/s, DM {_fmt(1e3 * m['dm'], 3)} ms, "
        f"GM ×{_fmt(m['gm_down'], 2)}…×{_fmt(m['gm_up'], 3)}"
    )


def _readme(data: _Data, fig: dict[str, str]) -> str:
    cfg = data.config
    P = cfg.params
    limit = data.feasible_limit
    om = np.asarray(cfg.sweep.omegas)
    L: list[str] = []
    add = L.append
    add("# Pole placement, linearized loops and the paper's cascade hypothesis")
    add("")
    add(
        f"Generated by `{COMMAND}` (equivalently `python -m analysis poles`); do not edit by hand. "
        f"Every number and sentence below is computed from the runs and linearizations of that command "
        f"(`analysis/poles.py`)."
    )
    if cfg.quick:
        add("")
        add("**Quick report (`--quick`, tiny grids): a test of the pipeline, not the study.**")
    add("")
    n_runs = sum(r.study.n_runs for r in data.studies.values())
    per_study = ", ".join(f"{k} {r.study.n_runs}" for k, r in data.studies.items())
    add(
        f"Studies: {n_runs} runs of {cfg.sweep.duration:g} s ({per_study}); their wall time is measured by "
        "`python -m analysis.benchmarks.poles_study`."
    )
    add("")
    add(
        f"Setup: Table I vehicle, s_max = {P.s_max:g} rad/s (T/W {P.thrust_to_weight:.3g}), "
        f"{'bidirectional' if P.bidirectional else 'unidirectional'} rotors with the paper's clamp; helix of radius "
        f"{cfg.sweep.radius:g} m, mean climb {cfg.sweep.climb_rate:g} m/s, T = {cfg.sweep.duration:g} s, yaw "
        f"{type(cfg.sweep.yaw).__name__}; w = {om.min():g} … {om.max():g} rad/s ({len(om)} values); controller "
        f"at 10 ms with zero-order hold, RK4 at 1 ms; a run breaks when |r - r_T| > 2 m or the vehicle flips. "
        f"The reference itself needs rotor speeds outside [0, s_max] from w = {_fmt(limit)} rad/s on "
        f"(flat-output map), so a breaking point of {_fmt(limit)} or more means *tracks the whole feasible sweep*; "
        f"comparisons below count breaking points >= {_fmt(limit)} as equal.  Grids use the `plant` gain "
        f"convention (gains scaled by m and J_i: the design loops realize exactly the requested poles)."
    )
    add("")

    # ---------------------------------------------------------------- verdict
    add("## Verdict")
    add("")
    verdict = _verdict(data)
    L.extend(verdict)
    add("")

    # ---------------------------------------------------------------- linearization
    add("## 1. Linearized closed loops: requested poles beside realized eigenvalues")
    add("")
    add(
        "Plant + controller linearized about hover by automatic differentiation (CasADi) of the closed loop "
        "(`flatctl.linearization.linearize`), rotor limits inactive, in error coordinates (dr, dv, theta with "
        "R = R_T exp(theta^), dw; Snap adds its memory p, p').  *Design loops*: the per-axis models the gains "
        "are placed on (m e'' = F, J_i theta'' = tau_i); *closed loop*: all 12 (Snap 14) eigenvalues of the "
        "coupled loop, continuous, and sampled (10 ms ZOH, mapped to s = log z / dt)."
    )
    add("")
    add(
        "| configuration | attitude (Snap: yaw): requested → realized (design, body x) "
        "| position: requested → realized (design) | closed loop at hover, continuous "
        "| sampled: max Re(log z/dt) [1/s] | hover stable (cont./sampled) |"
    )
    add("|---|---|---|---|---|---|")
    for label, d in data.linear.items():
        des = d["designs"]
        att = [g for g in des if "attitude" in g["loop"] or "yaw" in g["loop"].lower()]
        pos = [g for g in des if "position" in g["loop"]]

        def arrow(gs):
            if not gs:
                return "–"
            g = gs[0]
            req = np.array([complex(*z) for z in g["requested"]])
            rea = np.array([complex(*z) for z in g["realized"]])
            return f"{pole_text(req)} → {pole_text(rea)}"

        ev = np.array([complex(*z) for z in d["eigenvalues"]])
        evs = np.array([complex(*z) for z in d["sampled_s"]])
        add(
            f"| {label} | {arrow(att)} | {arrow(pos)} | {pole_text(ev)} | {_fmt(float(np.max(evs.real)))} | "
            f"{'yes' if d['max_real'] < 0 else '**no**'} / {'yes' if d['spectral_radius'] < 1 else '**no**'} |"
        )
    add("")
    add(
        f"The Lee et al. controller's hover linearization equals Mellinger's (largest |ΔA| = "
        f"{data.lee_equals_mellinger_at_hover:.1e}): its extra terms (gyroscopic, feedforward) vanish to first "
        f"order at hover; they differ on the helix (table 2, forcing).  In the `plant` convention the vertical "
        f"and yaw subspaces realize the requested poles exactly, the lateral ones do not: the cascade couples "
        f"attitude and position, per lateral axis s^4 + a1 s^3 + a0 s^2 + a0 b1 s + a0 b0 = 0 "
        f"(attitude s^2 + a1 s + a0, position s^2 + b1 s + b0), which factors into the two design "
        f"polynomials only in the limit of time-scale separation."
    )
    add("")
    add(f"![eigenvalues]({fig['eigenvalues']})")
    add("")

    # ---------------------------------------------------------------- separation and margins
    add("## 2. Time-scale separation and loop margins")
    add("")
    add(
        "Separation = slowest attitude decay rate / fastest position decay rate of the design loops (> 1: every "
        "attitude mode is faster than every position mode, the premise of designing the loops apart).  Margins "
        "by `control.stability_margins` on the loop broken at one channel with every other loop closed: the "
        "attitude loop at the body-x torque (`torque_x`), the position loop at the world-x desired force "
        "(`force_x`, the signal the cascade passes from its position to its attitude loop; Snap: desired snap "
        "`snap_x`).  Cascades with integrators are conditionally stable: GM ×a…×b means the loop gain may be "
        "scaled by any factor in (a, b); DM = delay margin (extra loop delay that destabilizes).  "
        "Sampled = the 10 ms ZOH loop (its own half-sample delay included).  Helix: frozen-time linearization "
        "at 21 instants of the w = 1 helix (largest real part; largest |error derivative at zero error|, "
        "nonzero when the law does not realize the reference exactly)."
    )
    add("")
    add(
        "| configuration | separation | attitude loop, continuous | attitude loop, sampled | position loop, "
        "continuous | position loop, sampled | helix w=1: max Re [1/s] / forcing |"
    )
    add("|---|---|---|---|---|---|---|")
    for label, d in data.linear.items():
        sep = _fmt(d.get("separation", math.nan))
        add(
            f"| {label} | {sep} | {_margin_cells(d['attitude_continuous'])} | {_margin_cells(d['attitude_sampled'])}"
            f" | {_margin_cells(d['position_continuous'])} | {_margin_cells(d['position_sampled'])} | "
            f"{_fmt(d['helix_max_real'])} / {_fmt(d['helix_forcing'])} |"
        )
    add("")
    add(
        "Margins are given only for stable closed loops (for an unstable one they describe no usable "
        "design).  For Snap both break points lie on one loop (at hover the snap map is static from the desired "
        "snap to the torque), so their margins coincide."
    )
    add("")
    add(f"![bode]({fig['bode']})")
    add("")

    # ---------------------------------------------------------------- responses
    add("## 3. Step and initial-condition responses")
    add("")
    add(
        "From hover with a 0.1 m position offset (the response to a -0.1 m step of the position reference) and a "
        "0.1 rad roll tilt: linear continuous, linear sampled, and the nonlinear simulation (10 ms controller, "
        "1 ms RK4) twice: with the rotor limits inactive (reversible rotors, s_max = 1e4 rad/s: what was "
        "linearized) and with the paper's rotors and clamp.  Where the clamped run departs from the others, "
        "the rotors saturated: the step asks for more torque than the rotors can give."
    )
    add("")
    add(f"![responses]({fig['responses']})")
    add("")

    # ---------------------------------------------------------------- paper sets
    add("## 4. The paper's pole sets")
    add("")
    add("| configuration | breaking point [rad/s] | delta at w = 0.5 [m] | delta at w = 1.0 [m] |")
    add("|---|---|---|---|")
    for label, d in data.paper.items():
        bp = _breaking(d["status"], om)
        row = []
        for w in (0.5, 1.0):
            k = int(np.argmin(np.abs(om - w)))
            row.append(_fmt(d["delta"][k]) if d["status"][k] == 0 else "broke")
        add(f"| {label} | {_fmt(bp) if math.isfinite(bp) else 'none broke'} | {row[0]} | {row[1]} |")
    add("")
    add(f"![paper sets]({fig['paper_sets']})")
    add("")

    # ---------------------------------------------------------------- studies
    add("## 5. Pole-placement studies")
    add("")
    add(
        "Each grid point is a pole pair by natural frequency w_n and damping ratio zeta (zeta < 1: complex "
        "pair; zeta >= 1: real pair), flown over the whole sweep.  Breaking point: the smallest w whose run "
        "broke.  Lines: where the hover linearization (continuous: black; sampled: cyan dashed) changes "
        "stability.  Stars: the paper's poles."
    )
    add("")
    for name, res in data.studies.items():
        s = _grid_summary(res, limit)
        add(f"### {STUDY_TITLES[name]}")
        add("")
        g = res.study.grid
        add(
            f"{g.shape[0]} x {g.shape[1]} grid, w_n = {g.natural_frequencies[0]:g} … "
            f"{g.natural_frequencies[-1]:g} rad/s; best breaking point {_fmt(s['best'])} rad/s.  "
            f"Reached by {s['complex_reach']} of {s['complex_n']} complex points "
            f"(w_n {_range(s['complex_wn_range'])}) and {s['real_reach']} of {s['real_n']} real points "
            f"(w_n {_range(s['real_wn_range'])}).  Linear hover prediction vs simulation: "
            f"{_agreement(res, limit)}."
        )
        add("")
        add(f"![{name}]({fig[name]})")
        add("")

    # ---------------------------------------------------------------- hypothesis
    add("## 6. The hypothesis at matched bandwidth")
    add("")
    wn_txt = ", ".join(f"{w:g}" for w in cfg.hypothesis_wn)
    z_txt = ", ".join(f"{z:g}" for z in cfg.hypothesis_zeta)
    add(
        f"Complex attitude pairs w_n in {{{wn_txt}}} rad/s x zeta in {{{z_txt}}}, each against a critically "
        "damped real pair (zeta = 1) matched three ways: the same natural frequency (the same K_R = J w_n^2); "
        "the same 2 % settling time of the attitude design loop's step response (python-control `step_info`); "
        "the same slowest eigenvalue (repeated real pole at -zeta w_n).  Position poles -5, -5, plant "
        "convention, the full sweep, for the Mellinger and the Lee et al. controllers.  'avg' = the paper's "
        "mechanism: pairs where the complex pair's mean attitude error integral(e) dt = 2 zeta / w_n (from e = 1, "
        "e' = 0) is smaller than the real partner's."
    )
    add("")
    add(
        "| controller | matching | complex breaks later | same | real breaks later | complex has the faster mean"
        " attitude (avg) | … and still does not break later | delta_complex / delta_real at w = 0.5 (pairs) "
        "| at w = 1.0 (pairs) |"
    )
    add("|---|---|---|---|---|---|---|---|---|")
    for kind, h in data.hypothesis.items():
        for m in Matching:
            t = _tally(h, m, limit)
            add(
                f"| {kind} | {m.value} | {t['complex']} | {t['same']} | {t['real']} | {t['avg_smaller']} | "
                f"{t['avg_smaller_but_real_not_worse']} | {_fmt(t['delta_ratio_0.5'])} ({t['delta_pairs_0.5']}) | "
                f"{_fmt(t['delta_ratio_1'])} ({t['delta_pairs_1']}) |"
            )
    add("")
    add(
        "delta ratios are geometric means over the pairs where neither run broke (< 1: the complex pair tracks "
        "more precisely)."
    )
    add("")
    add(f"![hypothesis]({fig['hypothesis']})")
    add("")
    add(f"![separation]({fig['separation']})")
    add("")

    # ---------------------------------------------------------------- method
    add("## Method and decisions")
    add("")
    add(
        "- **Linearization**: the closed loop on CasADi symbols evaluates the same generated control laws as the "
        "numba controllers (`derivations/control_laws.py`; `flatctl/linearization/closed_loop.py`); "
        "`tests/test_linearize.py` checks them against the numba step kernels at random states (to ~1e-13) and "
        "the Jacobians against finite "
        "differences of the numba closed loop (continuous) and of one simulator step (sampled)."
    )
    add(
        "- **On a trajectory** the linearization is frozen-time (the Jacobian of the time-varying error "
        "dynamics at one instant); it does not by itself prove stability along the helix."
    )
    add("- **Breaking point** = smallest sweep w whose run broke (the paper's 'fully lose stability').")
    add(
        "- **Lee et al.** (CDC 2010): their eqs. (10)-(11), (15)-(17) literally, with the commanded angular "
        "velocity and acceleration from the flat-output map of the reference (flatness feedforward) and the "
        "paper's heading construction eq. (i_b) for b_1c (see `flatctl/controllers/lee.py`)."
    )
    add(
        "- **Gain convention**: the grids use `plant` (the requested poles are the design loops' eigenvalues).  "
        "The `monic` reading changes what a pole set means; table 1 shows both for the paper's sets."
    )
    add(
        "- **Grids**: 20 damping ratios, 10 complex and 10 real (zeta = 1 included), natural frequencies "
        "geometric; the study runs through an executor in chunks of "
        f"{cfg.chunk_size} runs (`--dask ADDRESS` for a Dask cluster)."
    )
    add("")
    add("## Reproduce")
    add("")
    add("```")
    add(f"{COMMAND}                          # this folder")
    add(f"{COMMAND} --reuse                  # reuse data/*.npz of the same studies, redo the rest")
    add(f"{COMMAND} --dask tcp://HOST:8786   # the studies' chunks on a Dask cluster")
    add("flatctl poles study --controller mellinger --loop attitude --n-wn 20   # one study")
    add("flatctl poles analyze --controller mellinger --attitude-poles=-20,-20   # one linearization")
    add("python -m analysis.benchmarks.poles_study   # wall time of the 20 x 20 attitude grid")
    add("```")
    add("")
    add(
        "Data: `data/<study>.npz` (`flatctl.studies.poles.StudyResult.load`), `data/summary.json` (paper sets, "
        "matched comparisons, linear summaries)."
    )
    add("")
    return "\n".join(L)


def _range(r) -> str:
    return "–" if r is None else f"{r[0]:.3g} … {r[1]:.3g} rad/s"


def _agreement(res: StudyResult, limit: float) -> str:
    """How often hover linear stability agrees with 'tracks w = 0.5 without breaking'."""
    om = np.asarray(res.study.sweep.omegas)
    k = int(np.argmin(np.abs(om - 0.5)))
    stable = res.hover_spectral_radius < 1.0
    ok = res.ok[..., k]
    if not np.isfinite(res.hover_spectral_radius).all():
        return "not computed"
    agree = int(np.sum(stable == ok))
    unstable_ok = int(np.sum(~stable & ok))
    stable_broke = int(np.sum(stable & ~ok))
    return (
        f"the sampled hover loop is stable exactly where the w = {om[k]:g} run survives at {agree} of "
        f"{stable.size} points ({unstable_ok} survive although linearly unstable, {stable_broke} break "
        f"although stable)"
    )


def _verdict(data: _Data) -> list[str]:
    limit = data.feasible_limit
    om = np.asarray(data.config.sweep.omegas)
    out = []
    lin = data.linear
    P = PAPER_POLES

    def bp(label):
        return _breaking(data.paper[label]["status"], om)

    def stable(d):
        return "stable" if d["spectral_radius"] < 1 else "unstable"

    # 1. the paper's sets in both readings of the gains
    facts = {}
    for conv in ("plant", "monic"):
        real, cplx = f"Mellinger, paper real, {conv}", f"Mellinger, paper complex, {conv}"
        dr, dc = lin[real], lin[cplx]
        att_r = np.array([complex(*z) for z in dr["designs"][1]["realized"]])
        att_c = np.array([complex(*z) for z in dc["designs"][1]["realized"]])
        pos = np.array([complex(*z) for z in dr["designs"][0]["realized"]])
        c_is_complex = bool(np.any(np.abs(att_c.imag) > 1e-9))
        facts[conv] = {
            "c_is_complex": c_is_complex,
            "sep_r": dr["separation"],
            "sep_c": dc["separation"],
            "bp_r": bp(real),
            "bp_c": bp(cplx),
            "stable_r": dr["spectral_radius"] < 1,
            "stable_c": dc["spectral_radius"] < 1,
            "slow_r": float(np.min(np.abs(att_r.real))),
        }
        out.append(
            f"- **The paper's sets, `{conv}` gains.** Real {pole_label(P.mellinger_attitude_real)} realizes attitude "
            f"poles {pole_text(att_r)}, complex {pole_label(P.mellinger_attitude_complex)} realizes "
            f"{pole_text(att_c)}{'' if c_is_complex else ' (**no complex pole is left**)'}; the position loop "
            f"realizes {pole_text(pos)}.  Time-scale separation {_fmt(dr['separation'])} (real) and "
            f"{_fmt(dc['separation'])} (complex); hover closed loop {stable(dr)} (real) / {stable(dc)} (complex); "
            f"breaking points {_bp_text(bp(real), limit)} (real) and {_bp_text(bp(cplx), limit)} (complex)."
        )
    # 2. the attitude grids
    grids = {}
    for name, kind in (("mellinger_attitude", "Mellinger"), ("lee_attitude", "Lee")):
        s = _grid_summary(data.studies[name], limit)
        grids[kind] = s
        res = data.studies[name]
        bpg = np.minimum(res.breaking_point, limit)
        unstable_reach = int(np.sum((res.hover_spectral_radius >= 1.0) & (bpg >= s["best"] - 1e-9)))
        forcing = max(d["helix_forcing"] for lab, d in lin.items() if lab.startswith(kind))
        why = (
            "its law realizes the reference exactly, largest helix forcing "
            f"{forcing:.1e}, so nothing excites the unstable modes in 10 s"
            if forcing < 1e-9
            else "slow growth within the 10 s"
        )
        out.append(
            f"- **{kind} attitude grid.** The best breaking point, {_fmt(s['best'])} rad/s"
            f"{' (the feasibility limit)' if s['best'] >= limit else ''}, is reached by {s['real_reach']} of "
            f"{s['real_n']} real pairs (w_n {_range(s['real_wn_range'])}) and {s['complex_reach']} of "
            f"{s['complex_n']} complex pairs (w_n {_range(s['complex_wn_range'])}); {unstable_reach} of these "
            f"points have a linearly unstable sampled hover loop ({why})."
        )
    # 3. slowing the outer loop
    slowed = {}
    for name, which in (("mellinger_position_real", "real"), ("mellinger_position_complex", "complex")):
        res = data.studies[name]
        bpg = np.minimum(res.breaking_point, limit)
        i, j = np.unravel_index(int(np.argmax(bpg)), bpg.shape)
        g = res.study.grid
        slowed[which] = float(bpg[i, j])
        d05 = float(res.delta_at(0.5)[i, j])
        out.append(
            f"- **Slowing the outer loop** around the paper's {which} attitude poles: the best breaking point over "
            f"the position grid is {_fmt(float(bpg[i, j]))} rad/s (position w_n = {g.natural_frequencies[i]:.3g} "
            f"rad/s, zeta = {g.damping_ratios[j]:g}; its delta at w = 0.5 is {_fmt(d05)} m: so slow a position loop "
            f"hardly tracks), against {_bp_text(bp(f'Mellinger, paper {which}, plant'), limit)} with the paper's "
            f"-5, -5."
        )
    # 4. matched comparisons
    wins: dict[str, list[str]] = {}
    precise: dict[str, list[str]] = {}
    for kind, h in data.hypothesis.items():
        parts = []
        wins[kind], precise[kind] = [], []
        for m in Matching:
            t = _tally(h, m, limit)
            parts.append(
                f"{m.value}: complex later in {t['complex']}, real later in {t['real']}, same in "
                f"{t['same']} of {t['n']}"
            )
            if t["complex"] > t["real"]:
                wins[kind].append(m.value)
            r05, r1 = t["delta_ratio_0.5"], t["delta_ratio_1"]
            if np.isfinite(r05) and np.isfinite(r1) and r05 < 1 and r1 < 1:
                precise[kind].append(m.value)
        t_nf = _tally(h, Matching.NATURAL_FREQUENCY, limit)
        out.append(
            f"- **{kind}, matched bandwidth.** " + "; ".join(parts) + ".  At the same natural frequency "
            f"the complex pair has the faster mean attitude (the paper's mechanism) in {t_nf['avg_smaller']} "
            f"of {t_nf['n']} pairs, yet breaks later than its real partner in {t_nf['complex']} of them.  "
            f"Complex pairs track more precisely on average (delta ratio < 1 at w = 0.5 and 1) "
            + (f"when matched by {_join(precise[kind])}." if precise[kind] else "under no matching.")
        )
    # 5. conclusion, from the facts above
    complex_matters = all(len(v) >= 2 for v in wins.values())
    s_m = grids["Mellinger"]
    if complex_matters:
        out.append(
            "- **Conclusion: complex attitude poles matter.** At matched bandwidth the complex pairs break "
            "later under at least two of the three matchings for both cascaded controllers."
        )
        return out
    too_slow = facts["plant"]["sep_r"] < 1 and facts["plant"]["bp_r"] < limit and s_m["real_reach"] > 0
    head = (
        "complex poles do not matter in themselves; the paper's real-pole choice was too slow an inner loop "
        "for its outer loop"
        if too_slow
        else "complex poles do not matter in themselves"
    )
    if not wins["Mellinger"] and not wins["Lee"]:
        where = (
            "under none of the three matchings do complex pairs break later more often than their real "
            "partners, for either controller"
        )
    else:
        where = (
            f"complex pairs break later more often than their real partners only when matched by "
            f"{_join(wins['Mellinger']) or 'nothing'} (Mellinger) and {_join(wins['Lee']) or 'nothing'} (Lee)"
        )
    txt = (
        f"- **Conclusion: {head}.**  At matched bandwidth real (critically damped) pairs break no earlier "
        f"than complex ones in most comparisons: {where}."
    )
    agree, n_cmp = _stiffer_tracks_better(data)
    if n_cmp:
        txt += (
            f"  Over all matched pairs of both controllers where both runs tracked at w = 1, the pair with the "
            f"larger natural frequency (the stiffer attitude loop, K_R = J w_n^2) tracked more precisely in "
            f"{agree} of {n_cmp}" + (": precision follows speed, not oscillation." if agree >= 0.8 * n_cmp else ".")
        )
    if too_slow:
        txt += (
            f"  The paper's real set has a separation of {_fmt(facts['plant']['sep_r'])} (its attitude loop "
            f"{_fmt(1 / facts['plant']['sep_r'])} times slower than its position loop), while real pairs with "
            f"w_n {_range(s_m['real_wn_range'])} reach the best breaking point {_fmt(s_m['best'])} rad/s; "
            f"slowing the position loop instead lifts the paper's real set to {_fmt(slowed['real'])} rad/s "
            f"(its complex set to {_fmt(slowed['complex'])} rad/s)."
        )
    mon = facts["monic"]
    if not mon["c_is_complex"] and mon["sep_c"] > mon["sep_r"] and (mon["bp_c"] >= mon["bp_r"]):
        txt += (
            f"  The paper's own observation is reproduced by the `monic` reading of its gains, where its "
            f"'complex' set is a real, fast inner loop (separation {_fmt(mon['sep_c'])}) and its 'real' set has "
            f"a slow attitude mode at {_fmt(-mon['slow_r'])} 1/s (separation {_fmt(mon['sep_r'])})."
        )
    out.append(txt)
    return out


def _stiffer_tracks_better(data: _Data, omega: float = 1.0) -> tuple[int, int]:
    """(pairs where the larger-w_n pair has the smaller delta at ``omega``, pairs compared)."""
    k = int(np.argmin(np.abs(np.asarray(data.config.sweep.omegas) - omega)))
    agree = n = 0
    for h in data.hypothesis.values():
        for o in h.outcomes:
            dc, dr = o.complex_delta[k], o.real_delta[k]
            if not (np.isfinite(dc) and np.isfinite(dr)) or o.pair.complex_wn == o.pair.real_wn or dc == dr:
                continue
            n += 1
            agree += (o.pair.complex_wn > o.pair.real_wn) == (dc < dr)
    return agree, n


def _join(items: Sequence[str]) -> str:
    items = list(items)
    if len(items) <= 1:
        return "".join(items)
    return ", ".join(items[:-1]) + " and " + items[-1]


def _bp_text(bp: float, limit: float) -> str:
    if not math.isfinite(bp):
        return "none broke"
    return f"w = {bp:g}" + (" (at the feasibility limit)" if bp >= limit else "")


def _summary_json(data: _Data) -> dict:
    limit = data.feasible_limit
    return {
        "feasibility_limit": limit,
        "paper_sets": data.paper,
        "linear": data.linear,
        "hypothesis": {kind: {m.name: _tally(h, m, limit) for m in Matching} for kind, h in data.hypothesis.items()},
        "hypothesis_pairs": {
            kind: [
                {
                    "matching": o.pair.matching.name,
                    "complex_wn": o.pair.complex_wn,
                    "complex_zeta": o.pair.complex_zeta,
                    "real_wn": o.pair.real_wn,
                    "complex_breaking": o.complex_breaking,
                    "real_breaking": o.real_breaking,
                    "complex_delta": list(o.complex_delta),
                    "real_delta": list(o.real_delta),
                }
                for o in h.outcomes
            ]
            for kind, h in data.hypothesis.items()
        },
        "grids": {name: _grid_summary(res, limit) for name, res in data.studies.items()},
    }


def build_report(
    out: str | Path = "reports/poles",
    config: ReportConfig | None = None,
    executor: Executor | None = None,
    reuse: bool = False,
    progress: Callable[[str], None] | None = None,
    figures: bool = True,
    warn: Callable[[str], None] = _warn,
) -> Path:
    """Compute everything and write ``out/`` (README.md, figures, data) whole or not at all.

    Parameters
    ----------
    out : path
        Report folder (replaced at the end).
    config : ReportConfig, optional
        Default: the full report.
    executor : Executor, optional
        Where the study chunks run (default: this process).
    reuse : bool
        Reuse ``out/data/<study>.npz`` whose stored study equals the configured one.
    progress : callable(str), optional
        Called after each of the :func:`n_steps` steps with what was done (e.g. the ``advance``
        of :func:`flatctl.cli.progress.progress_bar`).
    figures : bool
        Draw the figures (False: README and data only, e.g. for tests).
    warn : callable(str)
        Warnings, shown with or without ``progress`` (default: stderr), e.g. a ``data/<study>.npz``
        that ``reuse`` could not read and recomputes.
    """
    config = ReportConfig() if config is None else config
    executor = LocalExecutor() if executor is None else executor
    step = progress or (lambda message: None)
    out = Path(out)
    with write_report(out, "poles") as staging:
        data = _compute(config, executor, out if (reuse and out.exists()) else None, step, warn)
        with staging() as tmp:
            _write(data, tmp, figures)
            step("figures and data" if figures else "data")
    return out / "README.md"


def _write(data: _Data, tmp: Path, figures: bool) -> None:
    (tmp / "data").mkdir()
    for name, res in data.studies.items():
        res.save(tmp / "data" / f"{name}.npz")
    fig = {}
    limit = data.feasible_limit
    P = PAPER_POLES
    marks_att = [
        (1.0, 1.0, "paper real"),
        (
            abs(P.mellinger_attitude_complex[0]),
            -P.mellinger_attitude_complex[0].real / abs(P.mellinger_attitude_complex[0]),
            "paper complex",
        ),
    ]
    marks = {
        "mellinger_attitude": marks_att,
        "lee_attitude": marks_att,
        "mellinger_position_real": [(5.0, 1.0, "paper")],
        "mellinger_position_complex": [(5.0, 1.0, "paper")],
        "snap_position": [(10.0, 1.0, "paper")],
        "snap_yaw": [(10.0, 1.0, "paper")],
    }
    from flatctl.plots import figure_style

    with figure_style():
        for name, res in data.studies.items():
            if figures:
                _heatmaps(res, STUDY_TITLES[name], tmp / f"study_{name}.png", limit, marks[name])
            fig[name] = f"study_{name}.png"
        for key, fn in (
            ("eigenvalues", _fig_eigenvalues),
            ("bode", _fig_bode),
            ("responses", _fig_responses),
            ("paper_sets", _fig_paper_sets),
            ("hypothesis", _fig_hypothesis),
            ("separation", _fig_separation),
        ):
            if figures:
                fn(data, tmp / f"{key}.png")
            fig[key] = f"{key}.png"
    atomic_write_text(
        tmp / "data" / "summary.json",
        json.dumps(_summary_json(data), indent=1, sort_keys=True, default=float) + "\n",
    )
    atomic_write_text(tmp / "README.md", _readme(data, fig))


@click.command("poles")
@report_options("poles", "poles-quick")
@dask_option
@click.option(
    "--chunk-size", type=click.IntRange(min=1), default=2048, show_default=True, help="Runs per batched simulate call."
)
@click.option("--reuse", is_flag=True, help="Reuse OUT/data/<study>.npz whose stored study is the same.")
@click.option("--quick", is_flag=True, help="Tiny grids (a test of the pipeline, not the study).")
def command(out, quiet, debug, dask_address, dask_timeout, chunk_size, reuse, quick) -> None:
    """Regenerate reports/poles/ (README with figures and the computed verdict)."""
    from dataclasses import replace

    config = ReportConfig.quick_config() if quick else replace(ReportConfig(), chunk_size=chunk_size)
    target = out if out is not None else default_out("poles-quick" if quick else "poles")
    run_command(debug, lambda: ReportFolder.check(target, "poles"))  # before the progress bar and the Dask client
    executor = run_command(debug, lambda: make_executor(dask_address, dask_timeout, debug))
    click.echo(f"computing on {executor.describe()}")
    with progress_bar(n_steps(config), f"{len(config.studies())} pole studies, then the paper sets", quiet) as step:
        readme = run_command(debug, lambda: build_report(target, config, executor, reuse, progress=step))
    click.echo(f"report: {readme}")


if __name__ == "__main__":
    command(prog_name="python -m analysis.poles")
