"""Waypoints of a minimum-snap course and their CSV file format.

File format (``flatctl minsnap WAYPOINTS.csv``)
-----------------------------------------------
A comma-separated file (UTF-8; a byte-order mark, as spreadsheets write it, is fine) with
one header row naming the columns, then one row per waypoint, in the order flown.  Lines
starting with ``#`` and blank lines are ignored; spaces around values are ignored.  Units
are SI, angles in radians, world axes (z up).  At most :data:`MAX_WAYPOINTS` rows.

==========================  ========  ======================================================
column                      unit      meaning
==========================  ========  ======================================================
``x``, ``y``, ``z``         m         position (required, every row)
``t``                       s         time of arrival (optional; if present, every row,
                                      t >= 0 and strictly increasing).  Without it, give
                                      segment durations (``--times``) or optimize them.
``psi``                     rad       yaw (optional, default 0).  Taken literally as a
                                      continuous angle: 0 then 6.2832 is one full turn
                                      (``--yaw-shortest`` turns the short way instead).
``vx``, ``vy``, ``vz``      m/s       velocity to pass with (optional)
``ax``, ``ay``, ``az``      m/s^2     acceleration (optional)
``jx``, ``jy``, ``jz``      m/s^3     jerk (optional)
``psi_dot``, ``psi_ddot``   rad/s,    yaw rate and acceleration (optional)
                            rad/s^2
==========================  ========  ======================================================

An empty derivative cell leaves that derivative free at an interior waypoint; at the
first and last waypoint an empty cell means zero (the course starts and ends at rest:
velocity, acceleration and jerk zero, yaw rate and acceleration zero).  Values must be
finite (``nan``/``inf`` are refused: leave the cell empty instead).

Example::

    # a square at 1 m height, 1.5 s per side
    t,   x,   y,   z
    0,   0,   0,   1
    1.5, 1,   0,   1
    3,   1,   1,   1
    4.5, 0,   1,   1
    6,   0,   0,   1
"""

from __future__ import annotations

import csv
import math
from array import array
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

__all__ = ["MAX_WAYPOINTS", "WAYPOINT_COLUMNS", "WaypointFileError", "Waypoints", "read_waypoints"]

#: Most waypoints a file may have.  ``flatctl minsnap`` (read, KKT solve, the dense rotor check
#: at 120 points per segment) needs some tens of kB per waypoint (measured by
#: ``python -m analysis.benchmarks.minsnap``): the limit keeps a command within a few GB.
MAX_WAYPOINTS = 100_000

#: Columns the waypoint file may have (x, y, z required).
WAYPOINT_COLUMNS = (
    "t",
    "x",
    "y",
    "z",
    "psi",
    "vx",
    "vy",
    "vz",
    "ax",
    "ay",
    "az",
    "jx",
    "jy",
    "jz",
    "psi_dot",
    "psi_ddot",
)
_DERIVATIVE_COLUMNS = ("vx", "vy", "vz", "ax", "ay", "az", "jx", "jy", "jz", "psi_dot", "psi_ddot")


class WaypointFileError(ValueError):
    """A waypoint file that cannot be read (names the file, line and column)."""


def _as_array(value, shape: tuple[int, ...], name: str, allow_nan: bool) -> np.ndarray:
    arr = np.array(value, dtype=float)
    if arr.shape != shape:
        raise ValueError(f"Waypoints.{name} must have shape {shape}, got {arr.shape}")
    bad = ~np.isfinite(arr) if not allow_nan else np.isinf(arr)
    if np.any(bad):
        i = int(np.argwhere(bad)[0][0])
        raise ValueError(
            f"Waypoints.{name} of waypoint {i} is not finite ({arr.reshape(arr.shape[0], -1)[i].tolist()}); "
            + ("use nan to leave a derivative free" if allow_nan else "every entry must be a finite float")
        )
    arr.setflags(write=False)
    return arr


@dataclass(frozen=True, eq=False)
class Waypoints:
    """A course: P >= 2 waypoints flown in order, with optional times and derivatives.

    Attributes
    ----------
    position : ndarray, shape (P, 3)
        Waypoint positions [m], world axes.
    psi : ndarray, shape (P,)
        Yaw at each waypoint [rad], a continuous (unwrapped) angle.  Default 0.
    times : ndarray, shape (P,), or None
        Times of arrival [s], strictly increasing; None when the segment durations are
        given separately or optimized.
    velocity, acceleration, jerk : ndarray, shape (P, 3)
        Derivatives the course must pass with [m/s, m/s^2, m/s^3]; nan leaves one free
        (at the first and last waypoint nan means 0: rest).  Default all nan.
    psi_dot, psi_ddot : ndarray, shape (P,)
        Yaw rate [rad/s] and acceleration [rad/s^2] to pass with; nan as above.
    source : str
        Where the course comes from (the file, for messages); "" if built in code.
    lines : ndarray of int, shape (P,), or None
        The file line of each waypoint (for messages); None if built in code.
    """

    position: np.ndarray
    psi: np.ndarray | None = None
    times: np.ndarray | None = None
    velocity: np.ndarray | None = None
    acceleration: np.ndarray | None = None
    jerk: np.ndarray | None = None
    psi_dot: np.ndarray | None = None
    psi_ddot: np.ndarray | None = None
    source: str = field(default="", compare=False)
    lines: np.ndarray | None = field(default=None, compare=False, repr=False)

    def __post_init__(self) -> None:
        pos = np.array(self.position, dtype=float)
        if pos.ndim != 2 or pos.shape[1] != 3:
            raise ValueError(f"Waypoints.position must have shape (P, 3), got {pos.shape}")
        P = pos.shape[0]
        if P < 2:
            raise ValueError(f"a course needs at least two waypoints, got {P}")
        object.__setattr__(self, "position", _as_array(pos, (P, 3), "position", allow_nan=False))
        object.__setattr__(self, "psi", _as_array(np.zeros(P) if self.psi is None else self.psi, (P,), "psi", False))
        for name in ("velocity", "acceleration", "jerk"):
            v = getattr(self, name)
            object.__setattr__(self, name, _as_array(np.full((P, 3), np.nan) if v is None else v, (P, 3), name, True))
        for name in ("psi_dot", "psi_ddot"):
            v = getattr(self, name)
            object.__setattr__(self, name, _as_array(np.full(P, np.nan) if v is None else v, (P,), name, True))
        if self.times is not None:
            t = _as_array(self.times, (P,), "times", allow_nan=False)
            object.__setattr__(self, "times", t)
            if t[0] < 0:
                raise ValueError(f"Waypoints.times must be >= 0 s: {self.describe(0)} has t = {t[0]:g} s")
            _check_increasing(t, self.position, "Waypoints.times")
        if self.lines is not None:
            lines = np.array(self.lines, dtype=np.int64).reshape(-1)
            if lines.shape != (P,):
                raise ValueError(f"Waypoints.lines must give one line per waypoint ({P}), got {lines.shape[0]}")
            lines.setflags(write=False)
            object.__setattr__(self, "lines", lines)

    def describe(self, i: int) -> str:
        """Waypoint i for a message: "waypoint 3", or "waypoint 3 (course.csv line 5)" for a file's course."""
        if self.lines is None:
            return f"waypoint {i}"
        return f"waypoint {i} ({self.source or 'file'} line {int(self.lines[i])})"

    @property
    def n_points(self) -> int:
        """Number of waypoints P."""
        return self.position.shape[0]

    @property
    def n_segments(self) -> int:
        """Number of segments M = P - 1."""
        return self.position.shape[0] - 1

    @property
    def durations(self) -> np.ndarray | None:
        """Segment durations T_j = t_j+1 - t_j [s] (None without times)."""
        return None if self.times is None else np.diff(self.times)

    def with_durations(self, durations, start: float | None = None) -> Waypoints:
        """A copy whose times follow from segment durations (M,) [s] (> 0), starting at ``start``.

        ``start`` defaults to the current first time, or 0.
        """
        T = np.array(durations, dtype=float).reshape(-1)
        if T.shape != (self.n_segments,):
            raise ValueError(
                f"durations must give one time per segment: {self.n_segments} for {self.n_points} waypoints, "
                f"got {T.shape[0]}"
            )
        if not np.all(np.isfinite(T)) or not np.all(T > 0):
            j = int(np.argmax(~(np.isfinite(T) & (T > 0))))
            raise ValueError(f"segment duration {j} (waypoint {j} -> {j + 1}) must be finite and > 0 s, got {T[j]!r}")
        t0 = (0.0 if self.times is None else float(self.times[0])) if start is None else float(start)
        return self.replace(times=t0 + np.concatenate([[0.0], np.cumsum(T)]))

    def with_shortest_yaw(self) -> Waypoints:
        """A copy whose yaw angles turn the short way between waypoints (each step in [-pi, pi))."""
        psi = np.array(self.psi)
        for i in range(1, psi.shape[0]):
            d = psi[i] - psi[i - 1]
            psi[i] = psi[i - 1] + (d + math.pi) % (2 * math.pi) - math.pi
        return self.replace(psi=psi)

    def replace(self, **changes) -> Waypoints:
        """A copy with some fields changed (the same waypoints: ``source`` and ``lines`` are kept)."""
        values = {n: getattr(self, n) for n in self.__dataclass_fields__}
        values.update(changes)
        return Waypoints(**values)

    def fixed(self, channel: int, order: int) -> np.ndarray:
        """Values (P,) a derivative must take, nan where free; ends resolved to rest (0).

        ``channel`` 0..2 (x, y, z) with ``order`` 1..3, or 3 (psi) with ``order`` 1..2.
        """
        if channel < 3:
            if not 1 <= order <= 3:
                raise ValueError(f"position derivatives can be fixed up to jerk (order 1..3), got {order}")
            v = (self.velocity, self.acceleration, self.jerk)[order - 1][:, channel].copy()
        else:
            if not 1 <= order <= 2:
                raise ValueError(f"yaw derivatives can be fixed up to psi_ddot (order 1..2), got {order}")
            v = (self.psi_dot, self.psi_ddot)[order - 1].copy()
        for end in (0, -1):
            if np.isnan(v[end]):
                v[end] = 0.0
        return v

    def nominal_durations(self, speed: float = 1.0, yaw_rate: float = 1.0, minimum: float = 0.2) -> np.ndarray:
        """A first guess of segment durations [s]: distance / speed, yaw change / yaw_rate, at least ``minimum``."""
        for name, v in (("speed", speed), ("yaw_rate", yaw_rate), ("minimum", minimum)):
            if not (math.isfinite(v) and v > 0):
                raise ValueError(f"{name} must be finite and > 0, got {v!r}")
        d = np.linalg.norm(np.diff(self.position, axis=0), axis=1) / speed
        y = np.abs(np.diff(self.psi)) / yaw_rate
        return np.maximum(np.maximum(d, y), minimum)


def _check_increasing(t: np.ndarray, position: np.ndarray, what: str, lines=None) -> None:
    dt = np.diff(t)
    for j in np.flatnonzero(~(dt > 0)):
        where = f"lines {lines[j]} and {lines[j + 1]}" if lines is not None else f"waypoints {j} and {j + 1}"
        if dt[j] == 0 and np.array_equal(position[j], position[j + 1]):
            raise ValueError(
                f"{what}: {where} repeat the same point at the same time t = {t[j]:g} s (a segment of zero "
                "duration); remove the duplicate, or give it a later time to hover there"
            )
        raise ValueError(f"{what} must be strictly increasing: {where} have t = {t[j]:g} s then {t[j + 1]:g} s")


def _decode(path: Path, data: bytes) -> str:
    """UTF-8 text (a leading byte-order mark dropped), or an error naming the line of the first bad byte."""
    try:
        return data.decode("utf-8-sig")
    except UnicodeDecodeError as exc:
        start = exc.start
        line = data.count(b"\n", 0, start) + 1
        column = start - (data.rfind(b"\n", 0, start) + 1) + 1
        raise WaypointFileError(
            f"{path}:{line}: not UTF-8 text (byte 0x{data[start]:02x} at column {column}); save the file as UTF-8 "
            "(in a spreadsheet: CSV UTF-8)"
        ) from None


def read_waypoints(path: str | Path) -> Waypoints:
    """Read a waypoint CSV file (format in this module's docstring).

    Memory: about 100 bytes per waypoint beyond the file's text (values are parsed row by
    row into packed arrays).

    Raises
    ------
    WaypointFileError
        Naming the file, the line and the column of the first problem: a missing file, text
        that is not UTF-8, no header, unknown, duplicate or missing required columns, a cell
        that is not a number, a non-finite value, a negative time, fewer than two waypoints
        or more than :data:`MAX_WAYPOINTS`, non-increasing times, a repeated waypoint at the
        same time.
    """
    path = Path(path)
    try:
        data = path.read_bytes()
    except OSError as exc:
        raise WaypointFileError(f"{path}: cannot read the waypoint file ({exc.strerror or exc})") from exc
    text = _decode(path, data)
    del data
    header: list[str] | None = None
    values: dict[str, array] = {}
    lines = array("q")
    for lineno, line in enumerate(text.splitlines(), start=1):
        if not line.strip() or line.lstrip().startswith("#"):
            continue
        cells = [c.strip() for c in next(csv.reader([line]))]
        if header is None:
            header = _read_header(path, lineno, cells)
            values = {name: array("d") for name in header}
            continue
        if len(lines) >= MAX_WAYPOINTS:
            raise WaypointFileError(
                f"{path}:{lineno}: more than {MAX_WAYPOINTS} waypoints; a course may have at most {MAX_WAYPOINTS} "
                "(each takes some tens of kB of memory): split it into shorter courses"
            )
        if len(cells) != len(header):
            raise WaypointFileError(
                f"{path}:{lineno}: {len(cells)} value(s) for {len(header)} column(s) ({', '.join(header)})"
            )
        for name, cell in zip(header, cells, strict=True):
            values[name].append(_read_cell(path, lineno, name, cell))
        lines.append(lineno)
    del text
    if header is None:
        raise WaypointFileError(f"{path}: empty file; expected a header row such as 't,x,y,z' and one row per waypoint")
    P = len(lines)
    if P < 2:
        raise WaypointFileError(f"{path}: a course needs at least two waypoints, found {P}")
    cols = {name: np.frombuffer(v, dtype=float) if len(v) else np.zeros(0) for name, v in values.items()}
    line_numbers = np.frombuffer(lines, dtype=np.int64)
    times = cols.get("t")
    if times is not None:
        try:
            _check_increasing(times, np.stack([cols[c] for c in "xyz"], 1), f"{path}: column 't'", line_numbers)
        except ValueError as exc:
            raise WaypointFileError(str(exc)) from None

    def vec(names):
        return np.stack([cols[c] if c in cols else np.full(P, np.nan) for c in names], 1)

    try:
        return Waypoints(
            position=vec(("x", "y", "z")),
            psi=cols.get("psi"),
            times=times,
            velocity=vec(("vx", "vy", "vz")),
            acceleration=vec(("ax", "ay", "az")),
            jerk=vec(("jx", "jy", "jz")),
            psi_dot=cols.get("psi_dot"),
            psi_ddot=cols.get("psi_ddot"),
            source=str(path),
            lines=line_numbers,
        )
    except ValueError as exc:  # pragma: no cover - the checks above catch these first
        raise WaypointFileError(f"{path}: {exc}") from None


def _read_header(path: Path, lineno: int, cells: list[str]) -> list[str]:
    header = [h.lower() for h in cells]
    for name in header:
        if name not in WAYPOINT_COLUMNS:
            try:
                float(name)
                hint = " (the first row must be the header, e.g. 't,x,y,z')"
            except ValueError:
                hint = ""
            raise WaypointFileError(
                f"{path}:{lineno}: unknown column {name!r}{hint}; allowed columns: {', '.join(WAYPOINT_COLUMNS)}"
            )
    dup = {h for h in header if header.count(h) > 1}
    if dup:
        raise WaypointFileError(f"{path}:{lineno}: column(s) {sorted(dup)} appear more than once")
    missing = [c for c in ("x", "y", "z") if c not in header]
    if missing:
        raise WaypointFileError(f"{path}:{lineno}: missing required column(s) {', '.join(missing)}")
    return header


def _read_cell(path: Path, lineno: int, name: str, cell: str) -> float:
    """The value of one cell (nan for an empty derivative cell)."""
    if cell == "":
        if name in _DERIVATIVE_COLUMNS:
            return math.nan
        raise WaypointFileError(f"{path}:{lineno}: column {name!r} is empty; it needs a value on every row")
    try:
        v = float(cell)
    except ValueError:
        raise WaypointFileError(f"{path}:{lineno}: column {name!r}: {cell!r} is not a number") from None
    if not math.isfinite(v):
        extra = " (leave the cell empty to keep the derivative free)" if name in _DERIVATIVE_COLUMNS else ""
        raise WaypointFileError(f"{path}:{lineno}: column {name!r}: {cell!r} is not finite{extra}")
    if name == "t" and v < 0:
        raise WaypointFileError(f"{path}:{lineno}: column 't': {cell!r} is negative; times must be >= 0 s")
    return v
