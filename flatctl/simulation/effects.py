"""The plant effects during one simulation: the simulator's side of :mod:`flatctl.vehicle.effects`.

:meth:`EffectsRun.start` returns None when every vehicle's effects are off; the simulator then
runs exactly the paper's loop (same code, same kernels, same bytes).  Otherwise, per control step:

1. :meth:`EffectsRun.sensed` - what the controllers read (noise, delay; the true state untouched);
2. ``EffectsRun.allocation_params`` - the allocator inverts eq. (rotors) with the controller's
   model (k_F, k_M of the model error) and the plant's rotor bounds;
3. :meth:`EffectsRun.advance` - vehicles with rotor dynamics, aerodynamics or wind go through the
   plant's :meth:`~flatctl.simulation.plant.Plant.advance_rotors` (rotor speeds as state, the
   wind of the period); the others through the ideal held-wrench :meth:`~flatctl.simulation.plant.Plant.advance`
   (with the wrench the true k_F, k_M make of the allocated rotor speeds when the model is wrong).
   Motor noise is added to the rotor state at the end of the period.

Each vehicle's arithmetic and random draws depend only on its own configuration and seed, so a
batch equals the separate runs bit for bit.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from .. import _jit
from ..controllers.base import Controller
from ..noise import STREAM_MOTOR, STREAM_SENSING, NoiseStream
from ..vehicle import dynamics
from ..vehicle.aero import rotor_drag_signs, rotor_positions
from ..vehicle.effects import Effects
from ..vehicle.params import ParamArrays, QuadParams, stack_params
from ..vehicle.rotors import rotor_speeds
from ..vehicle.sensing import SensorBank
from ..vehicle.state import VehicleState
from ..wind import WindField
from .plant import Plant

__all__ = ["EffectsRun", "plant_table", "stack_effects"]

_MODEL_FIELDS = ("m", "J_x", "J_y", "J_z", "k_F", "k_M")


def stack_effects(effects: Effects | Sequence[Effects], n: int) -> list[Effects]:
    """One :class:`Effects` per vehicle (broadcast one, or check a sequence of exactly N).

    Parameters
    ----------
    effects : Effects or sequence of Effects
        One for every vehicle, or one per vehicle.
    n : int
        Number of vehicles N.

    Returns
    -------
    list of Effects
        Length N.

    Raises
    ------
    ValueError
        If a sequence does not hold exactly N Effects.
    """
    if isinstance(effects, Effects):
        return [effects] * n
    elist = list(effects)
    if len(elist) != n or not all(isinstance(e, Effects) for e in elist):
        raise ValueError(
            f"effects must be one Effects or a sequence of exactly {n} Effects (one per vehicle), got {len(elist)} item(s)"
        )
    return elist


def plant_table(pa: ParamArrays, effects: Sequence[Effects]) -> np.ndarray:
    """The per-vehicle constants of :func:`flatctl.vehicle.dynamics.advance_rotors`.

    Parameters
    ----------
    pa : ParamArrays
        The plant's N vehicles.
    effects : sequence of Effects
        One per vehicle.

    Returns
    -------
    ndarray, shape (N, len(PLANT_TABLE_COLUMNS))
        Columns :data:`~flatctl.vehicle.dynamics.PLANT_TABLE_COLUMNS`: the plant's parameters
        [kg, m/s^2, kg m^2, N s^2/rad^2, N m s^2/rad^2], the rotor time constants [s] (0:
        instantaneous), the aerodynamic coefficients [their units, 0: no air] and the rotor speed
        bounds [rad/s] of each vehicle.
    """
    n = pa.n
    cols = {c: np.zeros(n) for c in dynamics.PLANT_TABLE_COLUMNS}
    for c in ("m", "g", "J_x", "J_y", "J_z", "k_F", "k_M"):
        cols[c] = np.asarray(getattr(pa, c), dtype=float)
    cols["s_hi"] = np.asarray(pa.s_max, dtype=float)
    cols["s_lo"] = np.where(pa.u_min < 0, -pa.s_max, 0.0)
    for i, e in enumerate(effects):
        if e.rotor_on:
            cols["tau_up"][i], cols["tau_down"][i] = e.rotor.up, e.rotor.down
        if e.aero_on:
            a = e.aero
            cols["c_Dx"][i], cols["c_Dy"][i], cols["c_Dz"][i] = a.c_D
            cols["k_d"][i], cols["k_z"][i], cols["k_h"][i], cols["k_flap"][i] = a.k_d, a.k_z, a.k_h, a.k_flap
    return np.ascontiguousarray(np.stack([cols[c] for c in dynamics.PLANT_TABLE_COLUMNS], axis=1))


class EffectsRun:
    """Runtime state of the effects of N vehicles (see the module docstring).

    Built by :meth:`start` (which returns None when every effect is off).

    Parameters
    ----------
    elist : list of Effects
        One per vehicle (:func:`stack_effects`).
    params : QuadParams or sequence of QuadParams
        The plant's vehicles as given to :func:`~flatctl.simulation.simulate`.
    pa : ParamArrays
        The same as arrays of N.
    plant : Plant
        The plant (checked: it must carry the plant-level effects).
    controller : Controller
        The controller (checked: with a ModelError its model must be the model error's).
    dt_control : float
        Control period [s].
    K : int
        Number of control steps.
    record : bool
        Keep the time series of the effects (sensed state, rotor speeds, wind).
    """

    @classmethod
    def start(
        cls,
        effects: Effects | Sequence[Effects] | None,
        params: QuadParams | Sequence[QuadParams],
        pa: ParamArrays,
        plant: Plant,
        controller: Controller,
        dt_control: float,
        K: int,
        record: bool,
    ) -> EffectsRun | None:
        """Validate the effects against the plant and controller; None when all are off."""
        if effects is None:
            return None
        n = pa.n
        elist = stack_effects(effects, n)
        if not any(e.active for e in elist):
            return None
        return cls(elist, params, pa, plant, controller, dt_control, K, record)

    def __init__(self, elist, params, pa, plant, controller, dt_control, K, record) -> None:
        n = pa.n
        self.n = n
        self.effects = elist
        plist = [params] * n if isinstance(params, QuadParams) else list(params)
        kinds = []
        for e in elist:
            kinds += [k for k in e.plant_level if k not in kinds]
        plant.check_effects(kinds)
        self.plant_mask = np.array([bool(e.plant_level) for e in elist])
        seeds = np.array([e.seed for e in elist], dtype=np.int64)

        # model error: the allocator's and the controller's model
        self.model_error = np.array([e.model_error_on for e in elist])
        if self.model_error.any():
            model = stack_params([e.model_params(p) for e, p in zip(elist, plist, strict=True)], n)
            cp = controller.params
            for f in _MODEL_FIELDS:
                got = np.broadcast_to(getattr(cp, f), (n,))
                want = getattr(model, f)
                bad = np.flatnonzero(~np.isclose(got, want, rtol=1e-12, atol=0.0))
                if bad.size:
                    i = int(bad[0])
                    raise ValueError(
                        f"the controller's model must be the ModelError's: vehicle {i} has controller {f} = "
                        f"{float(got[i])!r}, the model error gives {float(want[i])!r}; build the controller with "
                        "flatctl.vehicle.effects.model_params(params, effects)"
                    )
            self.allocation_params = model
        else:
            self.allocation_params = pa

        # sensing
        sensing = [e.sensing if e.sensing_on else None for e in elist]
        self.sensing_on = any(s is not None for s in sensing)
        if self.sensing_on:
            from ..vehicle.sensing import Sensing

            sl = [s if s is not None else Sensing() for s in sensing]
            noisy = np.array([s.noisy for s in sl])
            noise = NoiseStream(seeds, STREAM_SENSING, 12, noisy).next if noisy.any() else None
            self.sensors = SensorBank(sl, noise)

        # plant-level: rotor dynamics, aerodynamics, wind
        self.s = None
        if self.plant_mask.any():
            for i, e in enumerate(elist):
                if e.rotor_on and e.rotor.up != e.rotor.down and pa.u_min[i] < 0:
                    raise ValueError(
                        "RotorDynamics.tau_up != tau_down needs unidirectional rotors: spinning up or down "
                        f"is not defined across zero speed (vehicle {i} has bidirectional rotors)"
                    )
            self.table = plant_table(pa, elist)
            cols = dict(zip(dynamics.PLANT_TABLE_COLUMNS, self.table.T, strict=True))
            noise_std = np.array([e.rotor.noise_std if e.rotor_on else 0.0 for e in elist])
            self.positions = np.ascontiguousarray(rotor_positions(pa.L, pa.layout))
            self.signs = np.ascontiguousarray(rotor_drag_signs(pa.layout))
            self.s_lo, self.s_hi = cols["s_lo"].copy(), cols["s_hi"].copy()
            noisy = noise_std > 0
            self.motor_noise = (NoiseStream(seeds, STREAM_MOTOR, 4, noisy), noise_std[:, None]) if noisy.any() else None
            self.wind = WindField([e.wind if e.wind_on else None for e in elist], seeds, dt_control)
            self.s = np.zeros((n, 4))
            self._s_started = False

        self.rec = None
        if record:
            self.rec = {}
            if self.s is not None:
                self.rec["s_rotor"] = np.full((K + 1, n, 4), np.nan)
                self.rec["wind"] = np.zeros((K, n, 3))
            if self.sensing_on:
                for name, shape in (("r", (3,)), ("r_dot", (3,)), ("R", (3, 3)), ("omega", (3,))):
                    self.rec[f"{name}_sensed"] = np.zeros((K, n, *shape))
        self._k = 0

    # ------------------------------------------------------------------ per step
    def sensed(self, x: np.ndarray) -> VehicleState:
        """What the controllers read at this control instant (the true x is not changed)."""
        if not self.sensing_on:
            return dynamics.unpack(x)
        z = np.ascontiguousarray(self.sensors.sensed(x))
        if self.rec is not None:
            k, n = self._k, self.n
            self.rec["r_sensed"][k] = z[:, 0:3]
            self.rec["r_dot_sensed"][k] = z[:, 3:6]
            self.rec["R_sensed"][k] = z[:, 6:15].reshape(n, 3, 3)
            self.rec["omega_sensed"][k] = z[:, 15:18]
        return dynamics.unpack(z)

    def advance(
        self,
        plant: Plant,
        x: np.ndarray,
        u: np.ndarray,
        p_real: np.ndarray,
        tau_real: np.ndarray,
        pa: ParamArrays,
        duration: float,
        active: np.ndarray,
    ) -> None:
        """Advance every active vehicle over one control period under the allocated rotor speeds ``u``."""
        k = self._k
        ideal = active & ~self.plant_mask
        if ideal.any():
            if self.model_error.any():
                # what the plant's k_F, k_M make of the allocated speeds (eq. rotors, generated mixer)
                p_real, tau_real = p_real.copy(), tau_real.copy()
                _true_wrench(u, pa.k_F, pa.k_M, pa.L, pa.layout, self.model_error, p_real, tau_real)
            plant.advance(x, p_real, tau_real, pa, duration, ideal)
        if self.s is not None:
            s_cmd = rotor_speeds(u)
            if not self._s_started:  # the rotors start at the first command
                self.s[:] = np.clip(s_cmd, self.s_lo[:, None], self.s_hi[:, None])
                self._s_started = True
                if self.rec is not None:
                    self.rec["s_rotor"][0] = np.where(self.plant_mask[:, None], self.s, np.nan)
            wind = np.ascontiguousarray(self.wind.next())
            fx = active & self.plant_mask
            if fx.any():
                plant.advance_rotors(x, self.s, s_cmd, self.table, self.positions, self.signs, wind, duration, fx)
            if self.motor_noise is not None:
                stream, std = self.motor_noise
                e = stream.next()
                rows = stream.enabled[fx[stream.enabled]]
                self.s[rows] = np.clip(self.s[rows] + std[rows] * e[rows], self.s_lo[rows, None], self.s_hi[rows, None])
            if self.rec is not None:
                self.rec["s_rotor"][k + 1] = np.where(self.plant_mask[:, None], self.s, np.nan)
                self.rec["wind"][k] = wind
        self._k += 1

    def recording(self, K: int) -> dict[str, np.ndarray]:
        """The extra time series for :class:`~flatctl.simulation.Recording` (held after an early stop)."""
        if self.rec is None:
            return {}
        if "s_rotor" in self.rec:
            last = self._k
            self.rec["s_rotor"][last + 1 :] = self.rec["s_rotor"][last]
        return self.rec

    @property
    def rotor_state(self) -> np.ndarray | None:
        """The rotor speeds (N, 4) [rad/s] now (None without plant-level effects)."""
        return None if self.s is None else self.s.copy()

    def describe(self) -> list[dict]:
        """Per-vehicle effect configurations (plain data, for saved results)."""
        return [e.to_dict() for e in self.effects]


@_jit.njit
def _true_wrench(u, k_F, k_M, L, layout, rows, p, tau):
    """p, tau <- eq. (rotors) of the plant's k_F, k_M for the allocated u, on the vehicles in ``rows``."""
    for n in range(u.shape[0]):
        if rows[n]:
            w = _jit.mixer_of(layout[n], u[n, 0], u[n, 1], u[n, 2], u[n, 3], k_F[n], k_M[n], L[n])
            p[n] = w[0]
            tau[n, 0] = w[1]
            tau[n, 1] = w[2]
            tau[n, 2] = w[3]
