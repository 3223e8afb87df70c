"""Rotor dynamics: first-order lag of the rotor speeds, their bounds, motor speed noise.

The paper's plant (and flatctl's default) sets every rotor to its commanded speed at once.
With :class:`RotorDynamics` the rotor speeds ``s`` (N, 4) [rad/s] become plant state and follow
the allocator's command ``s_c`` (held over the control period) as in RotorPy [1]_::

    ds_i/dt = (s_c,i - s_i) / tau_m

with an optional pair of constants, ``tau_up`` while a rotor spins up (``|s_c,i| > |s_i|``) and
``tau_down`` while it spins down (as Gazebo's RotorS motor model has ``timeConstantUp/Down``).
Over a control period the command is constant, so flatctl integrates the lag *exactly*::

    s_i(t) = s_c,i + (s_i(t_k) - s_c,i) exp(-(t - t_k) / tau)

(monotone, so the rotor stays spinning up or down all period) and feeds ``s_i`` at the RK4 stage
times to the rigid body: the RK4 step keeps its order 4 and is stable for any ``tau_m``, also
``tau_m`` much smaller than the physics step.  ``tau_m = 0`` is the instantaneous rotor.

Rotor speed bounds: the command is within ``[0, s_max]`` (``[-s_max, s_max]`` for bidirectional
rotors, :class:`~flatctl.vehicle.params.QuadParams`) by the allocator; the rotor state is clipped
to the same bounds after the motor noise is added, as RotorPy clips its rotor speeds.

Motor speed noise (optional, seeded): at the end of every control period each rotor speed gets
an independent ``N(0, noise_std^2)`` perturbation [rad/s], then is clipped; the lag carries it into
the next period.  This is RotorPy's ``motor_noise_std`` (added to the rotor state after each
``Multirotor.step``, i.e. once per simulator step; RotorPy's comment gives the unit as
rad/s/sqrt(Hz), its code adds a per-step standard deviation in rad/s, which flatctl follows).

The initial rotor state is the first command (the vehicle starts in trim with its rotors at
the speeds its controller first asks for).

References
----------
.. [1] S. Folk et al., RotorPy, ``rotorpy/vehicles/multirotor.py`` (``rotor_accel = (1/tau_m)
   (cmd_rotor_speeds - rotor_speeds)``; ``motor_noise_std``), https://github.com/spencerfolk/rotorpy
.. [2] F. Furrer et al., "RotorS - A Modular Gazebo MAV Simulator Framework", in Robot Operating
   System (ROS), Springer 2016 (motor model with separate up/down time constants).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

__all__ = ["RotorDynamics"]


def _nonneg(name: str, value: object, unit: str) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise TypeError(f"RotorDynamics.{name} must be a real number [{unit}], got {value!r}")
    if not (math.isfinite(value) and value >= 0):
        raise ValueError(f"RotorDynamics.{name} must be finite and >= 0 {unit} (allowed range [0, inf)), got {value!r}")
    return float(value)


@dataclass(frozen=True)
class RotorDynamics:
    """First-order rotor speed lag with optional up/down constants and motor speed noise.

    Attributes
    ----------
    tau_m : float
        Motor time constant [s], >= 0 (0: the rotor reaches its command at once).
    tau_up, tau_down : float or None
        Separate time constants [s] while spinning up / down; None: ``tau_m``.  Must be
        equal for bidirectional rotors (spinning up or down is not defined across zero speed).
    noise_std : float
        Standard deviation of the motor speed noise added to each rotor speed once per
        control period [rad/s], >= 0; needs a lag (a rotor without state has nothing to perturb).
    """

    tau_m: float = 0.0
    tau_up: float | None = None
    tau_down: float | None = None
    noise_std: float = 0.0

    def __post_init__(self) -> None:
        object.__setattr__(self, "tau_m", _nonneg("tau_m", self.tau_m, "s"))
        for name in ("tau_up", "tau_down"):
            value = getattr(self, name)
            if value is not None:
                object.__setattr__(self, name, _nonneg(name, value, "s"))
        object.__setattr__(self, "noise_std", _nonneg("noise_std", self.noise_std, "rad/s"))
        if self.noise_std > 0 and (self.up == 0 or self.down == 0):
            raise ValueError(
                "RotorDynamics.noise_std > 0 needs a rotor lag (tau_m, tau_up and tau_down > 0 s): "
                "the noise perturbs the rotor state, which an instantaneous rotor does not have"
            )

    @property
    def up(self) -> float:
        """Time constant while spinning up [s]."""
        return self.tau_m if self.tau_up is None else self.tau_up

    @property
    def down(self) -> float:
        """Time constant while spinning down [s]."""
        return self.tau_m if self.tau_down is None else self.tau_down

    @property
    def active(self) -> bool:
        """False for the instantaneous, noise-free rotor (the paper's: no effect)."""
        return self.up > 0 or self.down > 0 or self.noise_std > 0

    def describe(self) -> str:
        if self.up == self.down:
            lag = f"tau_m = {self.up * 1e3:g} ms"
        else:
            lag = f"tau_up = {self.up * 1e3:g} ms, tau_down = {self.down * 1e3:g} ms"
        noise = f", motor speed noise {self.noise_std:g} rad/s per period" if self.noise_std > 0 else ""
        return f"rotor lag {lag}{noise}"
