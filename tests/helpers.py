"""Test helpers (importable as tests.helpers)."""

from __future__ import annotations

import numpy as np


def random_rotations(rng: np.random.Generator, n: int) -> np.ndarray:
    """n random rotation matrices (QR of Gaussian matrices, det fixed to +1)."""
    A = rng.standard_normal((n, 3, 3))
    Q, Rq = np.linalg.qr(A)
    Q = Q * np.sign(np.diagonal(Rq, axis1=1, axis2=2))[:, None, :]
    Q[np.linalg.det(Q) < 0, :, 0] *= -1
    return Q
