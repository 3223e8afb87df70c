"""Motor-aware controllers: invert the rotors' first-order lag on the commanded wrench.

With rotor dynamics (:class:`~flatctl.vehicle.motors.RotorDynamics`, time constant tau_m) the
thrust and torque the rotors deliver lag the commanded ones.  The Snap controller suffers in two
ways: its memory (p, p'), which it feeds back as the vehicle's thrust and thrust rate in r'' and
r''' and uses in the snap map, is the *commanded* thrust, ahead of the delivered one; and its
torque, like every controller's, reaches the body late.  :class:`MotorAwareController` wraps any
controller and makes the rotors deliver what it asks for, under the lag model

    dw/dt = (w_c - w) / tau,    w = (p, tau_x, tau_y, tau_z),

the small-signal form of the rotor lag (each rotor's u_i = s_i^2 obeys du_i/dt = 2 s_i (s_c,i -
s_i) / tau ~ (u_c,i - u_i) / tau, and the wrench is linear in u, eq. (rotors)).  Per control period:

1. the wrapped controller's step gives the wrench it wants, w_des;
2. the command is the one the lag model carries from the delivered wrench w_k to w_des by the end
   of the period (deadbeat): ``w_c = (w_des - w_k e) / (1 - e)``, ``e = exp(-Delta t / tau)``;
3. after allocation (``observe_actuation``) the lag model advances exactly with the wrench the
   rotors were actually commanded (the allocator's, which differs from w_c when they saturate):
   ``w_k+1 = w_alloc + (w_k - w_alloc) e``.  The wrapped controller observes its own command and
   w_k+1 as what was delivered (so its anti-windup, if any, acts on the delivered thrust).

Steps 2 and 3 are generated, like the control laws, from one symbolic definition
(``derivations/control_laws.py``: ``motor_lead_law``, ``motor_advance_law``, with the checks that the
lag model solves the ODE exactly and the command is deadbeat through it); the C versions are
``flatctl/_generated/c/flatctl_motor_aware.{h,c}`` (:func:`flatctl.export.c_controller` runs them).

For the Snap controller (end-of-step hold) w_des's thrust is the law's integrated p_next: the
delivered thrust then equals the Snap memory p at every control instant, i.e. the memory is the
thrust propagated through the motor lag model (the motor-aware Snap of the robustness study).
With ``torque=False`` only the thrust is passed through the lag inverse (the torque command is
the wrapped controller's): for the Snap controller, the memory fix alone.  The lag model starts at
the first command, as flatctl's rotor state does (:mod:`flatctl.simulation.effects`).  With ``tau = 0`` the wrapper is the wrapped controller
(identity).  Exact for a first-order lag of the wrench; the rotor speed lag is one in s, not in
s^2, so a large or fast change of the command is matched only to first order, and separate
up / down constants are not modelled.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from typing import Any, ClassVar

import numpy as np

from .. import _jit
from ..trajectories.flat_output import FlatOutput
from ..vehicle.params import QuadParams
from ..vehicle.state import VehicleState
from .base import Command, Controller, ControllerStatus
from .specs import ControllerSpec, Loop, spec_from_dict

__all__ = ["MotorAwareController", "MotorAwareMemory", "MotorAwareSpec"]

_OK = int(ControllerStatus.OK)


@dataclass(frozen=True, eq=False)
class MotorAwareMemory:
    """Memory of a :class:`MotorAwareController`.

    Attributes
    ----------
    inner : object
        The wrapped controller's memory.
    delivered : ndarray, shape (N, 4)
        The lag model's delivered wrench (p [N], tau_x, tau_y, tau_z [N m, body]) at this instant;
        NaN before the first command.
    wanted : ndarray, shape (N, 4)
        The wrapped controller's last command (what it observes it asked for): p [N],
        tau_x, tau_y, tau_z [N m, body].
    """

    inner: Any
    delivered: np.ndarray
    wanted: np.ndarray


@_jit.njit
def _lead_kernel(delivered, status, e, with_torque, p, tau, wanted):
    """Deadbeat command through the lag (in place on p, tau); ``wanted`` <- the wrapped command.

    The arithmetic is the generated ``motor_lead_law`` (``derivations/control_laws.py``)."""
    for n in range(p.shape[0]):
        wanted[n, 0] = p[n]
        wanted[n, 1] = tau[n, 0]
        wanted[n, 2] = tau[n, 1]
        wanted[n, 3] = tau[n, 2]
        if status[n] != _OK or not math.isfinite(delivered[n, 0]):
            continue  # a zero command, or the first one (the rotors start at it)
        law = _jit.motor_lead_law(p[n], tau[n], delivered[n, 0], delivered[n, 1:], e, with_torque)
        p[n] = law.p_c
        tau[n, 0] = law.tau_c_x
        tau[n, 1] = law.tau_c_y
        tau[n, 2] = law.tau_c_z


@_jit.njit
def _advance_kernel(delivered, e, p, tau, out):
    """The lag model over one period under the allocated wrench (the first period: held at it).

    The arithmetic is the generated ``motor_advance_law`` (``derivations/control_laws.py``)."""
    for n in range(p.shape[0]):
        if not math.isfinite(delivered[n, 0]):
            out[n, 0] = p[n]
            for i in range(3):
                out[n, i + 1] = tau[n, i]
            continue
        law = _jit.motor_advance_law(p[n], tau[n], delivered[n, 0], delivered[n, 1:], e)
        out[n, 0] = law.p_k_next
        out[n, 1] = law.tau_k_next_x
        out[n, 2] = law.tau_k_next_y
        out[n, 3] = law.tau_k_next_z


class MotorAwareController(Controller):
    """A controller whose commands are passed through the inverse of the rotor lag (module docstring).

    Parameters
    ----------
    inner : Controller
        The wrapped controller (its gains, model and period are kept).
    tau : float
        The motor time constant of the lag model [s], >= 0 (0: the wrapper is the identity).
    torque : bool
        Invert the lag on the torque too (default); False: on the thrust only.
    """

    def __init__(self, inner: Controller, tau: float, torque: bool = True) -> None:
        if not isinstance(inner, Controller):
            raise TypeError(f"MotorAwareController wraps a flatctl Controller, got {type(inner).__name__}")
        if isinstance(tau, bool) or not isinstance(tau, (int, float)) or not (math.isfinite(tau) and tau >= 0):
            raise ValueError(
                f"MotorAwareController.tau must be finite and >= 0 s (allowed range [0, inf)), got {tau!r}"
            )
        if not isinstance(torque, bool):
            raise TypeError(f"MotorAwareController.torque must be a bool, got {torque!r}")
        self.inner = inner
        self.tau = float(tau)
        self.torque = torque
        self.dt = inner.dt
        self.params = inner.params
        self.gains = getattr(inner, "gains", None)
        self._e = math.exp(-self.dt / self.tau) if self.tau > 0 else 0.0

    def __repr__(self) -> str:
        return f"MotorAwareController({self.inner!r}, tau={self.tau!r}, torque={self.torque!r})"

    def initial_memory(self, n: int) -> MotorAwareMemory:
        return MotorAwareMemory(self.inner.initial_memory(n), np.full((n, 4), np.nan), np.zeros((n, 4)))

    def step_into(
        self, state: VehicleState, reference: FlatOutput, memory: MotorAwareMemory, out: Command
    ) -> MotorAwareMemory:
        if not isinstance(memory, MotorAwareMemory):
            raise TypeError(f"memory must be MotorAwareMemory (from initial_memory), got {type(memory).__name__}")
        inner = self.inner.step_into(state, reference, memory.inner, out)
        wanted = np.empty((state.n, 4))
        if self.tau > 0:
            self._lead(memory.delivered, out.status, out.p, out.tau, wanted)
        else:
            wanted[:, 0], wanted[:, 1:] = out.p, out.tau
        return MotorAwareMemory(inner, memory.delivered, wanted)

    def _lead(self, delivered, status, p, tau, wanted) -> None:
        """The command through the lag inverse, in place on p (N,) and tau (N, 3); ``wanted`` <- the
        wrapped command (the C backend overrides this with the generated C)."""
        _lead_kernel(delivered, status, self._e, self.torque, p, tau, wanted)

    def _advance(self, delivered, p, tau) -> np.ndarray:
        """The lag model's delivered wrench (N, 4) after one period under the allocated (p, tau)."""
        out = np.empty_like(delivered)
        _advance_kernel(delivered, self._e, p, tau, out)
        return out

    def observe_actuation(self, memory, p_cmd, tau_cmd, p, tau) -> MotorAwareMemory:
        """Advance the lag model with the allocated wrench; the wrapped controller observes its
        own command and the delivered wrench at the next instant."""
        p = np.asarray(p, dtype=float)
        tau = np.asarray(tau, dtype=float)
        if self.tau > 0:
            delivered = self._advance(memory.delivered, p, tau)
        else:
            delivered = np.column_stack([p, tau])
        inner = self.inner.observe_actuation(
            memory.inner, memory.wanted[:, 0], memory.wanted[:, 1:], delivered[:, 0], delivered[:, 1:]
        )
        return MotorAwareMemory(inner, delivered, memory.wanted)


@dataclass(frozen=True)
class MotorAwareSpec(ControllerSpec):
    """A motor-aware configuration of any spec: ``inner`` with its commands through the lag inverse.

    Attributes
    ----------
    inner : ControllerSpec
        The wrapped configuration (poles, law, convention: its gains).
    tau : float
        Motor time constant of the lag model [s], >= 0.
    torque : bool
        Invert the lag on the torque too (default); False: the thrust only.
    """

    inner: ControllerSpec = None  # type: ignore[assignment]
    tau: float = 0.0
    torque: bool = True

    kind: ClassVar[str] = "motor-aware"
    name: ClassVar[str] = "motor-aware"
    loops: ClassVar[tuple[tuple[Loop, int], ...]] = ()

    def __post_init__(self) -> None:
        if not isinstance(self.inner, ControllerSpec) or isinstance(self.inner, MotorAwareSpec):
            raise TypeError(f"MotorAwareSpec.inner must be a (non motor-aware) ControllerSpec, got {self.inner!r}")
        tau = self.tau
        if isinstance(tau, bool) or not isinstance(tau, (int, float)) or not (math.isfinite(tau) and tau >= 0):
            raise ValueError(f"MotorAwareSpec.tau must be finite and >= 0 s (allowed range [0, inf)), got {tau!r}")
        object.__setattr__(self, "tau", float(tau))
        if not isinstance(self.torque, bool):
            raise TypeError(f"MotorAwareSpec.torque must be a bool, got {self.torque!r}")

    @property
    def label(self) -> str:
        what = "" if self.torque else ", thrust only"
        return f"{self.inner.label}, motor-aware (tau = {self.tau * 1e3:g} ms{what})"

    def gains(self, params: QuadParams) -> Any:
        return self.inner.gains(params)

    def build_with(self, gains: Any, params: QuadParams, dt: float) -> MotorAwareController:
        return MotorAwareController(self.inner.build_with(gains, params, dt), self.tau, self.torque)

    @property
    def batch_key(self) -> tuple:
        return (MotorAwareSpec, self.inner.batch_key, self.tau, self.torque)

    def poles(self, loop: Loop) -> tuple[complex, ...]:
        return self.inner.poles(loop)

    def with_poles(self, loop: Loop, poles) -> MotorAwareSpec:
        return dataclasses.replace(self, inner=self.inner.with_poles(loop, poles))

    def to_dict(self) -> dict:
        return {"kind": self.kind, "inner": self.inner.to_dict(), "tau": self.tau, "torque": self.torque}

    @classmethod
    def from_dict(cls, d) -> MotorAwareSpec:
        return cls(spec_from_dict(d["inner"]), float(d["tau"]), bool(d.get("torque", True)))
