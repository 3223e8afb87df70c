"""numba-compiled generated kernels for the batched hot paths.

The kernels are the generated functions of ``flatctl/_generated`` bound to
:data:`flatctl._backends.MATH` and compiled with numba (cached on disk).  Division by
zero yields inf/nan (``error_model="numpy"``) so that the callers can turn singular
points into statuses; no fast-math, so results are IEEE-reproducible.
"""

from __future__ import annotations

import dataclasses
import math
import os

import numba

from ._backends import MATH
from ._generated import control_laws, dynamics, flat_outputs, heading, snap_map, translational

JIT_OPTIONS = {"cache": True, "error_model": "numpy", "fastmath": False, "nogil": True}


def njit(fn=None, **extra):
    """numba.njit with flatctl's options (cache, numpy error model, no fast-math)."""
    options = {**JIT_OPTIONS, **extra}
    if fn is None:
        return lambda f: numba.njit(**options)(f)
    return numba.njit(**options)(fn)


@njit
def wrap(a):
    """Angle wrapped to (-pi, pi] [rad] (compiled; numpy twin: ``flatctl.so3.wrap_angle``)."""
    w = a - 2.0 * math.pi * math.floor((a + math.pi) / (2.0 * math.pi))
    if w <= -math.pi:
        w += 2.0 * math.pi
    return w


#: What numba compiles the generated kernels with: math's functions and the compiled wrap.
NUMBA = dataclasses.replace(MATH, name="numba", wrap=wrap)


def _compile(module, name: str, **extra):
    return njit(module.build(NUMBA)[name], **extra)


rigid_body_rhs = _compile(dynamics, "rigid_body_rhs")
#: The same, inlined into its caller (numba IR inlining): the structure-of-arrays RK4 of
#: ``flatctl.vehicle.dynamics.advance_soa`` loops over vehicles with it, and LLVM vectorizes that loop.
rigid_body_rhs_inline = _compile(dynamics, "rigid_body_rhs", inline="always")
mixer = _compile(dynamics, "mixer")
mixer_inverse = _compile(dynamics, "mixer_inverse")
mixer_x = _compile(dynamics, "mixer_x")
mixer_inverse_x = _compile(dynamics, "mixer_inverse_x")

#: Code of the "x" rotor layout in :attr:`flatctl.vehicle.params.ParamArrays.layout` ("+" is 0).
LAYOUT_X = 1


@njit(inline="always")
def mixer_of(layout, u_1, u_2, u_3, u_4, k_F, k_M, L):
    """Eq. (rotors) of a vehicle's rotor layout (code 0 "+", 1 "x"): (p, tau_x, tau_y, tau_z)."""
    if layout == LAYOUT_X:
        return mixer_x(u_1, u_2, u_3, u_4, k_F, k_M, L)
    return mixer(u_1, u_2, u_3, u_4, k_F, k_M, L)


@njit(inline="always")
def mixer_inverse_of(layout, p, tau_x, tau_y, tau_z, k_F, k_M, L):
    """Inverse of eq. (rotors) of a vehicle's rotor layout: (u_1, u_2, u_3, u_4)."""
    if layout == LAYOUT_X:
        return mixer_inverse_x(p, tau_x, tau_y, tau_z, k_F, k_M, L)
    return mixer_inverse(p, tau_x, tau_y, tau_z, k_F, k_M, L)


acceleration_jerk = _compile(translational, "acceleration_jerk")
acceleration_jerk_as_printed = _compile(translational, "acceleration_jerk_as_printed")
yaw_and_rate = _compile(heading, "yaw_and_rate")
heading_vector = _compile(heading, "heading_vector")
snap_map_kernel = _compile(snap_map, "snap_map")
body_frame = _compile(flat_outputs, "body_frame")
flat_output_rates = _compile(flat_outputs, "flat_output_rates")
flat_output_map = _compile(flat_outputs, "flat_output_map")
#: The control laws (``derivations/control_laws.py``); the controllers' batch loops call them.
#: Inlined into the batch loops (numba IR inlining), so that the per-vehicle array views they are
#: called with cost nothing (no call, no reference counting).
snap_law = _compile(control_laws, "snap_law", inline="always")
mellinger_law = _compile(control_laws, "mellinger_law", inline="always")
lee_law = _compile(control_laws, "lee_law", inline="always")
#: The motor-aware wrapper's laws (``flatctl.controllers.MotorAwareController``): the command through
#: the inverse of the rotor lag, and the lag model over one period.
motor_lead_law = _compile(control_laws, "motor_lead_law", inline="always")
motor_advance_law = _compile(control_laws, "motor_advance_law", inline="always")


# --------------------------------------------------------------------------- compiling ahead, in parallel

#: Compile the parts a first run needs in several processes (:func:`compile_ahead`); the environment
#: variable ``FLATCTL_PARALLEL_COMPILE=0`` turns it off.
PARALLEL_COMPILE = os.environ.get("FLATCTL_PARALLEL_COMPILE", "1") != "0"
#: Longest wait for the compiling processes [s]; then they are stopped and this process compiles
#: their shares itself.
COMPILE_TIMEOUT = 300.0
#: Most compiling processes (an LLVM each: more cost memory and gain little for ~8 parts).
MAX_COMPILE_PROCESSES = 4


def _in_cache(dispatcher, sig) -> bool:
    """``dispatcher`` is compiled for ``sig`` here, or numba's disk cache holds it (read from the
    cache's index, nothing loaded).  numba has no public query: this reads its cache index through
    the private API that ``Dispatcher.compile`` itself uses; if that API changes, False."""
    args = tuple(sig.args) if isinstance(sig, numba.core.typing.Signature) else tuple(sig)
    if args in dispatcher.overloads:
        return True
    try:
        cache = dispatcher._cache
        key = cache._index_key(sig, dispatcher.targetctx.codegen())
        return key in cache._cache_file._load_index()
    except Exception:  # noqa: BLE001 - no cache (cache=False), or another numba: compile as usual
        return False


def _cachable(dispatcher) -> bool:
    """numba's disk cache is on for ``dispatcher`` (else a compiling process's work would be lost)."""
    from numba.core import caching

    cache = getattr(dispatcher, "_cache", None)
    return isinstance(cache, caching.Cache) and bool(getattr(cache, "_enabled", False))


def _weight(dispatcher) -> float:
    return _COMPILE_SECONDS.get(dispatcher.py_func.__name__, 1.0)


#: Seconds each part of the compiled loop takes to compile on an empty cache (measured on the
#: 2.6 GHz Xeon of ``reports/benchmarks/reproduce.md``); they only balance the shares.
_COMPILE_SECONDS = {
    "_run_blocks": 4.1,
    "advance_soa": 3.7,
    "_snap_law": 2.6,
    "_lee_law": 2.6,
    "_mellinger_law": 1.5,
    "_least_squares": 2.0,
    "advance_serial_into": 1.2,
    "_torque_priority": 1.0,
    "_clamp": 0.9,
    "_snap_memory": 0.8,
    "divergence_check": 0.3,
    "_keep_memory": 0.1,
}


def _shares(units: list, n: int) -> list[list]:
    """``units`` in ``n`` shares of about equal compile time (longest first, each to the lightest)."""
    shares: list[list] = [[] for _ in range(n)]
    load = [0.0] * n
    for u in sorted(units, key=lambda u: -_weight(u[0])):
        k = load.index(min(load))
        shares[k].append(u)
        load[k] += _weight(u[0])
    return shares


def compile_ahead(units) -> None:
    """Compile every ``(dispatcher, signature)`` of ``units``; those numba's cache does not hold
    are compiled in parallel, in forked processes that write them to the cache.

    A first run of the compiled loop compiles ~8 independent parts (``flatctl.simulation.compiled``,
    15 s of LLVM on one core); they share no code, so they compile as fast in two processes as in
    one.  This process compiles its own share, waits for the others, then loads theirs from the
    cache (cheap).  The compiled code does not depend on the process that compiled it, so the
    results are the same bytes.  Serial (the plain compile) on one core, without ``fork`` (not
    Linux), off the main thread (e.g. a Dask worker's), with a warm cache, for a function numba
    does not cache, when :data:`PARALLEL_COMPILE` is False, and whenever anything of the parallel
    part fails: the serial compile at the end compiles what is missing.

    Parameters
    ----------
    units : iterable of (Dispatcher, Signature or tuple of types)
        The functions and the signatures to compile.
    """
    import sys
    import threading

    units = list(units)
    todo = [u for u in units if _cachable(u[0]) and not _in_cache(*u)]
    cores = len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else 1
    workers = min(cores, numba.config.NUMBA_NUM_THREADS, MAX_COMPILE_PROCESSES, len(todo))
    parallel = (
        PARALLEL_COMPILE
        and workers > 1
        and sys.platform.startswith("linux")
        and threading.current_thread() is threading.main_thread()
    )
    if parallel:
        try:
            _compile_shares(_shares(todo, workers))
        except Exception:  # noqa: BLE001 - no fork, no semaphore (/dev/shm), ...: compile here
            pass
    for dispatcher, sig in units:  # here, or loaded from the cache the other processes wrote
        dispatcher.compile(sig)


def _compile_shares(shares: list[list]) -> list[int]:
    """Compile ``shares[1:]`` in forked processes and ``shares[0]`` here; returns the processes'
    exit codes (0: compiled and cached; None: stopped at the deadline).

    * The fork happens holding numba's compiler lock: no other thread of this process is inside
      numba's compiler then, and each child's only thread owns the (re-entrant) lock.
    * A child resets SIGINT/SIGTERM to their defaults, writes nothing (warnings off) and ends with
      ``os._exit``: no inherited handler, stream lock or exit hook runs in it.
    * numba's cache index update is not atomic between processes (a save reads the index, picks a
      data file, writes both): while the children run, every cache save and load of this process
      tree takes one lock, and a child past the deadline is killed only while holding that lock
      (never in the middle of a save).
    """
    import multiprocessing
    import signal
    import time
    import warnings

    from numba.core import caching
    from numba.core.compiler_lock import global_compiler_lock

    lock = multiprocessing.get_context("fork").Lock()
    save, load = caching.IndexDataCacheFile.save, caching.IndexDataCacheFile.load

    def locked(method):
        def run(self, *args):
            got = lock.acquire(timeout=COMPILE_TIMEOUT)
            try:
                return method(self, *args)
            finally:
                if got:
                    lock.release()

        return run

    def compile_share(share) -> None:
        for dispatcher, sig in share:
            dispatcher.compile(sig)

    pids: list[int] = []
    codes: list[int | None] = []
    caching.IndexDataCacheFile.save, caching.IndexDataCacheFile.load = locked(save), locked(load)
    try:
        with global_compiler_lock, warnings.catch_warnings():
            warnings.simplefilter("ignore", DeprecationWarning)  # Python >= 3.12: fork with threads alive
            for share in shares[1:]:
                pid = os.fork()
                if pid == 0:  # the child
                    code = 1
                    try:
                        signal.signal(signal.SIGINT, signal.SIG_DFL)
                        signal.signal(signal.SIGTERM, signal.SIG_DFL)
                        warnings.simplefilter("ignore")
                        compile_share(share)
                        code = 0
                    finally:
                        os._exit(code)
                pids.append(pid)
        compile_share(shares[0])
        deadline = time.monotonic() + COMPILE_TIMEOUT
        for pid in pids:
            code = None
            while code is None and time.monotonic() < deadline:
                done, status = os.waitpid(pid, os.WNOHANG)
                if done:
                    code = os.waitstatus_to_exitcode(status)
                else:
                    time.sleep(0.01)
            codes.append(code)
    finally:
        stuck = [pid for pid, code in zip(pids, codes + [None] * len(pids), strict=False) if code is None]
        if stuck:
            got = lock.acquire(timeout=COMPILE_TIMEOUT)  # not in the middle of a cache save
            try:
                for pid in stuck:
                    os.kill(pid, signal.SIGKILL)
                    os.waitpid(pid, 0)
            finally:
                if got:
                    lock.release()
        caching.IndexDataCacheFile.save, caching.IndexDataCacheFile.load = save, load
    return codes
