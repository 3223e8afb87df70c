"""Safe output: atomic files, report folders flatctl owns, checks of output paths before any work.

Three rules, for every file flatctl writes:

* **complete or absent**: a file is written beside its target and renamed over it
  (:func:`atomic_file`), so a reader never sees half a file;
* **never lose a user's data**: a report folder (:class:`ReportFolder`) is written only when
  it is new, empty, or holds a report of the same kind that flatctl wrote before (a marker
  file, :data:`MARKER`, lists the files it wrote).  A report replaces only its own files
  and removes only files its previous run wrote; foreign files in the folder are left alone;
* **strict JSON numbers**: every float a JSON file of flatctl's holds goes through
  :func:`json_number` (NaN -> null, +-inf -> ``"inf"`` / ``"-inf"``);
* **fail before the work**: :meth:`ReportFolder.claim` and :func:`check_output_file` raise
  :class:`OutputError` (one line naming the option, the path and what is allowed) before a
  command starts computing.

A report folder is locked while a run writes it (an advisory ``flock`` on the folder itself,
released by the kernel when the process ends, even on SIGKILL): a second concurrent writer
fails at once.  The new files are staged in a hidden folder inside the report folder and
renamed into place at the end (``README.md`` last), with SIGTERM, SIGINT and SIGHUP held
until the last rename; a killed run leaves at most its staging folder, which the next run of
that report removes (it is the report's own).
"""

from __future__ import annotations

import errno
import fcntl
import json
import math
import os
import shutil
import signal
import tempfile
import threading
from collections.abc import Iterator, Sequence
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path

__all__ = [
    "MARKER",
    "OutputError",
    "ReportFolder",
    "atomic_file",
    "atomic_write_text",
    "check_output_file",
    "json_number",
]

#: Name of the marker file a report folder carries: JSON ``{"format", "kind", "files"}``.
MARKER = ".flatctl-report.json"
_MARKER_FORMAT = "flatctl report folder v1"
_STAGING_PREFIX = ".flatctl-staging-"


def json_number(x: float | None, digits: int | None = None) -> float | str | None:
    """A float for strict JSON (the one encoding of floats in flatctl's JSON files and reports).

    Parameters
    ----------
    x : float or None
        The number [the unit its JSON key names].
    digits : int, optional
        Round to that many significant digits (default: every digit).

    Returns
    -------
    float, str or None
        ``x`` [unit of ``x``] (rounded with ``digits``); None for NaN and None; ``"inf"`` /
        ``"-inf"`` for +-inf.
    """
    if x is None:
        return None
    x = float(x)
    if math.isnan(x):
        return None
    if math.isinf(x):
        return "inf" if x > 0 else "-inf"
    return float(f"{x:.{digits}g}") if digits else x


class OutputError(ValueError):
    """An output path flatctl may not, or cannot, write (the message is one line naming it)."""


def _nearest_existing(path: Path) -> Path:
    p = path.absolute()
    while not p.exists():
        p = p.parent
    return p


def _check_writable(path: Path, option: str) -> None:
    """The path (a file or folder to create) can be created: its nearest existing ancestor is a
    writable folder."""
    base = _nearest_existing(path.parent if not path.exists() else path)
    if not base.is_dir():
        raise OutputError(f"{option} {path}: {base} is a file, so nothing can be created under it")
    if not os.access(base, os.W_OK | os.X_OK):
        raise OutputError(f"{option} {path}: {base} is not writable")


def check_output_file(path: str | Path, option: str, suffixes: Sequence[str] = ()) -> Path:
    """Check an output file path before any work: a file (not a folder) that can be written.

    Parameters
    ----------
    path : path
        The file to write (it may exist: it will be replaced).
    option : str
        The option or parameter that named it (for the message, e.g. ``"--save"``).
    suffixes : sequence of str
        Allowed extensions (e.g. ``(".npz", ".csv", ".json")``); empty: any.

    Returns
    -------
    Path

    Raises
    ------
    OutputError
        Naming ``option``, the path and what is allowed.
    """
    path = Path(path)
    if suffixes and path.suffix.lower() not in suffixes:
        allowed = ", ".join(suffixes)
        got = path.suffix or "no extension"
        raise OutputError(f"{option} {path}: unknown format {got!r}; the extension must be one of {allowed}")
    if path.is_dir():
        raise OutputError(f"{option} {path}: is a folder; give a file name")
    if path.exists() and not os.access(path, os.W_OK):
        raise OutputError(f"{option} {path}: the file exists and is not writable")
    _check_writable(path, option)
    return path


@contextmanager
def atomic_file(path: str | Path, suffix: str = "") -> Iterator[Path]:
    """Yield a temporary path beside ``path``; on success it replaces ``path`` (mode 0644).

    Parameters
    ----------
    path : path
        The file to write.
    suffix : str
        Suffix of the temporary file (default: that of ``path``).

    Yields
    ------
    Path
        The temporary file to write; removed if the ``with`` block raises.
    """
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=".tmp-", suffix=suffix or path.suffix)
    os.close(fd)
    try:
        yield Path(tmp)
        os.chmod(tmp, 0o644)
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise


def atomic_write_text(path: str | Path, text: str) -> Path:
    """Write ``text`` to ``path`` atomically (UTF-8).

    Parameters
    ----------
    path : path
        The file.
    text : str
        Its content.

    Returns
    -------
    Path
        ``path``.
    """
    with atomic_file(path) as tmp:
        tmp.write_text(text, encoding="utf-8")
    return Path(path)


#: Signals held while a report's files are renamed into place.
_HELD_SIGNALS = tuple(getattr(signal, n) for n in ("SIGTERM", "SIGINT", "SIGHUP") if hasattr(signal, n))


@contextmanager
def _signals_held() -> Iterator[None]:
    """Hold SIGTERM, SIGINT and SIGHUP while the block runs, then deliver the first one caught.

    Python runs signal handlers in the main thread between bytecodes, so a handler that raises
    (a report stopped cleanly, KeyboardInterrupt) could cut the renames of a report half-way;
    held, it raises after them.  Outside the main thread (where handlers cannot be set) a no-op.
    """
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    caught: list[int] = []
    previous = {sig: signal.signal(sig, lambda signum, frame: caught.append(signum)) for sig in _HELD_SIGNALS}
    try:
        yield
    finally:
        for sig, old in previous.items():
            signal.signal(sig, signal.SIG_DFL if old is None else old)
        if caught:
            signal.raise_signal(caught[0])


def _read_marker(folder: Path) -> dict | None:
    marker = folder / MARKER
    if not marker.is_file():
        return None
    try:
        data = json.loads(marker.read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError, json.JSONDecodeError):
        return None
    if not (isinstance(data, dict) and data.get("format") == _MARKER_FORMAT and isinstance(data.get("files"), list)):
        return None
    return data


def _write_marker(folder: Path, kind: str, files: Sequence[str]) -> None:
    text = json.dumps({"format": _MARKER_FORMAT, "kind": kind, "files": sorted(set(files))}, indent=1)
    atomic_write_text(folder / MARKER, text + "\n")


@dataclass(frozen=True)
class ReportFolder:
    """A report folder this process has claimed (see the module docstring).

    Attributes
    ----------
    path : Path
        The folder.
    kind : str
        Which report it holds (e.g. ``"paper"``); a folder holding another kind is refused.
    """

    path: Path
    kind: str

    @classmethod
    def check(cls, path: str | Path, kind: str, option: str = "--out") -> Path:
        """Raise :class:`OutputError` unless ``path`` may receive a ``kind`` report (no side effect)."""
        path = Path(path)
        if path.exists() and not path.is_dir():
            raise OutputError(f"{option} {path}: is a file, not a folder")
        if path.is_dir():
            if not os.access(path, os.W_OK | os.X_OK):
                raise OutputError(f"{option} {path}: the folder is not writable")
            marker = _read_marker(path)
            entries = [e for e in os.listdir(path) if not e.startswith(_STAGING_PREFIX)]
            if marker is None and entries:
                raise OutputError(
                    f"{option} {path}: the folder is not empty and holds no flatctl report (no {MARKER}); "
                    "flatctl writes a report only into a new or empty folder, or one where it wrote that report"
                )
            if marker is not None and marker.get("kind") != kind:
                raise OutputError(
                    f"{option} {path}: the folder holds a flatctl {marker.get('kind')!r} report, not a {kind!r} "
                    "report; choose another folder"
                )
        else:
            _check_writable(path, option)
        return path

    @classmethod
    @contextmanager
    def claim(cls, path: str | Path, kind: str, option: str = "--out") -> Iterator[ReportFolder]:
        """Check ``path``, create it if new, and hold its lock while the ``with`` block runs.

        Raises
        ------
        OutputError
            If the folder may not be written (see :meth:`check`), or another process is writing it.
        """
        path = cls.check(path, kind, option)
        try:
            path.mkdir(parents=True, exist_ok=True)
            fd = os.open(path, os.O_RDONLY)
        except OSError as exc:
            raise OutputError(f"{option} {path}: cannot create or open the folder ({exc.strerror})") from None
        try:
            try:
                fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
            except OSError as exc:
                if exc.errno in (errno.EWOULDBLOCK, errno.EAGAIN, errno.EACCES):
                    raise OutputError(
                        f"{option} {path}: another flatctl run is writing this report now; wait for it to "
                        "finish or choose another folder"
                    ) from None
                raise
            cls.check(path, kind, option)  # again, under the lock
            for stale in path.glob(f"{_STAGING_PREFIX}*"):  # a killed run's staging folder (ours)
                shutil.rmtree(stale, ignore_errors=True)
            yield cls(path, kind)
        finally:
            os.close(fd)  # releases the lock

    @contextmanager
    def staging(self) -> Iterator[Path]:
        """Yield an empty folder to write the new report into; on success install it (see :meth:`install`)."""
        tmp = Path(tempfile.mkdtemp(prefix=_STAGING_PREFIX, dir=self.path))
        try:
            yield tmp
            self.install(tmp)
        finally:
            shutil.rmtree(tmp, ignore_errors=True)

    def install(self, staged: Path) -> list[str]:
        """Move every file of ``staged`` into the folder; remove this report's files it no longer has.

        Files are renamed one by one (each atomically), ``README.md`` last; the marker lists the
        union of the old and new files while they move, then the new ones.  Returns the new file
        list (relative POSIX paths).
        """
        with _signals_held():
            return self._install(staged)

    def _install(self, staged: Path) -> list[str]:
        new = sorted(p.relative_to(staged).as_posix() for p in staged.rglob("*") if p.is_file() or p.is_symlink())
        marker = _read_marker(self.path)
        old = [] if marker is None else [str(f) for f in marker["files"]]
        foreign = [f for f in new if (self.path / f).exists() and f not in old]
        if foreign:
            raise OutputError(
                f"{self.path}: would overwrite {foreign[0]}, which this report did not write; move it away "
                "and run again"
            )
        _write_marker(self.path, self.kind, [*old, *new])
        order = sorted(new, key=lambda f: (f == "README.md", f))
        for rel in order:
            target = self.path / rel
            target.parent.mkdir(parents=True, exist_ok=True)
            os.chmod(staged / rel, 0o644)
            os.replace(staged / rel, target)
        for rel in sorted(set(old) - set(new)):
            (self.path / rel).unlink(missing_ok=True)
            parent = (self.path / rel).parent
            while parent != self.path and parent.is_dir() and not any(parent.iterdir()):
                parent.rmdir()
                parent = parent.parent
        _write_marker(self.path, self.kind, new)
        return new

    def files(self) -> list[str]:
        """The files this report wrote (from its marker; empty for a new folder)."""
        marker = _read_marker(self.path)
        return [] if marker is None else [str(f) for f in marker["files"]]
