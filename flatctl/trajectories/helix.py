"""The helix reference of the paper's experiment (section "Simulation Results").

    r_w(t) = [R cos(w sigma_T(t)), R sin(w sigma_T(t)), c sigma_T(t)],
    sigma_T(t) = T sigma(t / T),  sigma(s) = -20 s^7 + 70 s^6 - 84 s^5 + 35 s^4,

with R = 1 m, c = 0.1 m/s (mean climb rate), T = 10 s.  For t > T the reference rests
at r_w(T); for t < 0 at r_w(0).  Derivatives up to snap are analytic: the generated
kernel ``helix`` (``derivations/helix.py``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from .. import kernels
from ..so3 import wrap_angle
from .flat_output import FlatOutput, Trajectory
from .yaw import ConstantYaw, TangentYaw, YawReference

__all__ = ["Helix"]


@dataclass(frozen=True, eq=False)
class Helix(Trajectory):
    """Helix of angular speed ``omega`` (one value, or an array for a batch).

    Attributes
    ----------
    omega : float or ndarray, shape (N,)
        Helix angular speed w [rad/s] (finite).
    radius : float
        Radius R [m], > 0.
    climb_rate : float
        Mean climb rate c [m/s]: the height gained is c T.
    duration : float
        T [s], > 0.
    yaw : YawReference
        :class:`ConstantYaw` (default psi_T = 0) or :class:`TangentYaw`.
    """

    omega: float | np.ndarray = 0.5
    radius: float = 1.0
    climb_rate: float = 0.1
    duration: float = 10.0
    yaw: YawReference = field(default_factory=ConstantYaw)

    def __post_init__(self) -> None:
        om = np.asarray(self.omega, dtype=float)
        if om.ndim > 1:
            raise ValueError(f"Helix.omega must be a scalar or a 1-D array, got shape {om.shape}")
        if not np.all(np.isfinite(om)):
            raise ValueError("Helix.omega must be finite [rad/s]")
        object.__setattr__(self, "omega", om)
        for name in ("radius", "duration"):
            v = getattr(self, name)
            if not (math.isfinite(v) and v > 0):
                raise ValueError(f"Helix.{name} must be finite and > 0, got {v!r}")
        if not math.isfinite(self.climb_rate):
            raise ValueError(f"Helix.climb_rate must be finite, got {self.climb_rate!r}")
        if not isinstance(self.yaw, YawReference):
            raise TypeError(f"Helix.yaw must be a YawReference (ConstantYaw, TangentYaw), got {self.yaw!r}")

    @property
    def batch_shape(self) -> tuple[int, ...]:
        return self.omega.shape

    def flat_output(self, t: np.ndarray | float) -> FlatOutput:
        t = np.asarray(t, dtype=float)
        tt = np.clip(t, 0.0, self.duration)
        T = self.duration
        # broadcast times against the batch of omegas: (K,) x (N,) -> (K, N)
        tb = tt.reshape(tt.shape + (1,) * self.omega.ndim)
        out = kernels.get("helix")(tb, T, self.omega, self.radius, self.climb_rate)
        shape = np.broadcast_shapes(tb.shape, self.omega.shape)
        out = [np.broadcast_to(o, shape) for o in out]
        vec = [np.stack(out[3 * k : 3 * k + 3], -1) for k in range(5)]
        theta, theta_dot, theta_ddot = out[15:18]
        # outside [0, T] the reference rests: derivatives vanish
        rest = ((t < 0.0) | (t > T)).reshape(tb.shape)
        if np.any(rest):
            for k in range(1, 5):
                vec[k] = np.where(rest[..., None], 0.0, vec[k])
            theta_dot = np.where(rest, 0.0, theta_dot)
            theta_ddot = np.where(rest, 0.0, theta_ddot)
        if isinstance(self.yaw, ConstantYaw):
            psi = np.full(shape, float(wrap_angle(self.yaw.psi)))
            psi_dot = np.zeros(shape)
            psi_ddot = np.zeros(shape)
        elif isinstance(self.yaw, TangentYaw):
            # direction of travel on the circle: theta +- pi/2 (sign of omega); defined at rest
            side = np.where(self.omega >= 0, 0.5 * math.pi, -0.5 * math.pi)
            psi = wrap_angle(theta + side)
            psi_dot = np.asarray(theta_dot, dtype=float)
            psi_ddot = np.asarray(theta_ddot, dtype=float)
        else:  # pragma: no cover - guarded in __post_init__
            raise TypeError(f"unsupported yaw reference {self.yaw!r}")
        return FlatOutput(*vec, psi, psi_dot, psi_ddot)

    def vehicle(self, i: int) -> Helix:
        """The i-th helix of a batch."""
        return Helix(float(self.omega[i]), self.radius, self.climb_rate, self.duration, self.yaw)
