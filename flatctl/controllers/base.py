"""The controller contract shared by every flatctl controller.

A controller is a small pure step (after the Crazyflie firmware's controllers)::

    command, memory = controller.step(state, reference, memory)

with its gains and vehicle model fixed at construction and its memory (e.g. the Snap
controller's thrust and thrust rate) kept apart, passed in and returned.  It works on
one vehicle (no batch axis) or on N vehicles (a leading axis on every array).

Singular points (zero thrust, undefined heading, ...) do not produce NaN: the command
carries a per-vehicle :class:`ControllerStatus` and a zero command for that vehicle.
Non-finite inputs are bad input and raise ``ValueError``.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from dataclasses import dataclass
from enum import IntEnum
from typing import Any

import numpy as np

from ..trajectories.flat_output import FlatOutput
from ..vehicle.params import ParamArrays, QuadParams, stack_params
from ..vehicle.state import VehicleState

__all__ = ["Command", "Controller", "ControllerStatus"]

# Codes the compiled step kernels write for non-finite inputs; step() raises on them.
NONFINITE_STATE = 100
NONFINITE_REFERENCE = 101
NONFINITE_MEMORY = 102
_NONFINITE_NAMES = {NONFINITE_STATE: "state", NONFINITE_REFERENCE: "reference", NONFINITE_MEMORY: "memory"}


class ControllerStatus(IntEnum):
    """Outcome of a controller step for one vehicle."""

    OK = 0
    #: Snap: stored thrust p <= 0; eq. (proj_2) divides by p.
    ZERO_THRUST = 1
    #: i_B vertical: heading (eq. heading_def) and yaw undefined.
    SINGULAR_HEADING = 2
    #: (k x h) . j_B = 0: denominator of eq. (al_k).
    SINGULAR_YAW_MAP = 3
    #: Mellinger: F_des = 0, so k_B,des (eq. 16) is undefined.
    ZERO_FORCE = 4
    #: Mellinger: denominator of eq. (i_b) is zero.
    SINGULAR_BODY_FRAME = 5
    #: The reference itself is singular (r''_T + g k = 0, or eq. (i_b) singular for R_T).
    SINGULAR_REFERENCE = 6

    @property
    def reason(self) -> str:
        return {
            0: "ok",
            1: "zero thrust (Snap memory p <= 0)",
            2: "singular heading (i_B vertical)",
            3: "eq. (al_k) denominator (k x h) . j_B = 0",
            4: "F_des = 0",
            5: "eq. (i_b) denominator zero",
            6: "reference singular",
        }[int(self)]


@dataclass(frozen=True, eq=False)
class Command:
    """Thrust and body torque a controller asks for.

    Attributes
    ----------
    p : ndarray, shape () or (N,)
        Collective thrust along k_B [N].
    tau : ndarray, shape (3,) or (N, 3)
        Torque in body axes [N m].
    status : ndarray of int8, shape () or (N,)
        :class:`ControllerStatus` code per vehicle.
    """

    p: np.ndarray
    tau: np.ndarray
    status: np.ndarray


class Controller(ABC):
    """Base class: gains and vehicle model fixed at construction."""

    #: Control period Delta t [s] (the paper's 10 ms).
    dt: float
    params: ParamArrays

    @abstractmethod
    def initial_memory(self, n: int) -> Any:
        """Memory for N vehicles at hover (``None`` for a stateless controller)."""

    @abstractmethod
    def _step_batch(self, state: VehicleState, reference: FlatOutput, memory: Any, out_p, out_tau, out_status) -> Any:
        """Batched step on validated, batched inputs; writes the command, returns new memory."""

    def observe_actuation(
        self, memory: Any, p_cmd: np.ndarray, tau_cmd: np.ndarray, p: np.ndarray, tau: np.ndarray
    ) -> Any:
        """Memory update after allocation, from the commanded and the realized (N,) thrust [N] and
        (N, 3) body torque [N m].  Default: unchanged (the controller ignores what the rotors did)."""
        return memory

    def step(self, state: VehicleState, reference: FlatOutput, memory: Any) -> tuple[Command, Any]:
        """One control step.

        Parameters
        ----------
        state : VehicleState
            Measured state, one vehicle or a batch of N.
        reference : FlatOutput
            Reference flat outputs at the current time, leading shape () or (N,).
        memory
            The controller's memory from :meth:`initial_memory` or the previous step.

        Returns
        -------
        command : Command
        memory
            The memory for the next step.
        """
        single = state.batch_shape == ()
        bstate = state.batched()
        n = bstate.n
        if reference.shape == (n,):
            ref = reference
        elif reference.shape == ():
            ref = reference[None].broadcast_to((n,))
        else:
            raise ValueError(f"reference has leading shape {reference.shape}; expected () or ({n},)")
        out_p = np.empty(n)
        out_tau = np.empty((n, 3))
        out_status = np.empty(n, dtype=np.int8)
        new_memory = self._step_batch(bstate, ref, memory, out_p, out_tau, out_status)
        worst = int(out_status[0]) if n == 1 else int(out_status.max())
        if worst >= NONFINITE_STATE:
            bad = np.flatnonzero(out_status >= NONFINITE_STATE)
            raise ValueError(
                f"{_NONFINITE_NAMES[worst]} is not finite for vehicle(s) {bad.tolist()[:10]}; "
                "every entry of the state, reference and memory must be a finite float"
            )
        if single:
            cmd = Command(out_p[0], out_tau[0], out_status[0])
        else:
            cmd = Command(out_p, out_tau, out_status)
        return cmd, new_memory


class StatelessController(Controller):
    """Base of memoryless controllers with one compiled kernel (Mellinger, Lee).

    The kernel has the signature ``kernel(r, r_dot, R, omega, r_T, r_dot_T, r_ddot_T, r_dddot_T,
    r_ddddot_T, psi_T, psi_dot_T, psi_ddot_T, G, M, out_p, out_tau, out_status)`` with ``G`` the
    gain table and ``M`` the model table (:func:`model_table`), each with 1 row (shared) or N.
    """

    _kernel = None  # staticmethod(compiled kernel), set by subclasses
    _gains_type: type = object  # the gains dataclass of the subclass
    _gain_fields: tuple[str, ...] = ()  # its fields, in the kernel's column order

    def __init__(self, gains, params, dt: float = 0.01) -> None:
        import math

        if not (math.isfinite(dt) and dt > 0):
            raise ValueError(f"dt must be finite and > 0 s (allowed range (0, inf)), got {dt!r}")
        self.params = model_arrays(params)
        if gains is None:
            gains = self._default_gains(params if isinstance(params, QuadParams) else QuadParams())
        if not isinstance(gains, self._gains_type):
            raise TypeError(f"gains must be {self._gains_type.__name__}, got {type(gains).__name__}")
        self.gains = gains
        self.dt = float(dt)
        self._G = np.ascontiguousarray(
            np.concatenate([np.atleast_2d(getattr(gains, f)) for f in self._gain_fields], axis=1)
        )
        self._M = model_table(self.params)

    def _default_gains(self, params: QuadParams):
        raise NotImplementedError

    @property
    def _gains_name(self) -> str:
        return self._gains_type.__name__

    def initial_memory(self, n: int) -> None:
        """A stateless controller has no memory."""
        return None

    def _step_batch(self, state: VehicleState, reference: FlatOutput, memory: None, out_p, out_tau, out_status) -> None:
        n = state.n
        check_rows(self._G, n, self._gains_name)
        check_rows(self._M, n, "params")
        self._kernel(
            state.r,
            state.r_dot,
            state.R,
            state.omega,
            reference.r,
            reference.r_dot,
            reference.r_ddot,
            reference.r_dddot,
            reference.r_ddddot,
            reference.psi,
            reference.psi_dot,
            reference.psi_ddot,
            self._G,
            self._M,
            out_p,
            out_tau,
            out_status,
        )
        return None


def model_arrays(params: QuadParams | ParamArrays | list[QuadParams] | tuple[QuadParams, ...]) -> ParamArrays:
    """Vehicle model as :class:`ParamArrays` (length 1 broadcasts to any batch)."""
    if isinstance(params, ParamArrays):
        return params
    if isinstance(params, QuadParams):
        return stack_params(params, 1)
    return stack_params(list(params), len(params))


def check_rows(arr: np.ndarray, n: int, name: str) -> None:
    """A per-vehicle table (rows: 1 shared by all, or n) must fit a batch of n vehicles."""
    if arr.shape[0] not in (1, n):
        raise ValueError(f"{name} is set for {arr.shape[0]} vehicles but the state has {n}")


def model_table(params: ParamArrays) -> np.ndarray:
    """Contiguous (rows, 8) table [m, g, J_x, J_y, J_z, k_F, k_M, L] for the compiled kernels."""
    cols = [params.m, params.g, params.J_x, params.J_y, params.J_z, params.k_F, params.k_M, params.L]
    return np.ascontiguousarray(np.stack(cols, axis=1))
