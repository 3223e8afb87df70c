"""Gains from poles (paper Table "Used poles"), placed with python-control.

Each sub-controller is designed on the linear error dynamics it imposes:

==========================  =======================================  =========
sub-controller              design model (per axis)                  poles
==========================  =======================================  =========
Snap position               e'''' = v        (4 integrators)         4
Snap yaw                    e_psi'' = v      (2 integrators)         2
Mellinger position          m e'' = u        (force -> position)     2
Mellinger attitude          J_i theta'' = tau_i  (torque -> angle)   2
==========================  =======================================  =========

The gains are placed with :func:`control.acker` (Ackermann's formula, which handles
repeated poles such as -10 x 4 where :func:`control.place` cannot) and the realized
closed-loop eigenvalues are computed from the resulting python-control ``StateSpace``.
python-control is imported when a loop is placed, not with this module (importing it
costs ~1 s: SciPy's signal module and matplotlib).  A loop designed with unit input gain
(the Snap loops, and every loop of the ``MONIC`` reading) needs no import: there Ackermann's
formula is exact in floating point, K = the coefficients of prod(s - lambda_i), and the
realized eigenvalues are numpy's ``eigvals`` of the closed loop, the function python-control
calls (:func:`chain_design`; ``tests/test_startup.py`` checks bit-equality with python-control).

The paper does not say whether the Mellinger gains absorb m and J.  Two readings:

* :attr:`GainConvention.PLANT` — gains scaled by m (position) and J_i (attitude), so the
  linearized loop has exactly the requested poles;
* :attr:`GainConvention.MONIC` — gains are the coefficients of the monic polynomial
  prod(s - lambda_i), not scaled; the realized poles are then the roots of
  m s^2 + K_p s + K_v (position) and J_i s^2 + K_omega s + K_R (attitude).

For the Snap controller both readings coincide: its design model has no m or J.

References
----------
.. [1] El Asslouj and Rastgoftar, Table "Used poles for the Snap and Mellinger controllers".
.. [2] python-control, ``control.acker``.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from enum import Enum

import numpy as np

from ..vehicle.params import QuadParams

__all__ = [
    "GainConvention",
    "LoopDesign",
    "MellingerGains",
    "PAPER_POLES",
    "PoleSet",
    "SnapGains",
    "cascade_designs",
    "chain_design",
    "mellinger_gains",
    "snap_gains",
    "stack_gains",
    "validate_poles",
]


class GainConvention(Enum):
    """How Mellinger gains relate to the requested poles (see module docstring)."""

    PLANT = "plant"
    MONIC = "monic"


@dataclass(frozen=True)
class PoleSet:
    """Poles of the paper's Table "Used poles" (closed-loop eigenvalues [1/s]).

    Attributes
    ----------
    snap_position : tuple of complex
        Snap position loop [1/s] (-10 x 4).
    snap_yaw : tuple of complex
        Snap yaw loop [1/s] (-10 x 2).
    mellinger_position : tuple of complex
        Mellinger position loop [1/s] (-5 x 2).
    mellinger_attitude_real : tuple of complex
        Mellinger attitude loop, real set [1/s] (-1 x 2).
    mellinger_attitude_complex : tuple of complex
        Mellinger attitude loop, complex set [1/s] (-0.5 +- 3j).
    """

    snap_position: tuple[complex, ...] = (-10.0, -10.0, -10.0, -10.0)
    snap_yaw: tuple[complex, ...] = (-10.0, -10.0)
    mellinger_position: tuple[complex, ...] = (-5.0, -5.0)
    mellinger_attitude_real: tuple[complex, ...] = (-1.0, -1.0)
    mellinger_attitude_complex: tuple[complex, ...] = (-0.5 + 3j, -0.5 - 3j)


PAPER_POLES = PoleSet()


def validate_poles(poles: Sequence[complex] | np.ndarray, order: int, name: str) -> np.ndarray:
    """Check a pole set: count, finite, strictly stable, complex poles in conjugate pairs.

    Parameters
    ----------
    poles : sequence of complex or ndarray
        The poles [1/s].
    order : int
        How many the loop needs.
    name : str
        The parameter that gave them, for the message.

    Returns
    -------
    ndarray of complex, shape (order,)
        The poles [1/s], sorted for reproducibility.

    Raises
    ------
    ValueError
        Naming ``name`` and what is wrong.
    """
    arr = np.atleast_1d(np.asarray(poles, dtype=complex))
    if arr.ndim != 1 or arr.size != order:
        raise ValueError(f"{name}: expected exactly {order} poles, got {arr.size}")
    if not np.all(np.isfinite(arr)):
        raise ValueError(f"{name}: poles must be finite, got {arr.tolist()}")
    if np.any(arr.real >= 0):
        bad = arr[arr.real >= 0]
        raise ValueError(
            f"{name}: poles must be stable, real part < 0 (allowed range Re(p) in (-inf, 0)); got {bad.tolist()}"
        )
    tol = 1e-9 * max(1.0, float(np.abs(arr).max()))
    remaining = list(arr[np.abs(arr.imag) > tol])
    while remaining:
        z = remaining.pop(0)
        match = [k for k, w in enumerate(remaining) if abs(w - np.conj(z)) <= tol]
        if not match:
            raise ValueError(
                f"{name}: complex pole {z} has no conjugate partner; complex poles must come in conjugate pairs a +- bj"
            )
        remaining.pop(match[0])
    cleaned = np.where(np.abs(arr.imag) <= tol, arr.real + 0j, arr)
    return np.array(sorted(cleaned, key=lambda z: (z.real, z.imag)))


@dataclass(frozen=True)
class LoopDesign:
    """Requested versus realized closed-loop eigenvalues of one designed loop.

    Attributes
    ----------
    loop : str
        Which loop and axis (e.g. ``"Mellinger attitude, x"``).
    requested : tuple of complex
        Poles asked for [1/s].
    realized : tuple of complex
        Eigenvalues of the closed linear loop with the gains applied [1/s].
    gains : tuple of float
        Gains on (e, e', e'', ...), lowest derivative first [unit of the input over that of
        each error derivative, e.g. N/m and N s/m for a position loop].
    """

    loop: str
    requested: tuple[complex, ...]
    realized: tuple[complex, ...]
    gains: tuple[float, ...]


def _chain(order: int, b: float) -> tuple[np.ndarray, np.ndarray]:
    A = np.diag(np.ones(order - 1), 1)
    B = np.zeros((order, 1))
    B[-1, 0] = b
    return A, B


def chain_design(poles: np.ndarray, b: float, loop: str, monic: bool = False) -> LoopDesign:
    """Gains for e^(n) = b u, u = -K [e, e', ..., e^(n-1)] with the requested poles.

    With ``monic=True`` the gains are the monic coefficients (placed for b = 1) and the
    realized eigenvalues are those of the true loop with input gain ``b``.

    Parameters
    ----------
    poles : ndarray of complex, shape (n,)
        Requested closed-loop poles [1/s] (conjugate pairs).
    b : float
        Input gain of the chain (e.g. 1/m [1/kg], 1/J_x [1/(kg m^2)]).
    loop : str
        Name of the loop, for the design record and messages.
    monic : bool
        Place for b = 1 (the ``MONIC`` reading) instead of the true ``b``.

    Returns
    -------
    LoopDesign
        The gains (lowest derivative first; unit: that of u over that of e^(k)) and the requested
        and realized poles.
    """
    order = len(poles)
    b_place = 1.0 if monic else b
    A_true, B_true = _chain(order, b)
    if b_place == 1.0:
        # Ackermann's formula K = e_n^T C^-1 p(A) on a chain of unit-gain integrators: C = [B, AB, ...]
        # is the exchange matrix and p(A) the upper-triangular Toeplitz matrix of the coefficients
        # p = real(poly(poles)), so K = (p_n, ..., p_1), every step of control.acker exact in floating
        # point; the closed loop's eigenvalues are numpy's eigvals, as StateSpace.poles computes them.
        K = np.real(np.poly(poles))[:0:-1].reshape(1, order).astype(float)
        realized = np.sort_complex(np.linalg.eigvals(A_true - B_true @ K).astype(complex))
    else:
        import control  # ~1 s (scipy.signal, matplotlib): only where python-control places the poles

        A, B = _chain(order, b_place)
        K = np.real_if_close(np.atleast_2d(control.acker(A, B, poles)), tol=1e6).astype(float)
        closed = control.ss(A_true - B_true @ K, B_true, np.eye(order), np.zeros((order, 1)))
        realized = np.sort_complex(closed.poles())
    return LoopDesign(
        loop, tuple(complex(z) for z in poles), tuple(complex(z) for z in realized), tuple(float(k) for k in K.ravel())
    )


@dataclass(frozen=True, eq=False)
class SnapGains:
    """Gains of the Snap controller (diagonal gain matrices as vectors).

    Attributes
    ----------
    K_1, K_2, K_3, K_4 : ndarray, shape (3,) or (N, 3)
        Position gains on the jerk [1/s], acceleration [1/s^2], velocity [1/s^3] and
        position [1/s^4] errors, per world axis.
    K_5, K_6 : ndarray, shape () or (N,)
        Yaw gains on the yaw-rate [1/s] and yaw [1/s^2] errors.
    designs : tuple of LoopDesign
        Requested and realized eigenvalues (empty for stacked batches).
    """

    K_1: np.ndarray
    K_2: np.ndarray
    K_3: np.ndarray
    K_4: np.ndarray
    K_5: np.ndarray
    K_6: np.ndarray
    designs: tuple[LoopDesign, ...] = ()

    def __post_init__(self) -> None:
        for name in ("K_1", "K_2", "K_3", "K_4", "K_5", "K_6"):
            arr = np.asarray(getattr(self, name), dtype=float)
            if not np.all(np.isfinite(arr)) or np.any(arr <= 0):
                raise ValueError(f"SnapGains.{name} must be finite and > 0, got {arr}")
            object.__setattr__(self, name, arr)


@dataclass(frozen=True, eq=False)
class MellingerGains:
    """Gains of the Mellinger controller (diagonal gain matrices as vectors).

    Attributes
    ----------
    K_p : ndarray, shape (3,) or (N, 3)
        Gain on the **velocity** error [N s/m] (the paper's naming: K_p multiplies
        r_dot - r_dot_T in F_des; flatctl keeps the paper's symbols).
    K_v : ndarray, shape (3,) or (N, 3)
        Gain on the **position** error [N/m].
    K_R : ndarray, shape (3,) or (N, 3)
        Gain on the attitude error e_R, body axes [N m].
    K_omega : ndarray, shape (3,) or (N, 3)
        Gain on the body-rate error e_omega [N m s].
    designs : tuple of LoopDesign
    """

    K_p: np.ndarray
    K_v: np.ndarray
    K_R: np.ndarray
    K_omega: np.ndarray
    designs: tuple[LoopDesign, ...] = ()

    def __post_init__(self) -> None:
        for name in ("K_p", "K_v", "K_R", "K_omega"):
            arr = np.asarray(getattr(self, name), dtype=float)
            if arr.shape[-1:] != (3,):
                raise ValueError(f"MellingerGains.{name} must have shape (..., 3), got {arr.shape}")
            if not np.all(np.isfinite(arr)) or np.any(arr <= 0):
                raise ValueError(f"MellingerGains.{name} must be finite and > 0, got {arr}")
            object.__setattr__(self, name, arr)


def snap_gains(
    position_poles: Sequence[complex] = PAPER_POLES.snap_position,
    yaw_poles: Sequence[complex] = PAPER_POLES.snap_yaw,
) -> SnapGains:
    """Snap gains placing the 4th-order position and 2nd-order yaw error poles.

    The same poles are used on the three world axes.  Gain conventions coincide for
    the Snap controller (its design model has no m or J).

    Parameters
    ----------
    position_poles : sequence of complex
        Four poles of the position error [1/s].
    yaw_poles : sequence of complex
        Two poles of the yaw error [1/s].

    Returns
    -------
    SnapGains
        K_1 ... K_4 [1/s^4 ... 1/s], K_5, K_6 [1/s, 1/s^2] with their designs.
    """
    pos = validate_poles(position_poles, 4, "Snap position poles")
    yaw = validate_poles(yaw_poles, 2, "Snap yaw poles")
    dp = chain_design(pos, 1.0, "Snap position (each world axis)")
    dy = chain_design(yaw, 1.0, "Snap yaw")
    K4, K3, K2, K1 = dp.gains
    K6, K5 = dy.gains
    return SnapGains(
        K_1=np.full(3, K1),
        K_2=np.full(3, K2),
        K_3=np.full(3, K3),
        K_4=np.full(3, K4),
        K_5=np.asarray(K5),
        K_6=np.asarray(K6),
        designs=(dp, dy),
    )


def cascade_designs(
    position_poles: Sequence[complex],
    attitude_poles: Sequence[complex],
    params: QuadParams | None,
    convention: GainConvention,
    name: str,
) -> tuple[LoopDesign, tuple[LoopDesign, LoopDesign, LoopDesign]]:
    """Designs of a cascaded controller: position (m e'' = F) and attitude (J_i theta'' = tau_i, i = x, y, z).

    The one design of the Mellinger and Lee et al. controllers (their gains differ only in name).

    Parameters
    ----------
    position_poles : 2 poles [1/s], the same on the three world axes
    attitude_poles : 2 poles [1/s], the same on the three body axes
    params : QuadParams or None
        Vehicle model (m, J); None: Table I.
    convention : GainConvention
        PLANT (scaled by m and J_i: the design models realize the requested poles) or MONIC
        (unscaled monic coefficients).
    name : str
        Controller name for the loop labels and messages (e.g. ``"Mellinger"``).

    Returns
    -------
    position : LoopDesign
        Gains (on e, on e') [N/m, N s/m].
    attitude : tuple of 3 LoopDesign
        Gains (on theta, on theta') per body axis [N m, N m s].
    """
    if not isinstance(convention, GainConvention):
        raise TypeError(f"convention must be a GainConvention (PLANT or MONIC), got {convention!r}")
    params = QuadParams() if params is None else params
    pos = validate_poles(position_poles, 2, f"{name} position poles")
    att = validate_poles(attitude_poles, 2, f"{name} attitude poles")
    monic = convention is GainConvention.MONIC
    dp = chain_design(pos, 1.0 / params.m, f"{name} position (each world axis)", monic)
    da = tuple(
        chain_design(att, 1.0 / J, f"{name} attitude, body {axis}", monic)
        for axis, J in zip("xyz", (params.J_x, params.J_y, params.J_z), strict=True)
    )
    return dp, da  # type: ignore[return-value]


def mellinger_gains(
    position_poles: Sequence[complex] = PAPER_POLES.mellinger_position,
    attitude_poles: Sequence[complex] = PAPER_POLES.mellinger_attitude_complex,
    params: QuadParams | None = None,
    convention: GainConvention = GainConvention.PLANT,
) -> MellingerGains:
    """Mellinger gains for the position loop (m e'' = F) and attitude loop (J_i theta'' = tau_i).

    Parameters
    ----------
    position_poles : 2 poles [1/s]
    attitude_poles : 2 poles [1/s] (the same on the three body axes)
    params : QuadParams
        Vehicle model (m, J); default Table I.
    convention : GainConvention
        PLANT (scaled by m and J_i) or MONIC (unscaled monic coefficients).

    Returns
    -------
    MellingerGains
        K_v on the position error and K_p on the velocity error (the paper's naming), K_R, K_omega.
    """
    dp, da = cascade_designs(position_poles, attitude_poles, params, convention, "Mellinger")
    K_v, K_p = dp.gains
    return MellingerGains(
        K_p=np.full(3, K_p),
        K_v=np.full(3, K_v),
        K_R=np.array([d.gains[0] for d in da]),
        K_omega=np.array([d.gains[1] for d in da]),
        designs=(dp, *da),
    )


def stack_gains(gains: Sequence[SnapGains] | Sequence[MellingerGains]):
    """Stack N gain sets into one with a leading batch axis (for pole studies).

    Parameters
    ----------
    gains : sequence of SnapGains or sequence of MellingerGains
        N gain sets of one type.

    Returns
    -------
    SnapGains or MellingerGains
        Every gain array with a leading axis of length N (units unchanged); no designs.
    """
    if not gains:
        raise ValueError("stack_gains: need at least one gain set")
    kind = type(gains[0])
    if not all(type(g) is kind for g in gains):
        raise TypeError("stack_gains: all gain sets must be of the same type")
    names = [n for n in kind.__dataclass_fields__ if n != "designs"]
    return kind(**{n: np.stack([getattr(g, n) for g in gains]) for n in names})
