"""The simulator's compiled loop: checks, controller, allocation and plant in one numba function.

:func:`flatctl.simulation.simulate` runs this loop when every part of the flight is compiled: a
:class:`~flatctl.controllers.base.CompiledController` (Snap, Mellinger, Lee), a
:class:`~flatctl.vehicle.rotors.CompiledAllocator` (clamp, torque priority, least squares), the
built-in :class:`~flatctl.simulation.plant.RK4Plant` and no plant effects.  Otherwise (a user's
controller or allocator, another plant such as MuJoCo, effects) it runs its Python loop, which
calls the same kernels one control step at a time.

Per control instant t_k the loop does, for each vehicle, what the Python loop does for the batch
(module docstring of :mod:`flatctl.simulation.simulator`): divergence checks, the controller's
batched kernel, the singular-point statuses, the allocator's kernel, the saturation counters, the
anti-windup, ``n_sub`` RK4 steps (``flatctl.vehicle.dynamics.advance_soa``, the arithmetic of
``advance_serial`` on a structure-of-arrays block) and the non-finite
check.  The kernels are the very functions the Python path calls (no copy of a law),
the arithmetic per vehicle is independent of the batch, so the two paths give the same bytes
(``tests/test_compiled_loop.py``).

Layout.  The vehicles are cut into blocks of :data:`BLOCK`; from ``PARALLEL_THRESHOLD`` vehicles
on, contiguous ranges of blocks run in ``numba.get_num_threads()`` Python threads (the compiled
driver releases the GIL; one driver, not a ``prange`` twin: a parallel twin re-optimizes every
kernel it links, ~30 s more on an empty cache).  A block runs every instant of a chunk of instants before the next block, so a thread synchronizes
once per chunk, not once per control step, and a block's state stays in the first-level cache.
The reference is evaluated per chunk of instants (:class:`ReferenceStream`): memory is
proportional to N, not to N x steps; the next chunk is evaluated (numpy, in a helper thread) while
the loop flies the current one (``PREFETCH``).  Inside a block the RK4 runs on the block's state
as structure of arrays (18, n) with the loops over vehicles innermost, which LLVM vectorizes (no
fast-math: the vector lanes round as the scalar code does).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numba
import numpy as np

from .. import _jit
from ..controllers.base import CompiledLaw, CompiledStep
from ..controllers.lee import lee_step_kernel
from ..controllers.mellinger import mellinger_step_kernel
from ..controllers.snap import antiwindup_kernel, snap_step_kernel
from ..trajectories.flat_output import FlatOutput, Trajectory
from ..vehicle.allocation import bls_kernel, torque_priority_kernel
from ..vehicle.dynamics import PARALLEL_THRESHOLD, advance_serial, advance_soa
from ..vehicle.params import ParamArrays
from ..vehicle.rotors import AllocationKind, CompiledAllocation, clamp_kernel

__all__ = ["BLOCK", "CHUNK_BYTES", "ReferenceStream", "divergence_check", "recording_buffers", "run_compiled"]

#: Vehicles per block of the compiled loop (a thread's unit of work).
BLOCK = 64
#: Fewest vehicles of a block for the structure-of-arrays RK4; smaller blocks (a single vehicle)
#: take the scalar RK4, which is faster there (same bytes).
SOA_MIN = 8
#: Budget of one chunk of evaluated reference [bytes]; a batched reference is evaluated this many
#: bytes at a time (at least 1, at most ``MAX_CHUNK`` instants).
CHUNK_BYTES = 32 * 2**20
#: Most instants in one chunk of a batched reference.
MAX_CHUNK = 256
#: Evaluate the next chunk of a batched reference in a helper thread while the loop flies this one.
PREFETCH = True
#: Bytes of one vehicle's flat outputs at one instant (5 vectors and 3 scalars of float64).
_FLAT_BYTES = 18 * 8

_SNAP = int(CompiledLaw.SNAP)
_MELLINGER = int(CompiledLaw.MELLINGER)
_CLAMP = int(AllocationKind.CLAMP)
_TORQUE_PRIORITY = int(AllocationKind.TORQUE_PRIORITY)
_POSITION_ERROR = 1
_NON_FINITE = 2
_FLIPPED = 3
_CONTROLLER_SINGULAR = 4


@_jit.njit
def divergence_check(x, rT, psiT, active, status, t_break, delta, yaw_err, t, max_err, min_kz):
    """Divergence checks at one control instant, in place, for the active vehicles of a batch.

    Parameters
    ----------
    x : ndarray, shape (N, 18)
        State array [m, m/s, -, rad/s] (:func:`flatctl.vehicle.dynamics.pack`).
    rT : ndarray, shape (N, 3)
        Reference position [m].
    psiT : ndarray, shape (N,)
        Reference yaw [rad].
    active : ndarray of bool, shape (N,)
        Vehicles still flying; a vehicle that breaks is set False.
    status : ndarray of int8, shape (N,)
        Set to 1 (position error) or 3 (flipped) where a vehicle breaks.
    t_break : ndarray, shape (N,)
        Set to ``t`` [s] where a vehicle breaks.
    delta : ndarray, shape (N,)
        Running maximum of |r - r_T| [m].
    yaw_err : ndarray, shape (N,)
        Running maximum of |wrap(psi - psi_T)| [rad] (where the heading is defined).
    t : float
        The instant [s].
    max_err : float
        Position error threshold [m].
    min_kz : float
        Threshold on k_B . k [-].
    """
    for n in range(x.shape[0]):
        if not active[n]:
            continue
        e0 = x[n, 0] - rT[n, 0]
        e1 = x[n, 1] - rT[n, 1]
        e2 = x[n, 2] - rT[n, 2]
        err = math.sqrt(e0 * e0 + e1 * e1 + e2 * e2)
        if err > delta[n]:
            delta[n] = err
        _c, _s, psi, n_h = _jit.heading_vector(x[n, 6], x[n, 9])  # eq. (atan) from i_B
        if n_h > 0.0:
            e = abs(_jit.wrap(psi - psiT[n]))
            if e > yaw_err[n]:
                yaw_err[n] = e
        if err > max_err:
            status[n] = _POSITION_ERROR
        elif x[n, 14] < min_kz:  # R[2, 2] = k_B . k
            status[n] = _FLIPPED
        if status[n] != 0:
            active[n] = False
            t_break[n] = t


@_jit.njit
def _run_block(
    b,
    law,
    G,
    M,
    opt,
    mem,
    akind,
    aopt,
    k_F,
    k_M,
    L,
    layout,
    u_min,
    u_max,
    m,
    g,
    J_x,
    J_y,
    J_z,
    x,
    active,
    status,
    ctrl_status,
    t_break,
    delta,
    yaw_err,
    sat_steps,
    steps_run,
    first_sat,
    block_off,
    t,
    i0,
    i1,
    K,
    rT,
    vT,
    aT,
    jT,
    sT,
    psiT,
    psidT,
    psiddT,
    dt,
    n_sub,
    max_err,
    min_kz,
    record,
    rec_r,
    rec_v,
    rec_R,
    rec_w,
    rec_p_cmd,
    rec_tau_cmd,
    rec_p,
    rec_tau,
    rec_u,
    rec_sat,
    rec_cs,
    block,
):
    """Instants i0 .. i1-1 of the loop for block b (module docstring); the reference arrays hold them."""
    N = x.shape[0]
    shared = rT.shape[1] == 1
    lo = b * block
    hi = min(N, lo + block)
    if record or block_off[b] > K:
        nv = hi - lo
        xb = x[lo:hi]
        act = active[lo:hi]
        st = status[lo:hi]
        tb = t_break[lo:hi]
        de = delta[lo:hi]
        ye = yaw_err[lo:hi]
        Gb = G[lo:hi] if G.shape[0] > 1 else G[0:1]
        Mb = M[lo:hi] if M.shape[0] > 1 else M[0:1]
        kFb = k_F[lo:hi]
        kMb = k_M[lo:hi]
        Lb = L[lo:hi]
        layb = layout[lo:hi]
        uminb = u_min[lo:hi]
        umaxb = u_max[lo:hi]
        mb = m[lo:hi]
        gb = g[lo:hi]
        Jxb = J_x[lo:hi]
        Jyb = J_y[lo:hi]
        Jzb = J_z[lo:hi]
        mem_b = np.empty((mem.shape[0], nv))
        mem_n = np.empty((mem.shape[0], nv))
        for i in range(mem.shape[0]):  # element loops, not array assignment: nothing to shape-check
            for n in range(nv):
                mem_b[i, n] = mem[i, lo + n]
        r = np.empty((nv, 3))
        v = np.empty((nv, 3))
        R = np.empty((nv, 3, 3))
        w = np.empty((nv, 3))
        rTb = np.empty((nv, 3))
        vTb = np.empty((nv, 3))
        aTb = np.empty((nv, 3))
        jTb = np.empty((nv, 3))
        sTb = np.empty((nv, 3))
        psiTb = np.empty(nv)
        psidTb = np.empty(nv)
        psiddTb = np.empty(nv)
        p_cmd = np.empty(nv)
        tau_cmd = np.empty((nv, 3))
        cs = np.empty(nv, dtype=np.int8)
        u_req = np.empty((nv, 4))
        u = np.empty((nv, 4))
        p_real = np.empty(nv)
        tau_real = np.empty((nv, 3))
        sat = np.empty((nv, 4), dtype=np.bool_)
        x_prev = np.empty((nv, 18))
        XS = np.empty((18, nv))  # the block's state as structure of arrays, for the vectorized RK4
        work = np.empty((6, 18, nv))
        tx = np.empty(nv)
        ty = np.empty(nv)
        tz = np.empty(nv)
        for k in range(i0, i1):
            j = k - i0
            for n in range(nv):
                q = 0 if shared else lo + n
                for i in range(3):
                    rTb[n, i] = rT[j, q, i]
                psiTb[n] = psiT[j, q]
            divergence_check(xb, rTb, psiTb, act, st, tb, de, ye, t[k], max_err, min_kz)
            if record:
                for n in range(nv):
                    for i in range(3):
                        rec_r[k, lo + n, i] = xb[n, i]
                        rec_v[k, lo + n, i] = xb[n, 3 + i]
                        rec_w[k, lo + n, i] = xb[n, 15 + i]
                        for c in range(3):
                            rec_R[k, lo + n, i, c] = xb[n, 6 + 3 * i + c]
            if k == K:
                break
            flying = False
            for n in range(nv):
                if act[n]:
                    flying = True
            if not flying:
                if block_off[b] > k:
                    block_off[b] = k
                if not record:
                    break
            # the controller reads the state and the reference of the block
            for n in range(nv):
                q = 0 if shared else lo + n
                for i in range(3):
                    r[n, i] = xb[n, i]
                    v[n, i] = xb[n, 3 + i]
                    w[n, i] = xb[n, 15 + i]
                    for c in range(3):
                        R[n, i, c] = xb[n, 6 + 3 * i + c]
                    vTb[n, i] = vT[j, q, i]
                    aTb[n, i] = aT[j, q, i]
                    jTb[n, i] = jT[j, q, i]
                    sTb[n, i] = sT[j, q, i]
                psidTb[n] = psidT[j, q]
                psiddTb[n] = psiddT[j, q]
            if law == _SNAP:
                snap_step_kernel(
                    r,
                    v,
                    R,
                    w,
                    rTb,
                    vTb,
                    aTb,
                    jTb,
                    sTb,
                    psiTb,
                    psidTb,
                    psiddTb,
                    mem_b[0],
                    mem_b[1],
                    Gb,
                    Mb,
                    opt[0],
                    opt[1] != 0.0,
                    opt[2] != 0.0,
                    opt[3] != 0.0,
                    opt[4] != 0.0,
                    p_cmd,
                    tau_cmd,
                    cs,
                    mem_n[0],
                    mem_n[1],
                )
            elif law == _MELLINGER:
                mellinger_step_kernel(
                    r, v, R, w, rTb, vTb, aTb, jTb, sTb, psiTb, psidTb, psiddTb, Gb, Mb, p_cmd, tau_cmd, cs
                )
            else:
                lee_step_kernel(r, v, R, w, rTb, vTb, aTb, jTb, sTb, psiTb, psidTb, psiddTb, Gb, Mb, p_cmd, tau_cmd, cs)
            for n in range(nv):
                if act[n] and cs[n] != 0:
                    st[n] = _CONTROLLER_SINGULAR
                    ctrl_status[lo + n] = cs[n]
                    tb[n] = t[k]
                    act[n] = False
            if akind == _CLAMP:
                clamp_kernel(p_cmd, tau_cmd, kFb, kMb, Lb, layb, uminb, umaxb, u_req, u, p_real, tau_real, sat)
            elif akind == _TORQUE_PRIORITY:
                torque_priority_kernel(
                    p_cmd,
                    tau_cmd,
                    kFb,
                    kMb,
                    Lb,
                    layb,
                    uminb,
                    umaxb,
                    aopt[0] != 0.0,
                    u_req,
                    u,
                    p_real,
                    tau_real,
                    sat,
                )
            else:
                bls_kernel(
                    p_cmd,
                    tau_cmd,
                    kFb,
                    kMb,
                    Lb,
                    layb,
                    mb,
                    Jxb,
                    Jyb,
                    Jzb,
                    uminb,
                    umaxb,
                    aopt,
                    u_req,
                    u,
                    p_real,
                    tau_real,
                    sat,
                )
            for n in range(nv):
                if act[n]:
                    if sat[n, 0] or sat[n, 1] or sat[n, 2] or sat[n, 3]:
                        sat_steps[lo + n] += 1.0
                        if math.isnan(first_sat[lo + n]):
                            first_sat[lo + n] = t[k]
                    steps_run[lo + n] += 1.0
            if record:
                for n in range(nv):
                    rec_p_cmd[k, lo + n] = p_cmd[n]
                    rec_p[k, lo + n] = p_real[n]
                    rec_cs[k, lo + n] = cs[n]
                    for i in range(3):
                        rec_tau_cmd[k, lo + n, i] = tau_cmd[n, i]
                        rec_tau[k, lo + n, i] = tau_real[n, i]
                    for i in range(4):
                        rec_u[k, lo + n, i] = u[n, i]
                        rec_sat[k, lo + n, i] = sat[n, i]
            # the memory of the next step (Snap: anti-windup after allocation, SnapAntiWindup)
            if law == _SNAP and opt[5] != 0.0:
                antiwindup_kernel(mem_n[0], mem_n[1], p_cmd, p_real, Mb, opt[0], opt[5] == 2.0, mem_b[0], mem_b[1])
            else:
                for i in range(mem.shape[0]):
                    for n in range(nv):
                        mem_b[i, n] = mem_n[i, n]
            for n in range(nv):
                for i in range(18):
                    x_prev[n, i] = xb[n, i]
            if nv < SOA_MIN:  # too few vehicles to fill a vector: the scalar RK4 (the same bytes)
                advance_serial(xb, p_real, tau_real, mb, gb, Jxb, Jyb, Jzb, dt, n_sub, act)
            else:
                for n in range(nv):
                    tx[n] = tau_real[n, 0]
                    ty[n] = tau_real[n, 1]
                    tz[n] = tau_real[n, 2]
                    for i in range(18):
                        XS[i, n] = xb[n, i]
                advance_soa(
                    XS, p_real, tx, ty, tz, mb, gb, Jxb, Jyb, Jzb, dt, n_sub, act,
                    work[0], work[1], work[2], work[3], work[4], work[5],
                )  # fmt: skip
                for n in range(nv):
                    for i in range(18):
                        xb[n, i] = XS[i, n]
            for n in range(nv):
                if act[n]:
                    finite = True
                    for i in range(18):
                        if not math.isfinite(xb[n, i]):
                            finite = False
                    if not finite:
                        for i in range(18):
                            xb[n, i] = x_prev[n, i]
                        st[n] = _NON_FINITE
                        tb[n] = t[k + 1]
                        act[n] = False
        for i in range(mem.shape[0]):
            for n in range(nv):
                mem[i, lo + n] = mem_b[i, n]


@_jit.njit
def _run_serial(
    b0,
    b1,
    law,
    G,
    M,
    opt,
    mem,
    akind,
    aopt,
    k_F,
    k_M,
    L,
    layout,
    u_min,
    u_max,
    m,
    g,
    J_x,
    J_y,
    J_z,
    x,
    active,
    status,
    ctrl_status,
    t_break,
    delta,
    yaw_err,
    sat_steps,
    steps_run,
    first_sat,
    block_off,
    t,
    i0,
    i1,
    K,
    rT,
    vT,
    aT,
    jT,
    sT,
    psiT,
    psidT,
    psiddT,
    dt,
    n_sub,
    max_err,
    min_kz,
    record,
    rec_r,
    rec_v,
    rec_R,
    rec_w,
    rec_p_cmd,
    rec_tau_cmd,
    rec_p,
    rec_tau,
    rec_u,
    rec_sat,
    rec_cs,
    block,
):
    """:func:`_run_block` for blocks ``b0 .. b1-1``, in this thread (without the GIL: the caller
    runs disjoint block ranges in several threads)."""
    for b in range(b0, b1):
        _run_block(
            b,
            law,
            G,
            M,
            opt,
            mem,
            akind,
            aopt,
            k_F,
            k_M,
            L,
            layout,
            u_min,
            u_max,
            m,
            g,
            J_x,
            J_y,
            J_z,
            x,
            active,
            status,
            ctrl_status,
            t_break,
            delta,
            yaw_err,
            sat_steps,
            steps_run,
            first_sat,
            block_off,
            t,
            i0,
            i1,
            K,
            rT,
            vT,
            aT,
            jT,
            sT,
            psiT,
            psidT,
            psiddT,
            dt,
            n_sub,
            max_err,
            min_kz,
            record,
            rec_r,
            rec_v,
            rec_R,
            rec_w,
            rec_p_cmd,
            rec_tau_cmd,
            rec_p,
            rec_tau,
            rec_u,
            rec_sat,
            rec_cs,
            block,
        )


def recording_buffers(K: int, N: int) -> dict[str, np.ndarray]:
    """The arrays a recorded flight of N vehicles over K control steps fills (both loops).

    Parameters
    ----------
    K : int
        Control steps (K + 1 instants).
    N : int
        Vehicles.

    Returns
    -------
    dict of str to ndarray
        ``r``, ``r_dot`` (K+1, N, 3) [m, m/s], ``R`` (K+1, N, 3, 3) [-], ``omega`` (K+1, N, 3)
        [rad/s], ``p_cmd``, ``p`` (K, N) [N], ``tau_cmd``, ``tau`` (K, N, 3) [N m], ``u`` (K, N, 4)
        [rad^2/s^2], ``saturated`` (K, N, 4) bool, ``controller_status`` (K, N) int8.
    """
    return {
        "r": np.empty((K + 1, N, 3)),
        "r_dot": np.empty((K + 1, N, 3)),
        "R": np.empty((K + 1, N, 3, 3)),
        "omega": np.empty((K + 1, N, 3)),
        "p_cmd": np.zeros((K, N)),
        "tau_cmd": np.zeros((K, N, 3)),
        "p": np.zeros((K, N)),
        "tau": np.zeros((K, N, 3)),
        "u": np.zeros((K, N, 4)),
        "saturated": np.zeros((K, N, 4), dtype=np.bool_),
        "controller_status": np.zeros((K, N), dtype=np.int8),
    }


@dataclass(frozen=True, eq=False)
class ReferenceStream:
    """A reference evaluated chunk by chunk over the control instants (memory O(N), not O(N K)).

    A reference shared by every vehicle (batch shape ()) is evaluated at once (one vehicle's
    worth); a batched one (N,) in chunks of at most :data:`CHUNK_BYTES`.  The chunks are the
    reference's own :meth:`~flatctl.trajectories.flat_output.Trajectory.flat_output` at a slice of
    the instants: numpy's element-wise operations give the same bytes as one call on all of them.

    Attributes
    ----------
    reference : Trajectory
        The reference, batch shape () or (N,).
    t : ndarray, shape (K+1,)
        The control instants [s].
    chunk : int
        Instants per chunk.
    """

    reference: Trajectory
    t: np.ndarray
    chunk: int

    @classmethod
    def of(cls, reference: Trajectory, t: np.ndarray) -> ReferenceStream:
        """The stream of ``reference`` at the instants ``t``.

        Parameters
        ----------
        reference : Trajectory
            Batch shape () or (N,).
        t : ndarray, shape (K+1,)
            Control instants [s].

        Returns
        -------
        ReferenceStream
            Chunks of :data:`CHUNK_BYTES` (all instants for a shared reference).
        """
        n_ref = int(np.prod(reference.batch_shape, dtype=np.int64))
        if reference.batch_shape == ():
            chunk = t.shape[0]
        else:
            chunk = int(min(MAX_CHUNK, max(1, CHUNK_BYTES // (_FLAT_BYTES * max(1, n_ref)))))
        return cls(reference, t, chunk)

    def bounds(self) -> list[tuple[int, int]]:
        """The chunks as instant ranges [i0, i1).

        Returns
        -------
        list of (int, int)
            Consecutive, covering 0 .. K+1.
        """
        n = self.t.shape[0]
        return [(i0, min(n, i0 + self.chunk)) for i0 in range(0, n, self.chunk)]

    def evaluate(self, i0: int, i1: int) -> FlatOutput:
        """The flat outputs at instants i0 .. i1-1, checked finite.

        Parameters
        ----------
        i0, i1 : int
            Instant range [i0, i1).

        Returns
        -------
        FlatOutput
            Leading shape (i1 - i0, N_ref), N_ref = 1 for a shared reference (units of
            :class:`~flatctl.trajectories.flat_output.FlatOutput`: m, m/s, ..., rad).

        Raises
        ------
        ValueError
            If an entry is not finite (the message of ``FlatOutput.check_finite``).
        """
        fo = self.reference.flat_output(self.t[i0:i1])
        fo.check_finite("reference")
        if self.reference.batch_shape == ():
            fo = fo[:, None]
        return fo


def _contiguous(fo: FlatOutput) -> tuple[np.ndarray, ...]:
    return tuple(
        np.ascontiguousarray(getattr(fo, f))
        for f in ("r", "r_dot", "r_ddot", "r_dddot", "r_ddddot", "psi", "psi_dot", "psi_ddot")
    )


def run_compiled(
    step: CompiledStep,
    allocation: CompiledAllocation,
    stream: ReferenceStream,
    first: FlatOutput,
    x: np.ndarray,
    params: ParamArrays,
    dt_physics: float,
    n_sub: int,
    max_err: float,
    min_kz: float,
    record: bool,
) -> dict:
    """Fly N vehicles through every control instant in the compiled loop (module docstring).

    Parameters
    ----------
    step : CompiledStep
        The controller's kernel and tables.
    allocation : CompiledAllocation
        The allocator's kernel and options.
    stream : ReferenceStream
        The reference at the K+1 control instants.
    first : FlatOutput
        ``stream``'s first chunk, already evaluated (it gave the initial state).
    x : ndarray, shape (N, 18)
        Initial state array [m, m/s, -, rad/s], advanced in place to the final state.
    params : ParamArrays
        The plant's vehicles.
    dt_physics : float
        RK4 step [s].
    n_sub : int
        RK4 steps per control period.
    max_err : float
        Position error threshold [m].
    min_kz : float
        Threshold on k_B . k [-].
    record : bool
        Keep the time series.

    Returns
    -------
    dict
        ``status``, ``controller_status``, ``t_break`` [s], ``delta`` [m], ``yaw_error_max`` [rad],
        ``sat_steps``, ``steps_run`` [-], ``first_saturation`` [s]; with ``record``, ``rec``: the
        time series keyed as the Python loop's (``r``, ``r_dot``, ``R``, ``omega``, ``p_cmd``,
        ``tau_cmd``, ``p``, ``tau``, ``u``, ``saturated``, ``controller_status``, ``r_T``, ``psi_T``).
    """
    t = stream.t
    K = t.shape[0] - 1
    N = x.shape[0]
    active = np.ones(N, dtype=np.bool_)
    status = np.zeros(N, dtype=np.int8)
    ctrl_status = np.zeros(N, dtype=np.int8)
    t_break = np.full(N, np.nan)
    delta = np.zeros(N)
    yaw_err = np.zeros(N)
    sat_steps = np.zeros(N)
    steps_run = np.zeros(N)
    first_sat = np.full(N, np.nan)
    nb = (N + BLOCK - 1) // BLOCK
    block_off = np.full(nb, K + 1, dtype=np.int64)  # first instant with the whole block broken
    mem = np.ascontiguousarray(step.memory, dtype=np.float64)
    if mem.shape[0] == 0:
        mem = np.zeros((0, N))
    if record:
        rec = recording_buffers(K, N)
        rec["r_T"] = np.empty((K + 1, N, 3))
        rec["psi_T"] = np.empty((K + 1, N))
    else:  # the compiled loop writes nothing into these (record is False): one element each
        rec = recording_buffers(0, 1)
    pa = params
    n_blocks = (N + BLOCK - 1) // BLOCK
    workers = min(numba.get_num_threads(), n_blocks) if N >= PARALLEL_THRESHOLD else 1
    # contiguous block ranges, one per thread (each vehicle's arithmetic is independent of the others':
    # the same bytes for any split); one compiled driver, so a first run compiles the loop once
    ranges = [(w * n_blocks // workers, (w + 1) * n_blocks // workers) for w in range(workers)]
    threads = None
    if workers > 1:
        from concurrent.futures import ThreadPoolExecutor

        threads = ThreadPoolExecutor(workers - 1, thread_name_prefix="flatctl-blocks")

    def run(*args):
        if threads is None:
            _run_serial(0, n_blocks, *args)
            return
        futures = [threads.submit(_run_serial, b0, b1, *args) for b0, b1 in ranges[1:]]
        _run_serial(ranges[0][0], ranges[0][1], *args)
        for f in futures:
            f.result()

    bounds = stream.bounds()
    prefetch = PREFETCH and len(bounds) > 1
    if prefetch:  # the next chunk of the reference is evaluated (numpy) while this one flies (numba)
        from concurrent.futures import ThreadPoolExecutor

        pool = ThreadPoolExecutor(1, thread_name_prefix="flatctl-reference")
        pending = pool.submit(stream.evaluate, *bounds[1])
    try:
        for c, (i0, i1) in enumerate(bounds):
            if c > 0 and not record and (block_off <= K).all():
                break  # every vehicle broke
            if c == 0:
                fo = first
            elif prefetch:
                fo = pending.result()
                if c + 1 < len(bounds):
                    pending = pool.submit(stream.evaluate, *bounds[c + 1])
            else:
                fo = stream.evaluate(i0, i1)
            rT, vT, aT, jT, sT, psiT, psidT, psiddT = _contiguous(fo)
            if record:
                rec["r_T"][i0:i1] = fo.r
                rec["psi_T"][i0:i1] = fo.psi
            run(
                int(step.law),
                step.gains,
                step.model,
                np.ascontiguousarray(step.options, dtype=np.float64),
                mem,
                int(allocation.kind),
                np.ascontiguousarray(allocation.options, dtype=np.float64),
                pa.k_F,
                pa.k_M,
                pa.L,
                pa.layout,
                pa.u_min,
                pa.u_max,
                pa.m,
                pa.g,
                pa.J_x,
                pa.J_y,
                pa.J_z,
                x,
                active,
                status,
                ctrl_status,
                t_break,
                delta,
                yaw_err,
                sat_steps,
                steps_run,
                first_sat,
                block_off,
                t,
                i0,
                i1,
                K,
                rT,
                vT,
                aT,
                jT,
                sT,
                psiT,
                psidT,
                psiddT,
                float(dt_physics),
                int(n_sub),
                float(max_err),
                float(min_kz),
                bool(record),
                rec["r"],
                rec["r_dot"],
                rec["R"],
                rec["omega"],
                rec["p_cmd"],
                rec["tau_cmd"],
                rec["p"],
                rec["tau"],
                rec["u"],
                rec["saturated"],
                rec["controller_status"],
                BLOCK,
            )
    finally:
        if prefetch:
            pool.shutdown(wait=True, cancel_futures=True)
        if threads is not None:
            threads.shutdown(wait=True)
    out = {
        "status": status,
        "controller_status": ctrl_status,
        "t_break": t_break,
        "delta": delta,
        "yaw_error_max": yaw_err,
        "sat_steps": sat_steps,
        "steps_run": steps_run,
        "first_saturation": first_sat,
    }
    if record:
        stop = int(block_off.max())
        if stop < K:
            # the Python loop stops when every vehicle has broken: no command from then on
            for name in ("p_cmd", "tau_cmd", "p", "tau", "u", "saturated", "controller_status"):
                rec[name][stop:] = 0
        out["rec"] = rec
    return out
