"""Rotation matrices, the hat/vee maps, heading and yaw — no Euler angles.

All functions take arrays with any leading (batch) axes: vectors ``(..., 3)``,
matrices ``(..., 3, 3)``.  ``R = [i_B j_B k_B]`` maps body to world coordinates
(column j is body axis j in world coordinates), as in the paper.

References
----------
.. [1] El Asslouj and Rastgoftar, "Quadcopter Tracking Using Euler-Angle-Free
   Flatness-Based Control", section "Quadcopter Model" (eqs. heading_def, atan).
"""

from __future__ import annotations

import math

import numpy as np

from . import kernels

__all__ = [
    "exp_map",
    "hat",
    "heading",
    "is_rotation",
    "orthonormalize",
    "rotation_about",
    "vee",
    "wrap_angle",
    "yaw",
]


def hat(v: np.ndarray) -> np.ndarray:
    """Skew-symmetric matrix with ``hat(v) @ w = v x w``.

    Parameters
    ----------
    v : ndarray, shape (..., 3)
        A vector (in the unit of the quantity it holds, e.g. [rad/s] for a body rate).

    Returns
    -------
    ndarray, shape (..., 3, 3)
        ``hat(v)`` [the unit of v].
    """
    v = np.asarray(v, dtype=float)
    if v.shape[-1:] != (3,):
        raise ValueError(f"hat: v must have shape (..., 3), got {v.shape}")
    z = np.zeros(v.shape[:-1])
    x, y, w = v[..., 0], v[..., 1], v[..., 2]
    return np.stack([np.stack([z, -w, y], -1), np.stack([w, z, -x], -1), np.stack([-y, x, z], -1)], -2)


def vee(S: np.ndarray) -> np.ndarray:
    """The paper's vee map, inverse of :func:`hat`.

    ``[[0, a, b], [-a, 0, c], [-b, -c, 0]]^vee = (-c, b, -a)``.  Only the upper triangle is read
    (the input is assumed skew-symmetric).

    Parameters
    ----------
    S : ndarray, shape (..., 3, 3)
        A skew-symmetric matrix (any unit, e.g. [-] for the attitude error's matrix).

    Returns
    -------
    ndarray, shape (..., 3)
        ``S^vee`` [the unit of S].
    """
    S = np.asarray(S, dtype=float)
    if S.shape[-2:] != (3, 3):
        raise ValueError(f"vee: S must have shape (..., 3, 3), got {S.shape}")
    a, b, c = S[..., 0, 1], S[..., 0, 2], S[..., 1, 2]
    return np.stack([-c, b, -a], -1)


def is_rotation(R: np.ndarray, tol: float = 1e-9) -> np.ndarray:
    """True where ``R`` is in SO(3) to ``tol`` (orthonormal and det = +1).

    Parameters
    ----------
    R : ndarray, shape (..., 3, 3)
        Matrices to test [-].
    tol : float
        Tolerance on the largest entry of ``R^T R - I`` and on ``det R - 1`` [-].

    Returns
    -------
    ndarray of bool, shape (...)
    """
    R = np.asarray(R, dtype=float)
    err = np.abs(np.swapaxes(R, -1, -2) @ R - np.eye(3)).max(axis=(-2, -1))
    return (err <= tol) & (np.abs(np.linalg.det(R) - 1.0) <= tol)


def orthonormalize(R: np.ndarray) -> np.ndarray:
    """Nearest rotation matrix (orthogonal polar factor, by SVD), batched.

    Parameters
    ----------
    R : ndarray, shape (..., 3, 3)
        Nearly orthonormal matrices [-].

    Returns
    -------
    ndarray, shape (..., 3, 3)
        The nearest rotations in the Frobenius norm [-].

    Raises
    ------
    ValueError
        If ``R`` is not finite or is (nearly) singular.
    """
    R = np.asarray(R, dtype=float)
    if not np.all(np.isfinite(R)):
        raise ValueError("orthonormalize: R must be finite")
    U, s, Vt = np.linalg.svd(R)
    if np.any(s[..., -1] <= 1e-12 * s[..., 0]):
        raise ValueError("orthonormalize: R is singular; no nearest rotation is defined")
    Q = U @ Vt
    if np.any(np.linalg.det(Q) < 0):
        raise ValueError("orthonormalize: R is closer to a reflection (det < 0) than to a rotation")
    return Q


def exp_map(theta: np.ndarray) -> np.ndarray:
    """Rotation ``exp(hat(theta))`` (Rodrigues' formula).

    Parameters
    ----------
    theta : ndarray, shape (..., 3)
        Rotation vector: axis times angle [rad].

    Returns
    -------
    ndarray, shape (..., 3, 3)
        The rotation matrix [-].
    """
    theta = np.asarray(theta, dtype=float)
    angle = np.linalg.norm(theta, axis=-1)[..., None, None]
    K = hat(theta)
    small = angle < 1e-8
    safe = np.where(small, 1.0, angle)
    a = np.where(small, 1.0 - angle**2 / 6.0, np.sin(safe) / safe)
    b = np.where(small, 0.5 - angle**2 / 24.0, (1.0 - np.cos(safe)) / safe**2)
    return np.eye(3) + a * K + b * (K @ K)


def rotation_about(axis: np.ndarray, angle: float | np.ndarray) -> np.ndarray:
    """Rotation by ``angle`` about ``axis``.

    Parameters
    ----------
    axis : ndarray, shape (..., 3)
        The axis (normalized here; nonzero) [-].
    angle : float or ndarray, shape (...)
        Angle, right-handed about ``axis`` [rad].

    Returns
    -------
    ndarray, shape (..., 3, 3)
        The rotation matrix [-].
    """
    axis = np.asarray(axis, dtype=float)
    n = np.linalg.norm(axis, axis=-1, keepdims=True)
    if np.any(n == 0):
        raise ValueError("rotation_about: axis must be nonzero")
    return exp_map(axis / n * np.asarray(angle, dtype=float)[..., None])


def heading(R: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Heading vector h of eq. (heading_def) and the norm of i_B's horizontal part.

    Parameters
    ----------
    R : ndarray, shape (..., 3, 3)
        Attitude (body to world) [-].

    Returns
    -------
    h : ndarray, shape (..., 3)
        ``(cos psi, sin psi, 0)`` [-]; nan where the heading is undefined.
    n_h : ndarray, shape (...)
        ``|(i_B . i) i + (i_B . j) j|`` [-]; zero where i_B is vertical.
    """
    R = np.asarray(R, dtype=float)
    with np.errstate(invalid="ignore", divide="ignore"):
        c, s, _psi, n_h = kernels.get("heading_vector")(R[..., 0, 0], R[..., 1, 0])
    return np.stack([c, s, np.zeros_like(c)], -1), n_h


def yaw(R: np.ndarray) -> np.ndarray:
    """Yaw of eq. (atan), ``psi = atan2(i_B . j, i_B . i)``.

    Parameters
    ----------
    R : ndarray, shape (..., 3, 3)
        Attitude (body to world) [-].

    Returns
    -------
    ndarray, shape (...)
        Yaw in (-pi, pi] [rad].

    Raises
    ------
    ValueError
        Where the heading is undefined (i_B vertical: singular heading).
    """
    R = np.asarray(R, dtype=float)
    with np.errstate(invalid="ignore", divide="ignore"):
        _c, _s, psi, n_h = kernels.get("heading_vector")(R[..., 0, 0], R[..., 1, 0])
    if np.any(np.asarray(n_h) <= 1e-12):
        raise ValueError("yaw: singular heading, i_B is vertical (|horizontal part of i_B| = 0)")
    return psi


def wrap_angle(angle: np.ndarray | float) -> np.ndarray:
    """Wrap angles to (-pi, pi] (the range of atan2).

    Parameters
    ----------
    angle : float or ndarray
        Angles [rad].

    Returns
    -------
    ndarray
        The same angles in (-pi, pi] [rad].
    """
    a = np.asarray(angle, dtype=float)
    w = np.mod(a + math.pi, 2.0 * math.pi) - math.pi  # in [-pi, pi)
    return np.where(w == -math.pi, math.pi, w)
