"""RotorPy adapters: any flatctl controller flies in RotorPy's simulator, RotorPy trajectories feed flatctl.

RotorPy [1]_ (the ``rotorpy`` extra) simulates a multirotor with motor dynamics, rotor and frame
aerodynamics, wind and sensors (``rotorpy.vehicles.multirotor.Multirotor``, integrated with
``scipy.integrate.solve_ivp``, RK45 by default, over each simulator step with the command held).
This module connects it to flatctl in both directions:

* :class:`RotorPyController` is a RotorPy controller (its interface: ``update(t, state,
  flat_output) -> control dict``, ``rotorpy/controllers/controller_template.py``) running a flatctl
  :class:`~flatctl.controllers.Controller`: it converts RotorPy's state (``x``, ``v``, quaternion ``q``
  as [i, j, k, w], body rates ``w``) and flat outputs to flatctl's, steps the controller, allocates
  with a flatctl allocator on the vehicle's rotor layout and returns ``cmd_motor_speeds`` (with the
  thrust, moment and per-rotor thrusts for the other control abstractions);
* :func:`quad_params` writes RotorPy's ``quad_params`` dictionary of a flatctl vehicle and its plant
  effects (rotor positions and directions of the layout, so that rotor i is rotor i in both);
  :func:`multirotor` builds the ``Multirotor``;
* :class:`RotorPyTrajectory` is a flatctl :class:`~flatctl.trajectories.Trajectory` of any RotorPy
  trajectory (``update(t) -> flat outputs``); :class:`FlatctlTrajectory` the other way round;
* :func:`fly_rotorpy` flies one controller on one trajectory in RotorPy's ``simulate`` and returns
  the flight on flatctl's control instants (:class:`RotorPyFlight`).

Conventions: RotorPy's quaternion is scalar-last ([i, j, k, w], scipy's); its body rates and
rotor directions are flatctl's body rates and drag-torque signs (``M_yaw = rotor_dir k_m s^2``);
its rotor ``r_i`` at ``rotor_pos['r<i>']``.  RotorPy has no reversible rotors and needs a motor time
constant > 0 (its ODE divides by tau_m).

References
----------
.. [1] S. Folk, J. Paulos, V. Kumar, "RotorPy: A Python-based Multirotor Simulator with
   Aerodynamics for Education and Research", arXiv:2306.04485 (2023); https://github.com/spencerfolk/rotorpy
   (version 3.0.0: ``rotorpy/simulate.py``, ``rotorpy/vehicles/multirotor.py``).
"""

from __future__ import annotations

import importlib
import math
from dataclasses import dataclass
from types import ModuleType

import numpy as np

from ..controllers.base import Command, Controller
from ..extras import install_hint
from ..trajectories.flat_output import FlatOutput, Trajectory
from ..vehicle.aero import Aerodynamics, rotor_drag_signs, rotor_positions
from ..vehicle.effects import Effects
from ..vehicle.params import QuadParams
from ..vehicle.rotors import Allocator, Clamp
from ..vehicle.state import VehicleState

__all__ = [
    "FlatctlTrajectory",
    "RotorPyController",
    "RotorPyFlight",
    "RotorPyTrajectory",
    "fly_rotorpy",
    "multirotor",
    "quad_params",
    "rotorpy_available",
    "rotorpy_module",
]

_HINT = f"the RotorPy adapter needs the rotorpy extra; install it {install_hint('rotorpy')}"


def rotorpy_module(name: str = "rotorpy") -> ModuleType:
    """A module of RotorPy (imported on first use), or an ImportError that says how to install it.

    Parameters
    ----------
    name : str, optional
        Dotted module name, e.g. ``"rotorpy.vehicles.multirotor"`` (default the package).

    Returns
    -------
    types.ModuleType
        The imported module.

    Raises
    ------
    ImportError
        The module cannot be imported; the message gives the install command of the
        ``rotorpy`` extra.
    """
    try:
        return importlib.import_module(name)
    except ImportError as exc:  # pragma: no cover - depends on the environment
        raise ImportError(_HINT) from exc


def rotorpy_available() -> bool:
    """True if the ``rotorpy`` package can be imported.

    Returns
    -------
    bool
        Whether :func:`rotorpy_module` imports ``rotorpy`` without error (the import happens).
    """
    try:
        rotorpy_module()
    except ImportError:
        return False
    return True


def quad_params(params: QuadParams, effects: Effects | None = None) -> dict:
    """RotorPy's ``quad_params`` of a flatctl vehicle and its plant effects.

    Inertia, mass, k_F (RotorPy ``k_eta``), k_M (``k_m``), rotor positions and directions of the
    vehicle's layout (flatctl's drag-torque signs are RotorPy's ``rotor_directions``), rotor speed
    bounds, the aerodynamic coefficients of ``effects.aero`` (zero without) and the motor time
    constant and noise of ``effects.rotor``.

    Parameters
    ----------
    params : QuadParams
        The vehicle: m [kg], J_x, J_y, J_z [kg m^2], k_F [N s^2], k_M [N m s^2], L [m],
        s_max [rad/s], layout; unidirectional rotors only.
    effects : Effects, optional
        Plant effects; ``effects.rotor`` must be on with one time constant tau_m > 0 [s].
        Default ``Effects()``, which has none and so raises.

    Returns
    -------
    dict
        RotorPy's keys: ``mass`` [kg], ``Ixx`` ... ``Ixz`` [kg m^2] (products zero),
        ``num_rotors`` (4), ``rotor_pos`` (``r1`` ... ``r4``, body frame [m]),
        ``rotor_directions`` (+-1), ``rI`` [m] (zero), ``c_Dx``, ``c_Dy``, ``c_Dz``, ``k_eta``,
        ``k_m``, ``k_d``, ``k_z``, ``k_h``, ``k_flap`` (units of
        :class:`~flatctl.vehicle.aero.Aerodynamics` and :class:`QuadParams`), ``tau_m`` [s],
        ``rotor_speed_min`` (0) and ``rotor_speed_max`` [rad/s], ``motor_noise_std`` [rad/s].

    Raises
    ------
    ValueError
        Without rotor dynamics (RotorPy's motor ODE divides by tau_m), with separate up/down
        constants, or with reversible rotors (RotorPy has none).
    """
    effects = Effects() if effects is None else effects
    if not effects.rotor_on or effects.rotor.up != effects.rotor.down or effects.rotor.up <= 0:
        raise ValueError(
            "RotorPy's Multirotor needs one motor time constant tau_m > 0 (its motor ODE divides by it): give "
            "Effects(rotor=RotorDynamics(tau_m=...))"
        )
    if params.bidirectional:
        raise ValueError("RotorPy's Multirotor has no reversible rotors: use bidirectional=False")
    aero = effects.aero if effects.aero_on else Aerodynamics()
    pos = rotor_positions(params.L, params.layout)
    return {
        "mass": params.m,
        "Ixx": params.J_x,
        "Iyy": params.J_y,
        "Izz": params.J_z,
        "Ixy": 0.0,
        "Iyz": 0.0,
        "Ixz": 0.0,
        "num_rotors": 4,
        "rotor_pos": {f"r{i + 1}": np.array(pos[i]) for i in range(4)},
        "rotor_directions": rotor_drag_signs(params.layout).astype(int),
        "rI": np.zeros(3),
        "c_Dx": aero.c_D[0],
        "c_Dy": aero.c_D[1],
        "c_Dz": aero.c_D[2],
        "k_eta": params.k_F,
        "k_m": params.k_M,
        "k_d": aero.k_d,
        "k_z": aero.k_z,
        "k_h": aero.k_h,
        "k_flap": aero.k_flap,
        "tau_m": effects.rotor.tau_m if effects.rotor.tau_up is None else effects.rotor.up,
        "rotor_speed_min": 0.0,
        "rotor_speed_max": params.s_max,
        "motor_noise_std": effects.rotor.noise_std,
    }


def multirotor(params: QuadParams, effects: Effects, initial_state: dict, integrator_kwargs: dict | None = None):
    """RotorPy's ``Multirotor`` of the vehicle (``cmd_motor_speeds`` abstraction, aerodynamics on).

    Parameters
    ----------
    params : QuadParams
        The vehicle (see :func:`quad_params`).
    effects : Effects
        Its plant effects; rotor dynamics with one tau_m > 0 [s] are required.
    initial_state : dict
        RotorPy's initial state: ``x`` [m], ``v`` [m/s], ``q`` (scalar-last quaternion
        [i, j, k, w]), ``w`` [rad/s], ``wind`` [m/s], ``rotor_speeds`` [rad/s].
    integrator_kwargs : dict, optional
        Passed to ``scipy.integrate.solve_ivp`` by RotorPy (default RotorPy's: RK45).

    Returns
    -------
    rotorpy.vehicles.multirotor.Multirotor
        The vehicle, with ``quad_params(params, effects)``.

    Raises
    ------
    ImportError
        RotorPy is not installed.
    ValueError
        As :func:`quad_params`.
    """
    mr = rotorpy_module("rotorpy.vehicles.multirotor")
    return mr.Multirotor(
        quad_params(params, effects),
        initial_state=initial_state,
        control_abstraction="cmd_motor_speeds",
        aero=True,
        integrator_kwargs=integrator_kwargs,
    )


def _rotation(q: np.ndarray) -> np.ndarray:
    from scipy.spatial.transform import Rotation

    return Rotation.from_quat(np.asarray(q, dtype=float)).as_matrix()


def _quaternion(R: np.ndarray) -> np.ndarray:
    from scipy.spatial.transform import Rotation

    return Rotation.from_matrix(np.asarray(R, dtype=float)).as_quat()


def _flat(flat_output: dict) -> FlatOutput:
    """flatctl's flat outputs (shape (1,)) of RotorPy's dict (missing derivatives are zero)."""

    def vec(name):
        return np.asarray(flat_output.get(name, np.zeros(3)), dtype=float).reshape(1, 3)

    def sca(name):
        return np.array([float(flat_output.get(name, 0.0))])

    return FlatOutput(vec("x"), vec("x_dot"), vec("x_ddot"), vec("x_dddot"), vec("x_ddddot"),
                      sca("yaw"), sca("yaw_dot"), sca("yaw_ddot"))  # fmt: skip


class RotorPyController:
    """A flatctl controller behind RotorPy's controller interface (module docstring).

    Parameters
    ----------
    controller : Controller
        Any flatctl controller (its period is RotorPy's simulator step ``t_step``).
    params : QuadParams
        The controller's vehicle model (allocation: k_F, k_M, L, layout, rotor bounds).
    allocator : Allocator
        Default the paper's clamp.

    Attributes
    ----------
    history : list of dict
        Per update: time, thrust and torque commanded and allocated, rotor speeds commanded.
    """

    def __init__(self, controller: Controller, params: QuadParams, allocator: Allocator | None = None) -> None:
        if not isinstance(controller, Controller):
            raise TypeError(f"RotorPyController wraps a flatctl Controller, got {type(controller).__name__}")
        self.controller = controller
        self.params = params
        self.allocator = Clamp() if allocator is None else allocator
        self.memory = controller.initial_memory(1)
        self.history: list[dict] = []

    def reset(self) -> None:
        """Forget the controller's memory and history (a new flight)."""
        self.memory = self.controller.initial_memory(1)
        self.history = []

    def command(self, state: VehicleState, reference: FlatOutput) -> tuple[Command, np.ndarray]:
        """One flatctl step on a batched state (1 vehicle): the allocated command and rotor speeds."""
        out = Command.empty(1)
        self.memory = self.controller.step_into(state, reference, self.memory, out)
        alloc = self.allocator.allocate(out.p, out.tau, self.params)
        self.memory = self.controller.observe_actuation(self.memory, out.p, out.tau, alloc.p, alloc.tau)
        return out, alloc

    def update(self, t: float, state: dict, flat_output: dict) -> dict:
        """RotorPy's controller interface: the control dict at time ``t``."""
        R = _rotation(state["q"])
        vs = VehicleState(
            np.asarray(state["x"], dtype=float).reshape(1, 3),
            np.asarray(state["v"], dtype=float).reshape(1, 3),
            R.reshape(1, 3, 3),
            np.asarray(state["w"], dtype=float).reshape(1, 3),
        )
        out, alloc = self.command(vs, _flat(flat_output))
        s = alloc.s[0]
        self.history.append(
            {
                "t": float(t),
                "p_cmd": float(out.p[0]),
                "tau_cmd": out.tau[0].copy(),
                "p": float(alloc.p[0]),
                "tau": alloc.tau[0].copy(),
                "s": s.copy(),
                "status": int(out.status[0]),
            }  # fmt: skip
        )
        return {
            "cmd_motor_speeds": s.copy(),
            "cmd_motor_thrusts": self.params.k_F * s**2,
            "cmd_thrust": float(alloc.p[0]),
            "cmd_moment": alloc.tau[0].copy(),
            "cmd_q": np.asarray(state["q"], dtype=float).copy(),
            "cmd_w": np.zeros(3),
            "cmd_v": np.zeros(3),
            "cmd_acc": np.zeros(3),
        }


class RotorPyTrajectory(Trajectory):
    """A flatctl trajectory of a RotorPy trajectory object (its ``update(t)`` at every time asked).

    ``yaw_ddot`` and any missing derivative are zero when RotorPy's trajectory does not give them.

    Parameters
    ----------
    trajectory : object
        A RotorPy trajectory: ``update(t)`` returns a dict of flat outputs (``x`` [m],
        ``x_dot`` ... ``x_ddddot`` [m/s^k], ``yaw`` [rad], ``yaw_dot`` [rad/s], ``yaw_ddot``
        [rad/s^2]).
    duration : float
        Its duration [s], finite and > 0 (RotorPy's trajectories do not carry one).

    Raises
    ------
    TypeError
        ``trajectory`` has no ``update`` method.
    ValueError
        ``duration`` is not finite and > 0.
    """

    def __init__(self, trajectory, duration: float) -> None:
        if not callable(getattr(trajectory, "update", None)):
            raise TypeError("RotorPyTrajectory needs a RotorPy trajectory (an object with update(t))")
        if not (math.isfinite(duration) and duration > 0):
            raise ValueError(f"duration must be finite and > 0 s, got {duration!r}")
        self.trajectory = trajectory
        self.duration = float(duration)

    def flat_output(self, t) -> FlatOutput:
        ts = np.atleast_1d(np.asarray(t, dtype=float))
        outs = [_flat(self.trajectory.update(float(x))) for x in ts]
        fo = FlatOutput(*(np.concatenate([getattr(o, f) for o in outs]) for f in (
            "r", "r_dot", "r_ddot", "r_dddot", "r_ddddot", "psi", "psi_dot", "psi_ddot")))  # fmt: skip
        return fo if np.ndim(t) else fo[0]


class FlatctlTrajectory:
    """A RotorPy trajectory (``update(t) -> dict``) of a flatctl trajectory of batch shape ().

    ``update(t)`` returns RotorPy's flat-output keys ``x``, ``x_dot``, ``x_ddot``, ``x_dddot``,
    ``x_ddddot`` [m/s^k], ``yaw`` [rad], ``yaw_dot`` [rad/s], ``yaw_ddot`` [rad/s^2].

    Parameters
    ----------
    trajectory : Trajectory
        One flatctl trajectory (``batch_shape == ()``).

    Raises
    ------
    ValueError
        A batched trajectory.
    """

    def __init__(self, trajectory: Trajectory) -> None:
        if trajectory.batch_shape != ():
            raise ValueError(f"FlatctlTrajectory needs one trajectory (batch shape ()), got {trajectory.batch_shape}")
        self.trajectory = trajectory

    def update(self, t: float) -> dict:
        f = self.trajectory.flat_output(float(t))
        return {
            "x": f.r.copy(), "x_dot": f.r_dot.copy(), "x_ddot": f.r_ddot.copy(), "x_dddot": f.r_dddot.copy(),
            "x_ddddot": f.r_ddddot.copy(), "yaw": float(f.psi), "yaw_dot": float(f.psi_dot),
            "yaw_ddot": float(f.psi_ddot),
        }  # fmt: skip


@dataclass(frozen=True, eq=False)
class RotorPyFlight:
    """A flight in RotorPy's simulator at its steps (the controller's instants).

    Attributes
    ----------
    t : ndarray (K+1,) [s]
    r, r_T : ndarray (K+1, 3) [m]
        Position and reference position (world frame).
    R : ndarray (K+1, 3, 3) [-]
        Attitude, body to world.
    omega : ndarray (K+1, 3) [rad/s]
        Body rates.
    rotor_speeds : ndarray (K+1, 4) [rad/s]
        RotorPy's rotor state.
    delta : float
        max |r - r_T| over the instants up to the break [m].
    broke_at : float
        First instant with |r - r_T| above ``max_error`` or k_B . k < 0 [s] (nan: none).
    """

    t: np.ndarray
    r: np.ndarray
    r_T: np.ndarray
    R: np.ndarray
    omega: np.ndarray
    rotor_speeds: np.ndarray
    delta: float
    broke_at: float


def fly_rotorpy(
    controller: Controller,
    trajectory: Trajectory,
    params: QuadParams,
    effects: Effects,
    duration: float | None = None,
    integrator_kwargs: dict | None = None,
    allocator: Allocator | None = None,
    max_error: float = 2.0,
) -> RotorPyFlight:
    """Fly ``controller`` on ``trajectory`` in RotorPy's ``simulate`` with the vehicle ``params`` and ``effects``.

    The simulator step is the controller's period (the command held over it, as in flatctl); the
    vehicle starts where flatctl's simulator starts it (the state that realizes the reference at
    t = 0) with its rotors at the first command.  No wind profile, and the controller reads the
    true state (RotorPy's mocap and IMU run but are not used).  ``integrator_kwargs`` go to
    ``solve_ivp`` (RotorPy's default: RK45, rtol 1e-3, atol 1e-6).

    Parameters
    ----------
    controller : Controller
        Any flatctl controller; its ``dt`` [s] is the simulator step.
    trajectory : Trajectory
        The reference, batch shape ().
    params : QuadParams
        The vehicle, for the plant and for the allocation (unidirectional rotors).
    effects : Effects
        Rotor dynamics (required, one tau_m > 0 [s]) and aerodynamics; no wind, sensing or
        model error.
    duration : float, optional
        Flight time [s] (default ``trajectory.duration``); K = round(duration / dt) steps.
    integrator_kwargs : dict, optional
        Passed to ``solve_ivp``.
    allocator : Allocator, optional
        Default the paper's :class:`~flatctl.vehicle.rotors.Clamp`.
    max_error : float, optional
        Tracking error |r - r_T| beyond which the flight counts as broken [m] (default 2).

    Returns
    -------
    RotorPyFlight
        The flight at the K + 1 control instants (fewer if RotorPy stopped early), its largest
        error up to the break [m] and the break time [s] (nan if none).

    Raises
    ------
    ValueError
        Wind, sensing or model error on, or ``effects`` / ``params`` that RotorPy cannot
        simulate (:func:`quad_params`).
    ImportError
        RotorPy is not installed.
    """
    from ..simulation.simulator import initial_state_on
    from ..vehicle.params import stack_params

    sim = rotorpy_module("rotorpy.simulate")
    world_mod = rotorpy_module("rotorpy.world")
    winds = rotorpy_module("rotorpy.wind.default_winds")
    imu_mod = rotorpy_module("rotorpy.sensors.imu")
    mocap_mod = rotorpy_module("rotorpy.sensors.external_mocap")
    est_mod = rotorpy_module("rotorpy.estimators.nullestimator")
    if effects.wind_on or effects.sensing_on or effects.model_error_on:
        raise ValueError("fly_rotorpy flies rotor dynamics and aerodynamics only (no wind, sensing or model error)")
    dt = controller.dt
    T = trajectory.duration if duration is None else float(duration)
    ref0 = trajectory.flat_output(np.array([0.0]))
    s0 = initial_state_on(ref0, stack_params(params, 1))
    adapter = RotorPyController(controller, params, allocator)
    _, alloc0 = adapter.command(s0, ref0)  # the rotors start at the first command (as flatctl's)
    adapter.reset()
    x0 = {
        "x": s0.r[0].copy(),
        "v": s0.r_dot[0].copy(),
        "q": _quaternion(s0.R[0]),
        "w": s0.omega[0].copy(),
        "wind": np.zeros(3),
        "rotor_speeds": alloc0.s[0].copy(),
    }
    vehicle = multirotor(params, effects, x0, integrator_kwargs)
    K = int(round(T / dt))
    extent = 50.0 + float(np.max(np.abs(trajectory.flat_output(np.linspace(0.0, T, 101)).r)))
    world = world_mod.World.empty((-extent, extent, -extent, extent, -extent, extent))
    rate = 1.0 / dt
    mocap = mocap_mod.MotionCapture(sampling_rate=rate, mocap_params={
        "pos_noise_density": np.zeros(3), "vel_noise_density": np.zeros(3), "att_noise_density": np.zeros(3),
        "rate_noise_density": np.zeros(3), "vel_artifact_max": 0.0, "vel_artifact_prob": 0.0,
        "rate_artifact_max": 0.0, "rate_artifact_prob": 0.0}, with_artifacts=False)  # fmt: skip
    out = sim.simulate(
        world,
        x0,
        vehicle,
        adapter,
        FlatctlTrajectory(trajectory),
        winds.NoWind(),
        imu_mod.Imu(sampling_rate=rate),
        mocap,
        est_mod.NullEstimator(),
        (K + 0.5) * dt,
        dt,
        0.0,
        use_mocap=False,
        terminate=False,
    )
    t, state, flat = out[0], out[1], out[3]
    n = min(K + 1, t.shape[0])
    r = state["x"][:n]
    r_T = flat["x"][:n]
    R = np.array([_rotation(q) for q in state["q"][:n]])
    err = np.linalg.norm(r - r_T, axis=1)
    bad = np.flatnonzero((err > max_error) | (R[:, 2, 2] < 0) | ~np.isfinite(err))
    end = n if bad.size == 0 else int(bad[0]) + 1
    return RotorPyFlight(
        t[:n], r, r_T, R, state["w"][:n], state["rotor_speeds"][:n], float(np.max(err[:end])),
        float(t[bad[0]]) if bad.size else math.nan,
    )  # fmt: skip
