"""The generated controllers on a Cortex-M4F: cross-compiled, sized, stack-bounded, free of double.

The Crazyflie 2.x flies an STM32F405 (Cortex-M4F, 168 MHz, single-precision FPU, 1 MB of flash,
192 KB of RAM), like most small flight controllers.  :func:`build` compiles the generated C for
that processor with Debian's ``arm-none-eabi-gcc`` and newlib, at each of
:data:`OPTIMIZATIONS`, with :data:`FLAGS` (thumbv7em, hard-float ABI, single precision, the
strict warnings of the host build and ``-Werror``), and measures each controller:

* **size**: text, data and bss of the controller's object, and of the step linked alone with
  newlib's libm (``-Wl,--gc-sections``): what the controller adds to a firmware that links no
  libm function yet;
* **stack**: the worst case of the step and everything it calls, newlib's libm included: gcc's
  ``-fstack-usage`` frames for flatctl's functions, the frames read from the machine code for
  the library's (:mod:`flatctl.export.stack`), summed along the deepest call chain; the call
  graph of ``-fcallgraph-info`` is kept to check the disassembly's;
* **no double**: no double-precision instruction (``*.f64``; the FPv4-SP has none, gcc would
  call libgcc's soft-double helpers) and no call to a soft-double helper (``__aeabi_d*``,
  ``__aeabi_f2d``, ``__*df*``) in the object or in the libm code it links (and
  ``-Wdouble-promotion -Werror`` at compile time).

against :data:`BUDGET` (per controller: 8 KB of flash, 1 KB of stack).  It also links, per
controller, the bare-metal harness of ``flatctl/export/harness/`` (start-up code that enables
the FPU, semihosting, a linker script for QEMU's ``mps2-an386`` board), which
:mod:`flatctl.export.emulator` runs under ``qemu-system-arm``.

The tools are Debian's packages :data:`PACKAGES`; :meth:`Toolchain.find` raises
:class:`ToolchainError` naming the package to install when one is missing.
"""

from __future__ import annotations

import json
import os
import re
import shutil
import subprocess
from collections.abc import Sequence
from dataclasses import asdict, dataclass, field, replace
from pathlib import Path

from ..io import ReportFolder
from .compiler import STRICT_FLAGS, CompilerError
from .sources import CONTROLLERS, KIND, source_dir, sources_of, write_sources
from .stack import StackBound, parse_objdump, worst_stack

__all__ = [
    "BUDGET",
    "CPU_FLAGS",
    "FLAGS",
    "HARNESS_FILES",
    "OPTIMIZATIONS",
    "PACKAGES",
    "Budget",
    "ControllerBuild",
    "Sections",
    "TargetBuild",
    "Toolchain",
    "ToolchainError",
    "build",
    "double_precision_code",
    "export_cortex_m4f",
    "harness_dir",
    "makefile",
]

#: The sub-folder of an export that holds the Cortex-M4F build.
TARGET_FOLDER = "cortex-m4f"

#: The Debian packages of the cross toolchain and the emulator.
PACKAGES = ("gcc-arm-none-eabi", "libnewlib-arm-none-eabi", "qemu-system-arm")

#: The processor: Cortex-M4 (thumbv7em), FPv4-SP with 16 double registers, hard-float ABI.
CPU_FLAGS = ("-mcpu=cortex-m4", "-mthumb", "-mfpu=fpv4-sp-d16", "-mfloat-abi=hard")
#: Every compile: the processor, single precision, the strict warnings of the host build
#: (-std=c99 -Wall -Wextra -Werror -pedantic -Wdouble-promotion), one section per function,
#: and -fno-math-errno as the Crazyflie firmware builds (its Makefile's ARCH_CFLAGS): sqrtf
#: becomes the FPU's vsqrt.f32 (the same correctly rounded result) instead of a call that
#: may set errno.
FLAGS = (
    *CPU_FLAGS,
    "-DFLATCTL_USE_FLOAT",
    *STRICT_FLAGS,
    "-fno-math-errno",
    "-ffunction-sections",
    "-fdata-sections",
)
#: The optimization levels built and measured.
OPTIMIZATIONS = ("-O2", "-Os")
#: The harness's sources (package data of flatctl/export/harness/).
HARNESS_FILES = (
    "flatctl_harness.c",
    "flatctl_m4f_startup.c",
    "flatctl_semihosting.c",
    "flatctl_semihosting.h",
    "mps2_an386.ld",
)
_HARNESS_SOURCES = ("flatctl_harness.c", "flatctl_semihosting.c", "flatctl_m4f_startup.c")


@dataclass(frozen=True)
class Budget:
    """What one controller may cost on a Crazyflie 2.x (STM32F405: 1 MB flash, 192 KB RAM).

    Attributes
    ----------
    flash : int
        Code and constants [bytes], with the libm functions the step links (text + data of
        the step linked alone).
    stack : int
        Worst-case stack of one step [bytes], libm included.  The firmware's stabilizer task,
        which calls the controller, has 3 x 150 words = 1800 bytes of stack
        (STABILIZER_TASK_STACKSIZE in bitcraze/crazyflie-firmware src/config/config.h), shared
        with the estimator and the 104-byte frame an interrupt pushes with the FPU context;
        1 KB leaves room for them.
    """

    flash: int = 8192
    stack: int = 1024


#: The budget of the Cortex-M4F build.
BUDGET = Budget()


class ToolchainError(CompilerError):
    """A tool of the Cortex-M4F build is missing; ``package`` is the Debian package to install."""

    def __init__(self, message: str, package: str):
        super().__init__(message)
        self.package = package


def harness_dir() -> Path:
    """``flatctl/export/harness``: the bare-metal harness's C sources and linker script.

    Returns
    -------
    Path
        Absolute path of the package-data folder holding :data:`HARNESS_FILES`.
    """
    return Path(__file__).resolve().parent / "harness"


def _tool(name: str, package: str) -> str:
    path = shutil.which(name)
    if path is None:
        raise ToolchainError(
            f"{name} not found: install the Debian package {package} (apt-get install {package})", package
        )
    return path


def _first_line(cmd: list[str]) -> str:
    try:
        out = subprocess.run(cmd, capture_output=True, text=True, timeout=30, check=False)
    except OSError as exc:
        raise CompilerError(f"cannot run {cmd[0]}: {exc}") from exc
    lines = (out.stdout or out.stderr).strip().splitlines()
    return lines[0] if lines else cmd[0]


@dataclass(frozen=True)
class Toolchain:
    """The cross toolchain: arm-none-eabi gcc and binutils, and newlib for the FPv4-SP multilib.

    Attributes
    ----------
    gcc, objdump, size, nm : str
        Paths of the tools.
    version : str
        First line of ``arm-none-eabi-gcc --version`` (sizes are deterministic for a given one).
    newlib : str
        The newlib version (from ``_newlib.h``).
    libm : str
        The libm of the multilib the flags select (``thumb/v7e-m+fp/hard``).
    """

    gcc: str
    objdump: str
    size: str
    nm: str
    version: str
    newlib: str
    libm: str

    @classmethod
    def find(cls) -> Toolchain:
        """The toolchain on PATH; :class:`ToolchainError` names the Debian package of a missing part."""
        gcc = _tool("arm-none-eabi-gcc", "gcc-arm-none-eabi")
        objdump = _tool("arm-none-eabi-objdump", "binutils-arm-none-eabi")
        size = _tool("arm-none-eabi-size", "binutils-arm-none-eabi")
        nm = _tool("arm-none-eabi-nm", "binutils-arm-none-eabi")
        libm = _first_line([gcc, *CPU_FLAGS, "-print-file-name=libm.a"])
        if not Path(libm).is_absolute() or not Path(libm).is_file():
            raise ToolchainError(
                "newlib's libm for the Cortex-M4F (thumb/v7e-m+fp/hard) not found: install the Debian package "
                "libnewlib-arm-none-eabi (apt-get install libnewlib-arm-none-eabi)",
                "libnewlib-arm-none-eabi",
            )
        return cls(gcc, objdump, size, nm, _first_line([gcc, "--version"]), _newlib_version(gcc), libm)


def _newlib_version(gcc: str) -> str:
    """_NEWLIB_VERSION of the headers the cross compiler uses."""
    cmd = [gcc, *CPU_FLAGS, "-E", "-dM", "-include", "_newlib_version.h", "-x", "c", "/dev/null"]
    try:
        out = subprocess.run(cmd, capture_output=True, text=True, timeout=30, check=False).stdout
    except OSError:
        out = ""
    m = re.search(r'#define\s+_NEWLIB_VERSION\s+"([^"]+)"', out)
    return m.group(1) if m else "unknown"


@dataclass(frozen=True)
class Sections:
    """Bytes of an object or program: text (code and constants), data, bss (``size``'s columns).

    Attributes
    ----------
    text : int
        Code and read-only constants [bytes].
    data : int
        Initialized data [bytes] (in RAM, its initial values in flash).
    bss : int
        Zero-initialized data [bytes] (RAM only).
    """

    text: int
    data: int
    bss: int

    @property
    def flash(self) -> int:
        """text + data: what goes into flash (data's initial values are copied from it)."""
        return self.text + self.data


@dataclass(frozen=True)
class ControllerBuild:
    """One controller at one optimization level on the Cortex-M4F.

    Attributes
    ----------
    controller : str
        ``snap``, ``mellinger`` or ``lee``.
    optimization : str
        ``-O2`` or ``-Os``.
    object : Sections
        The controller's object (its step and its inlined helpers).
    linked : Sections
        The step linked alone with newlib (``--gc-sections``): the object plus the libm
        functions it calls (and newlib's errno state, the data).
    libm : tuple of str
        The library functions linked in.
    frames : dict
        gcc's ``-fstack-usage`` frame of each function of the object [bytes].
    stack : StackBound
        Worst-case stack of the step, libm included, and its deepest call chain.
    calls : tuple of (str, str)
        The object's call graph (``-fcallgraph-info``): (caller, callee) pairs.
    undefined : tuple of str
        External symbols the object needs (the libm functions it calls).
    double : tuple of str
        Double-precision instructions or soft-double calls found in the object or the libm code
        it links (empty: none).
    files : dict
        Products, relative to the build folder: object, su, ci, linked, harness.
    """

    controller: str
    optimization: str
    object: Sections
    linked: Sections
    libm: tuple[str, ...]
    frames: dict[str, int]
    stack: StackBound
    calls: tuple[tuple[str, str], ...]
    undefined: tuple[str, ...]
    double: tuple[str, ...]
    files: dict[str, str] = field(default_factory=dict)

    def within(self, budget: Budget = BUDGET) -> bool:
        """Flash (linked text + data) and worst-case stack within ``budget``."""
        return self.linked.flash <= budget.flash and self.stack.bytes <= budget.stack


@dataclass(frozen=True)
class TargetBuild:
    """Every controller at every optimization level (see :func:`build`).

    Attributes
    ----------
    toolchain : Toolchain
    flags : tuple of str
        :data:`FLAGS` (without the optimization level).
    budget : Budget
    builds : tuple of ControllerBuild
    folder : Path
        Where the products are (``<folder>/<O2|Os>/...``).
    """

    toolchain: Toolchain
    flags: tuple[str, ...]
    budget: Budget
    builds: tuple[ControllerBuild, ...]
    folder: Path

    def get(self, controller: str, optimization: str) -> ControllerBuild:
        """The build of ``controller`` at ``optimization``."""
        for b in self.builds:
            if b.controller == controller and b.optimization == optimization:
                return b
        raise KeyError(f"{controller} {optimization} was not built")

    def path(self, b: ControllerBuild, product: str) -> Path:
        """Absolute path of a product (``object``, ``su``, ``ci``, ``linked``, ``harness``)."""
        return self.folder / b.files[product]

    def to_dict(self) -> dict:
        """JSON-ready summary (no paths outside the build folder, no timings)."""
        tc = self.toolchain
        return {
            "toolchain": {"gcc": tc.version, "newlib": tc.newlib},
            "flags": list(self.flags),
            "optimizations": sorted({b.optimization for b in self.builds}, key=OPTIMIZATIONS.index),
            "budget": asdict(self.budget),
            "controllers": [
                {
                    "controller": b.controller,
                    "optimization": b.optimization,
                    "object": asdict(b.object),
                    "linked": asdict(b.linked),
                    "libm": list(b.libm),
                    "frames": dict(b.frames),
                    "stack": {"bytes": b.stack.bytes, "chain": [list(c) for c in b.stack.chain]},
                    "calls": [list(c) for c in b.calls],
                    "undefined": list(b.undefined),
                    "double": list(b.double),
                    "within_budget": b.within(self.budget),
                    "files": dict(b.files),
                }
                for b in self.builds
            ],
        }


def _run(cmd: Sequence[str], cwd: Path, what: str) -> str:
    try:
        res = subprocess.run(list(cmd), capture_output=True, text=True, timeout=300, check=False, cwd=cwd)
    except OSError as exc:
        raise CompilerError(f"cannot run {cmd[0]}: {exc}") from exc
    if res.returncode != 0:
        msg = (res.stderr or res.stdout).strip().splitlines()
        raise CompilerError(f"{what} failed: {' '.join(cmd)}\n" + "\n".join(msg[:30]))
    return res.stdout


def _sections(tc: Toolchain, path: Path) -> Sections:
    out = _run([tc.size, "-B", path.name], path.parent, f"size of {path.name}")
    row = out.strip().splitlines()[1].split()
    return Sections(int(row[0]), int(row[1]), int(row[2]))


def _frames(su: Path) -> dict[str, int]:
    frames = {}
    for line in su.read_text().splitlines():
        where, size, qualifier = line.split("\t")
        name = where.rsplit(":", 1)[-1]
        if "dynamic" in qualifier and "bounded" not in qualifier:
            raise CompilerError(f"{su.name}: {name} has a dynamic stack frame ({qualifier})")
        frames[name] = int(size)
    return frames


def _calls(ci: Path) -> tuple[tuple[str, str], ...]:
    edges = re.findall(r'edge: \{ sourcename: "([^"]+)" targetname: "([^"]+)"', ci.read_text())
    # static functions are named "<file>:<function>"
    return tuple(dict.fromkeys((a.rsplit(":", 1)[-1], b.rsplit(":", 1)[-1]) for a, b in edges))


_DOUBLE_INSTRUCTION = re.compile(r"^\s+[0-9a-f]+:\s+(v[a-z]+(\.[a-z0-9]+)*\.f64(\.[a-z0-9]+)*)\s", re.M)
_SOFT_DOUBLE = re.compile(r"\b(__aeabi_(d[a-z0-9]+|f2d|u?i2d|u?l2d)|__[a-z]+df[23]|__extendsfdf2|__truncdfsf2)\b")


def double_precision_code(disassembly: str, symbols: str) -> list[str]:
    """Double-precision instructions (``*.f64``) in ``objdump -d`` output and soft-double helpers
    (``__aeabi_dmul``, ``__aeabi_f2d``, ``__muldf3``, ...) named in ``nm`` output.

    Parameters
    ----------
    disassembly : str
        ``objdump -d --no-show-raw-insn`` output, searched for ``v*.f64`` instructions.
    symbols : str
        Text searched for the names of the soft-double helpers of libgcc (typically ``nm``
        output, where calls to them show as undefined or linked symbols).

    Returns
    -------
    list of str
        ``"instruction <mnemonic>"`` for each ``*.f64`` instruction found (in order), then
        ``"soft-double <name>"`` for each helper (sorted), without repeats; empty for code
        free of double precision.
    """
    found = [f"instruction {m.group(1)}" for m in _DOUBLE_INSTRUCTION.finditer(disassembly)]
    found += [f"soft-double {s}" for s in sorted(set(m.group(1) for m in _SOFT_DOUBLE.finditer(symbols)))]
    return list(dict.fromkeys(found))


def makefile(controllers: Sequence[str] = CONTROLLERS, optimizations: Sequence[str] = OPTIMIZATIONS) -> str:
    """A Makefile that rebuilds what :func:`build` builds (objects, stack usage, call graphs,
    harness ELFs), for a user's copy of the export (``make -C DIR/cortex-m4f``).

    Parameters
    ----------
    controllers : sequence of str, optional
        Subset of :data:`~flatctl.export.sources.CONTROLLERS` (default: all).
    optimizations : sequence of str, optional
        Optimization flags (default :data:`OPTIMIZATIONS`); each gets a folder named without
        its dash (``O2/``, ``Os/``).

    Returns
    -------
    str
        The Makefile's text: ``arm-none-eabi-gcc`` with :data:`FLAGS`, targets ``all`` and
        ``clean``.
    """
    opt_dirs = " ".join(o.lstrip("-") for o in optimizations)
    lines = [
        "# flatctl: the generated controllers for a Cortex-M4F (written by flatctl export c --target cortex-m4f)",
        "# make: objects with stack usage (.su) and call graphs (.ci), and the QEMU harness, per level",
        "CC = arm-none-eabi-gcc",
        f"CFLAGS = {' '.join(FLAGS)} -I.. -I.",
        "LDFLAGS = -nostartfiles -Wl,--gc-sections -T mps2_an386.ld",
        f"LEVELS = {opt_dirs}",
        f"CONTROLLERS = {' '.join(controllers)}",
        "",
        "all: $(foreach o,$(LEVELS),$(foreach c,$(CONTROLLERS),$(o)/flatctl_$(c).o $(o)/harness_$(c).elf))",
        "",
        "define LEVEL",
        "$(1)/flatctl_%.o: ../flatctl_%.c ../flatctl_%.h ../flatctl_common.h",
        "\t@mkdir -p $(1)",
        "\t$(CC) $(CFLAGS) -$(1) -fstack-usage -fcallgraph-info=su -c $$< -o $$@",
        "$(1)/harness_%.elf: $(1)/flatctl_%.o " + " ".join(HARNESS_FILES),
        "\t$(CC) $(CFLAGS) -$(1) -DFLATCTL_HARNESS_$$(shell echo $$* | tr a-z A-Z) $(LDFLAGS) "
        + " ".join(_HARNESS_SOURCES)
        + " $$< -lm -o $$@",
        "endef",
        "$(foreach o,$(LEVELS),$(eval $(call LEVEL,$(o))))",
        "",
        "clean:",
        "\trm -rf $(LEVELS)",
        "",
        ".PHONY: all clean",
        "",
    ]
    return "\n".join(lines)


def build(
    folder: str | Path,
    controllers: Sequence[str] = CONTROLLERS,
    optimizations: Sequence[str] = OPTIMIZATIONS,
    sources: str | Path | None = None,
    harness: str | Path | None = None,
    toolchain: Toolchain | None = None,
    budget: Budget = BUDGET,
) -> TargetBuild:
    """Cross-compile, link and measure the controllers for the Cortex-M4F (see the module docstring).

    Parameters
    ----------
    folder : path
        An existing folder the caller owns; the products go to ``folder/O2/``, ``folder/Os/``.
    controllers : sequence of str
        Subset of ``snap``, ``mellinger``, ``lee``.
    optimizations : sequence of str
        Subset of :data:`OPTIMIZATIONS`.
    sources : path, optional
        Folder of the generated C (default: :func:`flatctl.export.source_dir`).
    harness : path, optional
        Folder of the harness sources (default: :func:`harness_dir`).
    toolchain : Toolchain, optional
        Default: :meth:`Toolchain.find`.
    budget : Budget

    Returns
    -------
    TargetBuild

    Raises
    ------
    ToolchainError
        A tool is missing (the message names the Debian package).
    CompilerError
        A compile or link failed (a warning is an error), or a frame is dynamic.
    flatctl.export.stack.StackError
        The stack of a step cannot be bounded.
    """
    tc = toolchain or Toolchain.find()
    folder = Path(folder)
    src = Path(sources) if sources is not None else source_dir()
    har = Path(harness) if harness is not None else harness_dir()
    unknown = [o for o in optimizations if o not in OPTIMIZATIONS]
    if unknown:
        raise ValueError(f"optimization {unknown[0]!r}: allowed {', '.join(OPTIMIZATIONS)}")
    builds = []
    for opt in optimizations:
        out = folder / opt.lstrip("-")
        out.mkdir(parents=True, exist_ok=True)
        for name in controllers:
            builds.append(_build_one(tc, src, har, out, folder, name, opt))
    return TargetBuild(tc, FLAGS, budget, tuple(builds), folder)


def _build_one(tc: Toolchain, src: Path, har: Path, out: Path, root: Path, name: str, opt: str) -> ControllerBuild:
    step = f"flatctl_{name}_step"
    obj = out / f"flatctl_{name}.o"
    src, har = Path(os.path.relpath(src, out)), Path(os.path.relpath(har, out))  # no build path in the products
    cflags = [*FLAGS, opt, f"-I{src}"]
    _run(
        [tc.gcc, *cflags, "-fstack-usage", "-fcallgraph-info=su", "-c", str(src / f"flatctl_{name}.c"), "-o", obj.name],
        out,
        f"compiling flatctl_{name}.c ({opt})",
    )
    su, ci = obj.with_suffix(".su"), obj.with_suffix(".ci")
    frames = _frames(su)
    calls = _calls(ci)
    own = set(frames)
    symbols = _run([tc.nm, obj.name], out, f"nm {obj.name}")
    undefined = tuple(sorted(ln.split()[-1] for ln in symbols.splitlines() if ln.split()[:1] == ["U"]))
    obj_asm = _run([tc.objdump, "-d", "--no-show-raw-insn", obj.name], out, f"objdump {obj.name}")
    # the step alone with newlib: the libm it pulls in, its size and its stack
    linked = out / f"flatctl_{name}_linked.elf"
    _run(
        [tc.gcc, *CPU_FLAGS, opt, "-nostartfiles", "-Wl,--gc-sections", f"-Wl,-e,{step}", f"-Wl,-u,{step}"]
        + [obj.name, "-lm", "-o", linked.name],
        out,
        f"linking {step} with newlib ({opt})",
    )
    asm = _run([tc.objdump, "-d", "--no-show-raw-insn", linked.name], out, f"objdump {linked.name}")
    functions = parse_objdump(asm)
    libm = tuple(sorted(f for f in functions if f not in own))
    linked_symbols = _run([tc.nm, linked.name], out, f"nm {linked.name}")
    double = double_precision_code(obj_asm + asm, symbols + linked_symbols)
    bound = worst_stack(functions, step, frames)
    # the harness: step the controller on records read over semihosting (flatctl.export.emulator)
    elf = out / f"harness_{name}.elf"
    _run(
        [tc.gcc, *cflags, f"-I{har}", f"-DFLATCTL_HARNESS_{name.upper()}", "-nostartfiles", "-Wl,--gc-sections"]
        + ["-T", str(har / "mps2_an386.ld"), *(str(har / f) for f in _HARNESS_SOURCES), obj.name, "-lm"]
        + ["-o", elf.name],
        out,
        f"linking the harness of {name} ({opt})",
    )
    files = {k: p.relative_to(root).as_posix() for k, p in (("object", obj), ("su", su), ("ci", ci))}
    files |= {"linked": linked.relative_to(root).as_posix(), "harness": elf.relative_to(root).as_posix()}
    return ControllerBuild(
        controller=name,
        optimization=opt,
        object=_sections(tc, obj),
        linked=_sections(tc, linked),
        libm=libm,
        frames=frames,
        stack=bound,
        calls=calls,
        undefined=undefined,
        double=tuple(double),
        files=files,
    )


def export_cortex_m4f(
    out: str | Path,
    controllers: Sequence[str] = CONTROLLERS,
    option: str = "--out",
    toolchain: Toolchain | None = None,
) -> tuple[list[Path], TargetBuild]:
    """:func:`flatctl.export.export_c`, plus the Cortex-M4F build in ``out/cortex-m4f/``.

    Writes the generated C (headers, sources, README), and in ``cortex-m4f/``: the harness's
    sources (:data:`HARNESS_FILES`), a ``Makefile`` that rebuilds everything with the same
    flags (:func:`makefile`), the products of :func:`build` at each of :data:`OPTIMIZATIONS`
    (``O2/``, ``Os/``: objects, ``.su`` stack usage, ``.ci`` call graphs, the step linked with
    newlib, the harness ELFs) and ``build.json`` (:meth:`TargetBuild.to_dict`).  The folder
    follows :class:`flatctl.io.ReportFolder`'s rules (kind ``c-export``); nothing is written
    if the build fails.

    Parameters
    ----------
    out : path
        A new or empty folder, or one holding a previous flatctl C export.
    controllers : sequence of str, optional
        Subset of :data:`~flatctl.export.sources.CONTROLLERS` (default: all).
    option : str, optional
        The option that named ``out`` (for error messages).
    toolchain : Toolchain, optional
        Default: :meth:`Toolchain.find`.

    Returns
    -------
    files : list of Path
        Every file written.
    build : TargetBuild
        The measurements (its ``folder`` is ``out/cortex-m4f``).

    Raises
    ------
    flatctl.io.OutputError, ToolchainError, CompilerError
    """
    tc = toolchain or Toolchain.find()
    names = sources_of(controllers)
    with ReportFolder.claim(out, KIND, option) as folder, folder.staging() as tmp:
        write_sources(tmp, names)
        sub = tmp / TARGET_FOLDER
        sub.mkdir()
        for name in HARNESS_FILES:
            (sub / name).write_text((harness_dir() / name).read_text(encoding="utf-8"), encoding="utf-8")
        (sub / "Makefile").write_text(makefile(controllers), encoding="utf-8")
        result = build(sub, controllers, sources=tmp, harness=sub, toolchain=tc)
        summary = json.dumps(result.to_dict(), indent=2, sort_keys=True) + "\n"
        (sub / "build.json").write_text(summary, encoding="utf-8")
        written = sorted(p.relative_to(tmp) for p in tmp.rglob("*") if p.is_file())
    return [Path(out) / p for p in written], replace(result, folder=Path(out) / TARGET_FOLDER)
