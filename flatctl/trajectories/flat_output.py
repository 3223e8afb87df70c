"""Flat outputs of a quadcopter reference and the trajectory interface.

The quadcopter is differentially flat in (r, psi): a reference is the position
r_T(t) with its derivatives up to snap, and the yaw psi_T(t) with its first two
derivatives.  Every trajectory (the paper's helix, minimum-snap polynomials, ...)
evaluates to a :class:`FlatOutput` on an array of times, so any controller and the
simulator accept any of them.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from collections.abc import Sequence
from dataclasses import dataclass, fields

import numpy as np

__all__ = ["FlatOutput", "StackedTrajectory", "Trajectory", "stack"]

_VECTORS = ("r", "r_dot", "r_ddot", "r_dddot", "r_ddddot")
_SCALARS = ("psi", "psi_dot", "psi_ddot")
_FIELDS = _VECTORS + _SCALARS


@dataclass(frozen=True, eq=False)
class FlatOutput:
    """Position derivatives up to snap and yaw up to its second derivative.

    All fields share leading shape ``S`` (e.g. ``(K,)`` times, ``(K, N)`` times x
    vehicles, ``(N,)`` vehicles at one time, or ``()``).

    Attributes
    ----------
    r, r_dot, r_ddot, r_dddot, r_ddddot : ndarray, shape S + (3,)
        Position [m], velocity [m/s], acceleration [m/s^2], jerk [m/s^3] and snap
        [m/s^4], world axes.
    psi : ndarray, shape S
        Yaw [rad], in (-pi, pi].
    psi_dot, psi_ddot : ndarray, shape S
        Yaw rate [rad/s] and yaw acceleration [rad/s^2].
    """

    r: np.ndarray
    r_dot: np.ndarray
    r_ddot: np.ndarray
    r_dddot: np.ndarray
    r_ddddot: np.ndarray
    psi: np.ndarray
    psi_dot: np.ndarray
    psi_ddot: np.ndarray

    def __post_init__(self) -> None:
        shape = None
        for name in _VECTORS:
            arr = np.asarray(getattr(self, name), dtype=np.float64)
            if arr.shape[-1:] != (3,):
                raise ValueError(f"FlatOutput.{name} must have shape (..., 3), got {arr.shape}")
            if shape is None:
                shape = arr.shape[:-1]
            elif arr.shape[:-1] != shape:
                raise ValueError(f"FlatOutput.{name} has leading shape {arr.shape[:-1]}, expected {shape}")
            object.__setattr__(self, name, arr)
        for name in _SCALARS:
            arr = np.asarray(getattr(self, name), dtype=np.float64)
            if arr.shape != shape:
                arr = np.broadcast_to(arr, shape).copy()
            object.__setattr__(self, name, arr)

    @classmethod
    def _unchecked(cls, *values: np.ndarray) -> FlatOutput:
        """Wrap already-validated float arrays (internal fast path: views of a checked output)."""
        obj = object.__new__(cls)
        obj.__dict__.update(zip(_FIELDS, values, strict=True))
        return obj

    @property
    def shape(self) -> tuple[int, ...]:
        """Leading shape S shared by the fields."""
        return self.psi.shape

    def __getitem__(self, index) -> FlatOutput:
        """Index the leading axes (e.g. one time of a (K, N) output); views, no copy."""
        if not isinstance(index, tuple):
            index = (index,)
        v = index + (slice(None),)
        return FlatOutput._unchecked(
            self.r[v],
            self.r_dot[v],
            self.r_ddot[v],
            self.r_dddot[v],
            self.r_ddddot[v],
            self.psi[index],
            self.psi_dot[index],
            self.psi_ddot[index],
        )

    def check_finite(self, name: str = "reference") -> None:
        """Raise ValueError naming the first non-finite field."""
        for f in fields(self):
            if not np.all(np.isfinite(getattr(self, f.name))):
                raise ValueError(f"{name}.{f.name} is not finite; every entry must be a finite float")

    def broadcast_to(self, shape: tuple[int, ...]) -> FlatOutput:
        """Broadcast the leading shape (e.g. one trajectory for N vehicles)."""
        if self.shape == shape:
            return self
        return FlatOutput._unchecked(
            *(np.broadcast_to(getattr(self, n), (*shape, 3)) for n in _VECTORS),
            *(np.broadcast_to(getattr(self, n), shape) for n in _SCALARS),
        )

    @classmethod
    def hover(cls, position: np.ndarray, psi: float = 0.0) -> FlatOutput:
        """A reference at rest at ``position`` (shape S + (3,)) with constant yaw."""
        pos = np.asarray(position, dtype=float)
        z = np.zeros_like(pos)
        s = np.full(pos.shape[:-1], float(psi))
        return cls(pos, z, z, z, z, s, np.zeros_like(s), np.zeros_like(s))


class Trajectory(ABC):
    """A reference that evaluates to flat outputs at arbitrary times.

    Subclasses define ``batch_shape`` (``()`` for one reference, ``(N,)`` for N
    references evaluated together) and :meth:`flat_output`.
    """

    #: Duration of the reference [s]; it rests at its final point afterwards.
    duration: float

    @property
    def batch_shape(self) -> tuple[int, ...]:
        return ()

    @abstractmethod
    def flat_output(self, t: np.ndarray | float) -> FlatOutput:
        """Flat outputs at times ``t`` (shape (K,) or scalar) -> leading shape (K,) + batch_shape."""


@dataclass(frozen=True, eq=False)
class StackedTrajectory(Trajectory):
    """N independent trajectories evaluated as one batch (batch_shape (N,)).

    Attributes
    ----------
    members : tuple of Trajectory
        The unbatched trajectories, one per vehicle.
    """

    members: tuple[Trajectory, ...]

    def __post_init__(self) -> None:
        if not self.members:
            raise ValueError("stack: need at least one trajectory")
        for k, m in enumerate(self.members):
            if m.batch_shape != ():
                raise ValueError(f"stack: member {k} is itself batched {m.batch_shape}; flatten first")

    @property
    def duration(self) -> float:  # type: ignore[override]
        return max(m.duration for m in self.members)

    @property
    def batch_shape(self) -> tuple[int, ...]:
        return (len(self.members),)

    def flat_output(self, t):
        outs = [m.flat_output(t) for m in self.members]
        axis = np.ndim(t)
        return FlatOutput(*(np.stack([getattr(o, f.name) for o in outs], axis=axis) for f in fields(FlatOutput)))


def stack(trajectories: Sequence[Trajectory]) -> StackedTrajectory:
    """Stack single trajectories into a batch, one per vehicle.

    Parameters
    ----------
    trajectories : sequence of Trajectory
        Unbatched trajectories (``batch_shape == ()``), possibly of different durations.

    Returns
    -------
    StackedTrajectory
        One trajectory of batch shape (N,); each member rests at its end after its duration.
    """
    return StackedTrajectory(tuple(trajectories))
