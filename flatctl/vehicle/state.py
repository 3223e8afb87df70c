"""The vehicle state s = {r, r_dot, R, omega} of the paper's problem statement."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

__all__ = ["VehicleState"]


def _as_float_array(name: str, value: object, tail: tuple[int, ...]) -> np.ndarray:
    arr = np.asarray(value, dtype=np.float64)
    if arr.shape[arr.ndim - len(tail) :] != tail or arr.ndim > len(tail) + 1:
        raise ValueError(
            f"VehicleState.{name} must have shape {tail} (one vehicle) or (N, {', '.join(map(str, tail))}) "
            f"(a batch), got {arr.shape}"
        )
    return arr


@dataclass(frozen=True, eq=False)
class VehicleState:
    """State of one vehicle, or of N vehicles with a leading batch axis.

    Attributes
    ----------
    r : ndarray, shape (3,) or (N, 3)
        Position of the centre of mass, world axes [m].
    r_dot : ndarray, shape (3,) or (N, 3)
        Velocity, world axes [m/s].
    R : ndarray, shape (3, 3) or (N, 3, 3)
        Rotation body -> world, ``R = [i_B j_B k_B]`` [-].
    omega : ndarray, shape (3,) or (N, 3)
        Angular velocity in body axes (omega_x, omega_y, omega_z) [rad/s].
    """

    r: np.ndarray
    r_dot: np.ndarray
    R: np.ndarray
    omega: np.ndarray

    def __post_init__(self) -> None:
        r = _as_float_array("r", self.r, (3,))
        r_dot = _as_float_array("r_dot", self.r_dot, (3,))
        R = _as_float_array("R", self.R, (3, 3))
        omega = _as_float_array("omega", self.omega, (3,))
        batch = {r.shape[:-1], r_dot.shape[:-1], R.shape[:-2], omega.shape[:-1]}
        if len(batch) != 1:
            raise ValueError(
                "VehicleState fields must share one batch shape; got r "
                f"{r.shape}, r_dot {r_dot.shape}, R {R.shape}, omega {omega.shape}"
            )
        for name, arr in (("r", r), ("r_dot", r_dot), ("R", R), ("omega", omega)):
            object.__setattr__(self, name, arr)

    @classmethod
    def _unchecked(cls, r: np.ndarray, r_dot: np.ndarray, R: np.ndarray, omega: np.ndarray) -> VehicleState:
        """Wrap float64 arrays of consistent shapes without validation (internal fast path)."""
        obj = object.__new__(cls)
        obj.__dict__.update(r=r, r_dot=r_dot, R=R, omega=omega)
        return obj

    @property
    def batch_shape(self) -> tuple[int, ...]:
        """``()`` for one vehicle, ``(N,)`` for a batch."""
        return self.r.shape[:-1]

    @property
    def n(self) -> int:
        """Number of vehicles (1 for an unbatched state)."""
        return self.r.shape[0] if self.r.ndim == 2 else 1

    def batched(self) -> VehicleState:
        """The same state with a leading batch axis (N = 1 if it had none)."""
        if self.batch_shape:
            return self
        return VehicleState._unchecked(self.r[None], self.r_dot[None], self.R[None], self.omega[None])

    def vehicle(self, i: int) -> VehicleState:
        """State of vehicle ``i`` of a batch (no batch axis)."""
        return VehicleState(self.r[i], self.r_dot[i], self.R[i], self.omega[i])

    def check_finite(self) -> None:
        """Raise ValueError naming the first field with a non-finite entry."""
        for name in ("r", "r_dot", "R", "omega"):
            arr = getattr(self, name)
            if not np.all(np.isfinite(arr)):
                bad = np.argwhere(~np.isfinite(arr.reshape(self.n, -1)))[0, 0]
                raise ValueError(f"state.{name} is not finite (vehicle {bad}); every entry must be a finite float")

    #: Tolerance of :meth:`check_rotation` on |R^T R - I| (max entry) and |det R - 1| [-].
    ROTATION_TOL = 1e-6

    def check_rotation(self, tol: float | None = None) -> None:
        """Raise ValueError unless every R is a rotation: orthonormal and det +1 within ``tol``.

        ``tol`` defaults to :attr:`ROTATION_TOL` (1e-6): well above rounding, far below any
        attitude error that matters; a reflection (det -1) or a scaled matrix is refused.
        """
        tol = self.ROTATION_TOL if tol is None else float(tol)
        R = self.R.reshape(-1, 3, 3)
        ortho = np.abs(np.einsum("nki,nkj->nij", R, R) - np.eye(3)).max(axis=(1, 2))
        det = np.linalg.det(R)
        bad = np.flatnonzero((ortho > tol) | (np.abs(det - 1.0) > tol))
        if bad.size:
            i = int(bad[0])
            raise ValueError(
                f"state.R of vehicle {i} is not a rotation matrix: |R^T R - I| = {ortho[i]:.3g}, det R = "
                f"{det[i]:.6g}; R must be orthonormal with det +1 (tolerance {tol:g})"
            )

    @classmethod
    def hover(cls, position: np.ndarray | None = None, n: int | None = None) -> VehicleState:
        """At rest, level (R = I), at ``position`` (shape (3,) or (N, 3); default origin)."""
        pos = np.zeros(3) if position is None else np.asarray(position, dtype=float)
        if n is not None and pos.ndim == 1:
            pos = np.broadcast_to(pos, (n, 3)).copy()
        batch = pos.shape[:-1]
        eye = np.broadcast_to(np.eye(3), (*batch, 3, 3)).copy()
        return cls(pos, np.zeros_like(pos), eye, np.zeros_like(pos))
