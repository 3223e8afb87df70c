"""Pole-placement studies: a grid of pole pairs x the helix sweep, batched and chunked.

A :class:`PoleStudy` varies one loop's poles of one controller kind over a grid of natural
frequencies w_n and damping ratios zeta (:func:`pole_pair`: complex pairs for zeta < 1,
real pairs for zeta >= 1) and flies the paper's helix at every sweep value w (default
0, 0.1, ..., 2 rad/s, 10 s) with each.  The runs are cut into chunks; each chunk is one
batched :func:`~flatctl.simulation.simulate` call (per-vehicle gains, ``record=False``)
executed by an :class:`~flatctl.studies.executors.Executor` (this process, or a Dask
cluster).  Beside the simulations, every grid point is linearized at hover (continuous and
sampled loops, :func:`~flatctl.linearization.linearize.linearize`).

===================  ==============================  ==========================
loop                 controller kinds                poles replaced
===================  ==============================  ==========================
``Loop.ATTITUDE``    MellingerSpec, LeeSpec          attitude pair
``Loop.POSITION``    MellingerSpec, LeeSpec          position pair
``Loop.POSITION``    SnapSpec                        the pair twice (4 poles)
``Loop.YAW``         SnapSpec                        yaw pair
===================  ==============================  ==========================

Any :class:`~flatctl.controllers.ControllerSpec` works, a user's included: the grid replaces
the poles of ``loop`` through :meth:`~flatctl.controllers.ControllerSpec.with_poles`.  The
runs go through the one runner :func:`~flatctl.studies.sweep.fly`; the **breaking point** of a
grid point is :func:`~flatctl.studies.sweep.breaking_points` of its sweep (``NO_BREAK``, inf,
when no run broke).
"""

from __future__ import annotations

import json
import math
import time
import zipfile
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field, fields
from pathlib import Path

import numpy as np

from ..controllers.specs import ControllerSpec, Loop, spec_from_dict
from ..io import atomic_file
from ..simulation import DivergenceCriteria, SimConfig, VehicleStatus
from ..trajectories import ConstantYaw, TangentYaw
from ..vehicle.params import QuadParams
from .executors import Executor, LocalExecutor
from .sweep import HelixSweep, breaking_points, fly

__all__ = [
    "DEFAULT_DAMPING",
    "PoleGrid",
    "PoleStudy",
    "StudyResult",
    "hover_linearization",
    "pole_pair",
    "run_study",
    "study_from_dict",
    "study_to_dict",
]


def pole_pair(natural_frequency: float, damping_ratio: float) -> tuple[complex, complex]:
    """Roots of s^2 + 2 zeta w_n s + w_n^2 [1/s].

    zeta < 1: the complex pair -zeta w_n +- j w_n sqrt(1 - zeta^2); zeta >= 1: the real pair
    -w_n (zeta -+ sqrt(zeta^2 - 1)) (repeated -w_n at zeta = 1).

    Raises
    ------
    ValueError
        Unless w_n > 0 and zeta > 0 (finite): the pair must be stable.
    """
    wn, z = float(natural_frequency), float(damping_ratio)
    if not (math.isfinite(wn) and wn > 0):
        raise ValueError(f"natural_frequency must be finite and > 0 rad/s (allowed range (0, inf)), got {wn!r}")
    if not (math.isfinite(z) and z > 0):
        raise ValueError(f"damping_ratio must be finite and > 0 (allowed range (0, inf)), got {z!r}")
    if z < 1.0:
        w = wn * math.sqrt(1.0 - z * z)
        return (complex(-z * wn, -w), complex(-z * wn, w))
    s = math.sqrt(z * z - 1.0)
    return (complex(-wn * (z + s)), complex(-wn * (z - s)))


@dataclass(frozen=True)
class PoleGrid:
    """A grid of pole pairs by natural frequency and damping ratio.

    Attributes
    ----------
    natural_frequencies : tuple of float
        w_n values [rad/s] (rows), each finite and > 0.
    damping_ratios : tuple of float
        zeta values [-] (columns), each finite and > 0; zeta >= 1 gives real pairs.
    """

    natural_frequencies: tuple[float, ...]
    damping_ratios: tuple[float, ...]

    def __post_init__(self) -> None:
        for name in ("natural_frequencies", "damping_ratios"):
            vals = tuple(float(v) for v in getattr(self, name))
            if not vals:
                raise ValueError(f"PoleGrid.{name} must not be empty")
            if not all(math.isfinite(v) and v > 0 for v in vals):
                raise ValueError(f"PoleGrid.{name} must be finite and > 0 (allowed range (0, inf)), got {vals}")
            object.__setattr__(self, name, vals)

    @classmethod
    def geometric(cls, wn_min: float, wn_max: float, n_wn: int, damping_ratios: Sequence[float]) -> PoleGrid:
        """``n_wn`` natural frequencies spaced geometrically from ``wn_min`` to ``wn_max`` [rad/s]."""
        if not (0 < wn_min <= wn_max) or int(n_wn) < 1:
            raise ValueError(f"need 0 < wn_min <= wn_max and n_wn >= 1, got {wn_min}, {wn_max}, {n_wn}")
        wn = np.geomspace(wn_min, wn_max, int(n_wn)) if n_wn > 1 else np.array([wn_min])
        return cls(tuple(float(round(v, 12)) for v in wn), tuple(damping_ratios))

    @property
    def shape(self) -> tuple[int, int]:
        return (len(self.natural_frequencies), len(self.damping_ratios))

    def poles(self, i: int, j: int) -> tuple[complex, complex]:
        return pole_pair(self.natural_frequencies[i], self.damping_ratios[j])


#: 20 damping ratios, 10 complex (zeta < 1) and 10 real (zeta >= 1, zeta = 1 critically damped).
DEFAULT_DAMPING = (
    0.1,
    0.15,
    0.2,
    0.3,
    0.4,
    0.5,
    0.6,
    0.7,
    0.8,
    0.9,
    1.0,
    1.1,
    1.25,
    1.5,
    1.75,
    2.0,
    2.5,
    3.0,
    4.0,
    5.0,
)


@dataclass(frozen=True)
class PoleStudy:
    """One pole-placement study (see module docstring).

    Attributes
    ----------
    base : ControllerSpec
        The configuration whose ``loop`` poles the grid replaces (its other poles, gain
        convention and law are kept).
    loop : Loop
    grid : PoleGrid
    sweep : HelixSweep
    params : QuadParams
        Vehicle (plant and controller model).
    dt_control, dt_physics : float
        Control period and RK4 step [s] (paper: 10 ms control).
    max_position_error : float
        Divergence threshold on |r - r_T| [m].
    """

    base: ControllerSpec
    loop: Loop
    grid: PoleGrid
    sweep: HelixSweep = field(default_factory=HelixSweep)
    params: QuadParams = field(default_factory=QuadParams)
    dt_control: float = 0.01
    dt_physics: float = 0.001
    max_position_error: float = 2.0

    def __post_init__(self) -> None:
        if not isinstance(self.base, ControllerSpec):
            raise TypeError(f"PoleStudy.base must be a ControllerSpec, got {self.base!r}")
        if not isinstance(self.loop, Loop):
            raise TypeError(f"PoleStudy.loop must be a Loop, got {self.loop!r}")
        if self.loop not in dict(self.base.loops):
            have = ", ".join(lp.name for lp, _ in self.base.loops)
            raise ValueError(f"PoleStudy: the {self.base.name} controller has no {self.loop.name} loop (it has {have})")
        SimConfig(
            dt_control=self.dt_control,
            dt_physics=self.dt_physics,
            divergence=DivergenceCriteria(max_position_error=self.max_position_error),
        )

    @property
    def shape(self) -> tuple[int, int, int]:
        """(n_wn, n_zeta, n_omega)."""
        return (*self.grid.shape, len(self.sweep.omegas))

    @property
    def n_runs(self) -> int:
        return int(np.prod(self.shape))

    @property
    def kind(self) -> str:
        """The controller's name (``"Mellinger"``, ...)."""
        return self.base.name

    @property
    def label(self) -> str:
        return f"{self.kind} {self.loop.value} poles"

    def spec_at(self, i: int, j: int) -> ControllerSpec:
        """The configuration at grid point (w_n index i, zeta index j)."""
        return self.base.with_poles(self.loop, self.grid.poles(i, j))

    def specs(self) -> list[ControllerSpec]:
        """The configuration of every grid point, row-major (w_n index, then zeta index)."""
        n_wn, n_z = self.grid.shape
        return [self.spec_at(i, j) for i in range(n_wn) for j in range(n_z)]

    def config(self) -> SimConfig:
        """The simulation settings of every run (no recording)."""
        return SimConfig(
            dt_control=self.dt_control,
            dt_physics=self.dt_physics,
            record=False,
            divergence=DivergenceCriteria(max_position_error=self.max_position_error),
        )


@dataclass(frozen=True, eq=False)
class StudyResult:
    """Outcome of a :class:`PoleStudy`.

    Attributes
    ----------
    study : PoleStudy
    delta : ndarray, shape (n_wn, n_zeta, n_omega)
        Maximum tracking error max |r - r_T| [m] (up to the break).
    status : ndarray of int8, same shape
        :class:`~flatctl.simulation.VehicleStatus`.
    t_break : ndarray, same shape
        Time of breaking [s] (NaN: did not break).
    saturation_fraction, first_saturation : ndarray, same shape
        Fraction of control steps with a rotor on a bound [-]; first such instant [s].
    controller_status : ndarray of int8, same shape
    hover_max_real : ndarray, shape (n_wn, n_zeta)
        Largest real part of the continuous closed loop's eigenvalues at hover [1/s].
    hover_spectral_radius : ndarray, shape (n_wn, n_zeta)
        Largest |z| of the sampled (10 ms ZOH) closed loop at hover [-].
    separation : ndarray, shape (n_wn, n_zeta)
        Time-scale separation of the design loops (Mellinger, Lee; NaN for Snap), see
        :class:`~flatctl.linearization.linearize.TimeScales`.
    wall_time : float
        Wall time of the simulations [s].
    executor : str
    chunk_size : int
    """

    study: PoleStudy
    delta: np.ndarray
    status: np.ndarray
    t_break: np.ndarray
    saturation_fraction: np.ndarray
    first_saturation: np.ndarray
    controller_status: np.ndarray
    hover_max_real: np.ndarray
    hover_spectral_radius: np.ndarray
    separation: np.ndarray
    wall_time: float = math.nan
    executor: str = ""
    chunk_size: int = 0

    @property
    def ok(self) -> np.ndarray:
        return self.status == VehicleStatus.OK

    @property
    def breaking_point(self) -> np.ndarray:
        """Breaking point per grid point [rad/s], shape (n_wn, n_zeta) (NO_BREAK, inf: none broke)."""
        return breaking_points(self.study.sweep.omegas, self.status)

    def delta_at(self, omega: float) -> np.ndarray:
        """delta at the sweep value nearest ``omega`` (NaN where that run broke) [m]."""
        k = int(np.argmin(np.abs(np.asarray(self.study.sweep.omegas) - omega)))
        return np.where(self.ok[..., k], self.delta[..., k], np.nan)

    # ------------------------------------------------------------------ persistence
    _ARRAYS = (
        "delta",
        "status",
        "t_break",
        "saturation_fraction",
        "first_saturation",
        "controller_status",
        "hover_max_real",
        "hover_spectral_radius",
        "separation",
    )

    def save(self, path: str | Path) -> Path:
        """Write a compressed ``.npz`` (arrays + the study as JSON), whole or not at all."""
        path = Path(path)
        arrays = {name: getattr(self, name) for name in self._ARRAYS}
        meta = {
            "format": "flatctl pole study v1",
            "study": study_to_dict(self.study),
            "units": {
                "delta": "m",
                "t_break": "s",
                "first_saturation": "s",
                "hover_max_real": "1/s",
                "natural_frequencies": "rad/s",
                "omegas": "rad/s",
            },
            "status_codes": {int(s): s.label for s in VehicleStatus},
        }
        arrays["metadata"] = np.array(json.dumps(meta, sort_keys=True))
        with atomic_file(path, ".npz") as tmp:
            np.savez_compressed(tmp, **arrays)
        return path

    @classmethod
    def load(cls, path: str | Path) -> StudyResult:
        """Read a file written by :meth:`save` (wall time, executor and chunk size are not stored).

        Raises
        ------
        ValueError
            If the file is not a readable flatctl pole study (corrupt, truncated, another format).
        """
        try:
            with np.load(Path(path), allow_pickle=False) as data:
                meta = json.loads(str(data["metadata"]))
                arrays = {name: data[name] for name in cls._ARRAYS}
        except (ValueError, OSError, KeyError, EOFError, zipfile.BadZipFile, json.JSONDecodeError) as exc:
            raise ValueError(f"{path}: not a readable flatctl pole study file ({type(exc).__name__})") from None
        if meta.get("format") != "flatctl pole study v1":
            raise ValueError(f"{path}: not a flatctl pole study file (format {meta.get('format')!r})")
        try:
            study = study_from_dict(meta["study"])
        except (KeyError, TypeError) as exc:
            raise ValueError(f"{path}: the stored study is not readable ({type(exc).__name__}: {exc})") from None
        return cls(study, **arrays)


def hover_linearization(study: PoleStudy) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Per grid point: largest real part (continuous), largest |z| (sampled) at hover, separation.

    Shapes (n_wn, n_zeta); separation NaN for Snap (see :class:`~flatctl.linearization.linearize.TimeScales`).
    """
    from ..linearization.linearize import linearize, time_scales

    n_wn, n_z, _ = study.shape
    mr = np.empty((n_wn, n_z))
    rho = np.empty((n_wn, n_z))
    sep = np.full((n_wn, n_z), np.nan)
    for i in range(n_wn):
        for j in range(n_z):
            spec = study.spec_at(i, j)
            lin = linearize(spec, study.params, dt=study.dt_control)
            mr[i, j] = lin.max_real
            rho[i, j] = lin.spectral_radius
            if Loop.ATTITUDE in dict(spec.loops):  # cascaded: attitude loop under a position loop
                sep[i, j] = time_scales(spec, study.params).separation
    return mr, rho, sep


def run_study(
    study: PoleStudy,
    executor: Executor | None = None,
    chunk_size: int = 2048,
    progress: Callable[[int, int], None] | None = None,
    linear: bool = True,
) -> StudyResult:
    """Run every (grid point, sweep value) of a study through an executor.

    Parameters
    ----------
    study : PoleStudy
    executor : Executor, optional
        Default :class:`LocalExecutor` (this process, all cores).
    chunk_size : int
        Runs per chunk (one batched ``simulate`` call each).  Memory per chunk is about
        0.35 MB per 10 s run (the reference's flat outputs at every control instant).
    progress : callable(done, total), optional
        Called after each chunk.
    linear : bool
        Also linearize every grid point at hover (``hover_max_real``, ...); NaN if False.
    """
    if not isinstance(study, PoleStudy):
        raise TypeError(f"run_study: study must be a PoleStudy, got {type(study).__name__}")
    executor = LocalExecutor() if executor is None else executor
    if not isinstance(executor, Executor):
        raise TypeError(f"run_study: executor must be an Executor, got {type(executor).__name__}")
    if int(chunk_size) < 1:
        raise ValueError(f"chunk_size must be >= 1 run, got {chunk_size!r}")
    if linear:
        from ..linearization.closed_loop import closed_loop_model

        try:
            closed_loop_model(study.base, study.params, study.dt_control)
        except TypeError:
            raise ValueError(
                f"run_study: the {study.base.name} controller has no closed-loop model to linearize at hover "
                "(flatctl linearizes its own controllers); run it with linear=False"
            ) from None
    n_om = len(study.sweep.omegas)
    specs = [s for s in study.specs() for _ in range(n_om)]
    t0 = time.perf_counter()
    res = fly(specs, study.sweep.omegas * (len(specs) // n_om), study.sweep, study.params, study.config(),
              executor=executor, chunk_size=chunk_size, progress=progress)  # fmt: skip
    wall = time.perf_counter() - t0
    shape = study.shape
    out = {name: getattr(res, name) for name in ("delta", "status", "t_break", "saturation_fraction",
                                                 "first_saturation", "controller_status")}  # fmt: skip
    if linear:
        mr, rho, sep = hover_linearization(study)
    else:
        mr = rho = sep = np.full(shape[:2], np.nan)
    return StudyResult(
        study,
        **{k: v.reshape(shape) for k, v in out.items()},
        hover_max_real=mr,
        hover_spectral_radius=rho,
        separation=sep,
        wall_time=wall,
        executor=executor.describe(),
        chunk_size=int(chunk_size),
    )


def study_to_dict(study: PoleStudy) -> dict:
    sw = study.sweep
    yaw = {"type": "tangent"} if isinstance(sw.yaw, TangentYaw) else {"type": "constant", "psi": sw.yaw.psi}
    return {
        "base": study.base.to_dict(),
        "loop": study.loop.value,
        "grid": {
            "natural_frequencies": list(study.grid.natural_frequencies),
            "damping_ratios": list(study.grid.damping_ratios),
        },
        "sweep": {
            "omegas": list(sw.omegas),
            "radius": sw.radius,
            "climb_rate": sw.climb_rate,
            "duration": sw.duration,
            "yaw": yaw,
        },
        "params": {f.name: getattr(study.params, f.name) for f in fields(QuadParams)},
        "dt_control": study.dt_control,
        "dt_physics": study.dt_physics,
        "max_position_error": study.max_position_error,
    }


def study_from_dict(d: dict) -> PoleStudy:
    sw = d["sweep"]
    yaw = TangentYaw() if sw["yaw"]["type"] == "tangent" else ConstantYaw(sw["yaw"]["psi"])
    return PoleStudy(
        base=spec_from_dict(d["base"]),
        loop=Loop(d["loop"]),
        grid=PoleGrid(tuple(d["grid"]["natural_frequencies"]), tuple(d["grid"]["damping_ratios"])),
        sweep=HelixSweep(tuple(sw["omegas"]), sw["radius"], sw["climb_rate"], sw["duration"], yaw),
        params=QuadParams(**d["params"]),
        dt_control=d["dt_control"],
        dt_physics=d["dt_physics"],
        max_position_error=d["max_position_error"],
    )
