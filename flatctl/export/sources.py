"""The generated C sources and their export into a user's folder.

:func:`export_c` writes only into a new or empty folder, or into one that holds a previous
flatctl export (its marker file :data:`MARKER` lists the files it wrote).  It replaces the
files it owns, never deletes a file it did not write, and leaves foreign files alone.
"""

from __future__ import annotations

import json
from collections.abc import Sequence
from pathlib import Path

from .. import __version__
from .._io import atomic_write_text

__all__ = ["CONTROLLERS", "MARKER", "ExportError", "export_c", "source_dir", "sources_of"]

#: Controllers with generated C, by the name their files carry (``flatctl_<name>.c``).
CONTROLLERS = ("snap", "mellinger", "lee")
#: The file a flatctl export leaves in its folder (JSON: format, flatctl version, files).
MARKER = ".flatctl-export"
_FORMAT = "flatctl C export v1"


class ExportError(ValueError):
    """The export cannot go where it was asked to (message names the option)."""


def source_dir() -> Path:
    """``flatctl/_generated/c``: the C99 sources ``python -m derivations`` generates."""
    return Path(__file__).resolve().parents[1] / "_generated" / "c"


def sources_of(controllers: Sequence[str] = CONTROLLERS) -> list[str]:
    """File names of the given controllers' sources (with the common header and the README)."""
    unknown = [c for c in controllers if c not in CONTROLLERS]
    if unknown:
        raise ExportError(f"--controller: unknown {', '.join(unknown)}; allowed: {', '.join(CONTROLLERS)}")
    names = ["flatctl_common.h", "README.md"]
    for c in controllers:
        names += [f"flatctl_{c}.h", f"flatctl_{c}.c"]
    return names


def _previous_export(out: Path) -> list[str] | None:
    """Files listed by the marker of a previous export in ``out`` (None: no valid marker)."""
    marker = out / MARKER
    if not marker.is_file():
        return None
    try:
        data = json.loads(marker.read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return None
    if not isinstance(data, dict) or data.get("format") != _FORMAT or not isinstance(data.get("files"), list):
        return None
    return [str(f) for f in data["files"]]


def check_destination(out: Path) -> list[str]:
    """Raise :class:`ExportError` unless ``out`` may receive an export; returns the files a
    previous export there owns (empty for a new or empty folder)."""
    if out.exists() and not out.is_dir():
        raise ExportError(f"--out {out}: exists and is not a folder")
    if not out.exists():
        return []
    previous = _previous_export(out)
    entries = [p.name for p in out.iterdir()]
    if previous is None:
        if entries:
            raise ExportError(
                f"--out {out}: folder is not empty and holds no flatctl export (no {MARKER}); "
                "choose a new or empty folder"
            )
        return []
    return previous


def export_c(out: str | Path, controllers: Sequence[str] = CONTROLLERS) -> list[Path]:
    """Copy the generated C controllers (headers, sources, README) into ``out``.

    Parameters
    ----------
    out : path
        A new or empty folder, or one holding a previous flatctl export.
    controllers : sequence of str
        Subset of :data:`CONTROLLERS` (default: all).

    Returns
    -------
    list of Path
        The files written (the marker last).  Files of a previous export that this one
        does not write again stay in place (they are still listed as owned by the marker).
    """
    out = Path(out)
    names = sources_of(controllers)
    previous = check_destination(out)
    src = source_dir()
    missing = [n for n in names if not (src / n).is_file()]
    if missing:
        raise ExportError(f"generated sources missing ({', '.join(missing)}): run `python -m derivations`")
    foreign = [n for n in names if (out / n).exists() and n not in previous]
    if foreign:
        raise ExportError(f"--out {out}: would overwrite {', '.join(foreign)}, which no flatctl export wrote")
    out.mkdir(parents=True, exist_ok=True)
    written = []
    for name in names:
        written.append(atomic_write_text(out / name, (src / name).read_text(encoding="utf-8")))
    owned = sorted(set(previous) | set(names))
    meta = {"format": _FORMAT, "flatctl": __version__, "controllers": list(controllers), "files": owned}
    written.append(atomic_write_text(out / MARKER, json.dumps(meta, indent=2, sort_keys=True) + "\n"))
    return written
