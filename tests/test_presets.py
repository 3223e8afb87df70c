"""Vehicle presets: valid rigid bodies that hover, the paper's vehicle the default, and they fly."""

from __future__ import annotations

import math

import numpy as np
import pytest

from flatctl import QuadParams
from flatctl.controllers import SnapController
from flatctl.simulation import SimConfig, simulate
from flatctl.trajectories import Helix
from flatctl.vehicle import CRAZYFLIE_2X, HUMMINGBIRD, PAPER_VEHICLE, VEHICLES


def test_the_paper_vehicle_is_the_default_and_has_no_published_effects():
    assert PAPER_VEHICLE.params == QuadParams()
    with pytest.raises(ValueError, match="no published motor time constant"):
        _ = PAPER_VEHICLE.rotor
    with pytest.raises(ValueError, match="no published aerodynamic"):
        _ = PAPER_VEHICLE.aero
    assert set(VEHICLES) == {"paper", "crazyflie", "hummingbird"}


def test_the_crazyflie_hovers_where_rotorpy_starts_it():
    """RotorPy's Multirotor starts its rotors at 1788.53 rad/s: the hover speed sqrt(m g / (4 k_F)) of
    its Crazyflie parameters (m = 0.03 kg, k_eta = 2.3e-8)."""
    p = CRAZYFLIE_2X.params
    assert p.s_hover == pytest.approx(1788.53, abs=0.05)
    assert 1.9 < p.thrust_to_weight < 2.0  # 4 k_F s_max^2 / (m g) with s_max = 2500 rad/s
    assert CRAZYFLIE_2X.rotor.tau_m == 0.072


def test_rotorpys_crazyflie_inertia_is_not_a_rigid_body():
    """J_z = 2.89e-5 > J_x + J_y = 2.86e-5: QuadParams rejects it, hence Förster's identified inertia."""
    with pytest.raises(ValueError, match="triangle inequality"):
        CRAZYFLIE_2X.params.replace(J_x=1.43e-5, J_y=1.43e-5, J_z=2.89e-5)
    p = CRAZYFLIE_2X.params
    assert p.J_z <= p.J_x + p.J_y


def test_hummingbird_values():
    p = HUMMINGBIRD.params
    assert (p.m, p.L, p.s_max) == (0.5, 0.17, 1500.0)
    assert p.s_hover == pytest.approx(math.sqrt(0.5 * 9.81 / (4 * 5.57e-6)))
    assert HUMMINGBIRD.aero.c_D == (0.005, 0.005, 0.01)


@pytest.mark.parametrize("name", sorted(VEHICLES))
def test_every_preset_tracks_the_helix_in_the_ideal_plant(name):
    """The derived Snap law tracks the omega = 0.5 helix on every vehicle (monic gains: the error dynamics
    do not depend on the vehicle while the rotors stay within their bounds)."""
    p = VEHICLES[name].params
    res = simulate(SnapController(params=p), Helix(0.5), p, config=SimConfig(record=False))
    assert res.ok.all() and res.saturation_fraction[0] == 0.0
    assert res.delta[0] < 1e-4
    assert np.isfinite(res.final_state.r).all()
