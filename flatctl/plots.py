"""Matplotlib figures of simulation runs (Agg backend; PNG and SVG)."""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
matplotlib.rcParams["svg.hashsalt"] = "flatctl"  # deterministic SVG ids: same run, same bytes
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from ._io import atomic_file  # noqa: E402
from .simulation.simulator import SimResult  # noqa: E402

__all__ = ["plot_components", "plot_rotor_speeds", "plot_run", "plot_trajectory_3d", "save_figure"]

REAL = "tab:red"
DESIRED = "tab:green"


def save_figure(fig, path: str | Path, formats: tuple[str, ...] = ("png", "svg")) -> list[Path]:
    """Save ``fig`` as ``path`` with each suffix in ``formats`` (atomic per file); close it."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    out = []
    for fmt in formats:
        target = path.with_suffix(f".{fmt}")
        meta = {"Software": "flatctl"} if fmt == "png" else {"Date": None}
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
    return save_figure(fig, path)
