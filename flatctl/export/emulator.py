"""The Cortex-M4F harness under QEMU: the generated controllers stepped on an emulated processor.

:func:`run_harness` writes the records (controller configuration, then per step a state, a
reference and, for Snap, a memory; the structs of the float build, byte for byte) into a file,
boots the harness ELF of :func:`flatctl.export.cortex_m4f.build` on QEMU's ``mps2-an386``
board (a Cortex-M4 with FPU), which reads them over semihosting, steps the controller on each
and prints every output word, and parses what it printed.

Instructions are counted, not timed: QEMU runs with ``-icount shift=10``, where each guest
instruction advances the virtual clock by exactly 2^10 ns, and the harness reads the SysTick
timer (clocked by the board's 25 MHz system clock) before and after each step: 25.6 ticks per
instruction, so the count is exact after rounding.  (QEMU 7.2 does not model the DWT cycle
counter, which reads 0, and Debian's QEMU ships no TCG plugins such as libinsn.)  An emulator
counts instructions, not cycles: on the silicon a VFP divide or square root takes 14 cycles, a
load 2, a taken branch 2 to 4; the M4 issues at most one instruction per cycle, so N
instructions take at least N cycles (N / 168 us at the Crazyflie's 168 MHz).

The stack a step used is measured too: the harness paints the free stack before each step and
finds the deepest word the step overwrote, a lower bound to check the static worst case of
:class:`flatctl.export.cortex_m4f.ControllerBuild` against.
"""

from __future__ import annotations

import shutil
import subprocess
import tempfile
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from .c_backend import struct_dtype
from .cortex_m4f import ToolchainError

__all__ = [
    "HARNESS_LIBM",
    "ICOUNT_SHIFT",
    "MACHINE",
    "SYSCLK_HZ",
    "Emulator",
    "HarnessError",
    "HarnessRun",
    "HostComparison",
    "compare_with_host",
    "host_libm",
    "run_harness",
    "seeded_inputs",
    "traced_step_instructions",
    "write_inputs",
]

#: QEMU's board: ARM MPS2 with the AN386 FPGA image, a Cortex-M4 with FPU (FPv4-SP).
MACHINE = "mps2-an386"
#: -icount shift: each instruction advances QEMU's virtual clock by 2^shift ns.
ICOUNT_SHIFT = 10
#: The MPS2 board's system clock, which SysTick counts (CLKSOURCE = processor clock) [Hz].
SYSCLK_HZ = 25_000_000
_TICKS_PER_INSTRUCTION = SYSCLK_HZ * 2**ICOUNT_SHIFT / 1e9

#: The libm calls the harness repeats on each record's inputs (the columns of HarnessRun.libm):
#: every argument the generated steps pass to a libm function that is not exact or correctly
#: rounded (sqrtf is the FPU's vsqrt.f32, floorf is exact): Snap's atan2f(R[1][0], R[0][0]),
#: the cascades' cosf(psi_T) and sinf(psi_T).
HARNESS_LIBM = ("atan2f", "cosf", "sinf")

_KIND_CODE = {"snap": 1, "mellinger": 2, "lee": 3}
_MAGIC = 0x54434C46
_VERSION = 1


class HarnessError(RuntimeError):
    """The harness failed on the emulator (the message has its output)."""


@dataclass(frozen=True)
class Emulator:
    """``qemu-system-arm`` and its version (first line of ``--version``).

    Found with :meth:`find`.

    Attributes
    ----------
    path : str
        The executable.
    version : str
        First line of its ``--version`` output (``"qemu-system-arm"`` if it printed none).
    """

    path: str
    version: str

    @classmethod
    def find(cls) -> Emulator:
        """The emulator on PATH; :class:`~flatctl.export.cortex_m4f.ToolchainError` names the package."""
        path = shutil.which("qemu-system-arm")
        if path is None:
            raise ToolchainError(
                "qemu-system-arm not found: install the Debian package qemu-system-arm (apt-get install qemu-system-arm)",
                "qemu-system-arm",
            )
        try:
            out = subprocess.run([path, "--version"], capture_output=True, text=True, timeout=30, check=False).stdout
        except OSError as exc:
            raise ToolchainError(f"cannot run {path}: {exc}", "qemu-system-arm") from exc
        return cls(path, out.splitlines()[0] if out else "qemu-system-arm")


@dataclass(frozen=True)
class HarnessRun:
    """What the harness printed for each record.

    Attributes
    ----------
    controller : str
        ``snap``, ``mellinger`` or ``lee``.
    command : numpy.ndarray, shape (n,)
        ``flatctl_command_t`` of each step (float build layout,
        :func:`~flatctl.export.c_backend.struct_dtype`): thrust ``p`` [N], torque ``tau``
        [N m], rotor speeds ``s`` [rad/s], the thrust and torque the clamped rotors deliver
        (``p_realized`` [N], ``tau_realized`` [N m]) and ``status``.
    memory : numpy.ndarray or None
        ``flatctl_snap_memory_t`` written by each Snap step (``p`` [N], ``p_dot`` [N/s]);
        None for the memoryless laws.
    instructions : numpy.ndarray of int
        Instructions each step executed, its call and return included.
    stack : numpy.ndarray of int
        Bytes of stack each step (and the libm functions it called) wrote below its caller.
    libm : numpy.ndarray, float32, shape (n, 3)
        newlib's ``atan2f(R[1][0], R[0][0])``, ``cosf(psi_T)``, ``sinf(psi_T)`` on the
        record's inputs: the arguments of every libm call of the steps (Snap's heading angle,
        the cascades' reference heading), to compare with the host's C library.
    emulator : str
        The QEMU version.
    """

    controller: str
    command: np.ndarray
    memory: np.ndarray | None
    instructions: np.ndarray
    stack: np.ndarray
    libm: np.ndarray
    emulator: str


def write_inputs(
    path: str | Path,
    controller: str,
    config: np.ndarray,
    state: np.ndarray,
    reference: np.ndarray,
    memory: np.ndarray | None = None,
) -> Path:
    """The harness's input file (layout in ``flatctl/export/harness/flatctl_harness.c``).

    A header of eight little-endian ``uint32`` (magic, version, controller code, record count,
    the four struct sizes), the configuration, then per record the state, reference and
    memory bytes.

    Parameters
    ----------
    path : path
        The file to write (overwritten).
    controller : str
        ``snap``, ``mellinger`` or ``lee``.
    config : numpy.ndarray
        One ``flatctl_<controller>_config_t`` (float layout; shape () or (1,)), fields in SI
        units (:func:`~flatctl.export.c_backend.config_struct`: [kg], [m], [s], ...).
    state, reference : numpy.ndarray
        ``flatctl_state_t`` and ``flatctl_flat_ref_t`` of each record (float layout), shape
        (n,): :func:`~flatctl.export.c_backend.state_struct` ([m], [m/s], [-], [rad/s]) and
        :func:`~flatctl.export.c_backend.reference_struct` ([m] ... [m/s^4], [rad]).
    memory : numpy.ndarray, optional
        ``flatctl_snap_memory_t`` of each record (Snap only), shape (n,): ``p`` [N],
        ``p_dot`` [N/s].

    Returns
    -------
    Path
        ``path``.

    Raises
    ------
    ValueError
        Unknown controller, more than one configuration row, record counts that differ, or a
        memory given for a memoryless law (or missing for Snap).
    """
    if controller not in _KIND_CODE:
        raise ValueError(f"controller must be one of {', '.join(_KIND_CODE)}, got {controller!r}")
    if np.shape(config) not in ((), (1,)):
        raise ValueError("the harness runs one configuration (one row of gains and parameters)")
    n = state.shape[0]
    if reference.shape[0] != n or (memory is not None and memory.shape[0] != n):
        raise ValueError("state, reference and memory must have the same number of records")
    if (memory is not None) != (controller == "snap"):
        raise ValueError("a memory is given for Snap, and only for Snap")
    mem_size = memory.dtype.itemsize if memory is not None else 0
    header = np.array(
        [_MAGIC, _VERSION, _KIND_CODE[controller], n, config.dtype.itemsize, state.dtype.itemsize]
        + [reference.dtype.itemsize, mem_size],
        dtype="<u4",
    )
    parts = [state.tobytes(), reference.tobytes()] + ([memory.tobytes()] if memory is not None else [])
    row = [state.dtype.itemsize, reference.dtype.itemsize, mem_size]
    records = np.empty((n, sum(row)), dtype=np.uint8)
    offset = 0
    for data, size in zip(parts, row, strict=False):
        records[:, offset : offset + size] = np.frombuffer(data, dtype=np.uint8).reshape(n, size)
        offset += size
    path = Path(path)
    path.write_bytes(header.tobytes() + np.ascontiguousarray(config).reshape(1).tobytes() + records.tobytes())
    return path


def _words(tokens: list[str]) -> np.ndarray:
    return np.array([int(t, 16) for t in tokens], dtype="<u4")


def run_harness(
    elf: str | Path,
    controller: str,
    config: np.ndarray,
    state: np.ndarray,
    reference: np.ndarray,
    memory: np.ndarray | None = None,
    emulator: Emulator | None = None,
    timeout: float = 300.0,
    trace: str | Path | None = None,
) -> HarnessRun:
    """Run the harness ELF of ``controller`` under QEMU on the given records.

    Parameters
    ----------
    elf : path
        ``harness_<controller>.elf`` of :func:`flatctl.export.cortex_m4f.build`.
    controller : str
        ``snap``, ``mellinger`` or ``lee`` (the one the ELF was built for).
    config, state, reference, memory : numpy.ndarray
        As for :func:`write_inputs` (float layout: :func:`~flatctl.export.c_backend.struct_dtype`
        with ``"float"``; SI units [m], [m/s], [rad/s], [N]); ``memory`` for Snap only.
    emulator : Emulator, optional
        Default: :meth:`Emulator.find`.
    timeout : float
        Wall-clock time before the emulation is abandoned [s].
    trace : path, optional
        Also log every executed instruction to this file (QEMU ``-singlestep -d exec,nochain``:
        one line per instruction, ``[.../pc/...]``), to check the instruction count.

    Returns
    -------
    HarnessRun
        Per record: the command and Snap memory the target computed, the instructions and
        stack bytes of the step, newlib's libm results, and the QEMU version.

    Raises
    ------
    HarnessError
        The harness did not finish (fault, bad input file, timeout).
    """
    emu = emulator or Emulator.find()
    n = state.shape[0]
    with tempfile.TemporaryDirectory(prefix="flatctl-qemu-") as tmp:
        folder = Path(tmp)
        write_inputs(folder / "inputs.bin", controller, config, state, reference, memory)
        console = folder / "console.txt"
        cmd = [
            emu.path,
            "-M",
            MACHINE,
            "-display",
            "none",
            "-monitor",
            "none",
            "-serial",
            "null",
            "-icount",
            f"shift={ICOUNT_SHIFT},align=off,sleep=off",
            "-chardev",
            f"file,id=semihosting,path={console}",
            "-semihosting-config",
            "enable=on,target=native,chardev=semihosting,arg=inputs.bin",
            "-kernel",
            str(Path(elf).resolve()),
        ]
        if trace is not None:
            cmd += ["-singlestep", "-d", "exec,nochain", "-D", str(Path(trace).resolve())]
        try:
            res = subprocess.run(
                cmd, cwd=folder, capture_output=True, text=True, timeout=timeout, stdin=subprocess.DEVNULL
            )
        except subprocess.TimeoutExpired:
            raise HarnessError(f"{Path(elf).name}: no result from {emu.version} after {timeout:.0f} s") from None
        except OSError as exc:
            raise HarnessError(f"cannot run {emu.path}: {exc}") from exc
        text = console.read_text() if console.is_file() else ""
        if res.returncode != 0 or not text.rstrip().endswith(f"end {n:08x}"):
            tail = "\n".join((text + res.stderr).strip().splitlines()[-5:])
            raise HarnessError(f"{Path(elf).name} on {MACHINE} exited with status {res.returncode}: {tail}")
    lines = text.strip().splitlines()
    head = lines[0].split()
    if head[0] != "flatctl-harness" or int(head[2], 16) != _KIND_CODE[controller] or int(head[3], 16) != n:
        raise HarnessError(f"{Path(elf).name}: unexpected first line {lines[0]!r}")
    calibration = int(head[4], 16)
    rows = [ln.split() for ln in lines[1 : n + 1]]
    if [int(r[0], 16) for r in rows] != list(range(n)):
        raise HarnessError(f"{Path(elf).name}: records missing from the output")
    cmd_dtype = struct_dtype("flatctl_command_t", "float")
    mem_dtype = struct_dtype("flatctl_snap_memory_t", "float") if memory is not None else None
    n_cmd = cmd_dtype.itemsize // 4
    n_mem = mem_dtype.itemsize // 4 if mem_dtype is not None else 0
    words = np.array([_words(r[3:]) for r in rows]).reshape(n, -1)
    if words.shape[1] != n_cmd + n_mem + 3:
        raise HarnessError(f"{Path(elf).name}: {words.shape[1]} words per record, expected {n_cmd + n_mem + 3}")
    ticks = np.array([int(r[1], 16) for r in rows], dtype=np.int64)
    overhead = round(calibration / _TICKS_PER_INSTRUCTION)
    instructions = np.rint(ticks / _TICKS_PER_INSTRUCTION).astype(np.int64) - overhead
    command = np.ascontiguousarray(words[:, :n_cmd]).view(cmd_dtype).reshape(n)
    mem = np.ascontiguousarray(words[:, n_cmd : n_cmd + n_mem]).view(mem_dtype).reshape(n) if n_mem else None
    libm = np.ascontiguousarray(words[:, n_cmd + n_mem :]).view(np.float32)
    return HarnessRun(
        controller=controller,
        command=command,
        memory=mem,
        instructions=instructions,
        stack=np.array([int(r[2], 16) for r in rows], dtype=np.int64),
        libm=libm,
        emulator=emu.version,
    )


def host_libm(state: np.ndarray, reference: np.ndarray) -> np.ndarray:
    """The host C library's ``atan2f(R[1][0], R[0][0])``, ``cosf(psi_T)``, ``sinf(psi_T)`` of each
    record: the columns of :attr:`HarnessRun.libm`, from the library the host's float build
    calls (glibc on Linux).

    Parameters
    ----------
    state : numpy.ndarray, shape (n,)
        ``flatctl_state_t`` records (:func:`~flatctl.export.c_backend.state_struct`); only
        ``R`` [-] is read.
    reference : numpy.ndarray, shape (n,)
        ``flatctl_flat_ref_t`` records; only ``psi`` [rad] is read.

    Returns
    -------
    numpy.ndarray, float32, shape (n, 3)
        Heading angle [rad], cosine [-] and sine [-] of the reference yaw, per record.

    Raises
    ------
    HarnessError
        The host's libm cannot be found.
    """
    import ctypes
    import ctypes.util

    name = ctypes.util.find_library("m")
    if name is None:
        raise HarnessError("the host's C math library (libm) was not found")
    lib = ctypes.CDLL(name)
    f = ctypes.c_float
    funcs = []
    for fn, nargs in zip(HARNESS_LIBM, (2, 1, 1), strict=True):
        c = getattr(lib, fn)
        c.argtypes, c.restype = [f] * nargs, f
        funcs.append(c)
    R, psi = state["R"], reference["psi"]
    out = np.empty((state.shape[0], 3), dtype=np.float32)
    for i in range(state.shape[0]):
        out[i, 0] = funcs[0](float(R[i, 1, 0]), float(R[i, 0, 0]))
        out[i, 1] = funcs[1](float(psi[i]))
        out[i, 2] = funcs[2](float(psi[i]))
    return out


@dataclass(frozen=True)
class HostComparison:
    """The emulated Cortex-M4F step against the host's float build of the same C, record by record.

    Attributes
    ----------
    controller : str
    status_equal : numpy.ndarray of bool
        The two builds returned the same status.
    identical : numpy.ndarray of bool
        Every output word (command, and the Snap memory) is the same bit pattern.
    libm_equal : numpy.ndarray of bool
        newlib (target) and the host's C library gave the same bits for every libm call the
        step makes on that record (the functions of ``calls``).
    libm_ulps : dict
        Per libm function the step calls: the difference in units in the last place between
        the two libraries, per record.
    max_relative : float
        Largest difference of the commanded thrust and torque over the records both builds
        call ok, relative to the largest magnitude of that output over them [-].
    """

    controller: str
    status_equal: np.ndarray
    identical: np.ndarray
    libm_equal: np.ndarray
    libm_ulps: dict
    max_relative: float


def _ulps(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """|a - b| in float32 units in the last place (ordered integer distance)."""

    def ordered(x):
        i = np.ascontiguousarray(x, dtype=np.float32).view(np.int32).astype(np.int64)
        return np.where(i < 0, -(i & 0x7FFFFFFF), i)

    return np.abs(ordered(a) - ordered(b))


def compare_with_host(
    run: HarnessRun,
    controller,
    state,
    reference,
    memory=None,
    calls: tuple[str, ...] = HARNESS_LIBM,
) -> HostComparison:
    """Compare a harness run with the host's float build (:func:`flatctl.export.c_controller`)
    stepping the same controller on the same inputs.

    Parameters
    ----------
    run : HarnessRun
        From :func:`run_harness` on the inputs below.
    controller : SnapController, MellingerController or LeeController
        The controller whose configuration the run used.
    state, reference, memory
        The batched inputs of the run (:class:`~flatctl.VehicleState`,
        :class:`~flatctl.trajectories.FlatOutput`, :class:`~flatctl.controllers.SnapMemory`).
    calls : tuple of str
        The libm functions the step calls (e.g. a build's ``undefined`` symbols); those of
        :data:`HARNESS_LIBM` among them decide :attr:`HostComparison.libm_equal`.

    Returns
    -------
    HostComparison
        Per record: equal status, bit-identical outputs, equal libm results (and their ulps);
        and the largest relative difference of thrust and torque [-].
    """
    from ..controllers import Command
    from .c_backend import c_controller, memory_struct, reference_struct, state_struct

    host = c_controller(controller, "float")
    out = Command.empty(state.n)
    mem_next = host.step_into(state, reference, memory, out)
    words = np.frombuffer(host.last_command.tobytes(), dtype="<u4").reshape(state.n, -1)
    target = np.frombuffer(run.command.tobytes(), dtype="<u4").reshape(state.n, -1)
    identical = np.all(words == target, axis=1)
    if run.memory is not None:
        hm = np.frombuffer(memory_struct(mem_next, "float").tobytes(), dtype="<u4").reshape(state.n, -1)
        tm = np.frombuffer(run.memory.tobytes(), dtype="<u4").reshape(state.n, -1)
        identical &= np.all(hm == tm, axis=1)
    libm = host_libm(state_struct(state, "float"), reference_struct(reference, "float"))
    used = [k for k, fn in enumerate(HARNESS_LIBM) if fn in calls]
    ulps = {HARNESS_LIBM[k]: _ulps(run.libm[:, k], libm[:, k]) for k in used}
    libm_equal = np.all(np.stack([u == 0 for u in ulps.values()]), axis=0) if ulps else np.ones(state.n, bool)
    hc, tc = host.last_command, run.command
    ok = (hc["status"] == 0) & (tc["status"] == 0)
    rel = 0.0
    for name in ("p", "tau"):
        h = hc[name][ok].astype(float).reshape(ok.sum(), -1)
        t = tc[name][ok].astype(float).reshape(ok.sum(), -1)
        scale = np.maximum(np.abs(h).max(axis=0, initial=0.0), 1e-30)
        rel = max(rel, float((np.abs(t - h) / scale).max(initial=0.0)))
    return HostComparison(
        controller=run.controller,
        status_equal=hc["status"] == tc["status"],
        identical=identical,
        libm_equal=libm_equal,
        libm_ulps=ulps,
        max_relative=rel,
    )


def seeded_inputs(n: int, seed: int = 0, psi_range: float = np.pi):
    """Seeded states, references and Snap memories to check a build on (n records).

    Attitudes spread over tilts up to ~70 degrees and every heading, positions and velocities
    within 1 m and 1 m/s of the reference, body rates up to 2 rad/s, reference derivatives of
    helix-like size, yaw psi_T uniform in [-psi_range, psi_range] [rad], stored thrust 2..8 N.

    Parameters
    ----------
    n : int
        Number of records.
    seed : int, optional
        Seed of :func:`numpy.random.default_rng` (same seed, same inputs).
    psi_range : float, optional
        Half-width of the reference yaw's range [rad] (default pi).

    Returns
    -------
    state : flatctl.VehicleState
    reference : flatctl.trajectories.FlatOutput
    memory : flatctl.controllers.SnapMemory
    """
    from .. import VehicleState, so3
    from ..controllers import SnapMemory
    from ..trajectories import FlatOutput

    rng = np.random.default_rng(seed)
    R = so3.exp_map(rng.uniform(-1, 1, (n, 3)) * np.array([[1.2, 1.2, 3.0]]))
    state = VehicleState(rng.uniform(-1, 1, (n, 3)), rng.uniform(-1, 1, (n, 3)), R, rng.uniform(-2, 2, (n, 3)))

    def v(scale):
        return scale * rng.uniform(-1, 1, (n, 3))

    psi = rng.uniform(-psi_range, psi_range, n)
    reference = FlatOutput(v(1), v(1), v(3), v(5), v(10), psi, rng.uniform(-1, 1, n), rng.uniform(-1, 1, n))
    memory = SnapMemory(rng.uniform(2, 8, n), rng.uniform(-5, 5, n))
    return state, reference, memory


def traced_step_instructions(trace: str | Path, elf: str | Path, controller: str, nm: str) -> np.ndarray:
    """Instructions of each call of the step in a single-step trace (``run_harness(trace=...)``).

    Counts the executed instructions from the step's entry up to the return to its caller (the
    instruction after the ``bl``), libm calls included and the caller's argument setup
    excluded: an independent count to check :attr:`HarnessRun.instructions` against.

    Parameters
    ----------
    trace : path
        The trace file.
    elf : path
        The harness ELF that ran (for the step's address).
    controller : str
        ``snap``, ``mellinger`` or ``lee``: whose ``flatctl_<controller>_step`` is counted.
    nm : str
        ``arm-none-eabi-nm`` (:attr:`flatctl.export.cortex_m4f.Toolchain.nm`).

    Returns
    -------
    numpy.ndarray of int
        Instructions of each call of the step, in the order of the trace.
    """
    symbols = subprocess.run([nm, str(elf)], capture_output=True, text=True, check=True).stdout
    entry = next(
        int(ln.split()[0], 16) for ln in symbols.splitlines() if ln.split()[-1:] == [f"flatctl_{controller}_step"]
    )
    pcs = [int(ln.split("[", 1)[1].split("/")[1], 16) for ln in Path(trace).read_text().splitlines() if "[" in ln]
    counts = []
    i = 0
    while True:
        try:
            i = pcs.index(entry & ~1, i)
        except ValueError:
            break
        back = pcs[i - 1] + 4  # the bl (a 32-bit Thumb-2 instruction) before the entry, and its return address
        j = pcs.index(back, i)
        counts.append(j - i)
        i = j
    return np.array(counts, dtype=np.int64)
