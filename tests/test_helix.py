"""The helix reference: analytic derivatives, the sigma time scaling, yaw references."""

import math

import numpy as np
import pytest

from flatctl.trajectories import ConstantYaw, Helix, TangentYaw


def _fd8(f, t, h):
    """8th-order central difference of f at t."""
    c = [4 / 5, -1 / 5, 4 / 105, -1 / 280]
    return sum(ck * (f(t + (k + 1) * h) - f(t - (k + 1) * h)) for k, ck in enumerate(c)) / h


@pytest.mark.parametrize("omega", [0.3, 1.0, 2.0])
def test_derivatives_agree_with_high_order_finite_differences(omega):
    hx = Helix(omega)
    t = np.linspace(0.3, 9.7, 41)
    names = ["r", "r_dot", "r_ddot", "r_dddot", "r_ddddot"]
    for k in range(4):
        fd = _fd8(lambda tt, k=k: getattr(hx.flat_output(tt), names[k]), t, 1e-2)
        exact = getattr(hx.flat_output(t), names[k + 1])
        scale = max(1.0, np.abs(exact).max())
        np.testing.assert_allclose(fd, exact, atol=2e-9 * scale, err_msg=names[k + 1])


def test_sigma_boundary_conditions():
    hx = Helix(0.0, climb_rate=0.1, duration=10.0)
    z = lambda name, t: getattr(hx.flat_output(np.array([t])), name)[0, 2]  # noqa: E731 (z = 0.1 sigma_T)
    assert z("r", 0.0) == 0.0
    assert z("r", 10.0) == pytest.approx(0.1 * 10.0, abs=1e-14)  # sigma(1) = 1
    for name in ("r_dot", "r_ddot", "r_dddot"):
        assert abs(z(name, 0.0)) < 1e-14 and abs(z(name, 10.0)) < 1e-12, name
    assert z("r_dot", 5.0) == pytest.approx(0.1 * 35 / 16)  # peak climb rate sigma'(1/2) = 35/16


def test_reference_rests_outside_its_duration():
    fo = Helix(1.0).flat_output(np.array([-1.0, 10.0, 12.0]))
    np.testing.assert_allclose(fo.r[2], fo.r[1])
    np.testing.assert_array_equal(fo.r_dot[[0, 2]], 0.0)
    np.testing.assert_array_equal(fo.psi_dot[[0, 2]], 0.0)


def test_tangent_yaw_winds_through_pi_with_consistent_rates():
    hx = Helix(2.0, yaw=TangentYaw())
    t = np.linspace(0, 10, 20001)
    fo = hx.flat_output(t)
    assert np.all(fo.psi > -math.pi) and np.all(fo.psi <= math.pi)
    assert np.sum(np.abs(np.diff(fo.psi)) > math.pi) >= 2  # it crosses +-pi
    unwrapped = np.unwrap(fo.psi)
    np.testing.assert_allclose(np.gradient(unwrapped, t)[5:-5], fo.psi_dot[5:-5], atol=1e-5)
    # the yaw faces the horizontal velocity where the vehicle moves
    moving = np.hypot(fo.r_dot[:, 0], fo.r_dot[:, 1]) > 1e-3
    heading = np.stack([np.cos(fo.psi), np.sin(fo.psi)], -1)[moving]
    vel = fo.r_dot[moving, :2] / np.linalg.norm(fo.r_dot[moving, :2], axis=-1, keepdims=True)
    np.testing.assert_allclose(np.einsum("ni,ni->n", heading, vel), 1.0, atol=1e-9)


def test_batched_helix_equals_single_helices():
    om = np.array([0.0, 0.7, 1.9])
    t = np.linspace(0, 10, 11)
    batch = Helix(om, yaw=TangentYaw()).flat_output(t)
    for i, w in enumerate(om):
        single = Helix(float(w), yaw=TangentYaw()).flat_output(t)
        np.testing.assert_array_equal(batch.r[:, i], single.r)
        np.testing.assert_array_equal(batch.psi[:, i], single.psi)


def test_bad_helix_arguments():
    with pytest.raises(ValueError, match="Helix.radius must be finite and > 0"):
        Helix(1.0, radius=-1.0)
    with pytest.raises(ValueError, match="Helix.omega must be finite"):
        Helix(np.nan)
    with pytest.raises(TypeError, match="YawReference"):
        Helix(1.0, yaw="tangent")
    with pytest.raises(ValueError, match="ConstantYaw.psi must be finite"):
        ConstantYaw(np.inf)
