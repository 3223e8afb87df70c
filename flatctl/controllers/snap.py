"""The Snap controller (paper section "Snap controller"), rotation-matrix form.

Per control step (period Delta t), for each vehicle:

1. r'' and r''' from the stored thrust p and thrust rate p' with the measured R and
   omega (eqs. after "Snap position controller"; generated kernel
   ``acceleration_jerk``).
2. Snap position law: r''''_des = [r''''_T] - K_1 (r''' - r'''_T) - K_2 (r'' - r''_T)
   - K_3 (r' - r'_T) - K_4 (r - r_T).
3. psi (eq. atan) and psi_dot (Snap yaw controller; kernel ``yaw_and_rate``);
   yaw law psi''_des = [psi''_T] - K_5 (psi_dot - psi_dot_T) - K_6 wrap(psi - psi_T).
4. Snap map, eq. (proj_2) with alpha_k of eq. (al_k): p''_des and alpha_des, and the
   body torque tau_B = J alpha_des + omega x J omega (eq. rotational; kernel
   ``snap_map``).
5. p'' integrated twice over the step: p <- p + p' dt + p'' dt^2 / 2, p' <- p' + p'' dt.
   The integrated p is commanded and held over the next step (zero-order hold); p and
   p' are the controller's memory (start at hover: p = m g, p' = 0).  The held thrust is,
   by default, the integrated p at the end of the step (the paper's "integrates p''_des
   twice to get desired thrust p_des"); with ``SnapLaw(midpoint_hold=True)`` it is p at
   the middle of the step, p + p' dt/2 + p'' dt^2/8 (the interval average to second
   order), which removes the half-step lead of the held thrust.

Where flatctl differs from the paper (see ``reports/derivations/README.md``):

* the paper's r''' has a sign error (``- p omega x k_B``; derived ``+``);
* the paper's laws omit the reference's own snap r''''_T and yaw acceleration psi''_T,
  so the placed poles would not govern the error;
* the yaw error is wrapped to (-pi, pi] (the paper is silent).

:class:`SnapLaw` selects each item; ``SnapLaw.PAPER`` is the law exactly as
printed, ``SnapLaw.CORRECTED`` (default) the derived one.

Anti-windup (flatctl's option; the paper has none).  p and p' are integrated open
loop from p''_des: when the rotors saturate, the thrust actually delivered differs from
the stored p, and the model-based r'' and r''' of step 1 drift from the vehicle's.
:class:`SnapAntiWindup` selects a re-synchronization after allocation (the simulator's
``observe_actuation`` hook), applied only to vehicles whose delivered thrust differs
from the commanded one by more than ``ANTIWINDUP_RTOL`` (so an unsaturated run is
bit-identical to one without anti-windup):

* ``NONE`` (default, the paper's): the memory keeps the commanded p and p';
* ``THRUST``: p <- p_delivered, p' kept;
* ``THRUST_AND_RATE``: p <- p_delivered and p' <- the rate the controller's own
  integration rule (step 5) ends with when it lands on the delivered thrust: with
  p_delivered = p_k + p'_k dt + p''_d dt^2 / 2 and p'_{k+1} = p'_k + p''_d dt,
  p' <- p'_cmd + 2 (p_delivered - p_cmd) / dt.

The torque needs no re-synchronization: the Snap law reads the attitude and body rates
from the measured state, so what the rotors delivered reaches it through the plant.

Steps 1-5 are generated from one symbolic definition (``derivations/control_laws.py``,
``snap_law``, with the :class:`SnapLaw` options as arguments); this module holds the batch
loop around it (input checks, statuses, memory) and the anti-windup.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from enum import Enum

import numpy as np

from .. import _jit
from .._generated.control_laws import HEADING_EPS, THRUST_EPS, YAW_MAP_EPS
from ..trajectories.flat_output import FlatOutput
from ..vehicle.params import ParamArrays, QuadParams
from ..vehicle.state import VehicleState
from ._common import GRAVITY, J_X, J_Y, J_Z, MASS, columns3, gain_columns, gain_table, input_status, row3
from .base import (
    NONFINITE_MEMORY,
    Command,
    CompiledController,
    CompiledLaw,
    CompiledStep,
    ControllerStatus,
    check_rows,
    model_arrays,
    model_table,
)
from .gains import SnapGains, snap_gains

__all__ = ["ANTIWINDUP_RTOL", "SnapAntiWindup", "SnapController", "SnapLaw", "SnapMemory"]

_OK = int(ControllerStatus.OK)
_ZERO_THRUST = int(ControllerStatus.ZERO_THRUST)
_SING_HEADING = int(ControllerStatus.SINGULAR_HEADING)
_SING_YAW_MAP = int(ControllerStatus.SINGULAR_YAW_MAP)

# Thresholds of the singularity tests (generated with the law; THRUST_EPS is relative to m g):
# THRUST_EPS, HEADING_EPS, YAW_MAP_EPS (imported above).
#: First column of each gain in the gain table (the generated law's order).
_COL = gain_columns("snap")
_K_1, _K_2, _K_3, _K_4, _K_5, _K_6 = (_COL[f"K_{k}"] for k in range(1, 7))
#: Anti-windup acts where |p_delivered - p_cmd| > ANTIWINDUP_RTOL max(|p_cmd|, m g) [-]: far
#: above the rounding of mix(unmix(p)) (a few ulps), far below any physical effect.
ANTIWINDUP_RTOL = 1e-9


class SnapAntiWindup(Enum):
    """Re-synchronization of the Snap memory with the delivered thrust (module docstring)."""

    #: No anti-windup: the memory keeps the commanded thrust and rate (the paper's).
    NONE = "none"
    #: Stored thrust p <- delivered thrust; thrust rate p' kept.
    THRUST = "thrust"
    #: p <- delivered thrust, p' <- back-calculated rate p'_cmd + 2 (p_delivered - p_cmd) / dt.
    THRUST_AND_RATE = "thrust-and-rate"


@dataclass(frozen=True)
class SnapLaw:
    """Which form of the Snap law to run.

    Attributes
    ----------
    snap_feedforward : bool
        Add the reference's snap r''''_T to r''''_des (derived; the paper omits it).
    yaw_feedforward : bool
        Add the reference's psi''_T to psi''_des (derived; the paper omits it).
    jerk_sign_as_printed : bool
        Use the paper's printed r''' = (p' k_B - p omega x k_B)/m (a sign error) instead
        of the derived ``+``.
    midpoint_hold : bool
        Hold the thrust of the middle of the control step instead of its end (the paper is
        silent; see the module docstring).
    """

    snap_feedforward: bool = True
    yaw_feedforward: bool = True
    jerk_sign_as_printed: bool = False
    midpoint_hold: bool = False

    @property
    def label(self) -> str:
        if self == SnapLaw.CORRECTED:
            return "corrected"
        if self == SnapLaw.PAPER:
            return "paper"
        if self == SnapLaw.PAPER_FIXED_SIGN:
            return "paper, jerk sign fixed"
        parts = []
        if self.snap_feedforward and self.yaw_feedforward and not self.jerk_sign_as_printed:
            parts.append("corrected")
        if not self.snap_feedforward:
            parts.append("no snap feedforward")
        if not self.yaw_feedforward:
            parts.append("no yaw feedforward")
        if self.jerk_sign_as_printed:
            parts.append("printed jerk sign")
        if self.midpoint_hold:
            parts.append("midpoint hold")
        return ", ".join(parts)


SnapLaw.CORRECTED = SnapLaw()  # type: ignore[attr-defined]
SnapLaw.PAPER = SnapLaw(snap_feedforward=False, yaw_feedforward=False, jerk_sign_as_printed=True)  # type: ignore[attr-defined]
#: The paper's laws (no feedforward) with the derived jerk sign: what an
#: implementation that fixed only the sign error would run.
SnapLaw.PAPER_FIXED_SIGN = SnapLaw(snap_feedforward=False, yaw_feedforward=False)  # type: ignore[attr-defined]


@dataclass(frozen=True, eq=False)
class SnapMemory:
    """The Snap controller's memory.

    Attributes
    ----------
    p : ndarray, shape (N,)
        Stored collective thrust (the thrust being applied) [N].
    p_dot : ndarray, shape (N,)
        Stored thrust rate [N/s].
    """

    p: np.ndarray
    p_dot: np.ndarray


@_jit.njit
def snap_step_kernel(
    r,
    v,
    R,
    w,
    rT,
    vT,
    aT,
    jT,
    sT,
    psiT,
    psidT,
    psiddT,
    p_mem,
    pd_mem,
    G,
    M,
    dt,
    ff_snap,
    ff_yaw,
    printed_jerk,
    midpoint,
    out_p,
    out_tau,
    out_status,
    new_p,
    new_pd,
):
    """Batched Snap step over N vehicles: input checks, the generated law, its statuses.

    G : (1 or N, 14) gain table (columns ``gain_columns("snap")``); M : (1 or N, 8) model table
    (``_common.MODEL_COLUMNS``).  A table with one row is shared by every vehicle.  A vehicle
    at a singular point gets a zero command and keeps its memory.
    """
    for n in range(r.shape[0]):
        gi = n if G.shape[0] > 1 else 0
        mi = n if M.shape[0] > 1 else 0
        out_p[n] = 0.0
        out_tau[n, 0] = 0.0
        out_tau[n, 1] = 0.0
        out_tau[n, 2] = 0.0
        new_p[n] = p_mem[n]
        new_pd[n] = pd_mem[n]
        code = input_status(n, r, v, R, w, rT, vT, aT, jT, sT, psiT, psidT, psiddT)
        if code != _OK:
            out_status[n] = code
            continue
        p = p_mem[n]
        pd = pd_mem[n]
        if not (math.isfinite(p) and math.isfinite(pd)):
            out_status[n] = NONFINITE_MEMORY
            continue
        if not (p > THRUST_EPS * M[mi, MASS] * M[mi, GRAVITY]):
            out_status[n] = _ZERO_THRUST
            continue
        law = _jit.snap_law(
            row3(r, n),
            row3(v, n),
            R[n],
            row3(w, n),
            row3(rT, n),
            row3(vT, n),
            row3(aT, n),
            row3(jT, n),
            row3(sT, n),
            psiT[n],
            psidT[n],
            psiddT[n],
            p,
            pd,
            columns3(G, gi, _K_1),
            columns3(G, gi, _K_2),
            columns3(G, gi, _K_3),
            columns3(G, gi, _K_4),
            G[gi, _K_5],
            G[gi, _K_6],
            M[mi, MASS],
            M[mi, GRAVITY],
            M[mi, J_X],
            M[mi, J_Y],
            M[mi, J_Z],
            dt,
            ff_snap,
            ff_yaw,
            printed_jerk,
            midpoint,
        )
        if not (law.n_h > HEADING_EPS):
            out_status[n] = _SING_HEADING
            continue
        if not (abs(law.den_alpha_k) > YAW_MAP_EPS):
            out_status[n] = _SING_YAW_MAP
            continue
        out_p[n] = law.p_cmd
        out_tau[n, 0] = law.tau_x
        out_tau[n, 1] = law.tau_y
        out_tau[n, 2] = law.tau_z
        new_p[n] = law.p_next
        new_pd[n] = law.p_dot_next
        out_status[n] = _OK


@_jit.njit
def _antiwindup_kernel(p_mem, pd_mem, p_cmd, p_real, M, dt, with_rate, new_p, new_pd):
    """Re-synchronize (p, p') with the delivered thrust where it differs from the command.

    The deficit d = p_delivered - p_cmd is added to the stored thrust (with the default end-of-step
    hold the stored thrust is the commanded one, so it becomes the delivered thrust).  M: model table.
    """
    for n in range(p_mem.shape[0]):
        mi = n if M.shape[0] > 1 else 0
        new_p[n] = p_mem[n]
        new_pd[n] = pd_mem[n]
        d = p_real[n] - p_cmd[n]
        if not (math.isfinite(d) and abs(d) > ANTIWINDUP_RTOL * max(abs(p_cmd[n]), M[mi, MASS] * M[mi, GRAVITY])):
            continue
        new_p[n] = p_mem[n] + d
        if with_rate:
            new_pd[n] = pd_mem[n] + 2.0 * d / dt


#: The anti-windup kernel, for the simulator's compiled loop (same arithmetic as ``observe_actuation``).
antiwindup_kernel = _antiwindup_kernel

#: Anti-windup codes of :attr:`CompiledStep.options` [5] (0: none, 1: thrust, 2: thrust and rate).
ANTIWINDUP_CODES = {SnapAntiWindup.NONE: 0, SnapAntiWindup.THRUST: 1, SnapAntiWindup.THRUST_AND_RATE: 2}


class SnapController(CompiledController):
    """The Snap controller.

    Parameters
    ----------
    gains : SnapGains, optional
        Default: the paper's poles (-10 x 4 position, -10 x 2 yaw).
    params : QuadParams or sequence of QuadParams
        Vehicle model used by the controller (m, g, J); one set or one per vehicle.
    law : SnapLaw
        ``SnapLaw.CORRECTED`` (default) or ``SnapLaw.PAPER``, or any mix.
    dt : float
        Control period [s] over which p'' is integrated (default 0.01, the paper's).
    anti_windup : SnapAntiWindup
        Re-synchronization of p, p' with the delivered thrust after allocation
        (default :data:`SnapAntiWindup.NONE`, the paper's controller).

    Examples
    --------
    >>> ctrl = SnapController()
    >>> memory = ctrl.initial_memory(1)
    >>> command, memory = ctrl.step(state, reference, memory)   # doctest: +SKIP
    """

    def __init__(
        self,
        gains: SnapGains | None = None,
        params: QuadParams | Sequence[QuadParams] | ParamArrays = QuadParams(),
        law: SnapLaw = SnapLaw.CORRECTED,  # type: ignore[attr-defined]
        dt: float = 0.01,
        anti_windup: SnapAntiWindup = SnapAntiWindup.NONE,
    ) -> None:
        if not isinstance(anti_windup, SnapAntiWindup):
            raise TypeError(
                f"anti_windup must be a SnapAntiWindup (NONE, THRUST, THRUST_AND_RATE), got {anti_windup!r}"
            )
        if not isinstance(law, SnapLaw):
            raise TypeError(f"law must be a SnapLaw, got {law!r}")
        if not (math.isfinite(dt) and dt > 0):
            raise ValueError(f"dt must be finite and > 0 s (allowed range (0, inf)), got {dt!r}")
        self.gains = snap_gains() if gains is None else gains
        if not isinstance(self.gains, SnapGains):
            raise TypeError(f"gains must be SnapGains, got {type(self.gains).__name__}")
        self.params = model_arrays(params)
        self.law = law
        self.dt = float(dt)
        self.anti_windup = anti_windup
        self._G = gain_table(self.gains, "snap")
        self._M = model_table(self.params)

    def __repr__(self) -> str:
        aw = "" if self.anti_windup is SnapAntiWindup.NONE else f", anti_windup={self.anti_windup.value!r}"
        return f"SnapController(law={self.law.label!r}, dt={self.dt}{aw})"

    def initial_memory(self, n: int) -> SnapMemory:
        """Hover memory for N vehicles: p = m g, p' = 0."""
        pa = self.params
        return SnapMemory(np.broadcast_to(pa.m * pa.g, (n,)).copy(), np.zeros(n))

    def step_into(self, state: VehicleState, reference: FlatOutput, memory: SnapMemory, out: Command) -> SnapMemory:
        """Batched step (see :meth:`Controller.step_into`)."""
        n = state.n
        if not isinstance(memory, SnapMemory):
            raise TypeError(f"memory must be SnapMemory (from initial_memory), got {type(memory).__name__}")
        if memory.p.shape != (n,) or memory.p_dot.shape != (n,):
            raise ValueError(f"memory is for {memory.p.shape} vehicles, the state has {n}")
        check_rows(self._G, n, "SnapGains")
        check_rows(self._M, n, "params")
        new_p = np.empty(n)
        new_pd = np.empty(n)
        snap_step_kernel(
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
            memory.p,
            memory.p_dot,
            self._G,
            self._M,
            self.dt,
            self.law.snap_feedforward,
            self.law.yaw_feedforward,
            self.law.jerk_sign_as_printed,
            self.law.midpoint_hold,
            out.p,
            out.tau,
            out.status,
            new_p,
            new_pd,
        )
        return SnapMemory(new_p, new_pd)

    def compiled_step(self, n: int) -> CompiledStep | None:
        """The step of N vehicles for the compiled loop (see :meth:`CompiledController.compiled_step`).

        Parameters
        ----------
        n : int
            Number of vehicles N.

        Returns
        -------
        CompiledStep or None
            :attr:`CompiledLaw.SNAP` with options (dt [s], snap feedforward, yaw feedforward, printed
            jerk sign, midpoint hold, anti-windup code) and the hover memory (p [N], p' [N/s]);
            None if a subclass overrides the step.
        """
        if self._overrides(SnapController, "step_into", "observe_actuation", "initial_memory"):
            return None
        check_rows(self._G, n, "SnapGains")
        check_rows(self._M, n, "params")
        law = self.law
        options = np.array(
            [
                self.dt,
                law.snap_feedforward,
                law.yaw_feedforward,
                law.jerk_sign_as_printed,
                law.midpoint_hold,
                ANTIWINDUP_CODES[self.anti_windup],
            ],
            dtype=np.float64,
        )
        memory = self.initial_memory(n)
        return CompiledStep(CompiledLaw.SNAP, self._G, self._M, options, np.stack([memory.p, memory.p_dot]))

    def observe_actuation(
        self, memory: SnapMemory, p_cmd: np.ndarray, tau_cmd: np.ndarray, p: np.ndarray, tau: np.ndarray
    ) -> SnapMemory:
        """Anti-windup (see :class:`SnapAntiWindup`): re-synchronize the stored thrust p [N]
        and rate p' [N/s] with the delivered thrust ``p`` (N,) [N] where it differs from the
        commanded ``p_cmd`` (N,) [N].  With ``NONE`` the memory is returned unchanged."""
        if self.anti_windup is SnapAntiWindup.NONE:
            return memory
        n = memory.p.shape[0]
        new_p = np.empty(n)
        new_pd = np.empty(n)
        _antiwindup_kernel(
            memory.p,
            memory.p_dot,
            np.asarray(p_cmd, dtype=float),
            np.asarray(p, dtype=float),
            self._M,
            self.dt,
            self.anti_windup is SnapAntiWindup.THRUST_AND_RATE,
            new_p,
            new_pd,
        )
        return SnapMemory(new_p, new_pd)
