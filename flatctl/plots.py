"""The figures a user asks for (``simulate --plot``, ``minsnap --plot``) and the figure style of every report.

The only module of flatctl that imports matplotlib (Agg backend; PNG and SVG, deterministic
bytes).  ``analysis/`` draws the reports' figures with these helpers and :data:`STYLE`.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
matplotlib.rcParams["svg.hashsalt"] = "flatctl"  # deterministic SVG ids: same run, same bytes
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from .flatness import reference_inputs  # noqa: E402
from .io import atomic_file  # noqa: E402
from .simulation.simulator import SimResult  # noqa: E402
from .trajectories.feasibility import FeasibilityLimits  # noqa: E402
from .trajectories.minsnap import MinSnapResult  # noqa: E402
from .vehicle.params import QuadParams  # noqa: E402

__all__ = [
    "FIGURE_FORMATS",
    "figure_format",
    "plot_components",
    "plot_minsnap",
    "plot_reference_rotor_speeds",
    "plot_rotor_speeds",
    "plot_run",
    "plot_trajectory_3d",
    "reference_rotor_speeds",
    "save_figure",
]

REAL = "tab:red"
DESIRED = "tab:green"


#: Formats a figure a user asks for may have (the extension of its path).
FIGURE_FORMATS = ("png", "pdf", "svg")


def figure_format(path: str | Path) -> str:
    """The format named by the extension of ``path`` (raises ValueError for an unknown one)."""
    fmt = Path(path).suffix.lstrip(".").lower()
    if fmt not in FIGURE_FORMATS:
        raise ValueError(f"{path}: unknown figure format {fmt or 'none'!r}; use .png, .pdf or .svg")
    return fmt


def save_figure(fig, path: str | Path, formats: tuple[str, ...] = ("png", "svg")) -> list[Path]:
    """Save ``fig`` as ``path`` with each suffix in ``formats`` (atomic per file); close it."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    out = []
    for fmt in formats:
        target = path.with_suffix(f".{fmt}")
        meta = {"Software": "flatctl"} if fmt == "png" else {"Date": None} if fmt == "svg" else {"CreationDate": None}
        with atomic_file(target) as tmp:
            fig.savefig(tmp, format=fmt, dpi=130, bbox_inches="tight", metadata=meta)
        out.append(target)
    plt.close(fig)
    return out


def _valid(result: SimResult, i: int) -> int:
    """Number of recorded instants up to the break of vehicle i."""
    if np.isnan(result.t_break[i]):
        return result.t.shape[0]
    return int(np.searchsorted(result.t, result.t_break[i], side="right"))


def plot_trajectory_3d(ax, result: SimResult, i: int, title: str = "") -> None:
    rec = result.recording
    k = _valid(result, i)
    ax.plot(*rec.r_T[:k, i].T, color=DESIRED, lw=2.5, label="desired")
    ax.plot(*rec.r[:k, i].T, color=REAL, lw=1.0, label="real")
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    ax.set_zlabel("z [m]")
    ax.set_title(title)
    ax.legend(loc="upper left")


def plot_components(axes, result: SimResult, i: int) -> None:
    rec = result.recording
    k = _valid(result, i)
    for a, ax in enumerate(axes):
        ax.plot(result.t[:k], rec.r_T[:k, i, a], color=DESIRED, lw=2.5, label="desired")
        ax.plot(result.t[:k], rec.r[:k, i, a], color=REAL, lw=1.0, label="real")
        ax.set_ylabel(f"{'xyz'[a]} [m]")
        ax.grid(alpha=0.3)
    axes[0].legend(loc="upper right")
    axes[-1].set_xlabel("t [s]")


def plot_rotor_speeds(ax, result: SimResult, i: int, s_max: float, bidirectional: bool = False) -> None:
    rec = result.recording
    k = min(_valid(result, i), rec.s.shape[0])
    for r in range(4):
        ax.plot(result.t[:k], rec.s[:k, i, r], lw=1.0, label=f"rotor {r + 1}")
    lo = -s_max if bidirectional else 0.0
    ax.axhline(s_max, color="k", ls="--", lw=1, label="s_max")
    ax.axhline(lo, color="k", ls=":", lw=1, label="-s_max" if bidirectional else "0")
    if not np.isnan(result.t_break[i]):
        ax.axvline(result.t_break[i], color="tab:gray", lw=1, label="break")
    ax.set_xlabel("t [s]")
    ax.set_ylabel("rotor speed [rad/s]")
    ax.grid(alpha=0.3)
    ax.legend(loc="lower left", fontsize=8, ncol=3)


def plot_run(
    result: SimResult, i: int, path: str | Path, title: str, s_max: float, bidirectional: bool = False
) -> list[Path]:
    """Four-panel summary of vehicle i: 3-D path, components, error, rotor speeds."""
    if result.recording is None:
        raise ValueError("plot_run needs a recorded simulation (SimConfig(record=True))")
    fig = plt.figure(figsize=(12, 8))
    ax3 = fig.add_subplot(2, 2, 1, projection="3d")
    plot_trajectory_3d(ax3, result, i)
    gs = fig.add_gridspec(6, 2)
    comp = [fig.add_subplot(gs[a, 1]) for a in range(3)]
    plot_components(comp, result, i)
    axe = fig.add_subplot(gs[3:, 1])
    k = _valid(result, i)
    err = np.linalg.norm(result.recording.r[:k, i] - result.recording.r_T[:k, i], axis=-1)
    axe.semilogy(result.t[:k], np.maximum(err, 1e-12))
    axe.set_xlabel("t [s]")
    axe.set_ylabel("|r - r_T| [m]")
    axe.grid(alpha=0.3)
    axr = fig.add_subplot(2, 2, 3)
    plot_rotor_speeds(axr, result, i, s_max, bidirectional)
    fig.suptitle(f"{title}: delta = {result.delta[i]:.3g} m, {result.reason(i)}")
    return save_figure(fig, path, formats=(figure_format(path),))


# ----------------------------------------------------------------------- minimum snap
_COLORS = ("tab:blue", "tab:orange", "tab:green", "tab:red", "tab:purple", "tab:brown")


def reference_rotor_speeds(result: MinSnapResult, params: QuadParams, points_per_segment: int = 100):
    """(t (K,), s (K, 4)): the rotor speeds of the flat-output map along a result [s, rad/s]."""
    traj = result.trajectory
    bp = traj.waypoint_times
    s = np.linspace(0.0, 1.0, points_per_segment + 1)[:-1]
    t = np.concatenate([(bp[:-1, None] + np.diff(bp)[:, None] * s).reshape(-1), bp[-1:]])
    return t, reference_inputs(traj.flat_output(t), params).s


def plot_reference_rotor_speeds(
    ax, result: MinSnapResult, params: QuadParams, title: str = "", limits: FeasibilityLimits | None = None
) -> None:
    """Rotor speeds the reference asks for, with the vehicle's range (and the limits' margin)."""
    t, s = reference_rotor_speeds(result, params)
    for i in range(4):
        ax.plot(t, s[:, i], lw=1.2, color=_COLORS[i], label=f"rotor {i + 1}")
    lo = -params.s_max if params.bidirectional else 0.0
    ax.axhline(params.s_max, color="k", ls="--", lw=1, label="s_max")
    ax.axhline(lo, color="k", ls=":", lw=1, label="-s_max" if params.bidirectional else "0")
    if limits is not None:
        a, b = limits.speed_bounds
        ax.axhspan(b, params.s_max, color="tab:gray", alpha=0.15, lw=0)
        ax.axhspan(lo, a, color="tab:gray", alpha=0.15, lw=0, label=f"margin {limits.margin:g}")
    for tw in result.trajectory.waypoint_times:
        ax.axvline(tw, color="tab:gray", lw=0.5, alpha=0.5)
    ax.set_xlabel("t [s]")
    ax.set_ylabel("reference rotor speed [rad/s]")
    ax.set_title(title)
    ax.grid(alpha=0.3)
    ax.legend(loc="lower left", fontsize=7, ncol=3)


def plot_minsnap(
    result: MinSnapResult,
    path: str | Path,
    params: QuadParams = QuadParams(),
    simulations: Sequence[tuple[str, object]] = (),
    title: str = "",
) -> list[Path]:
    """Summary figure: 3-D path and waypoints, components, reference rotor speeds, tracking errors.

    Parameters
    ----------
    result : MinSnapResult
    path : path
        Figure path; its extension names the format (.png, .pdf or .svg).
    params : QuadParams
    simulations : sequence of (label, SimResult)
        Recorded closed-loop runs on this trajectory (vehicle 0 of each).
    """
    traj = result.trajectory
    wp = result.problem.waypoints
    t = np.linspace(0.0, traj.duration, 1200)
    fo = traj.flat_output(t)
    fig = plt.figure(figsize=(13, 8.5))
    ax3 = fig.add_subplot(2, 2, 1, projection="3d")
    ax3.plot(*fo.r.T, color="tab:green", lw=2.0, label="reference")
    ax3.scatter(*wp.position.T, color="k", s=18, label="waypoints", depthshade=False)
    for k, (label, sim) in enumerate(simulations):
        rec = sim.recording
        n = rec.r.shape[0] if np.isnan(sim.t_break[0]) else int(np.searchsorted(sim.t, sim.t_break[0], "right"))
        ax3.plot(*rec.r[:n, 0].T, lw=1.0, color=_COLORS[(k + 3) % len(_COLORS)], label=label)
    ax3.set_xlabel("x [m]")
    ax3.set_ylabel("y [m]")
    ax3.set_zlabel("z [m]")
    ax3.legend(loc="upper left", fontsize=7)
    gs = fig.add_gridspec(8, 2)
    comp = [fig.add_subplot(gs[a, 1]) for a in range(4)]
    for a in range(3):
        comp[a].plot(t, fo.r[:, a], color="tab:green", lw=1.5)
        comp[a].scatter(traj.waypoint_times, wp.position[:, a], color="k", s=10, zorder=3)
        comp[a].set_ylabel(f"{'xyz'[a]} [m]")
        comp[a].grid(alpha=0.3)
        comp[a].tick_params(labelbottom=False)
    comp[3].plot(t, traj.yaw_unwrapped(t), color="tab:green", lw=1.5)
    comp[3].scatter(traj.waypoint_times, wp.psi, color="k", s=10, zorder=3)
    comp[3].set_ylabel("psi [rad]")
    comp[3].grid(alpha=0.3)
    axe = fig.add_subplot(gs[5:, 1])
    if simulations:
        for k, (label, sim) in enumerate(simulations):
            rec = sim.recording
            err = np.linalg.norm(rec.r[:, 0] - rec.r_T[:, 0], axis=-1)
            n = err.shape[0] if np.isnan(sim.t_break[0]) else int(np.searchsorted(sim.t, sim.t_break[0], "right"))
            axe.semilogy(
                sim.t[:n],
                np.maximum(err[:n], 1e-9),
                color=_COLORS[(k + 3) % len(_COLORS)],
                label=f"{label}: delta = {sim.delta[0]:.3g} m, {sim.reason(0)}",
            )
        axe.set_ylabel("|r - r_T| [m]")
        axe.legend(loc="lower right", fontsize=7)
    else:
        speed = np.linalg.norm(fo.r_dot, axis=-1)
        acc = np.linalg.norm(fo.r_ddot, axis=-1)
        axe.plot(t, speed, label="|v| [m/s]")
        axe.plot(t, acc, label="|a| [m/s^2]")
        axe.legend(loc="upper right", fontsize=7)
    axe.set_xlabel("t [s]")
    axe.grid(alpha=0.3)
    axr = fig.add_subplot(2, 2, 3)
    plot_reference_rotor_speeds(axr, result, params, limits=result.problem.feasibility)
    fig.suptitle(
        title or f"minimum snap: {wp.n_segments} segments, T = {result.total_time:.3g} s, J = {result.cost:.4g}"
    )
    return save_figure(fig, path, formats=(figure_format(path),))
