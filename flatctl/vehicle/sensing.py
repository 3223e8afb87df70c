"""Sensing: what the controller sees of the state - seeded noise and a delay of whole periods.

The paper's controllers read the exact state ``s = {r, r_dot, R, omega}``.  With :class:`Sensing`
the controller at control instant ``t_k`` reads the *measurement* taken ``delay_steps`` control
periods earlier,

    z_j = {r_j + n_r,  r_dot_j + n_v,  R_j exp(hat(n_R)),  omega_j + n_omega},   j = max(k - d, 0)

with independent zero-mean Gaussian noises (standard deviations ``position_std`` [m, world],
``velocity_std`` [m/s, world], ``attitude_std`` [rad, a rotation vector in the body frame] and
``rate_std`` [rad/s, body]) drawn once per control instant from the vehicle's seeded stream
(:mod:`flatctl.noise`).  The attitude perturbation is a rotation (Rodrigues' formula), so the
measured ``R`` stays in SO(3) to rounding.  Before ``d`` measurements exist the controller sees
the first one (the vehicle waits on the ground with its first reading).

The simulator measures the tracking error delta, the divergence checks and everything it records
as the vehicle's state on the *true* state; only the controller sees ``z``.  A channel whose
standard deviation is zero is passed through untouched, so with no noise and no delay the
measurement equals the true state bit for bit.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .. import _jit

__all__ = ["SensorBank", "Sensing"]


@dataclass(frozen=True)
class Sensing:
    """Sensor noise and delay (see the module docstring).

    Attributes
    ----------
    position_std : float
        Position noise [m] (world axes), >= 0.
    velocity_std : float
        Velocity noise [m/s] (world axes), >= 0.
    attitude_std : float
        Attitude noise [rad]: each component of the body-frame rotation vector, >= 0.
    rate_std : float
        Body-rate noise [rad/s], >= 0.
    delay_steps : int
        Measurement delay in whole control periods, >= 0.
    """

    position_std: float = 0.0
    velocity_std: float = 0.0
    attitude_std: float = 0.0
    rate_std: float = 0.0
    delay_steps: int = 0

    def __post_init__(self) -> None:
        for name, unit in (
            ("position_std", "m"),
            ("velocity_std", "m/s"),
            ("attitude_std", "rad"),
            ("rate_std", "rad/s"),
        ):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, (int, float)):
                raise TypeError(f"Sensing.{name} must be a real number [{unit}], got {v!r}")
            if not (math.isfinite(v) and v >= 0):
                raise ValueError(f"Sensing.{name} must be finite and >= 0 {unit} (allowed range [0, inf)), got {v!r}")
            object.__setattr__(self, name, float(v))
        d = self.delay_steps
        if isinstance(d, bool) or not isinstance(d, (int, np.integer)) or d < 0:
            raise ValueError(f"Sensing.delay_steps must be an integer >= 0 control periods, got {d!r}")
        object.__setattr__(self, "delay_steps", int(d))

    @property
    def noisy(self) -> bool:
        return any(v > 0 for v in (self.position_std, self.velocity_std, self.attitude_std, self.rate_std))

    @property
    def active(self) -> bool:
        """False for exact, immediate sensing (no effect)."""
        return self.noisy or self.delay_steps > 0

    def describe(self) -> str:
        parts = []
        for name, unit, label in (
            ("position_std", "m", "position"),
            ("velocity_std", "m/s", "velocity"),
            ("attitude_std", "rad", "attitude"),
            ("rate_std", "rad/s", "rates"),
        ):
            v = getattr(self, name)
            if v > 0:
                parts.append(f"{label} {v:g} {unit}")
        text = "sensor noise " + ", ".join(parts) if parts else "no sensor noise"
        if self.delay_steps:
            text += f", delay {self.delay_steps} control period(s)"
        return text


class SensorBank:
    """The sensors of N vehicles during one simulation: noise streams and the delay line.

    Parameters
    ----------
    sensing : sequence of N Sensing
        Each vehicle's sensor model (noise standard deviations and ``delay_steps``).
    noise : callable () -> ndarray (N, 12), or None
        The next control instant's standard normal variates [-] (position 0:3, velocity 3:6,
        attitude 6:9, rates 9:12), scaled by each vehicle's standard deviations; None when no
        vehicle is noisy.
    """

    def __init__(self, sensing, noise) -> None:
        n = len(sensing)
        self.n = n
        self.std = np.array(
            [[s.position_std, s.velocity_std, s.attitude_std, s.rate_std] for s in sensing], dtype=float
        ).reshape(n, 4)
        self.delay = np.array([s.delay_steps for s in sensing], dtype=np.int64)
        self.noise = noise
        self.depth = int(self.delay.max()) + 1 if n else 1
        self._line = None  # (depth, N, 18) ring of measurements
        self._k = 0
        self._rows = np.arange(n)

    def measure(self, x: np.ndarray) -> np.ndarray:
        """The measurement (N, 18) of the true state array x (N, 18) at the current instant."""
        z = x.copy()
        if self.noise is not None:
            _perturb(x, self.std, np.ascontiguousarray(self.noise()), z)
        return z

    def sensed(self, x: np.ndarray) -> np.ndarray:
        """Measure x now and return what each controller sees (delayed by its delay_steps), (N, 18)."""
        z = self.measure(x)
        if self.depth == 1:
            self._k += 1
            return z
        if self._line is None:
            self._line = np.broadcast_to(z, (self.depth, *z.shape)).copy()  # before d readings: the first
        k = self._k
        self._line[k % self.depth] = z
        j = np.maximum(k - self.delay, 0) % self.depth
        self._k += 1
        return self._line[j, self._rows]


@_jit.njit
def _perturb(x, std, e, z):
    """z <- the noisy measurement of x (channels with zero standard deviation left as copied).

    Attitude: z_R = R exp(hat(n)), n = attitude_std e[6:9] (Rodrigues' formula, as
    :func:`flatctl.so3.exp_map`, with its series below 1e-8 rad).
    """
    for n in range(x.shape[0]):
        for ch in range(3):  # position (x 0:3, std 0, e 0:3), velocity (3:6, 1, 3:6), rates (15:18, 3, 9:12)
            if ch == 0:
                lo, col, e0 = 0, 0, 0
            elif ch == 1:
                lo, col, e0 = 3, 1, 3
            else:
                lo, col, e0 = 15, 3, 9
            sd = std[n, col]
            if sd > 0.0:
                for k in range(3):
                    z[n, lo + k] = x[n, lo + k] + sd * e[n, e0 + k]
        sd = std[n, 2]
        if sd > 0.0:
            t0 = sd * e[n, 6]
            t1 = sd * e[n, 7]
            t2 = sd * e[n, 8]
            angle = math.sqrt(t0 * t0 + t1 * t1 + t2 * t2)
            if angle < 1e-8:
                a = 1.0 - angle * angle / 6.0
                b = 0.5 - angle * angle / 24.0
            else:
                a = math.sin(angle) / angle
                b = (1.0 - math.cos(angle)) / (angle * angle)
            # E = I + a K + b K^2, K = hat(t)
            K = np.array([[0.0, -t2, t1], [t2, 0.0, -t0], [-t1, t0, 0.0]])
            E = np.eye(3) + a * K + b * (K @ K)
            for i in range(3):
                for j in range(3):
                    acc = 0.0
                    for k in range(3):
                        acc += x[n, 6 + 3 * i + k] * E[k, j]
                    z[n, 6 + 3 * i + j] = acc
