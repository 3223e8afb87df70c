"""The paper's figures, redrawn from a :class:`~flatctl.studies.paper.PaperRun`.

Every function writes PNG and SVG (``flatctl.plots.save_figure``) and returns the paths.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import numpy as np

from flatctl.plots import (
    legend_below,
    legend_right,
    plot_components,
    plot_rotor_speeds,
    plot_trajectory_3d,
    plt,
    save_figure,
    styled,
)
from flatctl.studies.claims import pole_type_responses
from flatctl.studies.paper import PaperRun

__all__ = [
    "dataflow_mellinger",
    "dataflow_snap",
    "pole_types",
    "rotor_speeds_near_break",
    "tracking_error",
    "trajectories",
    "trajectory_3d",
    "trajectory_components",
]

STYLE = {
    "snap-corrected": ("tab:red", "-", "o"),
    "snap-corrected-midpoint": ("darkred", "--", "o"),
    "snap-paper": ("salmon", ":", "v"),
    "snap-paper-fixed-sign": ("tab:orange", "-.", "^"),
    "snap-corrected-complex": ("tab:pink", "--", "s"),
    "mellinger-real-plant": ("tab:blue", ":", "v"),
    "mellinger-complex-plant": ("tab:blue", "-", "o"),
    "mellinger-complex-position-plant": ("lightsteelblue", "--", "s"),
    "mellinger-real-monic": ("tab:green", ":", "v"),
    "mellinger-complex-monic": ("tab:green", "-", "o"),
    "mellinger-complex-position-monic": ("yellowgreen", "--", "s"),
}


@styled
def pole_types(path: Path) -> list[Path]:
    """Fig. pole_types: convergence from 1 to 0 with real and complex poles, cumulative averages."""
    t, resp = pole_type_responses()
    fig, ax = plt.subplots(figsize=(8.5, 4))
    for name, color, poles in (("real", "tab:blue", "-1, -1"), ("complex", "tab:red", "-0.5 ± 3j")):
        x, avg = resp[name]
        ax.plot(t, x, color=color, lw=1.5, label=f"{name} poles ({poles})")
        ax.plot(t, avg, color=color, lw=1.2, ls="--", label=f"cumulative average, {name}")
    ax.axhline(0, color="k", lw=0.6)
    ax.set_xlabel("t [s]")
    ax.set_ylabel("x [-] (unit initial value)")
    ax.set_title("Convergence from 1 to 0 (Mellinger attitude poles of Table 'Used poles')")
    legend_right(ax)
    return save_figure(fig, path)


@styled
def tracking_error(run: PaperRun, path: Path) -> list[Path]:
    """Fig. tracking: delta versus w for every configuration, log scale, breaking points marked."""
    fig, axes = plt.subplots(1, 2, figsize=(14, 6.5), sharey=True)
    groups = (
        ("Snap", [c for c in run.configurations if c.controller == "Snap"]),
        ("Mellinger", [c for c in run.configurations if c.controller == "Mellinger"]),
    )
    for ax, (title, configs) in zip(axes, groups, strict=True):
        for c in configs:
            sw = run.bounded[c.key]
            color, ls, marker = STYLE.get(c.key, ("k", "-", "o"))
            d = np.maximum(sw.delta, 1e-9)
            ok = sw.ok
            ax.plot(sw.omegas[ok], d[ok], color=color, ls=ls, marker=marker, ms=4, label=c.label)
            if (~ok).any():
                ax.plot(sw.omegas[~ok], d[~ok], color=color, ls="none", marker=marker, ms=5, mfc="none")
            bp = sw.breaking_point.omega_star
            if sw.breaking_point.broke:
                ax.plot([bp], [d[sw.index(bp)]], color=color, marker="X", ms=11, mec="k", ls="none")
        ax.set_yscale("log")
        ax.set_xlabel("helix angular speed w [rad/s]")
        ax.set_title(title)
        ax.legend(loc="upper left", bbox_to_anchor=(0.0, -0.13), ncol=1, frameon=False)
    axes[0].set_ylabel("delta = max |r - r_T| [m]")
    fig.suptitle("Maximum tracking error delta against w (X: breaking point; hollow markers: broken runs)")
    return save_figure(fig, path)


@styled
def trajectories(run: PaperRun, omega: float, keys: Sequence[str], path_3d: Path, path_components: Path) -> list[Path]:
    """Figs. 3d_* and 2d_*: real and desired trajectories at w, in 3-D and by component."""
    return trajectory_3d(run, omega, keys, path_3d) + trajectory_components(run, omega, keys, path_components)


@styled
def trajectory_3d(run: PaperRun, omega: float, keys: Sequence[str], path: Path) -> list[Path]:
    """Figs. 3d_*: real and desired trajectories at w in 3-D, one panel per configuration."""
    keys = [k for k in keys if k in run.bounded]
    fig = plt.figure(figsize=(5.5 * len(keys), 5))
    for j, key in enumerate(keys):
        sw = run.bounded[key]
        ax = fig.add_subplot(1, len(keys), j + 1, projection="3d")
        i = sw.index(omega)
        plot_trajectory_3d(ax, sw.result, i, f"{sw.label}\nw = {sw.omegas[i]:g} rad/s: delta = {sw.delta[i]:.2e} m")
    legend_below(fig, fig.axes[:1], ncol=2)
    return save_figure(fig, path)


@styled
def trajectory_components(run: PaperRun, omega: float, keys: Sequence[str], path: Path) -> list[Path]:
    """Figs. 2d_*: components of the real and desired trajectories at w against time, one column per configuration."""
    keys = [k for k in keys if k in run.bounded]
    fig, axes = plt.subplots(3, len(keys), figsize=(5.5 * len(keys), 6.5), sharex=True, squeeze=False)
    for j, key in enumerate(keys):
        sw = run.bounded[key]
        i = sw.index(omega)
        plot_components(axes[:, j], sw.result, i)
        axes[0, j].set_title(f"{sw.label}\nw = {sw.omegas[i]:g} rad/s")
    legend_below(fig, axes[:1, 0], ncol=2)
    return save_figure(fig, path)


@styled
def rotor_speeds_near_break(run: PaperRun, keys: Sequence[str], path: Path) -> list[Path]:
    """Fig. rotor_limit: rotor speeds at the last w before the break and at the break, 0 and s_max drawn."""
    keys = [k for k in keys if k in run.bounded]
    p = run.experiment.params
    fig, axes = plt.subplots(len(keys), 2, figsize=(13, 4.2 * len(keys)), squeeze=False)
    for row, key in enumerate(keys):
        sw = run.bounded[key]
        bp = sw.breaking_point
        j = sw.index(bp.omega_star) if bp.broke else len(sw.omegas) - 1
        for col, i in enumerate((max(j - 1, 0), j)):
            ax = axes[row, col]
            plot_rotor_speeds(ax, sw.result, i, p.s_max, p.bidirectional)
            ax.set_title(f"{sw.label}\nw = {sw.omegas[i]:g} rad/s: {sw.result.reason(i)}")
    legend_below(fig, ncol=7)
    return save_figure(fig, path)


def _block(ax, xy, text, color="#e8eef7", w=2.3, h=0.9):
    from matplotlib.patches import FancyBboxPatch

    x, y = xy
    ax.add_patch(FancyBboxPatch((x - w / 2, y - h / 2), w, h, boxstyle="round,pad=0.05", fc=color, ec="k", lw=1))
    ax.text(x, y, text, ha="center", va="center", fontsize=8)


def _path(ax, points, text="", at=0, offset=(0.0, 0.12)):
    """A routed connection: polyline through ``points``, arrowhead at the end, label on segment ``at``."""
    xs, ys = zip(*points, strict=True)
    ax.plot(xs, ys, color="k", lw=1.0)
    ax.annotate("", xy=points[-1], xytext=points[-2], arrowprops={"arrowstyle": "->", "lw": 1.0})
    if text:
        (x0, y0), (x1, y1) = points[at], points[at + 1]
        ax.text(
            (x0 + x1) / 2 + offset[0],
            (y0 + y1) / 2 + offset[1],
            text,
            ha="center",
            va="bottom",
            fontsize=7,
            bbox={"fc": "white", "ec": "none", "pad": 0.5},
        )


def _canvas(title, size=(14, 5.2), xlim=(0, 14.4), ylim=(0, 5.2)):
    fig, ax = plt.subplots(figsize=size)
    ax.set_xlim(*xlim)
    ax.set_ylim(*ylim)
    ax.axis("off")
    ax.set_title(title)
    return fig, ax


GREY, CTRL, MAP, MEM = "#eeeeee", "#e8eef7", "#e3f4e1", "#fdf2d0"


@styled
def dataflow_snap(path: Path) -> list[Path]:
    """Fig. snap_graph: data flow of the Snap controller (parallel position and yaw controllers)."""
    fig, ax = _canvas("Data flow of the Snap controller: parallel position and yaw controllers, thrust kept as state")
    _block(ax, (1.4, 4.2), "reference\nr_T ... r''''_T\npsi_T, psi'_T, psi''_T", GREY)
    _block(ax, (1.4, 1.4), "sensors\nr, r', R, omega", GREY)
    _block(ax, (4.3, 2.8), "r'', r''' from p, p', R, omega\n(translation; derived sign)", MAP)
    _block(ax, (4.3, 1.0), "memory\np, p'", MEM)
    _block(ax, (7.2, 4.2), "position controller\nr''''_des = r''''_T - K_1 e''' - ... - K_4 e", CTRL, w=2.6)
    _block(ax, (7.2, 1.4), "yaw controller\npsi''_des = psi''_T - K_5 e_psi' - K_6 e_psi", CTRL, w=2.6)
    _block(ax, (10.0, 2.8), "snap map\n(eqs. proj_2, al_k)", MAP)
    _block(ax, (12.6, 4.2), "integrate p'' twice\np_des, held 10 ms", MEM)
    _block(ax, (12.6, 1.4), "tau_B = J alpha + w x J w\n(eq. rotational)", MAP)
    _path(ax, [(2.55, 4.2), (5.9, 4.2)], "r_T ... r''''_T")
    _path(ax, [(2.55, 3.9), (5.7, 3.9), (5.7, 1.85)], "psi_T, psi'_T, psi''_T", at=1, offset=(0.75, -0.3))
    _path(ax, [(2.55, 1.75), (3.15, 2.35)], "R, omega", offset=(-0.55, -0.05))
    _path(ax, [(2.55, 1.6), (5.9, 1.6)], "R, omega", offset=(1.05, 0.0))
    _path(ax, [(4.3, 1.45), (4.3, 2.35)])
    _path(ax, [(5.45, 3.1), (6.0, 3.75)], "r'', r'''", offset=(-0.45, 0.0))
    _path(ax, [(8.5, 3.75), (9.6, 3.25)], "r''''_des", offset=(0.35, 0.05))
    _path(ax, [(8.5, 1.85), (9.6, 2.35)], "psi''_des", offset=(0.35, -0.25))
    _path(ax, [(11.15, 3.1), (11.45, 3.75)], "p''_des", offset=(-0.4, 0.0))
    _path(ax, [(11.15, 2.5), (11.45, 1.85)], "alpha_des", offset=(-0.5, -0.25))
    _path(
        ax,
        [(12.6, 3.75), (12.6, 3.3), (13.9, 3.3), (13.9, 0.3), (4.3, 0.3), (4.3, 0.55)],
        "p, p' stored for the next step",
        at=3,
        offset=(0, 0.05),
    )
    _path(ax, [(13.75, 4.2), (14.1, 4.2)])
    ax.text(14.12, 4.2, "p", fontsize=8, va="center")
    _path(ax, [(13.75, 1.4), (14.1, 1.4)])
    ax.text(14.12, 1.4, "tau", fontsize=8, va="center")
    return save_figure(fig, path)


@styled
def dataflow_mellinger(path: Path) -> list[Path]:
    """Fig. mellinger_graph: data flow of the Mellinger controller (cascaded loops)."""
    fig, ax = _canvas("Data flow of the Mellinger controller: position loop cascaded into the attitude loop")
    _block(ax, (1.4, 4.2), "reference\nr_T, r'_T, r''_T, r'''_T\npsi_T, psi'_T", GREY)
    _block(ax, (1.4, 1.2), "sensors\nr, r', R, omega", GREY)
    _block(ax, (4.6, 4.2), "position controller\nF_des = -K_p e_r' - K_v e_r\n+ m g k + m r''_T", CTRL)
    _block(ax, (7.9, 4.2), "p_des = F_des . k_B", CTRL)
    _block(ax, (7.9, 2.7), "R_des (eqs. 16, i_b)\nk_B,des = F_des/|F_des|, h_T", MAP)
    _block(ax, (4.6, 1.2), "omega_T (flat-output map,\neqs. proj_1, om_k)", MAP)
    _block(ax, (11.2, 2.7), "attitude controller\ntau_B = -K_R e_R - K_omega e_omega", CTRL, w=2.7)
    _path(ax, [(2.55, 4.2), (3.45, 4.2)])
    _path(ax, [(5.75, 4.2), (6.75, 4.2)], "F_des")
    _path(ax, [(6.25, 4.2), (6.25, 2.7), (6.75, 2.7)])
    _path(
        ax,
        [(1.4, 3.75), (1.4, 2.6), (3.0, 2.6), (3.0, 1.45), (3.45, 1.45)],
        "r''_T, r'''_T, psi_T, psi'_T",
        at=1,
        offset=(0.0, 0.05),
    )
    _path(
        ax,
        [(2.55, 1.0), (2.9, 1.0), (2.9, 0.3), (11.2, 0.3), (11.2, 2.25)],
        "R, omega (and r, r' to the position loop)",
        at=2,
        offset=(0, 0.05),
    )
    _path(ax, [(9.05, 2.7), (9.85, 2.7)], "R_des")
    _path(ax, [(5.75, 1.2), (10.4, 1.2), (10.4, 2.25)], "omega_T", offset=(0, 0.05))
    _path(ax, [(9.05, 4.2), (14.1, 4.2)], "p_des (thrust)")
    _path(ax, [(12.55, 2.7), (14.1, 2.7)], "tau_B")
    return save_figure(fig, path)
