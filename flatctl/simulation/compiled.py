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
driver releases the GIL; one driver, not a ``prange`` twin, which would be a second compile).
The driver calls the law, memory update, allocator and RK4 by address (see "the parts of a step"
below), so it links none of them and a first run compiles only the parts a flight uses.  A block runs every instant of a chunk of instants before the next block, so a thread synchronizes
once per chunk, not once per control step, and a block's state stays in the first-level cache.
The reference is evaluated per chunk of instants (:class:`ReferenceStream`): memory is
proportional to N, not to N x steps; the next chunk is evaluated (numpy, in a helper thread) while
the loop flies the current one (``PREFETCH``).  Inside a block the RK4 runs on the block's state
as structure of arrays (18, n) with the loops over vehicles innermost, which LLVM vectorizes (no
fast-math: the vector lanes round as the scalar code does).
"""

from __future__ import annotations

import functools
import math
import warnings
from dataclasses import dataclass

import numba
import numpy as np
from numba import types
from numba.core import cgutils
from numba.extending import intrinsic

from .. import _jit
from ..controllers.base import CompiledLaw, CompiledStep
from ..controllers.lee import lee_step_kernel
from ..controllers.mellinger import mellinger_step_kernel
from ..controllers.snap import antiwindup_kernel, snap_step_kernel
from ..trajectories.flat_output import FlatOutput, Trajectory
from ..vehicle.allocation import bls_kernel, torque_priority_kernel
from ..vehicle.dynamics import PARALLEL_THRESHOLD, advance_serial_into, advance_soa
from ..vehicle.params import ParamArrays
from ..vehicle.rotors import AllocationKind, CompiledAllocation, clamp_kernel

__all__ = [
    "BLOCK",
    "CHUNK_BYTES",
    "DRIVER_ARGS",
    "ReferenceStream",
    "divergence_check",
    "prepare",
    "recording_buffers",
    "run_compiled",
]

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

_POSITION_ERROR = 1
_NON_FINITE = 2
_FLIPPED = 3
_CONTROLLER_SINGULAR = 4

# --- the parts of a step, called by address ------------------------------------------------------
# The loop calls the law, the memory update, the allocator and the physics through function
# pointers (numba first-class functions made from the kernels' addresses), not as linked callees:
# a linked callee is re-optimized inside its caller's module, so a loop that linked every law and
# allocator took ~40 s to compile on an empty cache; called by address, each part compiles once, on
# its own, and only the parts a flight uses.  The addresses travel as one int64 array
# (:func:`_parts`), so a call costs what passing an array costs.  The parts are the kernels the
# Python loop calls, with the same argument types: the two loops give the same bytes.

_F1 = types.float64[::1]
_F2 = types.float64[:, ::1]
_F3 = types.float64[:, :, ::1]
_I1 = types.int64[::1]
_S1 = types.int8[::1]
_B1 = types.boolean[::1]
_B2 = types.boolean[:, ::1]

#: A law on a block of nv vehicles: (r, r_dot (nv, 3) [m, m/s], R (nv, 3, 3) [-], omega (nv, 3)
#: [rad/s], r_T .. r_T'''' (nv, 3) [m .. m/s^4], psi_T, psi_T', psi_T'' (nv,) [rad, rad/s, rad/s^2],
#: memory (n_mem, nv), gains and model tables (nv or 1, .), options, then the outputs p_cmd (nv,)
#: [N], tau_cmd (nv, 3) [N m], status (nv,) int8 and the next memory (n_mem, nv)).
LAW_SIGNATURE = types.none(
    _F2, _F2, _F3, _F2, _F2, _F2, _F2, _F2, _F2, _F1, _F1, _F1, _F2, _F2, _F2, _F1, _F1, _F2, _S1, _F2
)
#: The memory of the next step: (the law's next memory, p_cmd [N], p delivered [N], model table,
#: options, then the output: the memory).
MEMORY_SIGNATURE = types.none(_F2, _F1, _F1, _F2, _F1, _F2)
#: An allocator on a block: (p_cmd [N], tau_cmd [N m], k_F, k_M, L, layout, m, J_x, J_y, J_z, u_min,
#: u_max [rad^2/s^2], options, then the outputs u requested, u [rad^2/s^2], p, tau delivered,
#: saturated (nv, 4) bool).
ALLOCATION_SIGNATURE = types.none(
    _F1, _F2, _F1, _F1, _F1, _I1, _F1, _F1, _F1, _F1, _F1, _F1, _F1, _F2, _F2, _F1, _F2, _B2
)
_SOA_SIGNATURE = types.none(
    _F2, _F1, _F1, _F1, _F1, _F1, _F1, _F1, _F1, _F1, types.float64, types.int64, _B1, _F2, _F2, _F2, _F2, _F2, _F2
)
_SERIAL_SIGNATURE = types.none(_F2, _F1, _F2, _F1, _F1, _F1, _F1, _F1, types.float64, types.int64, _B1, _F2)
_CHECK_SIGNATURE = types.none(_F2, _F2, _F1, _B1, _S1, _F1, _F1, _F1, types.float64, types.float64, types.float64)


def _at(signature):
    """An intrinsic: the first-class function of ``signature`` at (cfunc address, jit address)."""
    fnty = types.FunctionType(signature)

    @intrinsic
    def at(typingctx, c_addr, jit_addr):
        def codegen(context, builder, sig, args):
            voidptr = context.get_value_type(types.voidptr)
            fn = cgutils.create_struct_proxy(fnty)(context, builder)
            fn.c_addr = builder.inttoptr(args[0], voidptr)
            fn.py_addr = cgutils.get_null_value(voidptr)
            fn.jit_addr = builder.inttoptr(args[1], voidptr)
            return fn._getvalue()

        return fnty(c_addr, jit_addr), codegen

    return at


_law_at = _at(LAW_SIGNATURE)
_memory_at = _at(MEMORY_SIGNATURE)
_allocation_at = _at(ALLOCATION_SIGNATURE)
_soa_at = _at(_SOA_SIGNATURE)
_serial_at = _at(_SERIAL_SIGNATURE)
_check_at = _at(_CHECK_SIGNATURE)
#: The driver's argument types (what :func:`run_compiled` passes; ``tests/test_compiled_loop.py``
#: checks that it compiles nothing else), compiled with the parts before the first flight.
DRIVER_ARGS = (
    types.int64, types.int64, types.Array(types.int64, 1, "C", readonly=True),  # b0, b1, parts
    _F2, _F2, _F1, _F2, _F1,  # G, M, opt, mem, aopt
    _F1, _F1, _F1, _I1, _F1, _F1, _F1, _F1, _F1, _F1, _F1,  # k_F, k_M, L, layout, u_min .. J_z
    _F2, _B1, _S1, _S1, _F1, _F1, _F1, _F1, _F1, _F1, _I1,  # x, active .. first_sat, block_off
    _F1, types.int64, types.int64, types.int64,  # t, i0, i1, K
    _F3, _F3, _F3, _F3, _F3, _F2, _F2, _F2,  # rT .. sT, psiT .. psiddT
    types.float64, types.int64, types.float64, types.float64, types.boolean,  # dt, n_sub, max_err, min_kz, record
    _F3, _F3, types.float64[:, :, :, ::1], _F3, _F2, _F3, _F2, _F3, _F3,  # rec_r .. rec_u
    types.boolean[:, :, ::1], types.int8[:, ::1], types.int64,  # rec_sat, rec_cs, block
)  # fmt: skip
# where each part's two addresses sit in the array of :func:`_parts`
_LAW, _MEMORY, _ALLOCATION, _SOA, _SERIAL, _CHECK = 0, 2, 4, 6, 8, 10


@_jit.njit
def _snap_law(r, v, R, w, rT, vT, aT, jT, sT, psiT, psidT, psiddT, mem, G, M, opt, p_cmd, tau_cmd, cs, mem_next):
    """:func:`~flatctl.controllers.snap.snap_step_kernel` as a law of :data:`LAW_SIGNATURE`
    (memory rows: p, p'; options: dt, then the law's flags as 0/1)."""
    snap_step_kernel(
        r, v, R, w, rT, vT, aT, jT, sT, psiT, psidT, psiddT, mem[0], mem[1], G, M,
        opt[0], opt[1] != 0.0, opt[2] != 0.0, opt[3] != 0.0, opt[4] != 0.0,
        p_cmd, tau_cmd, cs, mem_next[0], mem_next[1],
    )  # fmt: skip


@_jit.njit
def _mellinger_law(r, v, R, w, rT, vT, aT, jT, sT, psiT, psidT, psiddT, mem, G, M, opt, p_cmd, tau_cmd, cs, mem_next):
    """:func:`~flatctl.controllers.mellinger.mellinger_step_kernel` as a law (no memory)."""
    mellinger_step_kernel(r, v, R, w, rT, vT, aT, jT, sT, psiT, psidT, psiddT, G, M, p_cmd, tau_cmd, cs)


@_jit.njit
def _lee_law(r, v, R, w, rT, vT, aT, jT, sT, psiT, psidT, psiddT, mem, G, M, opt, p_cmd, tau_cmd, cs, mem_next):
    """:func:`~flatctl.controllers.lee.lee_step_kernel` as a law (no memory)."""
    lee_step_kernel(r, v, R, w, rT, vT, aT, jT, sT, psiT, psidT, psiddT, G, M, p_cmd, tau_cmd, cs)


@_jit.njit
def _keep_memory(mem_next, p_cmd, p_real, M, opt, mem):
    """The next memory is the law's (:data:`MEMORY_SIGNATURE`)."""
    for i in range(mem.shape[0]):
        for n in range(mem.shape[1]):
            mem[i, n] = mem_next[i, n]


@_jit.njit
def _snap_memory(mem_next, p_cmd, p_real, M, opt, mem):
    """Snap's next memory: after allocation, the anti-windup of options[5]
    (:data:`~flatctl.controllers.snap.ANTIWINDUP_CODES`), or the law's."""
    if opt[5] != 0.0:
        antiwindup_kernel(mem_next[0], mem_next[1], p_cmd, p_real, M, opt[0], opt[5] == 2.0, mem[0], mem[1])
    else:
        _keep_memory(mem_next, p_cmd, p_real, M, opt, mem)


@_jit.njit
def _clamp(p_cmd, tau_cmd, kF, kM, L, lay, m, Jx, Jy, Jz, umin, umax, aopt, u_req, u, p_real, tau_real, sat):
    """:func:`~flatctl.vehicle.rotors.clamp_kernel` as an allocator of :data:`ALLOCATION_SIGNATURE`."""
    clamp_kernel(p_cmd, tau_cmd, kF, kM, L, lay, umin, umax, u_req, u, p_real, tau_real, sat)


@_jit.njit
def _torque_priority(p_cmd, tau_cmd, kF, kM, L, lay, m, Jx, Jy, Jz, umin, umax, aopt, u_req, u, p_real, tau_real, sat):
    """:func:`~flatctl.vehicle.allocation.torque_priority_kernel` as an allocator (options[0]: yaw over thrust)."""
    torque_priority_kernel(p_cmd, tau_cmd, kF, kM, L, lay, umin, umax, aopt[0] != 0.0, u_req, u, p_real, tau_real, sat)


@_jit.njit
def _least_squares(p_cmd, tau_cmd, kF, kM, L, lay, m, Jx, Jy, Jz, umin, umax, aopt, u_req, u, p_real, tau_real, sat):
    """:func:`~flatctl.vehicle.allocation.bls_kernel` as an allocator (options: the weights)."""
    bls_kernel(p_cmd, tau_cmd, kF, kM, L, lay, m, Jx, Jy, Jz, umin, umax, aopt, u_req, u, p_real, tau_real, sat)


#: Each compiled law's (step, memory update); each compiled allocator's kernel.
_LAWS = {
    CompiledLaw.SNAP: (_snap_law, _snap_memory),
    CompiledLaw.MELLINGER: (_mellinger_law, _keep_memory),
    CompiledLaw.LEE: (_lee_law, _keep_memory),
}
_ALLOCATORS = {
    AllocationKind.CLAMP: _clamp,
    AllocationKind.TORQUE_PRIORITY: _torque_priority,
    AllocationKind.LEAST_SQUARES: _least_squares,
}


def _addresses(dispatcher, signature) -> tuple[int, int]:
    """(cfunc wrapper, jit entry) addresses of ``dispatcher`` compiled for ``signature`` (compiled,
    or loaded from numba's cache, on first use; the dispatchers are module globals, so the code
    stays alive)."""
    from numba.experimental.function_type import _get_jit_address, _get_wrapper_address

    with warnings.catch_warnings():  # numba marks first-class functions experimental
        warnings.simplefilter("ignore", numba.NumbaExperimentalFeatureWarning)
        return _get_wrapper_address(dispatcher, signature), _get_jit_address(dispatcher, signature)


def _units(law: CompiledLaw, kind: AllocationKind) -> list[tuple]:
    """The parts of a flight (law, memory, allocator, physics, checks) with their signatures."""
    step, memory = _LAWS[law]
    return [
        (step, LAW_SIGNATURE),
        (memory, MEMORY_SIGNATURE),
        (_ALLOCATORS[kind], ALLOCATION_SIGNATURE),
        (advance_soa, _SOA_SIGNATURE),
        (advance_serial_into, _SERIAL_SIGNATURE),
        (divergence_check, _CHECK_SIGNATURE),
    ]


def prepare(flights) -> None:
    """Compile the compiled loop of every ``(CompiledLaw, AllocationKind)`` of ``flights`` now: on an
    empty numba cache all their parts at once, in parallel processes (``flatctl._jit.compile_ahead``);
    with a warm cache this only loads them.  A study calls it before its first flight.

    Parameters
    ----------
    flights : iterable of (CompiledLaw, AllocationKind)
        The laws and allocators the flights will run.
    """
    units: dict = {}
    for law, kind in flights:
        for u in _units(CompiledLaw(law), AllocationKind(kind)):
            units[u[0]] = u
    if units:
        _jit.compile_ahead([*units.values(), (_run_blocks, DRIVER_ARGS)])


@functools.cache
def _parts(law: CompiledLaw, kind: AllocationKind) -> np.ndarray:
    """The addresses of a flight's parts (law, memory, allocator, physics) at ``_LAW`` .. ``_CHECK``."""
    parts = _units(law, kind)
    _jit.compile_ahead([*parts, (_run_blocks, DRIVER_ARGS)])  # a first run: in parallel processes
    out = np.array([a for fn, sig in parts for a in _addresses(fn, sig)], dtype=np.int64)
    out.setflags(write=False)
    return out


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
def _run_blocks(
    b0,
    b1,
    parts,
    G,
    M,
    opt,
    mem,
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
    """Instants i0 .. i1-1 of the loop for blocks b0 .. b1-1 (module docstring), the reference arrays
    holding them; without the GIL, so the caller runs disjoint block ranges in several threads."""
    law = _law_at(parts[_LAW], parts[_LAW + 1])
    memory = _memory_at(parts[_MEMORY], parts[_MEMORY + 1])
    allocate = _allocation_at(parts[_ALLOCATION], parts[_ALLOCATION + 1])
    rk4_soa = _soa_at(parts[_SOA], parts[_SOA + 1])
    rk4 = _serial_at(parts[_SERIAL], parts[_SERIAL + 1])
    check = _check_at(parts[_CHECK], parts[_CHECK + 1])
    N = x.shape[0]
    shared = rT.shape[1] == 1
    for b in range(b0, b1):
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
            rk4_work = np.empty((5, 18))  # the scalar RK4's stages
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
                check(xb, rTb, psiTb, act, st, tb, de, ye, t[k], max_err, min_kz)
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
                law(
                    r, v, R, w, rTb, vTb, aTb, jTb, sTb, psiTb, psidTb, psiddTb, mem_b, Gb, Mb, opt, p_cmd, tau_cmd, cs, mem_n
                )  # fmt: skip
                for n in range(nv):
                    if act[n] and cs[n] != 0:
                        st[n] = _CONTROLLER_SINGULAR
                        ctrl_status[lo + n] = cs[n]
                        tb[n] = t[k]
                        act[n] = False
                allocate(
                    p_cmd, tau_cmd, kFb, kMb, Lb, layb, mb, Jxb, Jyb, Jzb, uminb, umaxb, aopt, u_req, u, p_real, tau_real, sat
                )  # fmt: skip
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
                memory(mem_n, p_cmd, p_real, Mb, opt, mem_b)
                for n in range(nv):
                    for i in range(18):
                        x_prev[n, i] = xb[n, i]
                if nv < SOA_MIN:  # too few vehicles to fill a vector: the scalar RK4 (the same bytes)
                    rk4(xb, p_real, tau_real, mb, gb, Jxb, Jyb, Jzb, dt, n_sub, act, rk4_work)
                else:
                    for n in range(nv):
                        tx[n] = tau_real[n, 0]
                        ty[n] = tau_real[n, 1]
                        tz[n] = tau_real[n, 2]
                        for i in range(18):
                            XS[i, n] = xb[n, i]
                    rk4_soa(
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
    parts = _parts(CompiledLaw(step.law), AllocationKind(allocation.kind))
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
            _run_blocks(0, n_blocks, *args)
            return
        futures = [threads.submit(_run_blocks, b0, b1, *args) for b0, b1 in ranges[1:]]
        _run_blocks(ranges[0][0], ranges[0][1], *args)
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
                parts,
                step.gains,
                step.model,
                np.ascontiguousarray(step.options, dtype=np.float64),
                mem,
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
