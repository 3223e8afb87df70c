"""MuJoCo plant: the quadcopter of Table I as a free body in an engine flatctl did not write.

The paper validated its controllers in Gazebo; flatctl's own plant (:class:`~flatctl.simulation.plant.RK4Plant`)
is written here, so its results need an independent check.  :class:`MuJoCoPlant` advances the same
state array through MuJoCo (the ``mujoco`` package, optional extra ``flatctl[mujoco]``):

* the vehicle is one body on a free joint, with the mass ``m`` and the diagonal inertia ``J`` of
  :class:`~flatctl.vehicle.params.QuadParams` at its origin (``<inertial>``; geoms carry no mass),
  gravity ``-g k``, contacts disabled, no damping, no air (density and viscosity 0);
* four ``<motor>`` actuators with *site* transmission act at the rotor sites of the vehicle's layout
  (:attr:`~flatctl.vehicle.params.QuadParams.layout`): on the paper's "+" layout of eq. (rotors)
  rotor 1 at ``+L i_B``, 2 at ``-L j_B``, 3 at ``-L i_B``, 4 at ``+L j_B``; on the "x" layout rotor i at
  ``L (+-1, +-1, 0)/sqrt(2)`` (:func:`flatctl.vehicle.aero.rotor_positions`).  The control of
  rotor i is its signed squared speed ``u_i = s_i |s_i|`` and its gear ``(0, 0, k_F, 0, 0, sigma_i k_M)``
  in the site frame: thrust ``k_F u_i`` along ``k_B`` applied *at the site* (MuJoCo forms the roll and
  pitch torques from the geometry, an independent check of flatctl's mixer) and drag torque
  ``sigma_i k_M u_i`` about ``k_B`` (sigma = -, +, -, + on "+", +, -, +, - on "x");
* the integrator is MuJoCo's RK4 at ``dt`` = 1 ms by default (``<option integrator="RK4"
  timestep="0.001"/>``); see :class:`MuJoCoIntegrator` for the others and their orders.

Per control period the simulator hands the plant the realized wrench (thrust ``p``, body torque
``tau``, after the allocator).  The plant recovers the rotor controls with the inverse of eq. (rotors)
(exact: the mixer of either layout is invertible, so ``u`` are the allocator's rotor values to
rounding), writes the state into ``qpos``/``qvel``, holds ``ctrl`` for ``duration / dt`` MuJoCo steps
(zero-order hold) and reads the state back:

* ``qpos[0:3]`` = r, ``qvel[0:3]`` = r_dot: world frame (free-joint position and linear velocity of the
  body origin, here the centre of mass);
* ``qpos[3:7]`` = unit quaternion (w, x, y, z) of ``R`` (body -> world), converted with MuJoCo's own
  ``mju_mat2Quat`` / ``mju_quat2Mat``;
* ``qvel[3:6]`` = omega_B: MuJoCo's free-joint angular velocity is expressed in the *body* (local)
  frame (MuJoCo documentation, "Floating objects"; maintainer's statement in google-deepmind/mujoco
  issue #691), the paper's body rates.  ``tests/test_mujoco_plant.py`` checks this convention.

The plant is *stateless* between control periods: MuJoCo's data is rewritten from ``x`` every period, so
a result depends only on the simulator's state array (no history, reruns are bit identical) and one
``MjModel``/``MjData`` pair per distinct parameter set serves every vehicle that has it.

Frozen and non-finite vehicles (so that the simulator's divergence logic works unchanged):

* inactive rows (``active[n]`` False) are left untouched, as by the built-in plant;
* a row whose state or rotor controls are non-finite or exceed MuJoCo's ``mjMAXVAL`` (1e10; beyond it
  MuJoCo would zero all controls, or reset the state) becomes NaN without being stepped;
* MuJoCo's automatic reset (``mjDSBL_AUTORESET``) is disabled, and a period in which MuJoCo flags a
  bad ``qpos``, ``qvel``, ``qacc`` or ``ctrl`` (its warning counters, primed so that MuJoCo neither
  prints nor writes ``MUJOCO_LOG.TXT``) yields a NaN row.  Without this, MuJoCo would reset a diverging
  vehicle to the origin and the simulator would see a finite state.

The simulator then records ``NON_FINITE`` for a NaN row and keeps the last finite state, exactly as for
the built-in plant.  The ``Plant`` interface is unchanged.

Plant effects (:mod:`flatctl.vehicle.effects`).  Carried: sensing (noise, delay) and model error - they
act in the simulator, before the plant, so the MuJoCo plant flies them as the built-in one does.  Not
carried, and refused with a ValueError before the run (never ignored):

* rotor dynamics - MuJoCo's actuator dynamics (``dyntype="filterexact"``) filter the actuator's
  *control* exactly, but its force is linear in the activation; the rotor speed lag of
  :mod:`flatctl.vehicle.motors` has thrust ``k_F s^2`` of a lagged ``s``, which no built-in gain
  expresses.  Emulating it by rewriting ``ctrl`` every MuJoCo step would hold the thrust constant over
  each step and cost the integrator its order;
* aerodynamics and wind - MuJoCo's fluid models (inertia box, ellipsoid) give component-wise
  quadratic drag on shapes derived from the body, not RotorPy's ``-|v| C_D v`` frame drag, and have no
  rotor drag, induced inflow, translational lift or flapping (they need the rotor speeds).  Carrying
  them exactly would take a Python callback at every RK4 stage (``mjcb_passive``).

References
----------
.. [1] A. El Asslouj and H. Rastgoftar, "Quadcopter Tracking Using Euler-Angle-Free Flatness-Based
   Control", eqs. (rotors), (translation), (rotational); Table I.
.. [2] E. Todorov, T. Erez, Y. Tassa, "MuJoCo: A physics engine for model-based control", IROS 2012;
   documentation https://mujoco.readthedocs.io (MJCF reference: option, freejoint, motor, site).
"""

from __future__ import annotations

import importlib
import math
from dataclasses import dataclass, field
from enum import Enum
from types import ModuleType

import numpy as np

from .. import kernels
from ..extras import install_hint
from ..simulation.plant import Plant
from ..vehicle.params import LAYOUTS, ParamArrays, QuadParams

__all__ = ["MuJoCoIntegrator", "MuJoCoPlant", "mujoco_available", "quad_mjcf", "MJ_MAXVAL"]

#: MuJoCo's bound on qpos, qvel, qacc and ctrl (``mjMAXVAL``); beyond it MuJoCo declares instability.
MJ_MAXVAL = 1e10

_HINT = f"the MuJoCo plant needs the mujoco extra; install it {install_hint('mujoco')}"


def _mujoco() -> ModuleType:
    """The ``mujoco`` module, imported on first use, or an ImportError that says how to install it."""
    try:
        return importlib.import_module("mujoco")
    except ImportError as exc:  # pragma: no cover - exercised by a test with the module hidden
        raise ImportError(_HINT) from exc


def mujoco_available() -> bool:
    """True if the ``mujoco`` package can be imported.

    Returns
    -------
    bool
    """
    try:
        _mujoco()
    except ImportError:
        return False
    return True


class MuJoCoIntegrator(Enum):
    """MuJoCo's integrators (``<option integrator=...>``) and their orders of accuracy.

    ``RK4`` (flatctl's default) is MuJoCo's classical Runge-Kutta tableau on (qpos, qvel), with the
    quaternion stages formed by MuJoCo's ``mj_integratePos``.  Its order is measured, not assumed:
    ``flatctl validate`` integrates a tumbling, torqued, thrusting body against a DOP853 reference and
    reports the observed order in r, R and omega (4 with MuJoCo 4.0.1; see
    ``reports/validation/README.md``).  ``EULER`` (MuJoCo's default, semi-implicit) and
    ``IMPLICITFAST`` are first order.
    """

    RK4 = "RK4"
    EULER = "Euler"
    IMPLICITFAST = "implicitfast"

    @property
    def description(self) -> str:
        return {
            "RK4": "RK4 (classical 4th-order tableau; quaternion stages by mj_integratePos)",
            "Euler": "semi-implicit Euler (1st order)",
            "implicitfast": "implicit-fast Euler (1st order)",
        }[self.value]


def _num(v: float) -> str:
    """A float written so that MuJoCo's parser reads back the same double."""
    return repr(float(v))


def quad_mjcf(
    params: QuadParams = QuadParams(),
    dt: float = 0.001,
    integrator: MuJoCoIntegrator = MuJoCoIntegrator.RK4,
    rotor_limits: bool = False,
) -> str:
    """MJCF text of the quadcopter of ``params`` (see the module docstring for the model).

    Parameters
    ----------
    params : QuadParams
        m [kg], g [m/s^2], L [m], J_x, J_y, J_z [kg m^2], k_F [N s^2/rad^2], k_M [N m s^2/rad^2].
    dt : float
        MuJoCo time step [s], > 0.
    integrator : MuJoCoIntegrator
    rotor_limits : bool
        Write ``ctrlrange`` = [u_min, u_max] from s_max and the rotor direction (for a standalone model).
        The plant leaves it off: the rotor limits are the allocator's, upstream and identical for
        every plant, and the plant applies whatever wrench it is handed (as the built-in plant does).

    Returns
    -------
    str
        A complete ``<mujoco>`` document; rotor i is actuator ``rotor{i}`` at site ``rotor{i}``.
    """
    if not isinstance(params, QuadParams):
        raise TypeError(f"quad_mjcf: params must be a QuadParams, got {type(params).__name__}")
    if not (math.isfinite(dt) and dt > 0):
        raise ValueError(f"quad_mjcf: dt must be finite and > 0 s, got {dt!r}")
    if not isinstance(integrator, MuJoCoIntegrator):
        raise TypeError(f"quad_mjcf: integrator must be a MuJoCoIntegrator, got {integrator!r}")
    p = params
    L = p.L
    arm = 0.01 * L / 0.25
    if p.layout == "+":
        # eq. (rotors): rotor i at its arm end, drag torque sign -, +, -, + about k_B
        rotors = ((L, 0.0), (0.0, -L), (-L, 0.0), (0.0, L))
        drag = (-1.0, 1.0, -1.0, 1.0)
        frame = (
            f'      <geom name="arm_x" type="box" size="{_num(L)} {_num(arm)} {_num(arm)}" contype="0" conaffinity="0" rgba="0.2 0.2 0.8 1"/>\n'
            f'      <geom name="arm_y" type="box" size="{_num(arm)} {_num(L)} {_num(arm)}" contype="0" conaffinity="0" rgba="0.2 0.2 0.8 1"/>'
        )
    else:
        from ..vehicle.aero import rotor_drag_signs, rotor_positions

        rotors = tuple((float(x), float(y)) for x, y, _ in rotor_positions(L, p.layout))
        drag = tuple(float(v) for v in rotor_drag_signs(p.layout))
        frame = "\n".join(
            f'      <geom name="arm_{k}" type="box" size="{_num(L)} {_num(arm)} {_num(arm)}" '
            f'euler="0 0 {_num(angle)}" contype="0" conaffinity="0" rgba="0.2 0.2 0.8 1"/>'
            for k, angle in ((1, math.pi / 4), (2, -math.pi / 4))
        )
    colors = ("0.85 0.2 0.2 1", "0.3 0.3 0.3 1", "0.3 0.3 0.3 1", "0.3 0.3 0.3 1")  # rotor 1 (front) red
    u_max = p.s_max**2
    u_min = -u_max if p.bidirectional else 0.0
    limit = (
        f' ctrllimited="true" ctrlrange="{_num(u_min)} {_num(u_max)}"'
        if rotor_limits and math.isfinite(u_max)
        else ' ctrllimited="false"'
    )
    sites = "\n".join(
        f'      <site name="rotor{i + 1}" pos="{_num(x)} {_num(y)} 0" size="{_num(0.2 * L)} 0.005" '
        f'type="cylinder" rgba="{colors[i]}"/>'
        for i, (x, y) in enumerate(rotors)
    )
    motors = "\n".join(
        f'    <motor name="rotor{i + 1}" site="rotor{i + 1}" '
        f'gear="0 0 {_num(p.k_F)} 0 0 {_num(drag[i] * p.k_M)}"{limit}/>'
        for i in range(4)
    )
    what = (
        'The "+" quadcopter of El Asslouj and Rastgoftar, Table I and eq. (rotors).'
        if p.layout == "+"
        else 'An "x" quadcopter (rotor arms at 45 degrees, RotorPy\'s geometry), mixer of derivations/model.py.'
    )
    return f"""<mujoco model="flatctl-quadcopter">
  <!-- Generated by flatctl.plants.mujoco.quad_mjcf from QuadParams; do not edit.
       {what}
       ctrl of actuator rotor i: signed squared rotor speed u_i = s_i |s_i| [rad^2/s^2]. -->
  <compiler angle="radian" inertiafromgeom="false" autolimits="false"/>
  <option timestep="{_num(dt)}" integrator="{integrator.value}" gravity="0 0 {_num(-p.g)}" density="0" viscosity="0">
    <flag contact="disable" autoreset="disable"/>
  </option>
  <worldbody>
    <body name="quadcopter" pos="0 0 0">
      <freejoint name="root"/>
      <inertial pos="0 0 0" mass="{_num(p.m)}" diaginertia="{_num(p.J_x)} {_num(p.J_y)} {_num(p.J_z)}"/>
{frame}
{sites}
    </body>
  </worldbody>
  <actuator>
{motors}
  </actuator>
</mujoco>
"""


def _row_params(params: ParamArrays, n: int) -> QuadParams:
    """Vehicle n of a ParamArrays batch as QuadParams (for the MJCF)."""
    return QuadParams(
        m=float(params.m[n]),
        g=float(params.g[n]),
        L=float(params.L[n]),
        J_x=float(params.J_x[n]),
        J_y=float(params.J_y[n]),
        J_z=float(params.J_z[n]),
        k_F=float(params.k_F[n]),
        k_M=float(params.k_M[n]),
        s_max=float(params.s_max[n]),
        bidirectional=bool(params.u_min[n] < 0),
        layout=LAYOUTS[int(params.layout[n])],
    )


_KEY_FIELDS = ("m", "g", "L", "J_x", "J_y", "J_z", "k_F", "k_M")


def _row_key(params: ParamArrays, n: int) -> tuple:
    return (*(float(getattr(params, f)[n]) for f in _KEY_FIELDS), LAYOUTS[int(params.layout[n])])


class _Engine:
    """One compiled model and its data, with the scratch buffers of a vehicle's step."""

    def __init__(self, mj: ModuleType, xml: str) -> None:
        self.mj = mj
        self.model = mj.MjModel.from_xml_string(xml)
        self.data = mj.MjData(self.model)
        self.quat = np.empty(4)
        self.mat = np.empty(9)
        W = mj.mjtWarning
        self.bad = [int(w) for w in (W.mjWARN_BADQPOS, W.mjWARN_BADQVEL, W.mjWARN_BADQACC, W.mjWARN_BADCTRL)]
        # MuJoCo prints a warning (and appends it to MUJOCO_LOG.TXT in the working directory) only when its
        # counter is zero; primed at 1, the counters still count but MuJoCo stays silent, and the plant
        # reads them instead.
        for w in self.bad:
            self.data.warning[w].number = 1

    def step(self, row: np.ndarray, u: np.ndarray, n_steps: int) -> bool:
        """Advance one vehicle's state row (18,) in place under rotor controls u (4,); False if unstable."""
        mj, d = self.mj, self.data
        before = [d.warning[w].number for w in self.bad]
        d.time = 0.0
        d.qpos[0:3] = row[0:3]
        np.copyto(self.mat, row[6:15])
        mj.mju_mat2Quat(self.quat, self.mat)
        mj.mju_normalize4(self.quat)
        d.qpos[3:7] = self.quat
        d.qvel[0:3] = row[3:6]
        d.qvel[3:6] = row[15:18]  # free-joint angular velocity: body frame
        d.ctrl[:] = u
        mj.mj_step(self.model, d, n_steps)
        if any(d.warning[w].number != n for w, n in zip(self.bad, before, strict=True)):
            return False
        row[0:3] = d.qpos[0:3]
        row[3:6] = d.qvel[0:3]
        mj.mju_quat2Mat(self.mat, d.qpos[3:7])
        row[6:15] = self.mat
        row[15:18] = d.qvel[3:6]
        return True


@dataclass(frozen=True, eq=False)
class MuJoCoPlant(Plant):
    """The quadcopter in MuJoCo (see the module docstring): an independent check of :class:`RK4Plant`.

    Attributes
    ----------
    dt : float
        MuJoCo time step [s] (default 1 ms); must divide the control period.
    integrator : MuJoCoIntegrator
        Default RK4 (see :class:`MuJoCoIntegrator` for its order).
    name : str
        The plant's name in results and reports (``"mujoco"``).
    """

    dt: float = 0.001
    integrator: MuJoCoIntegrator = MuJoCoIntegrator.RK4
    name: str = "mujoco"
    _engines: dict = field(default_factory=dict, init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        if not (isinstance(self.dt, (int, float)) and math.isfinite(self.dt) and self.dt > 0):
            raise ValueError(f"MuJoCoPlant.dt must be finite and > 0 s, got {self.dt!r}")
        if not isinstance(self.integrator, MuJoCoIntegrator):
            raise TypeError(f"MuJoCoPlant.integrator must be a MuJoCoIntegrator, got {self.integrator!r}")
        _mujoco()  # fail here, with the install hint, rather than inside a simulation

    def __getstate__(self) -> dict:  # compiled models are rebuilt on demand, not pickled
        return {"dt": self.dt, "integrator": self.integrator, "name": self.name}

    def __setstate__(self, state: dict) -> None:
        for k, v in state.items():
            object.__setattr__(self, k, v)
        object.__setattr__(self, "_engines", {})

    @property
    def version(self) -> str:
        """The MuJoCo version in use."""
        return str(_mujoco().__version__)

    def substeps(self, duration: float) -> int:
        n = duration / self.dt
        if abs(n - round(n)) > 1e-9 * max(1.0, n) or round(n) < 1:
            raise ValueError(f"MuJoCoPlant.dt ({self.dt} s) must divide the control period ({duration} s)")
        return int(round(n))

    def mjcf(self, params: QuadParams = QuadParams()) -> str:
        """The MJCF this plant compiles for ``params``."""
        return quad_mjcf(params, self.dt, self.integrator)

    def engine(self, params: QuadParams) -> tuple[object, object]:
        """The (MjModel, MjData) pair this plant uses for ``params`` (compiled once, cached)."""
        e = self._engine(params)
        return e.model, e.data

    def _engine(self, params: QuadParams) -> _Engine:
        key = (*(float(getattr(params, f)) for f in _KEY_FIELDS), params.layout)
        e = self._engines.get(key)
        if e is None:
            e = self._engines[key] = _Engine(_mujoco(), self.mjcf(params))
        return e

    def advance(self, x, p, tau, params, duration, active) -> None:
        n_steps = self.substeps(duration)
        idx = np.flatnonzero(active)
        if idx.size == 0:
            return
        # inverse of eq. (rotors) of each vehicle's layout: the rotor controls that deliver the held wrench
        args = (p[idx], tau[idx, 0], tau[idx, 1], tau[idx, 2], params.k_F[idx], params.k_M[idx], params.L[idx])
        u = np.stack(np.broadcast_arrays(*kernels.get("mixer_inverse")(*args)), -1)
        x_rows = params.layout[idx] == LAYOUTS.index("x")
        if x_rows.any():
            ux = np.stack(np.broadcast_arrays(*kernels.get("mixer_inverse_x")(*args)), -1)
            u = np.where(x_rows[:, None], ux, u)
        with np.errstate(invalid="ignore"):  # NaN compares False: non-finite rows are not fine
            fine = (np.abs(x[idx]) < MJ_MAXVAL).all(axis=1) & (np.abs(u) < MJ_MAXVAL).all(axis=1)
        engines: dict[tuple[float, ...], _Engine] = {}
        for j, n in enumerate(idx):
            if not fine[j]:
                x[n] = np.nan
                continue
            key = _row_key(params, n)
            e = engines.get(key)
            if e is None:
                e = engines[key] = self._engine(_row_params(params, n))
            if not e.step(x[n], u[j], n_steps):
                x[n] = np.nan

    def why_not(self, kind: type) -> str:
        reasons = {
            "RotorDynamics": "MuJoCo's actuator dynamics filter the control linearly; a lag of the rotor speed "
            "with thrust k_F s^2 is not expressible (use --plant builtin)",
            "Aerodynamics": "MuJoCo's fluid models are not RotorPy's frame drag and have no rotor aerodynamics "
            "(use --plant builtin)",
            "Wind": "the wind acts through the aerodynamics, which MuJoCo does not carry (use --plant builtin)",
        }
        return reasons.get(kind.__name__, "not implemented by the MuJoCo plant")

    def describe(self) -> str:
        return (
            f"MuJoCo {self.version} {self.integrator.description}, {self.dt * 1e3:g} ms step; free body, "
            "quaternion attitude, rotor forces at the four rotor sites"
        )
