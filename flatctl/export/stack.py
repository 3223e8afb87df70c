"""Worst-case stack of a function of an ARM Thumb-2 program, from its disassembly.

For code flatctl compiles, gcc's ``-fstack-usage`` gives each function's frame; for code it
links but does not compile (newlib's libm, libgcc) there is no ``.su`` file, so the frames are
read from the machine code: :func:`parse_objdump` reads ``objdump -d`` of a linked ELF, and for
each function adds up every instruction that moves the stack pointer down (``push``,
``vpush``, ``stmdb sp!``, ``sub sp, #N``, ``str rX, [sp, #-N]!``) and collects its direct
calls (``bl``, and ``b``/``b.w`` to another function's entry: a tail call).

The sum of all the decrements of a function bounds its frame from above (a function whose
frame is built in two places, on two paths, is counted as if both ran); a tail call is counted
on top of the caller's frame, which the caller released before the branch (also an upper
bound).  :func:`worst_stack` adds the frames along the deepest chain of calls.  A dynamic
stack adjustment (``sub sp, sp, rN``: alloca, variable-length arrays), an indirect call
(``blx rN``) or recursion make the bound unknown, and the analysis says so instead of
guessing.  Interrupts are not included: on a Cortex-M4F an exception pushes up to 104 bytes
(with the lazily stacked FPU context) on the stack of the interrupted code.
"""

from __future__ import annotations

import re
from dataclasses import dataclass

__all__ = ["FunctionCode", "StackBound", "StackError", "parse_objdump", "worst_stack"]


class StackError(RuntimeError):
    """The worst-case stack cannot be bounded (dynamic stack, indirect call, recursion)."""


@dataclass(frozen=True)
class FunctionCode:
    """What the disassembly says of one function.

    Attributes
    ----------
    name : str
    frame : int
        Sum of the stack-pointer decrements [bytes] (an upper bound of its frame).
    calls : tuple of str
        Functions it calls directly (``bl``) or tail-calls (``b`` to a function entry).
    dynamic : tuple of str
        Instructions that move the stack by a run-time amount or call through a register
        (empty for a function whose stack is bounded).
    """

    name: str
    frame: int
    calls: tuple[str, ...]
    dynamic: tuple[str, ...] = ()


@dataclass(frozen=True)
class StackBound:
    """Worst-case stack of a function and the chain of calls that reaches it.

    Attributes
    ----------
    function : str
    bytes : int
        Upper bound of the stack the function and everything it calls use [bytes].
    chain : tuple of (str, int)
        The deepest call chain, from ``function`` down: (function, frame bytes).
    """

    function: str
    bytes: int
    chain: tuple[tuple[str, int], ...]


_FUNCTION = re.compile(r"^([0-9a-f]+) <([^>]+)>:$")
_INSTRUCTION = re.compile(r"^\s+([0-9a-f]+):\s+([a-z][a-z0-9.]*)\s*(.*)$")
_TARGET = re.compile(r"<([^>+]+)(\+0x[0-9a-f]+)?>")
_REGISTER = re.compile(r"^([rsd])(\d+)$")
_BRANCH = re.compile(r"^b(eq|ne|cs|cc|hs|lo|mi|pl|vs|vc|hi|ls|ge|lt|gt|le|al)?$")


def _count_registers(text: str) -> int:
    """Bytes of a register list ``{r4, r5, lr}``, ``{r4-r11, lr}``, ``{s16-s31}`` or ``{d8-d15}``."""
    inner = text[text.index("{") + 1 : text.index("}")]
    total = 0
    for item in (s.strip() for s in inner.split(",")):
        width = 8 if item.startswith("d") else 4
        if "-" in item:
            lo, hi = (_REGISTER.match(x.strip()) for x in item.split("-"))
            total += width * (int(hi.group(2)) - int(lo.group(2)) + 1)
        else:
            total += width
    return total


def _decrement(mnemonic: str, operands: str) -> int | None:
    """Bytes an instruction moves sp down (0: none); None: by a run-time amount."""
    base = mnemonic.split(".")[0]
    ops = operands.split(";")[0].split("@")[0].strip()
    if base in ("push", "vpush"):
        return _count_registers(ops)
    if base in ("stmdb", "stmfd", "vstmdb") and ops.startswith("sp!"):
        return _count_registers(ops)
    if base in ("sub", "subw") and re.match(r"^sp,\s*(sp,\s*)?", ops):
        rest = re.sub(r"^sp,\s*(sp,\s*)?", "", ops)
        if rest.startswith("#"):
            return int(rest[1:].split()[0], 0)
        return None  # sub sp, sp, rN
    if base in ("str", "strd", "vstr", "strb", "strh") and re.search(r"\[sp, #-(\d+)\]!", ops):
        return int(re.search(r"\[sp, #-(\d+)\]!", ops).group(1))
    if base == "add" and re.match(r"^sp,\s*(sp,\s*)?#-", ops):
        return int(re.sub(r"^sp,\s*(sp,\s*)?#-", "", ops).split()[0], 0)
    if base == "mov" and ops.startswith("sp,"):
        return 0  # restores a saved stack pointer (frame pointer epilogue)
    return 0


def parse_objdump(text: str) -> dict[str, FunctionCode]:
    """Functions of ``objdump -d --no-show-raw-insn`` output of a Thumb-2 ELF (see module docstring).

    Parameters
    ----------
    text : str
        The disassembly: function headers ``<addr> <name>:`` followed by instruction lines.

    Returns
    -------
    dict of str to FunctionCode
        Every function of the disassembly by name: the sum of its stack-pointer decrements
        [bytes], its direct and tail calls (in order of first appearance, without repeats), and
        the instructions whose stack effect is not static.
    """
    functions: dict[str, dict] = {}
    current = None
    for line in text.splitlines():
        m = _FUNCTION.match(line)
        if m:
            current = {"frame": 0, "calls": [], "dynamic": []}
            functions[m.group(2)] = current
            continue
        m = _INSTRUCTION.match(line)
        if not m or current is None:
            continue
        mnemonic, operands = m.group(2), m.group(3)
        if mnemonic.startswith(".") or mnemonic == "udf":
            continue
        dec = _decrement(mnemonic, operands)
        if dec is None:
            current["dynamic"].append(f"{mnemonic} {operands}".strip())
        else:
            current["frame"] += dec
        base = mnemonic.split(".")[0]
        target = _TARGET.search(operands)
        if base in ("bl", "blx"):
            if target:
                current["calls"].append(target.group(1))
            else:
                current["dynamic"].append(f"{mnemonic} {operands}".strip())
        elif _BRANCH.match(base) and target and target.group(2) is None:
            current["calls"].append(target.group(1))  # a branch to a function's entry: tail call
    out = {}
    for name, f in functions.items():
        out[name] = FunctionCode(name, f["frame"], tuple(dict.fromkeys(f["calls"])), tuple(f["dynamic"]))
    return out


def worst_stack(functions: dict[str, FunctionCode], root: str, frames: dict[str, int] | None = None) -> StackBound:
    """Worst-case stack of ``root``: its frame plus the deepest chain of its callees.

    Parameters
    ----------
    functions : dict
        From :func:`parse_objdump`.
    root : str
        The function (e.g. ``flatctl_snap_step``).
    frames : dict, optional
        Frames known better than from the disassembly (gcc's ``-fstack-usage``), by function
        [bytes].

    Returns
    -------
    StackBound
        ``root``, its worst-case stack [bytes] (its frame plus the deepest chain of callees; a
        call back to a function's own entry is ignored) and that chain.

    Raises
    ------
    StackError
        A function on some chain is unknown, has a dynamic stack or an indirect call, or the
        call graph has a cycle.
    """
    frames = frames or {}
    memo: dict[str, tuple[int, tuple[tuple[str, int], ...]]] = {}

    def visit(name: str, path: tuple[str, ...]) -> tuple[int, tuple[tuple[str, int], ...]]:
        if name in path:
            raise StackError(f"recursion: {' -> '.join((*path, name))}; the stack is unbounded")
        if name in memo:
            return memo[name]
        if name not in functions:
            raise StackError(f"{name} (called by {path[-1] if path else root}) is not in the disassembly")
        f = functions[name]
        if f.dynamic:
            raise StackError(f"{name}: stack not statically bounded ({f.dynamic[0]})")
        frame = frames.get(name, f.frame)
        best: tuple[int, tuple[tuple[str, int], ...]] = (0, ())
        for callee in f.calls:
            if callee == name:
                continue  # a loop back to the function's own entry
            got = visit(callee, (*path, name))
            if got[0] > best[0]:
                best = got
        result = (frame + best[0], ((name, frame), *best[1]))
        memo[name] = result
        return result

    total, chain = visit(root, ())
    return StackBound(root, total, chain)
