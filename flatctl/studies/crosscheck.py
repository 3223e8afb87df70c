"""Cross-check against RotorPy: the same controllers on the same trajectories in RotorPy's Multirotor.

flatctl's rotor-level plant (:mod:`flatctl.vehicle.dynamics`, rotor lag integrated exactly, RK4 at
1 ms) and RotorPy's ``Multirotor`` (the rotor lag and the rigid body in one ODE, ``solve_ivp``
RK45 with rtol 1e-3, atol 1e-6 over each 10 ms step by default) model the same vehicle term by term
(:mod:`flatctl.vehicle.aero`).  Flown by the same flatctl controller (through
:class:`~flatctl.plants.rotorpy.RotorPyController`) from the same initial state, their flights can
differ only by the two integrators' errors (and rounding), so:

**Tolerance.**  With x the flown quantity (position at every control instant, rotor speeds at
every control instant, delta), each simulator's own integration error is estimated by
self-convergence: ``e_flatctl = |x(flatctl, 1 ms) - x(flatctl, 0.25 ms)|`` (RK4 of order 4: the
0.25 ms run's error is 256 times smaller, so this is e(1 ms) to 0.4 %) and ``e_RotorPy =
|x(RotorPy, default) - x(RotorPy, rtol 1e-10, atol 1e-12)|``.  By the triangle inequality
``|x(flatctl) - x(RotorPy)| <= e_flatctl + e_RotorPy`` (each taken at the true solution); the check
allows twice that (the estimates' own error and the growth of the closed loop's sensitivity), plus
a rounding floor: ``tol = 2 (e_flatctl + e_RotorPy) + 1e-12 max|x|``.  The two fine runs are also
compared with each other (the models agree to far below either default run's error).

A run that breaks (|r - r_T| > 2 m or upside down) is compared by its time of breaking instead:
after the loss of stability the two flights diverge from each other exponentially.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..controllers.motor import MotorAwareSpec
from ..controllers.specs import ControllerSpec
from ..simulation.simulator import SimConfig, simulate
from ..trajectories.flat_output import Trajectory
from ..trajectories.helix import Helix
from ..vehicle.effects import Effects
from ..vehicle.params import QuadParams
from ..vehicle.presets import CRAZYFLIE_2X

__all__ = ["ROTORPY_TIGHT", "CrossCheck", "CrossCheckRow", "cross_check", "default_cases"]

#: solve_ivp settings of RotorPy's reference run.
ROTORPY_TIGHT = {"method": "RK45", "rtol": 1e-10, "atol": 1e-12}
#: flatctl's reference physics step [s] (a quarter of the default 1 ms).
FLATCTL_FINE = 0.00025


@dataclass(frozen=True, eq=False)
class CrossCheckRow:
    """One controller on one trajectory in both simulators (module docstring).

    Attributes
    ----------
    trajectory, controller : str
    label : str
        The controller configuration.
    delta : dict of str -> float
        delta [m] of the runs ``flatctl``, ``flatctl-fine``, ``rotorpy``, ``rotorpy-tight``.
    broke_at : dict of str -> float
        Time of breaking of each run [s] (nan: did not break).
    position, rotor_speeds, delta_diff : dict of str -> float
        ``default`` (flatctl vs RotorPy at their defaults), ``fine`` (the two references), ``e_flatctl``,
        ``e_rotorpy`` (the self-convergence estimates) and ``tolerance``: max over the control
        instants of |difference| of the position [m], of the rotor speeds [rad/s], and of delta [m].
    """

    trajectory: str
    controller: str
    label: str
    delta: dict
    broke_at: dict
    position: dict
    rotor_speeds: dict
    delta_diff: dict

    @property
    def broke(self) -> bool:
        return any(math.isfinite(v) for v in self.broke_at.values())

    @property
    def agree(self) -> bool:
        """Every default-run difference within its tolerance (flights that did not break)."""
        if self.broke:
            return False
        return all(d["default"] <= d["tolerance"] for d in (self.position, self.rotor_speeds, self.delta_diff))


@dataclass(frozen=True, eq=False)
class CrossCheck:
    """The cross-check's rows and set-up.

    Attributes
    ----------
    params : QuadParams
        The vehicle flown in both simulators.
    effects : Effects
        Its plant effects (rotor dynamics and aerodynamics).
    rows : tuple of CrossCheckRow
        One per (trajectory, controller), trajectories outermost.
    rotorpy_version : str
        The installed RotorPy's version.
    """

    params: QuadParams
    effects: Effects
    rows: tuple[CrossCheckRow, ...]
    rotorpy_version: str


def default_cases(params: QuadParams = CRAZYFLIE_2X.params) -> tuple[tuple[str, ControllerSpec], ...]:
    """Lee and Snap at matched bandwidth (the robustness study's designs), Snap motor-aware.

    Parameters
    ----------
    params : QuadParams, optional
        The vehicle the designs are matched on (default the Crazyflie 2.x).

    Returns
    -------
    tuple of (str, ControllerSpec)
        ``("lee", ...)``, ``("snap-ma", ...)`` (Snap wrapped by
        :class:`~flatctl.controllers.motor.MotorAwareSpec` with the Crazyflie's tau_m [s]) and
        ``("snap", ...)``, from :func:`~flatctl.studies.robustness.matched_designs`.
    """
    from .robustness import matched_designs

    d = {x.key: x.spec for x in matched_designs(params)}
    tau = CRAZYFLIE_2X.tau_m
    return (("lee", d["lee"]), ("snap-ma", MotorAwareSpec(d["snap"], tau)), ("snap", d["snap"]))


def default_trajectories(duration: float = 10.0) -> tuple[tuple[str, Trajectory], ...]:
    """flatctl's helix at w = 0.5 rad/s and RotorPy's ThreeDCircularTraj (1 m, 0.1 Hz, level), both T."""
    from ..plants.rotorpy import RotorPyTrajectory, rotorpy_module

    circ = rotorpy_module("rotorpy.trajectories.circular_traj").ThreeDCircularTraj(
        center=np.zeros(3), radius=np.array([1.0, 1.0, 0.0]), freq=np.array([0.1, 0.1, 0.0])
    )
    return (
        ("helix w = 0.5 (flatctl)", Helix(0.5, duration=duration)),
        ("circle 1 m, 0.1 Hz (RotorPy ThreeDCircularTraj)", RotorPyTrajectory(circ, duration)),
    )


def _max_diff(a: np.ndarray, b: np.ndarray) -> float:
    n = min(a.shape[0], b.shape[0])
    return float(np.max(np.linalg.norm(np.asarray(a[:n]) - np.asarray(b[:n]), axis=-1)))


def cross_check(
    params: QuadParams = CRAZYFLIE_2X.params,
    effects: Effects | None = None,
    cases: tuple[tuple[str, ControllerSpec], ...] | None = None,
    trajectories: tuple[tuple[str, Trajectory], ...] | None = None,
    progress=None,
) -> CrossCheck:
    """Fly every case on every trajectory in flatctl (1 ms, 0.25 ms) and RotorPy (default, tight).

    Default: the Crazyflie with RotorPy's motor dynamics (tau_m = 72 ms) and aerodynamics.

    Parameters
    ----------
    params : QuadParams, optional
        The vehicle (default the Crazyflie 2.x).
    effects : Effects, optional
        Plant effects RotorPy can model (:func:`~flatctl.plants.rotorpy.fly_rotorpy`); default
        the Crazyflie's rotor dynamics and aerodynamics.
    cases : tuple of (str, ControllerSpec), optional
        Key and controller of each case (default :func:`default_cases` of ``params``).
    trajectories : tuple of (str, Trajectory), optional
        Name and reference of each trajectory (default flatctl's helix at 0.5 rad/s and
        RotorPy's 1 m, 0.1 Hz circle, 10 s each).
    progress : callable, optional
        Called with ``"<trajectory>, <case>"`` after each pair's four flights.

    Returns
    -------
    CrossCheck
        One :class:`CrossCheckRow` per pair: delta [m] and break time [s] of the four runs, and
        the position [m], rotor speed [rad/s] and delta [m] differences with their tolerances
        (module docstring).

    Raises
    ------
    ImportError
        RotorPy is not installed.
    """
    import importlib.metadata

    from ..plants.rotorpy import fly_rotorpy

    effects = Effects(rotor=CRAZYFLIE_2X.rotor, aero=CRAZYFLIE_2X.aero) if effects is None else effects
    cases = default_cases(params) if cases is None else cases
    trajectories = default_trajectories() if trajectories is None else trajectories
    rows = []
    for tname, traj in trajectories:
        for key, spec in cases:
            runs = {}
            for name, h in (("flatctl", 0.001), ("flatctl-fine", FLATCTL_FINE)):
                res = simulate(spec.build(params), traj, params, config=SimConfig(dt_physics=h), effects=effects)
                rec = res.recording
                runs[name] = (float(res.delta[0]), float(res.t_break[0]), rec.r[:, 0], rec.s_rotor[:, 0])
            for name, kw in (("rotorpy", None), ("rotorpy-tight", ROTORPY_TIGHT)):
                f = fly_rotorpy(spec.build(params), traj, params, effects, integrator_kwargs=kw)
                runs[name] = (f.delta, f.broke_at, f.r, f.rotor_speeds)
            if progress:
                progress(f"{tname}, {key}")

            def compare(index: int, runs=runs) -> dict:
                if index == 0:
                    diff = lambda a, b: abs(runs[a][0] - runs[b][0])  # noqa: E731
                    scale = max(abs(runs["flatctl"][0]), 1.0)
                else:
                    diff = lambda a, b: _max_diff(runs[a][index], runs[b][index])  # noqa: E731
                    scale = float(np.max(np.abs(runs["flatctl"][index])))
                out = {
                    "default": diff("flatctl", "rotorpy"),
                    "fine": diff("flatctl-fine", "rotorpy-tight"),
                    "e_flatctl": diff("flatctl", "flatctl-fine"),
                    "e_rotorpy": diff("rotorpy", "rotorpy-tight"),
                }
                out["tolerance"] = 2.0 * (out["e_flatctl"] + out["e_rotorpy"]) + 1e-12 * scale
                return out

            rows.append(
                CrossCheckRow(
                    tname,
                    key,
                    spec.label,
                    {k: v[0] for k, v in runs.items()},
                    {k: v[1] for k, v in runs.items()},
                    compare(2),
                    compare(3),
                    compare(0),
                )
            )
    return CrossCheck(params, effects, tuple(rows), importlib.metadata.version("rotorpy"))
