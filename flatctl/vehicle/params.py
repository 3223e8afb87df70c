"""Physical parameters of the "+" quadcopter (paper Table I) and their batched form.

The paper's Table I gives m, g, L, J and the aerodynamic constants k_F, k_M; it does
not give the rotor speed bound s_max.  flatctl chooses ``s_max = 300 rad/s`` (a
thrust-to-weight ratio of 2.20 with Table I), documented here and in every report,
and configurable.

References
----------
.. [1] A. El Asslouj and H. Rastgoftar, "Quadcopter Tracking Using Euler-Angle-Free
   Flatness-Based Control", Table I ("Parameters of quadcopter model used for
   simulation").
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, fields

import numpy as np

__all__ = ["QuadParams", "ParamArrays", "stack_params"]


@dataclass(frozen=True)
class QuadParams:
    """Parameters of one "+" quadcopter.

    Defaults are the paper's Table I, plus flatctl's choice of ``s_max``.

    Attributes
    ----------
    m : float
        Mass [kg]. Must be finite and > 0.
    g : float
        Gravitational acceleration [m/s^2], acting along ``-k`` (world z). Finite, > 0.
    L : float
        Distance from the centre of mass to each rotor [m]. Finite, > 0.
    J_x, J_y, J_z : float
        Principal moments of inertia about the body axes i_B, j_B, k_B [kg m^2].
        Finite, > 0, and physically realizable (each one at most the sum of the
        other two).
    k_F : float
        Rotor thrust constant [N s^2/rad^2]: rotor i thrust ``k_F s_i^2`` along k_B.
    k_M : float
        Rotor drag-torque constant [N m s^2/rad^2]: rotor i yaw torque ``+-k_M s_i^2``
        about k_B.  (Table I prints the unit as N s^2/rad^2; a torque constant
        carries N m.)
    s_max : float
        Rotor angular speed bound [rad/s]. Not given by the paper; flatctl default
        300 rad/s.  May be ``math.inf`` (no bound).  Must exceed the hover rotor
        speed so that hover is feasible.
    bidirectional : bool
        False (the paper's vehicle): rotor speeds in [0, s_max].  True (the paper's
        future-work vehicle with reversible rotors): speeds in [-s_max, s_max], thrust
        and drag torque of rotor i proportional to ``s_i |s_i|``.
    """

    m: float = 0.5
    g: float = 9.81
    L: float = 0.25
    J_x: float = 0.0196
    J_y: float = 0.0196
    J_z: float = 0.0264
    k_F: float = 3e-5
    k_M: float = 1.1e-6
    s_max: float = 300.0
    bidirectional: bool = False

    def __post_init__(self) -> None:
        for name in ("m", "g", "L", "J_x", "J_y", "J_z", "k_F", "k_M"):
            value = getattr(self, name)
            if not isinstance(value, (int, float, np.floating, np.integer)) or isinstance(value, bool):
                raise TypeError(f"QuadParams.{name} must be a real number, got {value!r}")
            if not math.isfinite(value) or value <= 0.0:
                raise ValueError(f"QuadParams.{name} must be finite and > 0 (allowed range (0, inf)), got {value!r}")
        if not isinstance(self.bidirectional, bool):
            raise TypeError(f"QuadParams.bidirectional must be a bool, got {self.bidirectional!r}")
        J = (self.J_x, self.J_y, self.J_z)
        for i, name in enumerate(("J_x", "J_y", "J_z")):
            others = J[(i + 1) % 3] + J[(i + 2) % 3]
            if J[i] > others * (1.0 + 1e-12):
                raise ValueError(
                    f"QuadParams.{name} = {J[i]!r} violates the triangle inequality of "
                    f"a rigid body's principal inertia: it must be <= the sum of the "
                    f"other two moments ({others!r})"
                )
        s_max = self.s_max
        if isinstance(s_max, bool) or not isinstance(s_max, (int, float, np.floating, np.integer)):
            raise TypeError(f"QuadParams.s_max must be a real number, got {s_max!r}")
        if math.isnan(s_max) or s_max <= 0.0:
            raise ValueError(f"QuadParams.s_max must be > 0 (allowed range (s_hover, inf]), got {s_max!r}")
        if not s_max > self.s_hover:
            raise ValueError(
                f"QuadParams.s_max = {s_max!r} rad/s cannot hold hover: it must exceed the "
                f"hover rotor speed sqrt(m g / (4 k_F)) = {self.s_hover:.6g} rad/s "
                f"(allowed range ({self.s_hover:.6g}, inf])"
            )

    # ------------------------------------------------------------------ derived
    @property
    def J(self) -> np.ndarray:
        """Diagonal inertia matrix in body axes [kg m^2], shape (3, 3)."""
        return np.diag([self.J_x, self.J_y, self.J_z])

    @property
    def hover_thrust(self) -> float:
        """Collective thrust that holds hover, m g [N]."""
        return self.m * self.g

    @property
    def s_hover(self) -> float:
        """Rotor speed at hover, sqrt(m g / (4 k_F)) [rad/s]."""
        return math.sqrt(self.m * self.g / (4.0 * self.k_F))

    @property
    def max_thrust(self) -> float:
        """Largest collective thrust, 4 k_F s_max^2 [N] (inf when s_max is inf)."""
        return 4.0 * self.k_F * self.s_max**2

    @property
    def thrust_to_weight(self) -> float:
        """Thrust-to-weight ratio 4 k_F s_max^2 / (m g) [-]."""
        return self.max_thrust / self.hover_thrust

    def with_thrust_to_weight(self, ratio: float) -> QuadParams:
        """Return a copy whose s_max gives the thrust-to-weight ``ratio`` (> 1)."""
        if not (ratio > 1.0):
            raise ValueError(f"thrust-to-weight ratio must be > 1 (allowed range (1, inf]), got {ratio!r}")
        s_max = math.inf if math.isinf(ratio) else math.sqrt(ratio * self.hover_thrust / (4 * self.k_F))
        return self.replace(s_max=s_max)

    def replace(self, **changes: object) -> QuadParams:
        """Return a validated copy with some fields changed."""
        values = {f.name: getattr(self, f.name) for f in fields(self)}
        unknown = set(changes) - set(values)
        if unknown:
            raise TypeError(f"QuadParams has no field(s) {sorted(unknown)}")
        values.update(changes)
        return QuadParams(**values)  # type: ignore[arg-type]

    def describe(self) -> list[tuple[str, str, str, str]]:
        """Rows (symbol, value, unit, meaning) for printing and reports."""
        return [
            ("m", f"{self.m:g}", "kg", "mass"),
            ("g", f"{self.g:g}", "m/s^2", "gravitational acceleration"),
            ("L", f"{self.L:g}", "m", "arm length (centre of mass to rotor)"),
            ("J_x", f"{self.J_x:g}", "kg m^2", "moment of inertia about i_B"),
            ("J_y", f"{self.J_y:g}", "kg m^2", "moment of inertia about j_B"),
            ("J_z", f"{self.J_z:g}", "kg m^2", "moment of inertia about k_B"),
            ("k_F", f"{self.k_F:g}", "N s^2/rad^2", "rotor thrust constant"),
            ("k_M", f"{self.k_M:g}", "N m s^2/rad^2", "rotor drag-torque constant"),
            ("s_max", f"{self.s_max:g}", "rad/s", "rotor speed bound (flatctl choice)"),
            (
                "rotors",
                "bidirectional" if self.bidirectional else "unidirectional",
                "-",
                "speeds in [-s_max, s_max]" if self.bidirectional else "speeds in [0, s_max]",
            ),
            ("s_hover", f"{self.s_hover:.6g}", "rad/s", "hover rotor speed sqrt(m g/(4 k_F))"),
            ("T/W", f"{self.thrust_to_weight:.4g}", "-", "thrust-to-weight 4 k_F s_max^2/(m g)"),
        ]


@dataclass(frozen=True)
class ParamArrays:
    """Parameters of N vehicles as arrays of shape (N,), for the batched kernels.

    Attributes
    ----------
    m : ndarray, shape (N,)
        Mass [kg].
    g : ndarray, shape (N,)
        Gravity [m/s^2].
    L : ndarray, shape (N,)
        Arm length [m].
    J_x, J_y, J_z : ndarray, shape (N,)
        Principal moments of inertia [kg m^2].
    k_F : ndarray, shape (N,)
        Thrust coefficient [N s^2/rad^2].
    k_M : ndarray, shape (N,)
        Drag torque coefficient [N m s^2/rad^2].
    s_max : ndarray, shape (N,)
        Rotor speed bound [rad/s].
    u_min, u_max : ndarray, shape (N,)
        Bounds on the signed squared rotor speed ``u_i = s_i |s_i|`` [rad^2/s^2].
    """

    m: np.ndarray
    g: np.ndarray
    L: np.ndarray
    J_x: np.ndarray
    J_y: np.ndarray
    J_z: np.ndarray
    k_F: np.ndarray
    k_M: np.ndarray
    s_max: np.ndarray
    u_min: np.ndarray
    u_max: np.ndarray

    @property
    def n(self) -> int:
        """Number of vehicles N."""
        return self.m.shape[0]


def stack_params(params: QuadParams | Sequence[QuadParams], n: int) -> ParamArrays:
    """Stack one parameter set (broadcast) or N sets into :class:`ParamArrays`.

    Parameters
    ----------
    params : QuadParams or sequence of QuadParams
        A single set, used by every vehicle, or one set per vehicle.
    n : int
        Number of vehicles N.

    Returns
    -------
    ParamArrays
        Every parameter as an array of shape (N,) (units of :class:`QuadParams`).
    """
    if isinstance(params, QuadParams):
        plist = [params] * n
    else:
        plist = list(params)
        if len(plist) != n or not all(isinstance(p, QuadParams) for p in plist):
            raise ValueError(
                f"params must be one QuadParams or a sequence of exactly {n} QuadParams "
                f"(one per vehicle), got {len(plist)} item(s)"
            )

    def col(name: str) -> np.ndarray:
        return np.array([float(getattr(p, name)) for p in plist], dtype=np.float64)

    s_max = col("s_max")
    u_max = s_max**2
    u_min = np.where(np.array([p.bidirectional for p in plist]), -u_max, 0.0)
    return ParamArrays(
        m=col("m"),
        g=col("g"),
        L=col("L"),
        J_x=col("J_x"),
        J_y=col("J_y"),
        J_z=col("J_z"),
        k_F=col("k_F"),
        k_M=col("k_M"),
        s_max=s_max,
        u_min=u_min,
        u_max=u_max,
    )
