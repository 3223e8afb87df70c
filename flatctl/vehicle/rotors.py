"""Rotor mixing (eq. rotors), rotor limits and control allocation.

The mixer is the generated one of the vehicle's rotor layout (:attr:`QuadParams.layout`: the
paper's "+" or the "x" of the published vehicles, ``derivations/model.py``).  On the "+" layout
rotor i produces thrust ``k_F u_i`` along k_B and drag torque ``-+k_M u_i`` about k_B,
where ``u_i = s_i |s_i|`` is the *signed squared speed*.  A unidirectional rotor (the
paper's) has ``u_i in [0, s_max^2]``; a bidirectional one (the paper's future-work
vehicle) has ``u_i in [-s_max^2, s_max^2]``.  The bounds come from
:class:`~flatctl.vehicle.params.QuadParams` (``s_max``, ``bidirectional``).

An *allocator* maps a commanded thrust and body torque to realizable rotor speeds and
reports what they deliver.  :class:`Clamp` is the paper's: clip each squared speed to
its bounds.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from dataclasses import dataclass
from enum import IntEnum

import numpy as np

from .. import _jit, kernels
from .params import ParamArrays, QuadParams, stack_params

__all__ = [
    "AllocationKind",
    "AllocationResult",
    "Allocator",
    "Clamp",
    "CompiledAllocation",
    "CompiledAllocator",
    "mix",
    "rotor_speeds",
    "unmix",
]


def _suffix(params: QuadParams) -> str:
    """Generated-kernel suffix of the vehicle's layout ("" for "+", "_x" for "x")."""
    return "" if params.layout == "+" else "_x"


def mix(u: np.ndarray, params: QuadParams) -> tuple[np.ndarray, np.ndarray]:
    """Eq. (rotors) of ``params.layout``: thrust [N] and body torque [N m] from signed squared speeds.

    Parameters
    ----------
    u : array_like, shape (..., 4)
        Signed squared rotor speeds ``s_i |s_i|`` [rad^2/s^2].
    params : QuadParams
        The rotor model: ``k_F`` [N s^2], ``k_M`` [N m s^2], arm length ``L`` [m] and
        ``layout`` ("+" or "x").

    Returns
    -------
    p : ndarray, shape (...)
        Collective thrust along k_B [N].
    tau : ndarray, shape (..., 3)
        Body torque (body frame, ``R^T tau`` of the paper's eq. (rotors)) [N m].

    Raises
    ------
    ValueError
        ``u``'s last axis is not of length 4.
    """
    u = np.asarray(u, dtype=float)
    if u.shape[-1:] != (4,):
        raise ValueError(f"mix: u must have shape (..., 4), got {u.shape}")
    p, tx, ty, tz = kernels.get("mixer" + _suffix(params))(
        u[..., 0], u[..., 1], u[..., 2], u[..., 3], params.k_F, params.k_M, params.L
    )
    return np.asarray(p, dtype=float), np.stack(np.broadcast_arrays(tx, ty, tz), -1)


def unmix(p: np.ndarray, tau: np.ndarray, params: QuadParams) -> np.ndarray:
    """Inverse of eq. (rotors) of ``params.layout``: signed squared speeds ``(..., 4)`` for thrust and body torque.

    The exact inverse of :func:`mix`, without rotor limits (the result may be negative or
    exceed ``s_max^2``; an :class:`Allocator` applies the bounds).

    Parameters
    ----------
    p : array_like, shape (...)
        Collective thrust along k_B [N].
    tau : array_like, shape (..., 3)
        Body torque (body frame) [N m].
    params : QuadParams
        The rotor model: ``k_F`` [N s^2], ``k_M`` [N m s^2], ``L`` [m], ``layout``.

    Returns
    -------
    ndarray, shape (..., 4)
        Signed squared rotor speeds ``s_i |s_i|`` [rad^2/s^2] (``p``, ``tau`` broadcast).

    Raises
    ------
    ValueError
        ``tau``'s last axis is not of length 3.
    """
    p = np.asarray(p, dtype=float)
    tau = np.asarray(tau, dtype=float)
    if tau.shape[-1:] != (3,):
        raise ValueError(f"unmix: tau must have shape (..., 3), got {tau.shape}")
    u = kernels.get("mixer_inverse" + _suffix(params))(
        p, tau[..., 0], tau[..., 1], tau[..., 2], params.k_F, params.k_M, params.L
    )
    return np.stack(np.broadcast_arrays(*u), -1)


def rotor_speeds(u: np.ndarray) -> np.ndarray:
    """Rotor speeds ``s = sign(u) sqrt(|u|)`` [rad/s] from signed squared speeds.

    Parameters
    ----------
    u : array_like
        Signed squared rotor speeds ``s_i |s_i|`` [rad^2/s^2], any shape.

    Returns
    -------
    ndarray
        Signed rotor speeds [rad/s], same shape (negative: a reversed bidirectional rotor).
    """
    u = np.asarray(u, dtype=float)
    return np.sign(u) * np.sqrt(np.abs(u))


@dataclass(frozen=True, eq=False)
class AllocationResult:
    """What an allocator decided for N vehicles.

    Attributes
    ----------
    u_requested : ndarray, shape (N, 4)
        Signed squared speeds that would realize the command exactly [rad^2/s^2].
    u : ndarray, shape (N, 4)
        Realized signed squared speeds, within the rotor bounds [rad^2/s^2].
    s : ndarray, shape (N, 4)
        Realized rotor speeds [rad/s].
    p : ndarray, shape (N,)
        Realized collective thrust [N].
    tau : ndarray, shape (N, 3)
        Realized body torque [N m].
    saturated : ndarray of bool, shape (N, 4)
        True where rotor i sits on a bound it was pushed against.
    """

    u_requested: np.ndarray
    u: np.ndarray
    s: np.ndarray
    p: np.ndarray
    tau: np.ndarray
    saturated: np.ndarray


class Allocator(ABC):
    """Maps commanded (thrust, body torque) to rotor speeds within their bounds.

    Subclasses implement :meth:`allocate_into`, a batched kernel writing into
    preallocated arrays (the simulator's hot path).  :meth:`allocate` is the
    convenient, allocating front end.
    """

    name: str = "allocator"

    @abstractmethod
    def allocate_into(
        self,
        p: np.ndarray,
        tau: np.ndarray,
        params: ParamArrays,
        u_requested: np.ndarray,
        u: np.ndarray,
        p_out: np.ndarray,
        tau_out: np.ndarray,
        saturated: np.ndarray,
    ) -> None:
        """Allocate for N vehicles: inputs (N,), (N, 3); outputs (N, 4), (N, 4), (N,), (N, 3), (N, 4)."""

    def allocate(self, p: np.ndarray, tau: np.ndarray, params: QuadParams | ParamArrays) -> AllocationResult:
        """Allocate a commanded thrust ``p`` (N,) [N] and body torque ``tau`` (N, 3) [N m]."""
        p = np.atleast_1d(np.asarray(p, dtype=float))
        tau = np.atleast_2d(np.asarray(tau, dtype=float))
        n = p.shape[0]
        if tau.shape != (n, 3):
            raise ValueError(f"allocate: tau must have shape ({n}, 3), got {tau.shape}")
        if not (np.all(np.isfinite(p)) and np.all(np.isfinite(tau))):
            raise ValueError("allocate: thrust p and torque tau must be finite")
        pa = params if isinstance(params, ParamArrays) else stack_params(params, n)
        u_req = np.empty((n, 4))
        u = np.empty((n, 4))
        p_out = np.empty(n)
        tau_out = np.empty((n, 3))
        sat = np.empty((n, 4), dtype=np.bool_)
        self.allocate_into(p, tau, pa, u_req, u, p_out, tau_out, sat)
        return AllocationResult(u_req, u, rotor_speeds(u), p_out, tau_out, sat)


class AllocationKind(IntEnum):
    """Which built-in allocation kernel a :class:`CompiledAllocation` runs (the compiled loop's switch)."""

    #: :class:`Clamp`.
    CLAMP = 0
    #: :class:`flatctl.vehicle.allocation.TorquePriority` (option: yaw over thrust, 0/1).
    TORQUE_PRIORITY = 1
    #: :class:`flatctl.vehicle.allocation.BoundedLeastSquares` (options: the 4 weights).
    LEAST_SQUARES = 2


@dataclass(frozen=True, eq=False)
class CompiledAllocation:
    """An allocator as data for the simulator's compiled loop (same arithmetic as ``allocate_into``).

    Attributes
    ----------
    kind : AllocationKind
        The kernel.
    options : ndarray, shape (k,)
        Its settings as floats [-] (flags 0/1, weights).
    """

    kind: AllocationKind
    options: np.ndarray


class CompiledAllocator(Allocator):
    """An allocator the simulator can run inside its compiled loop (:meth:`compiled_allocation`)."""

    @abstractmethod
    def compiled_allocation(self) -> CompiledAllocation | None:
        """The allocation as kernel and options, or None when it cannot be compiled.

        Returns
        -------
        CompiledAllocation or None
            None (the simulator then runs its Python loop) e.g. for a subclass that overrides
            :meth:`~Allocator.allocate_into`.
        """


@_jit.njit
def _clamp_kernel(p, tau, k_F, k_M, L, layout, u_min, u_max, u_req, u, p_out, tau_out, sat):
    for n in range(p.shape[0]):
        r = _jit.mixer_inverse_of(layout[n], p[n], tau[n, 0], tau[n, 1], tau[n, 2], k_F[n], k_M[n], L[n])
        for i in range(4):
            u_req[n, i] = r[i]
            lo = u_min[n]
            hi = u_max[n]
            if r[i] < lo:
                u[n, i] = lo
                sat[n, i] = True
            elif r[i] > hi:
                u[n, i] = hi
                sat[n, i] = True
            else:
                u[n, i] = r[i]
                sat[n, i] = False
        w = _jit.mixer_of(layout[n], u[n, 0], u[n, 1], u[n, 2], u[n, 3], k_F[n], k_M[n], L[n])
        p_out[n] = w[0]
        tau_out[n, 0] = w[1]
        tau_out[n, 1] = w[2]
        tau_out[n, 2] = w[3]


@dataclass(frozen=True)
class Clamp(CompiledAllocator):
    """The paper's allocation: solve eq. (rotors) exactly, then clip each signed squared
    speed to ``[u_min, u_max]`` (``[0, s_max^2]``, or ``[-s_max^2, s_max^2]`` for
    bidirectional rotors).  Thrust and torque are what the clipped speeds deliver.

    Attributes
    ----------
    name : str
        ``"clamp"``: the allocator's name in reports and specs.
    """

    name: str = "clamp"

    def allocate_into(self, p, tau, params, u_requested, u, p_out, tau_out, saturated) -> None:
        _clamp_kernel(
            p,
            tau,
            params.k_F,
            params.k_M,
            params.L,
            params.layout,
            params.u_min,
            params.u_max,
            u_requested,
            u,
            p_out,
            tau_out,
            saturated,
        )

    def compiled_allocation(self) -> CompiledAllocation | None:
        """The clamp for the compiled loop (see :meth:`CompiledAllocator.compiled_allocation`).

        Returns
        -------
        CompiledAllocation or None
            :attr:`AllocationKind.CLAMP`; None for a subclass that overrides ``allocate_into``.
        """
        if type(self).allocate_into is not Clamp.allocate_into:
            return None
        return CompiledAllocation(AllocationKind.CLAMP, np.zeros(1))


#: The clamp's batched kernel, for the simulator's compiled loop.
clamp_kernel = _clamp_kernel
