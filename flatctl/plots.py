"""The figures a user asks for (``simulate --plot``, ``minsnap --plot``) and the figure style of every report.

The only module of flatctl that imports matplotlib (Agg backend; PNG and SVG, deterministic
bytes).  ``analysis/`` draws the reports' figures with these helpers: every figure, here and in
the reports, is drawn inside :func:`figure_style` (the rc settings :data:`STYLE`), puts its legend
outside the data (:func:`legend_below`, :func:`legend_right`) and is written by :func:`save_figure`
(PNG and SVG).
"""

from __future__ import annotations

import functools
from collections.abc import Callable, Iterator, Sequence
from contextlib import contextmanager
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
matplotlib.rcParams["svg.hashsalt"] = "flatctl"  # deterministic SVG ids: same run, same bytes
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from matplotlib.ticker import MaxNLocator  # noqa: E402

from .flatness import reference_inputs  # noqa: E402
from .io import atomic_file  # noqa: E402
from .simulation.simulator import SimResult  # noqa: E402
from .trajectories.feasibility import FeasibilityLimits  # noqa: E402
from .trajectories.minsnap import MinSnapResult  # noqa: E402
from .vehicle.params import QuadParams  # noqa: E402

__all__ = [
    "FIGURE_FORMATS",
    "STYLE",
    "figure_format",
    "figure_style",
    "legend_below",
    "legend_right",
    "plot_components",
    "plot_minsnap",
    "plot_reference_rotor_speeds",
    "plot_rotor_speeds",
    "plot_run",
    "plot_trajectory_3d",
    "reference_rotor_speeds",
    "save_figure",
    "styled",
]

REAL = "tab:red"
DESIRED = "tab:green"
_COLORS = ("tab:blue", "tab:orange", "tab:green", "tab:red", "tab:purple", "tab:brown")
#: Rotor colours: none is the desired (green) or real (red) path's.
ROTOR_COLORS = ("tab:blue", "tab:orange", "tab:purple", "tab:cyan")


#: The one figure style of flatctl (reports and user figures): matplotlib rc settings.  Sizes are
#: for a figure printed at 1/2 to 1/1 of a page width: titles 10 pt, labels 10 pt, ticks 9 pt,
#: legends 8 pt; constrained layout (titles, labels and outside legends never overlap); a light
#: grid; SVG text as text and deterministic SVG ids (same run, same bytes).
STYLE: dict[str, object] = {
    "font.size": 10.0,
    "axes.titlesize": 10.0,
    "axes.labelsize": 10.0,
    "xtick.labelsize": 9.0,
    "ytick.labelsize": 9.0,
    "legend.fontsize": 8.0,
    "legend.framealpha": 0.9,
    "figure.titlesize": 11.0,
    "axes.grid": True,
    "axes.grid.which": "both",
    "grid.alpha": 0.25,
    "grid.linewidth": 0.6,
    "lines.linewidth": 1.4,
    "lines.markersize": 4.0,
    "axes.formatter.use_mathtext": True,
    "figure.constrained_layout.use": True,
    "savefig.dpi": 130,
    "svg.fonttype": "none",
    "svg.hashsalt": "flatctl",
}


@contextmanager
def figure_style() -> Iterator[None]:
    """Draw inside flatctl's figure style: ``with figure_style(): fig, ax = plt.subplots(...)``.

    Yields
    ------
    None
        The rc settings :data:`STYLE` hold inside the ``with`` block (matplotlib reads them when
        a figure and its artists are created).
    """
    with matplotlib.rc_context(STYLE):
        yield


def styled(draw: Callable) -> Callable:
    """Decorator: run the figure function ``draw`` inside :func:`figure_style`.

    Parameters
    ----------
    draw : callable
        A function that creates and saves figures.

    Returns
    -------
    callable
        The same function, drawing in flatctl's style.
    """

    @functools.wraps(draw)
    def wrapper(*args, **kwargs):
        with figure_style():
            return draw(*args, **kwargs)

    return wrapper


def _unique_handles(axes) -> tuple[list, list[str]]:
    handles, labels = [], []
    for ax in np.ravel(axes):
        for h, lab in zip(*ax.get_legend_handles_labels(), strict=True):
            if lab not in labels and not lab.startswith("_"):
                handles.append(h)
                labels.append(lab)
    return handles, labels


def legend_below(fig, axes=None, ncol: int = 4, **kwargs):
    """One legend for the whole figure, below its panels (so it covers no data).

    Parameters
    ----------
    fig : matplotlib.figure.Figure
        A figure with constrained layout (:func:`figure_style`).
    axes : sequence of Axes, optional
        The panels whose labelled artists the legend lists (each label once); default: all.
    ncol : int
        Number of legend columns.
    **kwargs
        Passed to :meth:`matplotlib.figure.Figure.legend`.

    Returns
    -------
    matplotlib.legend.Legend or None
        None when no artist has a label.
    """
    handles, labels = _unique_handles(fig.axes if axes is None else axes)
    if not handles:
        return None
    return fig.legend(handles, labels, loc="outside lower center", ncol=min(ncol, len(labels)), **kwargs)


def legend_right(ax, **kwargs):
    """The legend of one panel, outside it on the right (so it covers no data).

    Parameters
    ----------
    ax : matplotlib.axes.Axes
        The panel.
    **kwargs
        Passed to :meth:`matplotlib.axes.Axes.legend`.

    Returns
    -------
    matplotlib.legend.Legend
    """
    return ax.legend(loc="upper left", bbox_to_anchor=(1.01, 1.0), borderaxespad=0.0, **kwargs)


#: Formats a figure a user asks for may have (the extension of its path).
FIGURE_FORMATS = ("png", "pdf", "svg")


def figure_format(path: str | Path) -> str:
    """The format named by the extension of ``path``.

    Parameters
    ----------
    path : path
        A figure file name.

    Returns
    -------
    str
        One of :data:`FIGURE_FORMATS`.

    Raises
    ------
    ValueError
        For an unknown extension (the message names the allowed ones).
    """
    fmt = Path(path).suffix.lstrip(".").lower()
    if fmt not in FIGURE_FORMATS:
        raise ValueError(f"{path}: unknown figure format {fmt or 'none'!r}; use .png, .pdf or .svg")
    return fmt


def save_figure(fig, path: str | Path, formats: tuple[str, ...] = ("png", "svg")) -> list[Path]:
    """Save ``fig`` as ``path`` with each suffix in ``formats`` (each file atomic); close the figure.

    Every report figure is written by this function, in PNG and SVG, with deterministic bytes
    (no dates in the metadata, fixed SVG ids).

    Parameters
    ----------
    fig : matplotlib.figure.Figure
        The figure.
    path : path
        The file name; its suffix is replaced by each format's.
    formats : tuple of str
        Formats to write (from :data:`FIGURE_FORMATS`).

    Returns
    -------
    list of Path
        The files written, in the order of ``formats``.
    """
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
    """Desired and real paths of vehicle ``i`` in 3-D, up to its break.

    Parameters
    ----------
    ax : mpl_toolkits.mplot3d.axes3d.Axes3D
        A 3-D panel.
    result : SimResult
        A recorded simulation (``SimConfig(record=True)``).
    i : int
        The vehicle.
    title : str
        Panel title.

    Notes
    -----
    Labels "desired" and "real": add the legend with :func:`legend_below` or :func:`legend_right`.
    """
    rec = result.recording
    k = _valid(result, i)
    ax.plot(*rec.r_T[:k, i].T, color=DESIRED, lw=2.5, label="desired")
    ax.plot(*rec.r[:k, i].T, color=REAL, lw=1.0, label="real")
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    ax.set_zlabel("z [m]")
    for axis in (ax.xaxis, ax.yaxis, ax.zaxis):  # few enough ticks that the labels do not run together
        axis.set_major_locator(MaxNLocator(5))
    ax.set_title(title)


def plot_components(axes, result: SimResult, i: int, time_label: bool = True) -> None:
    """Desired and real x, y, z of vehicle ``i`` against time, one panel each, up to its break.

    Parameters
    ----------
    axes : sequence of 3 Axes
        The panels for x, y and z (a stack sharing the time axis).
    result : SimResult
        A recorded simulation (``SimConfig(record=True)``).
    i : int
        The vehicle.
    time_label : bool
        Label the last panel's time axis "t [s]" (False when a panel below carries it).
    """
    rec = result.recording
    k = _valid(result, i)
    for a, ax in enumerate(axes):
        ax.plot(result.t[:k], rec.r_T[:k, i, a], color=DESIRED, lw=2.5, label="desired")
        ax.plot(result.t[:k], rec.r[:k, i, a], color=REAL, lw=1.0, label="real")
        ax.set_ylabel(f"{'xyz'[a]} [m]")
        if a < len(axes) - 1:
            ax.tick_params(labelbottom=False)
    if time_label:
        axes[-1].set_xlabel("t [s]")


def plot_rotor_speeds(ax, result: SimResult, i: int, s_max: float, bidirectional: bool = False) -> None:
    """Rotor speeds of vehicle ``i`` against time with the bounds (0 or -s_max, s_max) and the break.

    Parameters
    ----------
    ax : matplotlib.axes.Axes
        The panel.
    result : SimResult
        A recorded simulation (``SimConfig(record=True)``).
    i : int
        The vehicle.
    s_max : float
        Rotor speed bound [rad/s].
    bidirectional : bool
        Rotors in [-s_max, s_max] (else [0, s_max]).

    Notes
    -----
    The lines are labelled ("rotor 1" ... "rotor 4", "s_max", "0", "break"): add the legend with
    :func:`legend_below` or :func:`legend_right`, outside the data.
    """
    rec = result.recording
    k = min(_valid(result, i), rec.s.shape[0])
    for r in range(4):
        ax.plot(result.t[:k], rec.s[:k, i, r], lw=1.0, color=ROTOR_COLORS[r], label=f"rotor {r + 1}")
    lo = -s_max if bidirectional else 0.0
    ax.axhline(s_max, color="k", ls="--", lw=1, label="s_max")
    ax.axhline(lo, color="k", ls=":", lw=1, label="-s_max" if bidirectional else "0 (lower bound)")
    if not np.isnan(result.t_break[i]):
        ax.axvline(result.t_break[i], color="tab:gray", lw=1, label="break")
    ax.set_xlabel("t [s]")
    ax.set_ylabel("rotor speed [rad/s]")


@styled
def plot_run(
    result: SimResult, i: int, path: str | Path, title: str, s_max: float, bidirectional: bool = False
) -> list[Path]:
    """Summary figure of vehicle ``i`` (``flatctl simulate --plot``): 3-D path, rotor speeds, and a
    stack of x, y, z and the tracking error against time.

    Parameters
    ----------
    result : SimResult
        A recorded simulation (``SimConfig(record=True)``).
    i : int
        The vehicle.
    path : path
        The figure file; its extension (.png, .pdf, .svg) is the format.
    title : str
        Figure title (the status and delta of the run are appended).
    s_max : float
        Rotor speed bound drawn on the rotor panel [rad/s].
    bidirectional : bool
        Rotors in [-s_max, s_max] (else [0, s_max]).

    Returns
    -------
    list of Path
        The file written.

    Raises
    ------
    ValueError
        If ``result`` has no recording, or the extension is not a figure format.
    """
    if result.recording is None:
        raise ValueError("plot_run needs a recorded simulation (SimConfig(record=True))")
    fmt = figure_format(path)
    fig = plt.figure(figsize=(12, 8))
    outer = fig.add_gridspec(1, 2, width_ratios=(1.0, 1.1))
    left = outer[0].subgridspec(2, 1, height_ratios=(1.25, 1.0))
    ax3 = fig.add_subplot(left[0], projection="3d")
    plot_trajectory_3d(ax3, result, i)
    axr = fig.add_subplot(left[1])
    plot_rotor_speeds(axr, result, i, s_max, bidirectional)
    right = outer[1].subgridspec(4, 1, height_ratios=(1, 1, 1, 1.4))
    stack = [fig.add_subplot(right[0])]
    stack += [fig.add_subplot(right[a], sharex=stack[0]) for a in range(1, 4)]
    plot_components(stack[:3], result, i, time_label=False)
    stack[2].tick_params(labelbottom=False)
    k = _valid(result, i)
    err = np.linalg.norm(result.recording.r[:k, i] - result.recording.r_T[:k, i], axis=-1)
    stack[3].semilogy(result.t[:k], np.maximum(err, 1e-12), color="k", lw=1.0)
    stack[3].set_xlabel("t [s]")
    stack[3].set_ylabel("|r - r_T| [m]")
    legend_below(fig, [ax3, axr], ncol=7)
    fig.suptitle(f"{title}: delta = {result.delta[i]:.3g} m, {result.reason(i)}")
    return save_figure(fig, path, formats=(fmt,))


# ----------------------------------------------------------------------- minimum snap


def reference_rotor_speeds(result: MinSnapResult, params: QuadParams, points_per_segment: int = 100):
    """The rotor speeds the flat-output map asks for along a minimum-snap result.

    Parameters
    ----------
    result : MinSnapResult
        A solved minimum-snap problem.
    params : QuadParams
        The vehicle.
    points_per_segment : int
        Samples per segment (the waypoint instants are included).

    Returns
    -------
    t : ndarray, shape (K,)
        Sample instants [s].
    s : ndarray, shape (K, 4)
        Rotor speeds of the reference [rad/s] (signed for a bidirectional vehicle).
    """
    traj = result.trajectory
    bp = traj.waypoint_times
    s = np.linspace(0.0, 1.0, points_per_segment + 1)[:-1]
    t = np.concatenate([(bp[:-1, None] + np.diff(bp)[:, None] * s).reshape(-1), bp[-1:]])
    return t, reference_inputs(traj.flat_output(t), params).s


def plot_reference_rotor_speeds(
    ax, result: MinSnapResult, params: QuadParams, title: str = "", limits: FeasibilityLimits | None = None
) -> None:
    """Rotor speeds a minimum-snap reference asks for, with the vehicle's range and the limits' margin.

    Parameters
    ----------
    ax : matplotlib.axes.Axes
        The panel.
    result : MinSnapResult
        A solved minimum-snap problem.
    params : QuadParams
        The vehicle (its s_max and rotor kind are drawn).
    title : str
        Panel title.
    limits : FeasibilityLimits, optional
        Shade the margin of these limits inside [0, s_max].

    Notes
    -----
    The lines are labelled: add the legend with :func:`legend_below` or :func:`legend_right`.
    """
    t, s = reference_rotor_speeds(result, params)
    for i in range(4):
        ax.plot(t, s[:, i], lw=1.2, color=ROTOR_COLORS[i], label=f"rotor {i + 1}")
    lo = -params.s_max if params.bidirectional else 0.0
    ax.axhline(params.s_max, color="k", ls="--", lw=1, label="s_max")
    ax.axhline(lo, color="k", ls=":", lw=1, label="-s_max" if params.bidirectional else "0 (lower bound)")
    if limits is not None:
        a, b = limits.speed_bounds
        ax.axhspan(b, params.s_max, color="tab:gray", alpha=0.15, lw=0)
        ax.axhspan(lo, a, color="tab:gray", alpha=0.15, lw=0, label=f"margin {limits.margin:g}")
    for tw in result.trajectory.waypoint_times:
        ax.axvline(tw, color="tab:gray", lw=0.5, alpha=0.5)
    ax.set_xlabel("t [s]")
    ax.set_ylabel("reference rotor speed [rad/s]")
    ax.set_title(title)


@styled
def plot_minsnap(
    result: MinSnapResult,
    path: str | Path,
    params: QuadParams = QuadParams(),
    simulations: Sequence[tuple[str, object]] = (),
    title: str = "",
) -> list[Path]:
    """Summary figure of a minimum-snap result (``flatctl minsnap --plot``): 3-D path and waypoints,
    x, y, z and yaw against time, reference rotor speeds, and the tracking errors of simulations.

    Parameters
    ----------
    result : MinSnapResult
        A solved minimum-snap problem.
    path : path
        Figure path; its extension names the format (.png, .pdf or .svg).
    params : QuadParams
        The vehicle of the reference rotor speeds.
    simulations : sequence of (str, SimResult)
        Labelled recorded closed-loop runs on this trajectory (vehicle 0 of each).
    title : str
        Figure title (default: segments, total time and cost).

    Returns
    -------
    list of Path
        The file written.

    Raises
    ------
    ValueError
        If the extension is not a figure format.
    """
    traj = result.trajectory
    wp = result.problem.waypoints
    t = np.linspace(0.0, traj.duration, 1200)
    fo = traj.flat_output(t)
    fig = plt.figure(figsize=(13, 9))
    outer = fig.add_gridspec(1, 2)
    left = outer[0].subgridspec(2, 1, height_ratios=(1.2, 1.0))
    ax3 = fig.add_subplot(left[0], projection="3d")
    ax3.plot(*fo.r.T, color="tab:green", lw=2.0, label="reference")
    ax3.scatter(*wp.position.T, color="k", s=18, label="waypoints", depthshade=False)
    for k, (label, sim) in enumerate(simulations):
        rec = sim.recording
        n = rec.r.shape[0] if np.isnan(sim.t_break[0]) else int(np.searchsorted(sim.t, sim.t_break[0], "right"))
        ax3.plot(*rec.r[:n, 0].T, lw=1.0, color=_COLORS[(k + 3) % len(_COLORS)], label=label)
    ax3.set_xlabel("x [m]")
    ax3.set_ylabel("y [m]")
    ax3.set_zlabel("z [m]")
    axr = fig.add_subplot(left[1])
    plot_reference_rotor_speeds(axr, result, params, limits=result.problem.feasibility)
    right = outer[1].subgridspec(5, 1, height_ratios=(1, 1, 1, 1, 1.6))
    comp = [fig.add_subplot(right[0])]
    comp += [fig.add_subplot(right[a], sharex=comp[0]) for a in range(1, 5)]
    for a in range(3):
        comp[a].plot(t, fo.r[:, a], color="tab:green", lw=1.5)
        comp[a].scatter(traj.waypoint_times, wp.position[:, a], color="k", s=10, zorder=3)
        comp[a].set_ylabel(f"{'xyz'[a]} [m]")
    comp[3].plot(t, traj.yaw_unwrapped(t), color="tab:green", lw=1.5)
    comp[3].scatter(traj.waypoint_times, wp.psi, color="k", s=10, zorder=3)
    comp[3].set_ylabel("psi [rad]")
    for ax in comp[:4]:
        ax.tick_params(labelbottom=False)
    axe = comp[4]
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
    else:
        axe.plot(t, np.linalg.norm(fo.r_dot, axis=-1), color="tab:blue", label="|v| [m/s]")
        axe.plot(t, np.linalg.norm(fo.r_ddot, axis=-1), color="tab:orange", label="|a| [m/s^2]")
        axe.set_ylabel("|v| [m/s], |a| [m/s^2]")
    axe.set_xlabel("t [s]")
    legend_below(fig, [ax3, axr, axe], ncol=4)
    fig.suptitle(
        title or f"minimum snap: {wp.n_segments} segments, T = {result.total_time:.3g} s, J = {result.cost:.4g}"
    )
    return save_figure(fig, path, formats=(figure_format(path),))
