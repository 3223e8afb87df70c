"""The controller contract shared by every flatctl controller.

A controller is a small pure step (after the Crazyflie firmware's controllers)::

    command, memory = controller.step(state, reference, memory)

with its gains and vehicle model fixed at construction and its memory (e.g. the Snap
controller's thrust and thrust rate) kept apart, passed in and returned.  It works on
one vehicle (no batch axis) or on N vehicles (a leading axis on every array).

Singular points (zero thrust, undefined heading, ...) do not produce NaN: the command
carries a per-vehicle :class:`ControllerStatus` and a zero command for that vehicle.
Non-finite inputs are bad input: :meth:`Controller.step` raises ``ValueError`` on them, while
the batched :meth:`Controller.step_into` reports them as statuses (``NONFINITE_*``).

Writing a controller
--------------------
Subclass :class:`Controller` and implement :meth:`~Controller.initial_memory` and
:meth:`~Controller.step_into` (numpy or numba, on a batch of N vehicles); set ``dt`` and
``params`` (:func:`model_arrays`) in ``__init__``.  The simulator calls only
:meth:`~Controller.step_into`, :meth:`~Controller.initial_memory` and
:meth:`~Controller.observe_actuation`; ``step`` then works on one vehicle or a batch for free.
``tests/test_custom_controller.py`` flies such a controller (a PD law on position with the
flat-output map's attitude) in ``simulate`` and in a pole study.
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

__all__ = [
    "Command",
    "CompiledController",
    "CompiledLaw",
    "CompiledStep",
    "Controller",
    "ControllerStatus",
    "check_rows",
    "model_arrays",
    "model_table",
]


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
    #: An entry of the measured state is not finite (bad input, not a singular point).
    NONFINITE_STATE = 100
    #: An entry of the reference is not finite.
    NONFINITE_REFERENCE = 101
    #: An entry of the controller's memory is not finite.
    NONFINITE_MEMORY = 102

    @property
    def reason(self) -> str:
        """What the status means, in a few words."""
        return _REASONS[self]

    @property
    def nonfinite_input(self) -> bool:
        """True for the codes of non-finite inputs (>= 100)."""
        return self.value >= 100


_REASONS = {
    ControllerStatus.OK: "ok",
    ControllerStatus.ZERO_THRUST: "zero thrust (Snap memory p <= 0)",
    ControllerStatus.SINGULAR_HEADING: "singular heading (i_B vertical)",
    ControllerStatus.SINGULAR_YAW_MAP: "eq. (al_k) denominator (k x h) . j_B = 0",
    ControllerStatus.ZERO_FORCE: "F_des = 0",
    ControllerStatus.SINGULAR_BODY_FRAME: "eq. (i_b) denominator zero",
    ControllerStatus.SINGULAR_REFERENCE: "reference singular",
    ControllerStatus.NONFINITE_STATE: "non-finite state",
    ControllerStatus.NONFINITE_REFERENCE: "non-finite reference",
    ControllerStatus.NONFINITE_MEMORY: "non-finite controller memory",
}

# Integer codes for the compiled kernels (numba compares ints).
NONFINITE_STATE = int(ControllerStatus.NONFINITE_STATE)
NONFINITE_REFERENCE = int(ControllerStatus.NONFINITE_REFERENCE)
NONFINITE_MEMORY = int(ControllerStatus.NONFINITE_MEMORY)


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

    @classmethod
    def empty(cls, n: int) -> Command:
        """A command for N vehicles to be filled by :meth:`Controller.step_into`."""
        return cls(np.empty(n), np.empty((n, 3)), np.empty(n, dtype=np.int8))


class Controller(ABC):
    """Base class of every controller: gains and vehicle model fixed at construction.

    Attributes
    ----------
    dt : float
        Control period Delta t [s] (the paper's 10 ms); the simulator checks it against its own.
    params : ParamArrays
        The controller's vehicle model (one row shared, or one per vehicle); see :func:`model_arrays`.
    """

    dt: float
    params: ParamArrays

    @abstractmethod
    def initial_memory(self, n: int) -> Any:
        """Memory for N vehicles at hover (``None`` for a stateless controller)."""

    @abstractmethod
    def step_into(self, state: VehicleState, reference: FlatOutput, memory: Any, out: Command) -> Any:
        """One batched step on N vehicles: write the command into ``out``, return the new memory.

        Parameters
        ----------
        state : VehicleState
            Measured state with batch shape (N,) (finite is not guaranteed: report a
            non-finite input as ``ControllerStatus.NONFINITE_STATE``, never raise for it).
        reference : FlatOutput
            Reference flat outputs at the current instant, shape (N,).
        memory
            The memory of the previous step (or of :meth:`initial_memory`).
        out : Command
            Preallocated arrays, ``p`` (N,) [N], ``tau`` (N, 3) [N m, body axes], ``status``
            (N,) int8, to fill for every vehicle (a zero command where the status is not OK).

        Returns
        -------
        memory
            The memory for the next step (the input must not be modified in place).
        """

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
        out = Command.empty(n)
        new_memory = self.step_into(bstate, ref, memory, out)
        worst = int(out.status[0]) if n == 1 else int(out.status.max())
        if worst >= NONFINITE_STATE:
            bad = np.flatnonzero(out.status >= NONFINITE_STATE)
            what = ControllerStatus(worst).name.removeprefix("NONFINITE_").lower()
            raise ValueError(
                f"{what} is not finite for vehicle(s) {bad.tolist()[:10]}; "
                "every entry of the state, reference and memory must be a finite float"
            )
        if single:
            return Command(out.p[0], out.tau[0], out.status[0]), new_memory
        return out, new_memory


class CompiledLaw(IntEnum):
    """Which built-in batched kernel a :class:`CompiledStep` runs (the compiled loop's switch)."""

    #: ``flatctl.controllers.snap.snap_step_kernel`` (memory p, p').
    SNAP = 0
    #: ``flatctl.controllers.mellinger.mellinger_step_kernel`` (no memory).
    MELLINGER = 1
    #: ``flatctl.controllers.lee.lee_step_kernel`` (no memory).
    LEE = 2


@dataclass(frozen=True, eq=False)
class CompiledStep:
    """A controller's batched step as data for the simulator's compiled loop.

    The loop (:mod:`flatctl.simulation.compiled`) calls the kernel ``law`` names with these tables
    on blocks of vehicles; the arithmetic is that of :meth:`Controller.step_into` and
    :meth:`Controller.observe_actuation`, so both paths give the same bytes.

    Attributes
    ----------
    law : CompiledLaw
        The kernel.
    gains : ndarray, shape (1 or N, n_gains)
        Gain table in the kernel's column order [units of each gain].
    model : ndarray, shape (1 or N, 8)
        Model table (:func:`model_table`) [kg, m/s^2, kg m^2, N s^2/rad^2, N m s^2/rad^2, m].
    options : ndarray, shape (k,)
        Scalar settings of the law as floats [s for a period, flags 0/1].
    memory : ndarray, shape (n_memory, N)
        Initial memory, one row per memory field (e.g. Snap's p [N] and p' [N/s]).
    """

    law: CompiledLaw
    gains: np.ndarray
    model: np.ndarray
    options: np.ndarray
    memory: np.ndarray


class CompiledController(Controller):
    """A controller whose step the simulator can run inside its compiled loop.

    Subclasses implement :meth:`compiled_step`; the simulator uses it (instead of calling
    :meth:`Controller.step_into` from Python at every control step) with the built-in plant,
    a compiled allocator and no plant effects.
    """

    @abstractmethod
    def compiled_step(self, n: int) -> CompiledStep | None:
        """The step of N vehicles as kernel and tables, or None when it cannot be compiled.

        Parameters
        ----------
        n : int
            Number of vehicles N.

        Returns
        -------
        CompiledStep or None
            None (the simulator then runs its Python loop) e.g. for a subclass that overrides
            :meth:`~Controller.step_into` or :meth:`~Controller.observe_actuation`.
        """

    def _overrides(self, base: type, *names: str) -> bool:
        """True if the class of ``self`` redefines one of ``names`` of ``base`` (then not compiled)."""
        return any(getattr(type(self), name) is not getattr(base, name) for name in names)


class StatelessController(CompiledController):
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

    def step_into(self, state: VehicleState, reference: FlatOutput, memory: None, out: Command) -> None:
        """Batched step (see :meth:`Controller.step_into`); the compiled kernel fills ``out``."""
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
            out.p,
            out.tau,
            out.status,
        )
        return None

    def compiled_step(self, n: int) -> CompiledStep | None:
        """The step of N vehicles for the compiled loop (see :meth:`CompiledController.compiled_step`).

        Parameters
        ----------
        n : int
            Number of vehicles N.

        Returns
        -------
        CompiledStep or None
            The kernel of the subclass (``_compiled_law``) with the gain and model tables; None if
            a subclass overrides the step.
        """
        law = getattr(type(self), "_compiled_law", None)
        if law is None or self._overrides(StatelessController, "step_into", "observe_actuation", "initial_memory"):
            return None
        check_rows(self._G, n, self._gains_name)
        check_rows(self._M, n, "params")
        return CompiledStep(law, self._G, self._M, np.zeros(1), np.zeros((0, n)))


def model_arrays(params: QuadParams | ParamArrays | list[QuadParams] | tuple[QuadParams, ...]) -> ParamArrays:
    """Vehicle model as :class:`~flatctl.vehicle.ParamArrays` (length 1 broadcasts to any batch).

    Parameters
    ----------
    params : QuadParams, ParamArrays, or sequence of QuadParams
        One vehicle, or one per vehicle of a batch.

    Returns
    -------
    ParamArrays
        One row per vehicle (or one row shared by all).
    """
    if isinstance(params, ParamArrays):
        return params
    if isinstance(params, QuadParams):
        return stack_params(params, 1)
    return stack_params(list(params), len(params))


def check_rows(arr: np.ndarray, n: int, name: str) -> None:
    """A per-vehicle table (rows: 1 shared by all, or n) must fit a batch of n vehicles.

    Parameters
    ----------
    arr : ndarray, shape (rows, ...)
        The table (gains, parameters) [the unit of its entries].
    n : int
        Number of vehicles of the batch.
    name : str
        The table's name, for the message.

    Raises
    ------
    ValueError
        If ``rows`` is neither 1 nor ``n``.
    """
    if arr.shape[0] not in (1, n):
        raise ValueError(f"{name} is set for {arr.shape[0]} vehicles but the state has {n}")


def model_table(params: ParamArrays) -> np.ndarray:
    """Contiguous table of the model for the compiled kernels.

    Parameters
    ----------
    params : ParamArrays
        The vehicles.

    Returns
    -------
    ndarray, shape (rows, 8)
        Columns m [kg], g [m/s^2], J_x, J_y, J_z [kg m^2], k_F [N s^2/rad^2], k_M [N m s^2/rad^2], L [m].
    """
    cols = [params.m, params.g, params.J_x, params.J_y, params.J_z, params.k_F, params.k_M, params.L]
    return np.ascontiguousarray(np.stack(cols, axis=1))
