"""The generated C sources and their export into a user's folder.

:func:`export_c` writes through :class:`flatctl.io.ReportFolder` (kind ``"c-export"``): only into
a new or empty folder, or one that holds a previous flatctl C export (its marker lists the files
it wrote).  It replaces the files it owns, removes those a previous export wrote and this one
does not, and never touches a file it did not write.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

from ..io import MARKER, OutputError, ReportFolder

__all__ = [
    "CONTROLLERS",
    "KIND",
    "MARKER",
    "WRAPPER_FILES",
    "ExportError",
    "OutputError",
    "export_c",
    "source_dir",
    "sources_of",
    "write_sources",
]

#: Controllers with generated C, by the name their files carry (``flatctl_<name>.c``).
CONTROLLERS = ("snap", "mellinger", "lee")
#: The motor-aware wrapper (``flatctl.controllers.MotorAwareController``): exported with every controller.
WRAPPER_FILES = ("flatctl_motor_aware.h", "flatctl_motor_aware.c")
#: The kind of flatctl output folder an export is (the marker of :class:`flatctl.io.ReportFolder`).
KIND = "c-export"


class ExportError(ValueError):
    """An export that cannot be made (unknown controller, sources not generated)."""


def source_dir() -> Path:
    """``flatctl/_generated/c``: the C99 sources ``python -m derivations`` generates.

    Returns
    -------
    Path
        Absolute path of the folder inside the installed package (it may not exist before the
        sources are generated).
    """
    return Path(__file__).resolve().parents[1] / "_generated" / "c"


def sources_of(controllers: Sequence[str] = CONTROLLERS) -> list[str]:
    """File names of the given controllers' sources (with the common header and the README).

    Parameters
    ----------
    controllers : sequence of str, optional
        Subset of :data:`CONTROLLERS` (default: all).

    Returns
    -------
    list of str
        ``flatctl_common.h``, ``README.md``, then ``flatctl_<name>.h`` and ``flatctl_<name>.c``
        for each controller, in the given order, then the motor-aware wrapper's
        (:data:`WRAPPER_FILES`, which wraps any of them).

    Raises
    ------
    ExportError
        A name is not in :data:`CONTROLLERS`.
    """
    unknown = [c for c in controllers if c not in CONTROLLERS]
    if unknown:
        raise ExportError(f"--controller: unknown {', '.join(unknown)}; allowed: {', '.join(CONTROLLERS)}")
    names = ["flatctl_common.h", "README.md"]
    for c in controllers:
        names += [f"flatctl_{c}.h", f"flatctl_{c}.c"]
    return names + list(WRAPPER_FILES)


def check_destination(out: str | Path, option: str = "--out") -> Path:
    """Raise :class:`flatctl.io.OutputError` unless ``out`` may receive an export (no side effect)."""
    return ReportFolder.check(out, KIND, option)


def export_c(out: str | Path, controllers: Sequence[str] = CONTROLLERS, option: str = "--out") -> list[Path]:
    """Copy the generated C controllers (headers, sources, README) into ``out``.

    Parameters
    ----------
    out : path
        A new or empty folder, or one holding a previous flatctl C export.
    controllers : sequence of str
        Subset of :data:`CONTROLLERS` (default: all).
    option : str
        The option that named ``out`` (for error messages).

    Returns
    -------
    list of Path
        The files of the export (the marker :data:`MARKER` lists them).

    Raises
    ------
    flatctl.io.OutputError
        The folder holds foreign files, another kind of flatctl output, or an export would
        overwrite a file it did not write.
    """
    names = sources_of(controllers)
    _check_generated(names)
    with ReportFolder.claim(out, KIND, option) as folder, folder.staging() as tmp:
        write_sources(tmp, names)
    return [Path(out) / name for name in names]


def _check_generated(names: Sequence[str]) -> None:
    src = source_dir()
    missing = [n for n in names if not (src / n).is_file()]
    if missing:
        raise ExportError(f"generated sources missing ({', '.join(missing)}): run `python -m derivations`")


def write_sources(folder: Path, names: Sequence[str]) -> None:
    """Copy the generated files ``names`` (of :func:`sources_of`) into ``folder``.

    Parameters
    ----------
    folder : Path
        Existing destination folder; files of the same names are overwritten.
    names : sequence of str
        File names in :func:`source_dir`, e.g. from :func:`sources_of`.

    Raises
    ------
    ExportError
        A file is not generated yet (run ``python -m derivations``).
    """
    _check_generated(names)
    src = source_dir()
    for name in names:
        (folder / name).write_text((src / name).read_text(encoding="utf-8"), encoding="utf-8")
