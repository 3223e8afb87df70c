"""The system C compiler: shared libraries in a cache, and strict compile checks.

The compiler is ``$CC`` if set, else the first of ``cc``, ``gcc``, ``clang`` on ``PATH``.
Libraries are cached under ``$FLATCTL_CACHE_DIR`` (default ``$XDG_CACHE_HOME/flatctl`` or
``~/.cache/flatctl``) in ``c/<hash>/``, the hash covering the sources, the flags and the
compiler's identity, so a changed source or compiler builds anew and a second run reuses
the library.
"""

from __future__ import annotations

import hashlib
import os
import shlex
import shutil
import subprocess
import tempfile
from collections.abc import Sequence
from functools import cache
from pathlib import Path

__all__ = ["STRICT_FLAGS", "CompilerError", "build_shared_library", "cache_dir", "check_compiles", "find_compiler"]

#: The flags every generated file must compile with, in both precisions.
STRICT_FLAGS = ("-std=c99", "-Wall", "-Wextra", "-Werror", "-pedantic", "-Wdouble-promotion")


class CompilerError(RuntimeError):
    """No C compiler, or a compilation that failed (the message says which)."""


def find_compiler() -> list[str]:
    """The compiler command (``$CC`` split like a shell would, or cc / gcc / clang).

    Returns
    -------
    list of str
        ``$CC`` split by ``shlex.split`` when it is set and not blank, else the full path of
        the first of ``cc``, ``gcc``, ``clang`` found on ``PATH``.

    Raises
    ------
    CompilerError
        ``$CC`` names no executable on ``PATH``, or no compiler is found.
    """
    env = os.environ.get("CC", "").strip()
    if env:
        cmd = shlex.split(env)
        if shutil.which(cmd[0]) is None:
            raise CompilerError(f"$CC is {env!r}, which is not an executable on PATH")
        return cmd
    for name in ("cc", "gcc", "clang"):
        path = shutil.which(name)
        if path is not None:
            return [path]
    raise CompilerError(
        "no C compiler found: the C backend needs cc, gcc or clang on PATH (or $CC), e.g. `apt-get install gcc`"
    )


@cache
def _identity(compiler: tuple[str, ...]) -> str:
    try:
        out = subprocess.run([*compiler, "--version"], capture_output=True, text=True, timeout=30, check=False)
    except OSError as exc:
        raise CompilerError(f"cannot run the C compiler {compiler[0]}: {exc}") from exc
    return out.stdout.splitlines()[0] if out.stdout else compiler[0]


def cache_dir() -> Path:
    """Where compiled libraries are kept (see the module docstring).

    Returns
    -------
    Path
        ``$FLATCTL_CACHE_DIR`` if set, else ``$XDG_CACHE_HOME/flatctl``, else
        ``~/.cache/flatctl`` (not created here).
    """
    root = os.environ.get("FLATCTL_CACHE_DIR")
    if root:
        return Path(root)
    xdg = os.environ.get("XDG_CACHE_HOME")
    return (Path(xdg) if xdg else Path.home() / ".cache") / "flatctl"


def _run(cmd: list[str], what: str) -> None:
    try:
        res = subprocess.run(cmd, capture_output=True, text=True, timeout=300, check=False)
    except OSError as exc:
        raise CompilerError(f"cannot run the C compiler {cmd[0]}: {exc}") from exc
    if res.returncode != 0:
        msg = (res.stderr or res.stdout).strip().splitlines()
        raise CompilerError(f"{what} failed: {' '.join(map(shlex.quote, cmd))}\n" + "\n".join(msg[:30]))


def build_shared_library(
    sources: dict[str, str], compile_files: Sequence[str], flags: Sequence[str], name: str
) -> Path:
    """Compile ``sources`` (file name -> text) into a shared library in the cache.

    Parameters
    ----------
    sources : dict
        Every file the build reads (headers included), written into the build folder.
    compile_files : sequence of str
        The ``.c`` files of ``sources`` to compile.
    flags : sequence of str
        Extra compiler flags (e.g. ``-O2``, ``-DFLATCTL_USE_FLOAT``).
    name : str
        Base name of the library.

    Returns
    -------
    Path
        The library (built once per hash; later calls return the cached file).
    """
    compiler = tuple(find_compiler())
    h = hashlib.sha256()
    for part in (_identity(compiler), " ".join(compiler), " ".join(flags), name):
        h.update(part.encode() + b"\0")
    for fname in sorted(sources):
        h.update(fname.encode() + b"\0" + sources[fname].encode() + b"\0")
    folder = cache_dir() / "c" / h.hexdigest()[:20]
    lib = folder / f"lib{name}.so"
    if lib.is_file():
        return lib
    folder.mkdir(parents=True, exist_ok=True)
    with tempfile.TemporaryDirectory(prefix="build-", dir=folder) as tmp:
        build = Path(tmp)
        for fname, text in sources.items():
            (build / fname).write_text(text, encoding="utf-8")
        out = build / lib.name
        cmd = [*compiler, *STRICT_FLAGS, "-fPIC", "-shared", *flags, *(str(build / f) for f in compile_files)]
        cmd += ["-o", str(out), "-lm"]
        _run(cmd, f"compiling {name}")
        os.replace(out, lib)
    return lib


def check_compiles(folder: Path, files: Sequence[str], defines: Sequence[str] = ()) -> None:
    """Compile each ``.c`` of ``files`` in ``folder`` to an object with :data:`STRICT_FLAGS`.

    ``-fsyntax-only`` would skip the optimizer's warnings, so objects are built with ``-O2``
    in a temporary folder and discarded.

    Parameters
    ----------
    folder : Path
        Folder holding the files (and the headers they include).
    files : sequence of str
        File names in ``folder``; those not ending in ``.c`` (headers, README) are skipped.
    defines : sequence of str, optional
        Extra flags, e.g. ``("-DFLATCTL_USE_FLOAT",)`` to check the float build.

    Raises
    ------
    CompilerError
        No compiler, or a file does not compile warning-free.
    """
    compiler = find_compiler()
    with tempfile.TemporaryDirectory(prefix="flatctl-check-") as tmp:
        for f in files:
            if f.endswith(".c"):
                obj = Path(tmp) / (Path(f).stem + ".o")
                _run(
                    [*compiler, *STRICT_FLAGS, "-O2", *defines, "-c", str(folder / f), "-o", str(obj)], f"compiling {f}"
                )
