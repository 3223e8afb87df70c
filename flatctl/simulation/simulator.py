"""Batched fixed-step simulator: controller at Delta t with zero-order hold, RK4 physics.

One call advances N vehicles together, each with its own reference and parameters.
Per control step k (time t_k = k Delta t):

1. divergence checks at t_k (position error, flip, non-finite); a vehicle that breaks
   is frozen with its status and time of breaking, the others go on;
2. the controller's step (batched) -> commanded thrust and body torque;
3. the allocator -> rotor speeds within their bounds, realized thrust and torque;
4. the realized wrench is held for ``n_sub = Delta t / dt_physics`` RK4 steps.

The paper's Delta t = 10 ms; the physics step defaults to 1 ms.  The maximum tracking
error delta is the largest |r(t_k) - r_T(t_k)| over the control instants (up to the
break for a vehicle that breaks).

Plant effects (``effects=``, :mod:`flatctl.vehicle.effects`): the controller reads the *sensed*
state (noise, delay) and carries the model of the model error, the allocator inverts eq. (rotors)
with that model, and vehicles with rotor dynamics, aerodynamics or wind go through the plant's
rotor-level step (:mod:`flatctl.simulation.effects`).  delta, the divergence checks and the
recorded state are always the *true* state.  With every effect off the loop is the paper's.

Two loops run these steps, with the same bytes (``tests/test_compiled_loop.py``):

* the **compiled loop** (:mod:`flatctl.simulation.compiled`): when the controller is a
  :class:`~flatctl.controllers.base.CompiledController` (Snap, Mellinger, Lee), the allocator a
  :class:`~flatctl.vehicle.rotors.CompiledAllocator` (clamp, torque priority, least squares), the
  plant the built-in :class:`~flatctl.simulation.plant.RK4Plant` and no effect is on, steps 1-4 of
  every control instant and every vehicle run in one numba function (blocks of vehicles over
  threads), and the reference is evaluated in chunks of instants (memory O(N), not O(N K));
* the **Python loop** (below in this module): anything else -- a user's controller or allocator,
  another plant (MuJoCo), plant effects -- one batched call per part and control step.

``SimConfig(compiled=False)`` forces the Python loop (checks, benchmarks).
"""

from __future__ import annotations

import dataclasses
import json
import math
import zipfile
from collections.abc import Sequence
from dataclasses import dataclass, field
from enum import IntEnum
from pathlib import Path

import numpy as np

from .. import kernels
from ..controllers.base import Command, CompiledController, Controller, ControllerStatus
from ..io import atomic_file, atomic_write_text
from ..trajectories.flat_output import FlatOutput, Trajectory
from ..vehicle import dynamics
from ..vehicle.effects import Effects
from ..vehicle.params import ParamArrays, QuadParams, stack_params
from ..vehicle.rotors import Allocator, Clamp, CompiledAllocator, rotor_speeds
from ..vehicle.state import VehicleState
from .compiled import ReferenceStream, divergence_check, recording_buffers, run_compiled
from .effects import EffectsRun
from .plant import Plant, RK4Plant

__all__ = [
    "DivergenceCriteria",
    "Recording",
    "SimConfig",
    "SimResult",
    "VehicleStatus",
    "initial_state_on",
    "load_metadata",
    "prepare_compiled",
    "simulate",
]


class VehicleStatus(IntEnum):
    """How a simulated vehicle ended."""

    OK = 0
    #: |r - r_T| exceeded DivergenceCriteria.max_position_error.
    POSITION_ERROR = 1
    #: The state became non-finite (the last finite state is kept).
    NON_FINITE = 2
    #: k_B . k fell below DivergenceCriteria.min_k_B_z (upside down).
    FLIPPED = 3
    #: The controller met a singular point (see SimResult.controller_status).
    CONTROLLER_SINGULAR = 4

    @property
    def label(self) -> str:
        return {0: "ok", 1: "position error", 2: "non-finite state", 3: "flipped", 4: "controller singular"}[int(self)]


@dataclass(frozen=True)
class DivergenceCriteria:
    """When a vehicle counts as broken (the paper: 'spiral out of control').

    Attributes
    ----------
    max_position_error : float
        Threshold on |r - r_T| [m] (default 2 m, twice the helix radius).
    min_k_B_z : float
        Threshold on k_B . k [-] (default 0: the thrust axis points below the horizon).
    """

    max_position_error: float = 2.0
    min_k_B_z: float = 0.0

    def __post_init__(self) -> None:
        if not (self.max_position_error > 0):
            raise ValueError(
                f"max_position_error must be > 0 m (allowed range (0, inf]), got {self.max_position_error}"
            )
        if not (-1.0 <= self.min_k_B_z < 1.0):
            raise ValueError(f"min_k_B_z must lie in [-1, 1), got {self.min_k_B_z}")


@dataclass(frozen=True)
class SimConfig:
    """Simulation settings.

    Attributes
    ----------
    duration : float or None
        Simulated time [s], a whole number of control periods; None: the reference's duration,
        rounded to the nearest whole number of control periods.
    dt_control : float
        Controller period Delta t [s] (paper: 0.01).
    dt_physics : float
        RK4 step [s] of the built-in plant (default 0.001); must divide dt_control.
    plant : Plant or None
        What advances the vehicles; None: :class:`RK4Plant` at ``dt_physics``.
    allocator : Allocator
        Rotor allocation (default :class:`~flatctl.vehicle.rotors.Clamp`, the paper's).
    divergence : DivergenceCriteria
    record : bool
        Keep time series (:class:`Recording`); False keeps only the summaries.
    compiled : bool
        Run the compiled loop (:mod:`flatctl.simulation.compiled`) when the flight allows it
        (default); False: always the Python loop (the same bytes; for checks and benchmarks).
    """

    duration: float | None = None
    dt_control: float = 0.01
    dt_physics: float = 0.001
    plant: Plant | None = None
    allocator: Allocator = field(default_factory=Clamp)
    divergence: DivergenceCriteria = field(default_factory=DivergenceCriteria)
    record: bool = True
    compiled: bool = True

    def __post_init__(self) -> None:
        for name in ("dt_control", "dt_physics"):
            v = getattr(self, name)
            if not (math.isfinite(v) and v > 0):
                raise ValueError(f"SimConfig.{name} must be finite and > 0 s, got {v!r}")
        ratio = self.dt_control / self.dt_physics
        if abs(ratio - round(ratio)) > 1e-9 * ratio or round(ratio) < 1:
            raise ValueError(
                f"SimConfig.dt_physics ({self.dt_physics}) must divide dt_control ({self.dt_control}) "
                "into a whole number of RK4 steps"
            )
        if self.duration is not None and not (math.isfinite(self.duration) and self.duration > 0):
            raise ValueError(f"SimConfig.duration must be finite and > 0 s, got {self.duration!r}")
        if not isinstance(self.allocator, Allocator):
            raise TypeError(f"SimConfig.allocator must be an Allocator, got {self.allocator!r}")
        if self.plant is not None and not isinstance(self.plant, Plant):
            raise TypeError(f"SimConfig.plant must be a Plant, got {self.plant!r}")

    @property
    def physics(self) -> Plant:
        """The plant in use (the built-in RK4 at dt_physics unless ``plant`` is set)."""
        return RK4Plant(self.dt_physics) if self.plant is None else self.plant


@dataclass(frozen=True, eq=False)
class Recording:
    """Time series of a simulation at the control instants (K steps, K+1 instants).

    Attributes
    ----------
    r, r_dot : ndarray, shape (K+1, N, 3)
        Position [m] and velocity [m/s], world axes.
    R : ndarray, shape (K+1, N, 3, 3)
        Attitude body -> world [-].
    omega : ndarray, shape (K+1, N, 3)
        Body rates [rad/s].
    r_T : ndarray, shape (K+1, N, 3)
        Reference position [m].
    psi_T : ndarray, shape (K+1, N)
        Reference yaw [rad].
    p_cmd, tau_cmd : ndarray, shapes (K, N), (K, N, 3)
        Commanded thrust [N] and body torque [N m], held over [t_k, t_k+1).
    p, tau : ndarray, shapes (K, N), (K, N, 3)
        Realized thrust [N] and body torque [N m] after allocation.
    s : ndarray, shape (K, N, 4)
        Rotor speeds the allocator commanded [rad/s] (the rotors' speeds without rotor dynamics).
    saturated : ndarray of bool, shape (K, N, 4)
        Rotor on a bound it was pushed against.
    controller_status : ndarray of int8, shape (K, N)
    s_rotor : ndarray, shape (K+1, N, 4), or None
        With rotor dynamics, aerodynamics or wind: the rotor speed state at the control instants
        [rad/s] (NaN for vehicles without those effects).
    wind : ndarray, shape (K, N, 3), or None
        With plant-level effects: the wind [m/s, world] held over [t_k, t_k+1).
    r_sensed, r_dot_sensed, R_sensed, omega_sensed : ndarray or None
        With sensing effects: what the controller read at t_k [m, m/s, -, rad/s], shapes (K, N, 3),
        (K, N, 3), (K, N, 3, 3), (K, N, 3).
    """

    r: np.ndarray
    r_dot: np.ndarray
    R: np.ndarray
    omega: np.ndarray
    r_T: np.ndarray
    psi_T: np.ndarray
    p_cmd: np.ndarray
    tau_cmd: np.ndarray
    p: np.ndarray
    tau: np.ndarray
    s: np.ndarray
    saturated: np.ndarray
    controller_status: np.ndarray
    s_rotor: np.ndarray | None = None
    wind: np.ndarray | None = None
    r_sensed: np.ndarray | None = None
    r_dot_sensed: np.ndarray | None = None
    R_sensed: np.ndarray | None = None
    omega_sensed: np.ndarray | None = None


@dataclass(frozen=True, eq=False)
class SimResult:
    """Outcome of a batched simulation of N vehicles.

    Attributes
    ----------
    t : ndarray, shape (K+1,)
        Control instants [s].
    status : ndarray of int8, shape (N,)
        :class:`VehicleStatus` per vehicle.
    t_break : ndarray, shape (N,)
        Time of breaking [s]; nan for vehicles that did not break.
    controller_status : ndarray of int8, shape (N,)
        The :class:`ControllerStatus` that broke a CONTROLLER_SINGULAR vehicle (else OK).
    delta : ndarray, shape (N,)
        Maximum tracking error max_k |r(t_k) - r_T(t_k)| [m], up to the break.
    yaw_error_max : ndarray, shape (N,)
        Maximum |wrap(psi - psi_T)| [rad] (nan where the heading was undefined).
    saturation_fraction : ndarray, shape (N,)
        Fraction of control steps with at least one rotor on a bound (up to the break) [-].
    first_saturation : ndarray, shape (N,)
        First control instant with a saturated rotor [s]; nan if none.
    final_state : VehicleState
        State at the end (or, for a broken vehicle, when it broke).
    recording : Recording or None
    config : SimConfig
    effects : tuple of Effects, or None
        The per-vehicle effects when any was on (None: the paper's plant).
    final_rotor_speeds : ndarray, shape (N, 4), or None
        The rotor speed state at the end [rad/s], with plant-level effects.
    """

    t: np.ndarray
    status: np.ndarray
    t_break: np.ndarray
    controller_status: np.ndarray
    delta: np.ndarray
    yaw_error_max: np.ndarray
    saturation_fraction: np.ndarray
    first_saturation: np.ndarray
    final_state: VehicleState
    recording: Recording | None
    config: SimConfig
    effects: tuple | None = None
    final_rotor_speeds: np.ndarray | None = None

    @property
    def n(self) -> int:
        return self.status.shape[0]

    @classmethod
    def concatenate(cls, results: Sequence[SimResult]) -> SimResult:
        """One result of the vehicles of several results, in order (e.g. the chunks of a study).

        The results must share their control instants and configuration; recordings are kept
        only if every result has one.
        """
        results = list(results)
        if not results:
            raise ValueError("SimResult.concatenate: need at least one result")
        if len(results) == 1:
            return results[0]
        first = results[0]
        if any(r.t.shape != first.t.shape or not np.array_equal(r.t, first.t) for r in results):
            raise ValueError("SimResult.concatenate: the results must share their control instants")

        def cat(name: str, axis: int = 0) -> np.ndarray:
            return np.concatenate([getattr(r, name) for r in results], axis=axis)

        recording = None
        if all(r.recording is not None for r in results):

            def cat_rec(f: str):
                parts = [getattr(r.recording, f) for r in results]
                return None if any(p is None for p in parts) else np.concatenate(parts, axis=1)

            recording = Recording(**{f: cat_rec(f) for f in Recording.__dataclass_fields__})
        final = VehicleState._unchecked(
            *(np.concatenate([getattr(r.final_state, f) for r in results]) for f in ("r", "r_dot", "R", "omega"))
        )
        return cls(
            t=first.t,
            status=cat("status"),
            t_break=cat("t_break"),
            controller_status=cat("controller_status"),
            delta=cat("delta"),
            yaw_error_max=cat("yaw_error_max"),
            saturation_fraction=cat("saturation_fraction"),
            first_saturation=cat("first_saturation"),
            final_state=final,
            recording=recording,
            config=first.config,
            effects=None if any(r.effects is None for r in results) else sum((tuple(r.effects) for r in results), ()),
            final_rotor_speeds=None
            if any(r.final_rotor_speeds is None for r in results)
            else np.concatenate([r.final_rotor_speeds for r in results]),
        )

    def vehicles(self, start: int, stop: int) -> SimResult:
        """The result of vehicles ``start <= i < stop`` (the inverse of :meth:`concatenate`).

        Parameters
        ----------
        start, stop : int
            The vehicle range, 0 <= start < stop <= N.

        Returns
        -------
        SimResult
            Copies of those vehicles' summaries, final state, recording and effects (this result
            itself when the range is every vehicle).
        """
        if not (0 <= start < stop <= self.n):
            raise ValueError(f"SimResult.vehicles: need 0 <= start < stop <= {self.n}, got {start}, {stop}")
        if start == 0 and stop == self.n:
            return self
        cut = slice(start, stop)
        recording = None
        if self.recording is not None:
            rec = self.recording
            recording = Recording(
                **{
                    f: None if getattr(rec, f) is None else getattr(rec, f)[:, cut].copy()
                    for f in Recording.__dataclass_fields__
                }
            )
        return dataclasses.replace(
            self,
            status=self.status[cut].copy(),
            t_break=self.t_break[cut].copy(),
            controller_status=self.controller_status[cut].copy(),
            delta=self.delta[cut].copy(),
            yaw_error_max=self.yaw_error_max[cut].copy(),
            saturation_fraction=self.saturation_fraction[cut].copy(),
            first_saturation=self.first_saturation[cut].copy(),
            final_state=VehicleState._unchecked(
                *(getattr(self.final_state, f)[cut].copy() for f in ("r", "r_dot", "R", "omega"))
            ),
            recording=recording,
            effects=None if self.effects is None else self.effects[start:stop],
            final_rotor_speeds=None if self.final_rotor_speeds is None else self.final_rotor_speeds[cut].copy(),
        )

    @property
    def ok(self) -> np.ndarray:
        return self.status == VehicleStatus.OK

    def reason(self, i: int) -> str:
        """Readable status of vehicle i (with the time of breaking)."""
        st = VehicleStatus(int(self.status[i]))
        if st is VehicleStatus.OK:
            return "ok"
        text = st.label
        if st is VehicleStatus.CONTROLLER_SINGULAR:
            text += f" ({ControllerStatus(int(self.controller_status[i])).reason})"
        return f"{text} at t = {self.t_break[i]:.2f} s"

    _SUMMARY = ("delta", "status", "t_break", "controller_status", "yaw_error_max", "saturation_fraction",
                "first_saturation")  # fmt: skip

    def _metadata(self, metadata: dict | None) -> dict:
        cfg = self.config
        return {
            "format": "flatctl simulation result v1",
            "units": {
                "t": "s",
                "delta": "m",
                "r": "m",
                "r_dot": "m/s",
                "omega": "rad/s (body)",
                "p": "N",
                "tau": "N m (body)",
                "s": "rad/s",
                "yaw_error_max": "rad",
            },
            "status_codes": {int(s): s.label for s in VehicleStatus},
            "controller_status_codes": {int(s): s.reason for s in ControllerStatus},
            "config": {
                "dt_control": cfg.dt_control,
                "dt_physics": cfg.dt_physics,
                "plant": cfg.physics.describe(),
                "builtin_plant": cfg.plant is None or isinstance(cfg.plant, RK4Plant),
                "duration": float(self.t[-1]),
                "allocator": cfg.allocator.name,
                "max_position_error": cfg.divergence.max_position_error,
                "min_k_B_z": cfg.divergence.min_k_B_z,
            },
            "reasons": [self.reason(i) for i in range(self.n)],
            "user": metadata or {},
            **({} if self.effects is None else {"effects": [e.to_dict() for e in self.effects]}),
        }

    def save(self, path: str | Path, metadata: dict | None = None) -> Path:
        """Write the result in the format its extension names (whole or not at all).

        * ``.npz``: everything, read back by :meth:`load`.  Keys: ``t``, ``status``, ``t_break``,
          ``controller_status``, ``delta``, ``yaw_error_max``, ``saturation_fraction``,
          ``first_saturation``, the final state (``final_r``, ``final_r_dot``, ``final_R``,
          ``final_omega``), every :class:`Recording` field prefixed ``rec_`` when recorded, and
          ``metadata`` (a JSON string: configuration, status labels, units, and ``metadata``);
        * ``.csv``: one row per vehicle, the summaries (delta [m], status, t_break [s], ...);
        * ``.json``: the summaries per vehicle and the metadata (no time series).

        Raises
        ------
        ValueError
            For another extension.
        """
        path = Path(path)
        suffix = path.suffix.lower()
        meta = self._metadata(metadata)
        if suffix == ".npz":
            arrays = {name: getattr(self, name) for name in self._SUMMARY}
            arrays["t"] = self.t
            for f in ("r", "r_dot", "R", "omega"):
                arrays[f"final_{f}"] = getattr(self.final_state, f)
            if self.recording is not None:
                for name in Recording.__dataclass_fields__:
                    if getattr(self.recording, name) is not None:
                        arrays[f"rec_{name}"] = getattr(self.recording, name)
            if self.final_rotor_speeds is not None:
                arrays["final_rotor_speeds"] = self.final_rotor_speeds
            arrays["metadata"] = np.array(json.dumps(meta, sort_keys=True))
            with atomic_file(path, ".npz") as tmp:
                np.savez_compressed(tmp, **arrays)
        elif suffix == ".csv":
            lines = ["vehicle,delta_m,status,reason,t_break_s,controller_status,yaw_error_max_rad,"
                     "saturation_fraction,first_saturation_s"]  # fmt: skip
            for i in range(self.n):
                lines.append(
                    f'{i},{float(self.delta[i])!r},{VehicleStatus(int(self.status[i])).label},"{self.reason(i)}",'
                    f"{'' if math.isnan(self.t_break[i]) else repr(float(self.t_break[i]))},"
                    f"{int(self.controller_status[i])},{float(self.yaw_error_max[i])!r},"
                    f"{float(self.saturation_fraction[i])!r},"
                    f"{'' if math.isnan(self.first_saturation[i]) else repr(float(self.first_saturation[i]))}"
                )
            atomic_write_text(path, "\n".join(lines) + "\n")
        elif suffix == ".json":

            def num(x: float):
                return None if math.isnan(x) else float(x)

            meta["vehicles"] = [
                {
                    "delta_m": float(self.delta[i]),
                    "status": VehicleStatus(int(self.status[i])).label,
                    "reason": self.reason(i),
                    "t_break_s": num(self.t_break[i]),
                    "controller_status": int(self.controller_status[i]),
                    "yaw_error_max_rad": num(self.yaw_error_max[i]),
                    "saturation_fraction": float(self.saturation_fraction[i]),
                    "first_saturation_s": num(self.first_saturation[i]),
                }
                for i in range(self.n)
            ]
            atomic_write_text(path, json.dumps(meta, indent=1, sort_keys=True, allow_nan=False) + "\n")
        else:
            raise ValueError(f"{path}: unknown format {suffix or 'none'!r}; use .npz, .csv or .json")
        return path

    @classmethod
    def load(cls, path: str | Path) -> SimResult:
        """Read a result written by :meth:`save` as ``.npz``.

        The configuration is rebuilt from the file (control period, duration, allocator by name,
        divergence criteria, flatctl's RK4 plant at its step); a result of another plant gets the
        built-in plant's description in ``config`` — :func:`load_metadata` gives the original.

        Raises
        ------
        ValueError
            If the file is not a readable flatctl simulation result.
        """
        from ..vehicle.allocation import ALLOCATORS

        try:
            with np.load(Path(path), allow_pickle=False) as data:
                meta = json.loads(str(data["metadata"]))
                arrays = {k: data[k] for k in data.files if k != "metadata"}
        except (ValueError, OSError, KeyError, EOFError, zipfile.BadZipFile, json.JSONDecodeError) as exc:
            raise ValueError(f"{path}: not a readable flatctl simulation result ({type(exc).__name__})") from None
        if meta.get("format") != "flatctl simulation result v1":
            raise ValueError(f"{path}: not a flatctl simulation result (format {meta.get('format')!r})")
        c = meta["config"]
        config = SimConfig(
            duration=c["duration"],
            dt_control=c["dt_control"],
            dt_physics=c.get("dt_physics", 0.001),
            allocator=ALLOCATORS.get(c["allocator"], Clamp()),
            divergence=DivergenceCriteria(c["max_position_error"], c["min_k_B_z"]),
            record="rec_r" in arrays,
        )
        recording = None
        if "rec_r" in arrays:
            recording = Recording(**{f: arrays.get(f"rec_{f}") for f in Recording.__dataclass_fields__})
        final = VehicleState(arrays["final_r"], arrays["final_r_dot"], arrays["final_R"], arrays["final_omega"])
        effects = None
        if "effects" in meta:
            effects = tuple(Effects.from_dict(e) for e in meta["effects"])
        return cls(
            t=arrays["t"],
            **{name: arrays[name] for name in cls._SUMMARY},
            final_state=final,
            recording=recording,
            config=config,
            effects=effects,
            final_rotor_speeds=arrays.get("final_rotor_speeds"),
        )


def load_metadata(path: str | Path) -> dict:
    """The metadata JSON of a result saved as ``.npz`` (configuration, plant, units, user's fields).

    Parameters
    ----------
    path : str or Path
        A file written by :meth:`SimResult.save`.

    Returns
    -------
    dict
        The ``metadata`` entry, decoded.
    """
    with np.load(Path(path), allow_pickle=False) as data:
        return json.loads(str(data["metadata"]))


def initial_state_on(reference: FlatOutput, params: ParamArrays | None = None) -> VehicleState:
    """The state that realizes a reference exactly at one instant.

    Position and velocity of the reference, attitude R_T and body rates omega_T of the
    flat-output map (eqs. i_b, proj_1).  At rest this is hover with the reference yaw.

    Parameters
    ----------
    reference : FlatOutput
        The reference at one instant, leading shape () or (N,) [m, m/s, ..., rad].
    params : ParamArrays, optional
        The vehicles (g [m/s^2]); default g = 9.81 m/s^2.

    Returns
    -------
    VehicleState
        Batch shape of the reference; NaN where the attitude is undefined (zero thrust,
        r''_T + g k = 0, or i_B vertical).
    """
    g = 9.81 if params is None else params.g
    m = 1.0 if params is None else params.m  # omega_T does not depend on m
    with np.errstate(divide="ignore", invalid="ignore"):  # a singular reference gives NaN, checked by the caller
        out = kernels.get("flat_output_rates")(
            reference.r_ddot[..., 0],
            reference.r_ddot[..., 1],
            reference.r_ddot[..., 2],
            reference.r_dddot[..., 0],
            reference.r_dddot[..., 1],
            reference.r_dddot[..., 2],
            reference.psi,
            reference.psi_dot,
            m,
            g,
        )
    out = np.broadcast_arrays(*out)
    R = np.stack(out[0:9], -1).reshape(*reference.shape, 3, 3)
    omega = np.stack(out[11:14], -1)
    return VehicleState(reference.r.copy(), reference.r_dot.copy(), R, omega)


def _as_params(params: QuadParams | Sequence[QuadParams], n: int) -> ParamArrays:
    return stack_params(params, n)


def simulate(
    controller: Controller,
    reference: Trajectory,
    params: QuadParams | Sequence[QuadParams] = QuadParams(),
    initial_state: VehicleState | None = None,
    config: SimConfig = SimConfig(),
    n: int | None = None,
    effects: Effects | Sequence[Effects] | None = None,
) -> SimResult:
    """Simulate N vehicles tracking their references.

    Parameters
    ----------
    controller : Controller
        Snap, Mellinger, ...; its gains may carry a batch axis (one set per vehicle).
    reference : Trajectory
        Batch shape () (shared by all vehicles) or (N,).
    params : QuadParams or sequence of N QuadParams
        The plant (may differ from the controller's model).
    initial_state : VehicleState, optional
        Default: the state that realizes the reference at t = 0 (hover at its start).
    config : SimConfig
    n : int, optional
        Number of vehicles when neither the reference nor the parameters say it.
    effects : Effects or sequence of N Effects, optional
        Plant effects (:mod:`flatctl.vehicle.effects`), one for all or one per vehicle; default
        none (the paper's plant).  With a ModelError the controller must be built with
        :func:`flatctl.vehicle.effects.model_params`; an effect the plant cannot carry is a
        ValueError before the run starts.

    Returns
    -------
    SimResult
    """
    if not isinstance(controller, Controller):
        raise TypeError(f"controller must be a flatctl Controller, got {type(controller).__name__}")
    if abs(controller.dt - config.dt_control) > 1e-12:
        raise ValueError(f"controller.dt ({controller.dt} s) must equal SimConfig.dt_control ({config.dt_control} s)")
    sizes = {
        s
        for s in (
            reference.batch_shape[0] if reference.batch_shape else None,
            None if isinstance(params, QuadParams) else len(params),
            None if effects is None or not isinstance(effects, Sequence) else len(effects),
            n,
            initial_state.n if (initial_state is not None and initial_state.batch_shape) else None,
        )
        if s is not None
    }
    if len(sizes) > 1:
        raise ValueError(
            f"inconsistent numbers of vehicles among reference, params, initial_state, effects, n: {sorted(sizes)}"
        )
    N = sizes.pop() if sizes else 1
    pa = _as_params(params, N)
    duration = reference.duration if config.duration is None else config.duration
    periods = duration / config.dt_control
    K = int(round(periods))
    if K < 1:
        raise ValueError(f"duration {duration} s is shorter than one control period {config.dt_control} s")
    if config.duration is not None and abs(periods - K) > 1e-9 * max(1.0, periods):
        raise ValueError(
            f"duration {duration} s must be a whole number of control periods ({config.dt_control} s); "
            f"the nearest are {K * config.dt_control:g} s and {(K + (1 if periods > K else -1)) * config.dt_control:g} s"
        )
    t = np.arange(K + 1) * config.dt_control
    fx = EffectsRun.start(effects, params, pa, config.physics, controller, config.dt_control, K, config.record)
    plan = None if fx is not None else _compiled_plan(controller, config, N)
    if plan is None:
        ref_all = reference.flat_output(t)
        if reference.batch_shape == ():
            ref_all = ref_all[:, None].broadcast_to((K + 1, N))
        ref_all.check_finite("reference")
        ref_0 = ref_all[0]
    else:  # the compiled loop evaluates the reference chunk by chunk
        stream = ReferenceStream.of(reference, t)
        first = stream.evaluate(*stream.bounds()[0])
        ref_0 = first[0].broadcast_to((N,))
    if initial_state is None:
        state0 = initial_state_on(ref_0, pa)
        bad = np.flatnonzero(~np.isfinite(dynamics.pack(state0)).all(axis=1))
        if bad.size:
            raise ValueError(
                f"the reference cannot be flown from t = 0 (vehicle(s) {bad.tolist()[:10]}): its attitude is "
                "undefined there (zero thrust, r''_T + g k = 0, or i_B vertical); give initial_state or a "
                "reference with r''_T(0) + g k != 0"
            )
    else:
        state0 = initial_state.batched()
        if state0.n == 1 and N > 1:
            state0 = VehicleState(
                *(np.broadcast_to(a, (N, *a.shape[1:])) for a in (state0.r, state0.r_dot, state0.R, state0.omega))
            )
        state0.check_finite()
        state0.check_rotation()
    x = dynamics.pack(state0)
    max_err = float(config.divergence.max_position_error)
    min_kz = float(config.divergence.min_k_B_z)
    plant = config.physics
    if plan is not None:
        out = run_compiled(
            *plan, stream, first, x, pa, plant.dt, plant.substeps(config.dt_control), max_err, min_kz, config.record
        )
        return _result(t, config, x, out, out.get("rec"), None)
    memory = controller.initial_memory(N)
    active = np.ones(N, dtype=np.bool_)
    status = np.zeros(N, dtype=np.int8)
    ctrl_status_final = np.zeros(N, dtype=np.int8)
    t_break = np.full(N, np.nan)
    delta = np.zeros(N)
    yaw_err = np.zeros(N)
    sat_steps = np.zeros(N)
    steps_run = np.zeros(N)
    first_sat = np.full(N, np.nan)

    rec = recording_buffers(K, N) if config.record else None

    command = Command.empty(N)
    cmd_p, cmd_tau, cmd_status = command.p, command.tau, command.status
    u_req = np.empty((N, 4))
    u = np.empty((N, 4))
    p_real = np.empty(N)
    tau_real = np.empty((N, 3))
    sat = np.empty((N, 4), dtype=np.bool_)
    x_prev = np.empty_like(x)
    alloc_pa = pa if fx is None else fx.allocation_params
    rT_all = ref_all.r
    psiT_all = ref_all.psi

    def record_state(k: int) -> None:
        if rec is not None:
            rec["r"][k] = x[:, 0:3]
            rec["r_dot"][k] = x[:, 3:6]
            rec["R"][k] = x[:, 6:15].reshape(N, 3, 3)
            rec["omega"][k] = x[:, 15:18]

    for k in range(K):
        divergence_check(x, rT_all[k], psiT_all[k], active, status, t_break, delta, yaw_err, t[k], max_err, min_kz)
        record_state(k)
        if not active.any():
            if rec is not None:
                for kk in range(k + 1, K + 1):
                    record_state(kk)
            break
        state = dynamics.unpack(x) if fx is None else fx.sensed(x)
        memory = controller.step_into(state, ref_all[k], memory, command)
        singular = active & (cmd_status != ControllerStatus.OK)
        if singular.any():
            status[singular] = VehicleStatus.CONTROLLER_SINGULAR
            ctrl_status_final[singular] = cmd_status[singular]
            t_break[singular] = t[k]
            active &= ~singular
        config.allocator.allocate_into(cmd_p, cmd_tau, alloc_pa, u_req, u, p_real, tau_real, sat)
        any_sat = sat.any(axis=1) & active
        sat_steps += any_sat
        steps_run += active
        new_sat = any_sat & np.isnan(first_sat)
        if new_sat.any():
            first_sat[new_sat] = t[k]
        if rec is not None:
            rec["p_cmd"][k] = cmd_p
            rec["tau_cmd"][k] = cmd_tau
            rec["p"][k] = p_real
            rec["tau"][k] = tau_real
            rec["u"][k] = u
            rec["saturated"][k] = sat
            rec["controller_status"][k] = cmd_status
        memory = controller.observe_actuation(memory, cmd_p, cmd_tau, p_real, tau_real)
        np.copyto(x_prev, x)
        if fx is None:
            plant.advance(x, p_real, tau_real, pa, config.dt_control, active)
        else:
            fx.advance(plant, x, u, p_real, tau_real, pa, config.dt_control, active)
        bad = active & ~np.isfinite(x).all(axis=1)
        if bad.any():
            x[bad] = x_prev[bad]
            status[bad] = VehicleStatus.NON_FINITE
            t_break[bad] = t[k + 1]
            active &= ~bad
    else:
        divergence_check(x, rT_all[K], psiT_all[K], active, status, t_break, delta, yaw_err, t[K], max_err, min_kz)
        record_state(K)

    if rec is not None:
        rec["r_T"] = np.ascontiguousarray(rT_all)
        rec["psi_T"] = np.ascontiguousarray(psiT_all)
    summary = {
        "status": status,
        "controller_status": ctrl_status_final,
        "t_break": t_break,
        "delta": delta,
        "yaw_error_max": yaw_err,
        "sat_steps": sat_steps,
        "steps_run": steps_run,
        "first_saturation": first_sat,
    }
    return _result(t, config, x, summary, rec, fx)


def prepare_compiled(controllers: Sequence[Controller], config: SimConfig) -> None:
    """Compile now, in parallel on an empty numba cache, the compiled loop that ``simulate`` will run
    for each of ``controllers`` under ``config`` (those that run the Python loop are skipped).

    A study that flies several controller kinds calls it once before its first flight, so that a
    first run compiles all their parts at once on every core (:func:`flatctl.simulation.compiled.prepare`);
    with a warm cache it costs a few milliseconds.

    Parameters
    ----------
    controllers : sequence of Controller
        Controllers the study will fly (one of each kind is enough).
    config : SimConfig
        The settings they fly with (plant, allocator).
    """
    from .compiled import prepare

    flights = set()
    for controller in controllers:
        plan = _compiled_plan(controller, config, 1)
        if plan is not None:
            flights.add((int(plan[0].law), int(plan[1].kind)))
    prepare(sorted(flights))


def _compiled_plan(controller: Controller, config: SimConfig, n: int):
    """(CompiledStep, CompiledAllocation) when the whole flight can run compiled, else None."""
    if not config.compiled:
        return None
    plant = config.physics
    if not (isinstance(plant, RK4Plant) and type(plant).advance is RK4Plant.advance):
        return None
    if not (isinstance(controller, CompiledController) and isinstance(config.allocator, CompiledAllocator)):
        return None
    step = controller.compiled_step(n)
    allocation = config.allocator.compiled_allocation()
    if step is None or allocation is None:
        return None
    return step, allocation


def _result(t: np.ndarray, config: SimConfig, x: np.ndarray, out: dict, rec: dict | None, fx) -> SimResult:
    """The SimResult of either loop from its summaries and (optionally) its time series."""
    K = t.shape[0] - 1
    recording = None
    if rec is not None:
        recording = Recording(
            r=rec["r"],
            r_dot=rec["r_dot"],
            R=rec["R"],
            omega=rec["omega"],
            r_T=rec["r_T"],
            psi_T=rec["psi_T"],
            p_cmd=rec["p_cmd"],
            tau_cmd=rec["tau_cmd"],
            p=rec["p"],
            tau=rec["tau"],
            s=rotor_speeds(rec["u"]),
            saturated=rec["saturated"],
            controller_status=rec["controller_status"],
            **({} if fx is None else fx.recording(K)),
        )
    steps_run = out["steps_run"]
    with np.errstate(invalid="ignore", divide="ignore"):
        sat_frac = np.where(steps_run > 0, out["sat_steps"] / np.maximum(steps_run, 1), 0.0)
    return SimResult(
        t=t,
        status=out["status"],
        t_break=out["t_break"],
        controller_status=out["controller_status"],
        delta=out["delta"],
        yaw_error_max=out["yaw_error_max"],
        saturation_fraction=sat_frac,
        first_saturation=out["first_saturation"],
        final_state=dynamics.unpack(x.copy()),
        recording=recording,
        config=config,
        effects=None if fx is None else tuple(fx.effects),
        final_rotor_speeds=None if fx is None else fx.rotor_state,
    )
