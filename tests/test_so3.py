"""SO(3) utilities: hat/vee (the paper's vee), heading, yaw, orthonormalization."""

import math

import numpy as np
import pytest

from flatctl import so3
from tests.helpers import random_rotations


def test_vee_is_the_papers_and_inverts_hat(rng):
    a, b, c = 0.3, -1.2, 2.5
    S = np.array([[0, a, b], [-a, 0, c], [-b, -c, 0]])
    np.testing.assert_array_equal(so3.vee(S), [-c, b, -a])
    v = rng.standard_normal((50, 3))
    np.testing.assert_allclose(so3.vee(so3.hat(v)), v)
    w = rng.standard_normal((50, 3))
    np.testing.assert_allclose(np.einsum("nij,nj->ni", so3.hat(v), w), np.cross(v, w), atol=1e-14)


def test_heading_and_yaw_of_a_rotation_about_z(rng):
    psi = rng.uniform(-math.pi, math.pi, 40)
    R = so3.rotation_about([0, 0, 1], psi)
    np.testing.assert_allclose(so3.yaw(R), psi, atol=1e-13)
    h, n_h = so3.heading(R)
    np.testing.assert_allclose(h[:, :2], np.stack([np.cos(psi), np.sin(psi)], -1), atol=1e-13)
    np.testing.assert_allclose(n_h, 1.0)


def test_heading_properties_hold_for_random_rotations(rng):
    R = random_rotations(rng, 200)
    h, n_h = so3.heading(R)
    i_B = R[..., :, 0]
    kxh = np.cross([0.0, 0.0, 1.0], h)
    np.testing.assert_allclose(np.einsum("ni,ni->n", kxh, i_B), 0.0, atol=1e-14)  # eq. heading_constraint_1
    assert np.all(np.einsum("ni,ni->n", h, i_B) > 0)  # eq. heading_constraint_2


def test_yaw_raises_on_singular_heading():
    R = so3.rotation_about([0, 1, 0], -math.pi / 2)  # i_B points straight up
    with pytest.raises(ValueError, match="singular heading"):
        so3.yaw(R)


def test_wrap_angle_range_is_half_open():
    w = so3.wrap_angle(np.array([-math.pi, math.pi, 3 * math.pi, -3 * math.pi + 1e-9, 0.1]))
    assert np.all(w > -math.pi) and np.all(w <= math.pi)
    assert w[0] == math.pi and w[1] == math.pi


def test_orthonormalize_projects_to_nearest_rotation(rng):
    R = random_rotations(rng, 20)
    noisy = R + 1e-6 * rng.standard_normal(R.shape)
    Q = so3.orthonormalize(noisy)
    assert so3.is_rotation(Q, 1e-13).all()
    assert np.abs(Q - R).max() < 1e-5
    with pytest.raises(ValueError, match="singular"):
        so3.orthonormalize(np.zeros((3, 3)))
    with pytest.raises(ValueError, match="finite"):
        so3.orthonormalize(np.full((3, 3), np.nan))


def test_compiled_and_numpy_angle_wrapping_agree(rng):
    from flatctl import _jit

    a = np.concatenate([rng.uniform(-20, 20, 500), [-math.pi, math.pi, 3 * math.pi, -3 * math.pi, 0.0]])
    np.testing.assert_array_equal(np.array([_jit.wrap(v) for v in a]), so3.wrap_angle(a))
