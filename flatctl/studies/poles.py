"""Pole-placement studies: a grid of pole pairs x the helix sweep, batched and chunked.

A :class:`PoleStudy` varies one loop's poles of one controller kind over a grid of natural
frequencies w_n and damping ratios zeta (:func:`pole_pair`: complex pairs for zeta < 1,
real pairs for zeta >= 1) and flies the paper's helix at every sweep value w (default
0, 0.1, ..., 2 rad/s, 10 s) with each.  The runs are cut into chunks; each chunk is one
batched :func:`~flatctl.simulation.simulate` call (per-vehicle gains, ``record=False``)
executed by an :class:`~flatctl.studies.executors.Executor` (this process, or a Dask
cluster).  Beside the simulations, every grid point is linearized at hover (continuous and
sampled loops, :func:`~flatctl.linearization.linearize.linearize`).

========================  ==============================  ==========================
loop                      controller kinds                poles replaced
========================  ==============================  ==========================
``StudyLoop.ATTITUDE``    MellingerSpec, LeeSpec          attitude pair
``StudyLoop.POSITION``    MellingerSpec, LeeSpec          position pair
``StudyLoop.POSITION``    SnapSpec                        the pair twice (4 poles)
``StudyLoop.YAW``         SnapSpec                        yaw pair
========================  ==============================  ==========================

The **breaking point** of a grid point is the smallest sweep value w whose run broke
(any :class:`~flatctl.simulation.VehicleStatus` but OK); NaN when no run broke.
"""

from __future__ import annotations

import json
import math
import threading
import time
import zipfile
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field, fields, replace
from enum import Enum
from pathlib import Path

import numpy as np

from ..controllers import GainConvention, LeeController, MellingerController, SnapController, SnapLaw, stack_gains
from ..controllers.specs import LeeSpec, MellingerSpec, SnapSpec, build_batch
from ..io import atomic_file
from ..simulation import DivergenceCriteria, SimConfig, VehicleStatus, simulate
from ..trajectories import ConstantYaw, Helix, TangentYaw
from ..vehicle.params import QuadParams
from .executors import Executor, LocalExecutor

__all__ = [
    "ChunkResult",
    "HelixSweep",
    "PoleGrid",
    "PoleStudy",
    "StudyChunk",
    "StudyLoop",
    "StudyResult",
    "SweepChunk",
    "hover_linearization",
    "pole_pair",
    "run_chunk",
    "run_study",
    "run_sweep_chunk",
    "sweep_specs",
]

#: Paper sweep: w = 0, 0.1, ..., 2 rad/s.
PAPER_OMEGAS = tuple(round(0.1 * k, 10) for k in range(21))


class StudyLoop(Enum):
    """Which loop's poles a study varies."""

    ATTITUDE = "attitude"
    POSITION = "position"
    YAW = "yaw"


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
class HelixSweep:
    """The paper's helix experiment (section "Simulation Results").

    Attributes
    ----------
    omegas : tuple of float
        Helix angular speeds w [rad/s] (default 0, 0.1, ..., 2).
    radius : float
        [m] (paper: 1).
    climb_rate : float
        Mean climb rate [m/s] (paper: 0.1).
    duration : float
        T [s] (paper: 10).
    yaw : ConstantYaw or TangentYaw
        Yaw reference (paper silent; default psi_T = 0).
    """

    omegas: tuple[float, ...] = PAPER_OMEGAS
    radius: float = 1.0
    climb_rate: float = 0.1
    duration: float = 10.0
    yaw: ConstantYaw | TangentYaw = field(default_factory=ConstantYaw)

    def __post_init__(self) -> None:
        om = tuple(float(w) for w in self.omegas)
        if not om or not all(math.isfinite(w) for w in om):
            raise ValueError(f"HelixSweep.omegas must be a non-empty list of finite rad/s, got {self.omegas!r}")
        object.__setattr__(self, "omegas", om)
        Helix(np.array(om), self.radius, self.climb_rate, self.duration, self.yaw)  # validates

    def helix(self, omegas: np.ndarray) -> Helix:
        return Helix(np.asarray(omegas, dtype=float), self.radius, self.climb_rate, self.duration, self.yaw)


ControllerSpecT = MellingerSpec | LeeSpec | SnapSpec


@dataclass(frozen=True)
class PoleStudy:
    """One pole-placement study (see module docstring).

    Attributes
    ----------
    base : MellingerSpec, LeeSpec or SnapSpec
        The configuration whose ``loop`` poles the grid replaces (its other poles, gain
        convention and law are kept).
    loop : StudyLoop
    grid : PoleGrid
    sweep : HelixSweep
    params : QuadParams
        Vehicle (plant and controller model).
    dt_control, dt_physics : float
        Control period and RK4 step [s] (paper: 10 ms control).
    max_position_error : float
        Divergence threshold on |r - r_T| [m].
    """

    base: ControllerSpecT
    loop: StudyLoop
    grid: PoleGrid
    sweep: HelixSweep = field(default_factory=HelixSweep)
    params: QuadParams = field(default_factory=QuadParams)
    dt_control: float = 0.01
    dt_physics: float = 0.001
    max_position_error: float = 2.0

    def __post_init__(self) -> None:
        if not isinstance(self.base, (MellingerSpec, LeeSpec, SnapSpec)):
            raise TypeError(f"PoleStudy.base must be a MellingerSpec, LeeSpec or SnapSpec, got {self.base!r}")
        if not isinstance(self.loop, StudyLoop):
            raise TypeError(f"PoleStudy.loop must be a StudyLoop, got {self.loop!r}")
        cascaded = isinstance(self.base, (MellingerSpec, LeeSpec))
        if cascaded and self.loop is StudyLoop.YAW:
            raise ValueError("PoleStudy: loop YAW is for SnapSpec; Mellinger and Lee have ATTITUDE and POSITION")
        if not cascaded and self.loop is StudyLoop.ATTITUDE:
            raise ValueError("PoleStudy: loop ATTITUDE is for MellingerSpec and LeeSpec; Snap has POSITION and YAW")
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
        return {MellingerSpec: "Mellinger", LeeSpec: "Lee", SnapSpec: "Snap"}[type(self.base)]

    @property
    def label(self) -> str:
        return f"{self.kind} {self.loop.value} poles"

    def spec_at(self, i: int, j: int) -> ControllerSpecT:
        """The configuration at grid point (w_n index i, zeta index j)."""
        pair = self.grid.poles(i, j)
        if self.loop is StudyLoop.ATTITUDE:
            return replace(self.base, attitude_poles=pair)
        if self.loop is StudyLoop.YAW:
            return replace(self.base, yaw_poles=pair)
        if isinstance(self.base, SnapSpec):
            return replace(self.base, position_poles=pair + pair)
        return replace(self.base, position_poles=pair)

    def config(self) -> SimConfig:
        return SimConfig(
            dt_control=self.dt_control,
            dt_physics=self.dt_physics,
            record=False,
            divergence=DivergenceCriteria(max_position_error=self.max_position_error),
        )

    def chunks(self, chunk_size: int) -> list[StudyChunk]:
        """Consecutive runs (flat index (i * n_zeta + j) * n_omega + k) in chunks of ``chunk_size``."""
        if int(chunk_size) < 1:
            raise ValueError(f"chunk_size must be >= 1 run, got {chunk_size!r}")
        n = self.n_runs
        return [StudyChunk(self, s, min(s + int(chunk_size), n)) for s in range(0, n, int(chunk_size))]


@dataclass(frozen=True)
class StudyChunk:
    """Runs ``start <= index < stop`` of a study (picklable, for any executor)."""

    study: PoleStudy
    start: int
    stop: int


@dataclass(frozen=True, eq=False)
class ChunkResult:
    """Per-run outcomes of one chunk (arrays of shape (stop - start,))."""

    start: int
    stop: int
    delta: np.ndarray
    status: np.ndarray
    t_break: np.ndarray
    saturation_fraction: np.ndarray
    first_saturation: np.ndarray
    controller_status: np.ndarray
    wall_time: float


# numba's default threading layer must not be entered by two threads at once; a worker with
# several threads runs its chunks one at a time (each already uses every core).
_SIM_LOCK = threading.Lock()


def run_chunk(chunk: StudyChunk) -> ChunkResult:
    """Simulate one chunk: one batched ``simulate`` call over its runs."""
    t0 = time.perf_counter()
    study = chunk.study
    n_wn, n_z, n_om = study.shape
    idx = np.arange(chunk.start, chunk.stop)
    k = idx % n_om
    ij = idx // n_om
    specs, cache = [], {}
    for flat in ij:
        if flat not in cache:
            cache[flat] = study.spec_at(int(flat // n_z), int(flat % n_z))
        specs.append(cache[flat])
    # place gains once per grid point, then one batched controller
    gains_of = {flat: spec.gains(study.params) for flat, spec in cache.items()}
    gains = stack_gains([gains_of[f] for f in ij])
    base = study.base
    if isinstance(base, LeeSpec):
        ctrl = LeeController(gains, study.params, study.dt_control)
    elif isinstance(base, MellingerSpec):
        ctrl = MellingerController(gains, study.params, study.dt_control)
    else:
        ctrl = SnapController(gains, study.params, base.law, study.dt_control)
    omegas = np.asarray(study.sweep.omegas)[k]
    with _SIM_LOCK:
        res = simulate(ctrl, study.sweep.helix(omegas), study.params, config=study.config())
    return ChunkResult(
        chunk.start,
        chunk.stop,
        res.delta,
        res.status,
        res.t_break,
        res.saturation_fraction,
        res.first_saturation,
        res.controller_status,
        time.perf_counter() - t0,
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
        """Smallest sweep w that broke, per grid point [rad/s] (NaN: none broke)."""
        om = np.asarray(self.study.sweep.omegas)
        broke = ~self.ok
        first = np.argmax(broke, axis=-1)
        return np.where(broke.any(axis=-1), om[first], np.nan)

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
                if meta.get("format") != "flatctl pole study v1":
                    raise ValueError(f"{path}: not a flatctl pole study file")
                arrays = {name: data[name] for name in cls._ARRAYS}
            study = study_from_dict(meta["study"])
        except ValueError:
            raise
        except (OSError, KeyError, TypeError, EOFError, zipfile.BadZipFile, json.JSONDecodeError) as exc:
            raise ValueError(f"{path}: not a readable flatctl pole study file ({type(exc).__name__}: {exc})") from None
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
            if not isinstance(spec, SnapSpec):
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
    chunks = study.chunks(chunk_size)
    t0 = time.perf_counter()
    results = executor.map(run_chunk, chunks, progress)
    wall = time.perf_counter() - t0
    shape = study.shape
    out = _gather(results, study.n_runs)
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


@dataclass(frozen=True)
class SweepChunk:
    """Runs ``start <= index < stop`` of a list of specs x a sweep (flat index spec * n_omega + k)."""

    specs: tuple
    sweep: HelixSweep
    params: QuadParams
    dt_control: float
    dt_physics: float
    max_position_error: float
    start: int
    stop: int


def run_sweep_chunk(chunk: SweepChunk) -> ChunkResult:
    """Simulate one chunk of :func:`sweep_specs` (one batched ``simulate`` call)."""
    t0 = time.perf_counter()
    n_om = len(chunk.sweep.omegas)
    idx = np.arange(chunk.start, chunk.stop)
    runs = [chunk.specs[i] for i in idx // n_om]
    ctrl = build_batch(runs, chunk.params, chunk.dt_control)
    omegas = np.asarray(chunk.sweep.omegas)[idx % n_om]
    cfg = SimConfig(
        dt_control=chunk.dt_control,
        dt_physics=chunk.dt_physics,
        record=False,
        divergence=DivergenceCriteria(max_position_error=chunk.max_position_error),
    )
    with _SIM_LOCK:
        res = simulate(ctrl, chunk.sweep.helix(omegas), chunk.params, config=cfg)
    return ChunkResult(
        chunk.start,
        chunk.stop,
        res.delta,
        res.status,
        res.t_break,
        res.saturation_fraction,
        res.first_saturation,
        res.controller_status,
        time.perf_counter() - t0,
    )


def _gather(results: Sequence[ChunkResult], n: int) -> dict[str, np.ndarray]:
    out = {
        name: np.empty(n, dtype=dt)
        for name, dt in (
            ("delta", float),
            ("status", np.int8),
            ("t_break", float),
            ("saturation_fraction", float),
            ("first_saturation", float),
            ("controller_status", np.int8),
        )
    }
    for r in sorted(results, key=lambda r: r.start):
        for name in out:
            out[name][r.start : r.stop] = getattr(r, name)
    return out


def sweep_specs(
    specs: Sequence[ControllerSpecT],
    sweep: HelixSweep = HelixSweep(),
    params: QuadParams = QuadParams(),
    dt_control: float = 0.01,
    dt_physics: float = 0.001,
    max_position_error: float = 2.0,
    executor: Executor | None = None,
    chunk_size: int = 2048,
) -> dict[str, np.ndarray]:
    """Fly the sweep with a list of configurations of one kind, chunked through an executor.

    Returns arrays of shape (len(specs), n_omega): ``delta`` [m], ``status``, ``t_break`` [s],
    ``saturation_fraction``, ``first_saturation`` [s], ``controller_status``.
    """
    specs = tuple(specs)
    if not specs:
        raise ValueError("sweep_specs: need at least one spec")
    if int(chunk_size) < 1:
        raise ValueError(f"chunk_size must be >= 1 run, got {chunk_size!r}")
    n_om = len(sweep.omegas)
    n = len(specs) * n_om
    chunks = [
        SweepChunk(specs, sweep, params, dt_control, dt_physics, max_position_error, s, min(s + int(chunk_size), n))
        for s in range(0, n, int(chunk_size))
    ]
    executor = LocalExecutor() if executor is None else executor
    out = _gather(executor.map(run_sweep_chunk, chunks), n)
    return {k: v.reshape(len(specs), n_om) for k, v in out.items()}


# ----------------------------------------------------------------------------- JSON round trip


def _poles_to_json(poles) -> list[list[float]]:
    return [[complex(p).real, complex(p).imag] for p in poles]


def _poles_from_json(items) -> tuple[complex, ...]:
    return tuple(complex(a, b) for a, b in items)


def spec_to_dict(spec: ControllerSpecT) -> dict:
    if isinstance(spec, SnapSpec):
        return {
            "kind": "snap",
            "law": {f.name: getattr(spec.law, f.name) for f in fields(SnapLaw)},
            "position_poles": _poles_to_json(spec.position_poles),
            "yaw_poles": _poles_to_json(spec.yaw_poles),
        }
    kind = "lee" if isinstance(spec, LeeSpec) else "mellinger"
    return {
        "kind": kind,
        "attitude_poles": _poles_to_json(spec.attitude_poles),
        "position_poles": _poles_to_json(spec.position_poles),
        "convention": spec.convention.value,
    }


def spec_from_dict(d: dict) -> ControllerSpecT:
    if d["kind"] == "snap":
        return SnapSpec(SnapLaw(**d["law"]), _poles_from_json(d["position_poles"]), _poles_from_json(d["yaw_poles"]))
    cls = LeeSpec if d["kind"] == "lee" else MellingerSpec
    return cls(
        _poles_from_json(d["attitude_poles"]), _poles_from_json(d["position_poles"]), GainConvention(d["convention"])
    )


def study_to_dict(study: PoleStudy) -> dict:
    sw = study.sweep
    yaw = {"type": "tangent"} if isinstance(sw.yaw, TangentYaw) else {"type": "constant", "psi": sw.yaw.psi}
    return {
        "base": spec_to_dict(study.base),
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
        loop=StudyLoop(d["loop"]),
        grid=PoleGrid(tuple(d["grid"]["natural_frequencies"]), tuple(d["grid"]["damping_ratios"])),
        sweep=HelixSweep(tuple(sw["omegas"]), sw["radius"], sw["climb_rate"], sw["duration"], yaw),
        params=QuadParams(**d["params"]),
        dt_control=d["dt_control"],
        dt_physics=d["dt_physics"],
        max_position_error=d["max_position_error"],
    )
