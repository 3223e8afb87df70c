"""A user's controller through the public API: subclass Controller, describe it with a ControllerSpec,
fly it in simulate, in the sweep runner and in a pole study (the extension path of flatctl)."""

from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar

import numpy as np
import pytest

from flatctl import QuadParams, VehicleState
from flatctl.controllers import (
    Command,
    Controller,
    ControllerSpec,
    ControllerStatus,
    Loop,
    cascade_designs,
    check_rows,
    model_arrays,
    pole_label,
    spec_from_dict,
    stack_gains,
)
from flatctl.flatness import reference_inputs
from flatctl.simulation import SimConfig, simulate
from flatctl.studies.poles import PoleGrid, PoleStudy, run_study
from flatctl.studies.sweep import HelixSweep, run_sweep
from flatctl.trajectories import FlatOutput, Helix

P = QuadParams()


@dataclass(frozen=True, eq=False)
class PDGains:
    """Diagonal PD gains: position (k_x [N/m], k_v [N s/m]) and attitude (k_R [N m], k_w [N m s])."""

    k_x: np.ndarray
    k_v: np.ndarray
    k_R: np.ndarray
    k_w: np.ndarray
    designs: tuple = ()


class PDController(Controller):
    """A PD law on position whose attitude comes from the flat-output map: the commanded acceleration
    a = r''_T - (k_x e_x + k_v e_v) / m is taken as the flat output's r'', and its map gives the desired
    attitude R_d, body rates w_d and torque tau_d; thrust F . k_B with F = m (a + g k); torque
    tau_d - k_R e_R - k_w (w - w_d)."""

    def __init__(self, gains: PDGains, params=P, dt: float = 0.01) -> None:
        self.gains, self.vehicle, self.params, self.dt = gains, params, model_arrays(params), dt

    def initial_memory(self, n: int) -> None:
        return None

    def step_into(self, state: VehicleState, reference: FlatOutput, memory, out: Command) -> None:
        n = state.n
        g = self.gains
        for name in ("k_x", "k_v", "k_R", "k_w"):
            check_rows(np.atleast_2d(getattr(g, name)), n, f"PDGains.{name}")
        m = self.params.m[:, None]
        a = reference.r_ddot - (g.k_x * (state.r - reference.r) + g.k_v * (state.r_dot - reference.r_dot)) / m
        f = reference
        cmd = FlatOutput(f.r, f.r_dot, a, f.r_dddot, f.r_ddddot, f.psi, f.psi_dot, f.psi_ddot)
        ri = reference_inputs(cmd, self.vehicle)  # R_d, omega_d, tau_d of the commanded flat output
        F = m * (a + np.array([0.0, 0.0, self.params.g[0]]))
        out.p[:] = np.einsum("ni,ni->n", F, state.R[:, :, 2])
        E = np.einsum("nki,nkj->nij", ri.R, state.R)  # R_T^T R
        e_R = 0.5 * np.stack([E[:, 2, 1] - E[:, 1, 2], E[:, 0, 2] - E[:, 2, 0], E[:, 1, 0] - E[:, 0, 1]], -1)
        out.tau[:] = ri.tau - g.k_R * e_R - g.k_w * (state.omega - ri.omega)
        finite = np.isfinite(state.r).all(1) & np.isfinite(state.R).all((1, 2))
        out.status[:] = np.where(finite, ControllerStatus.OK, ControllerStatus.NONFINITE_STATE)
        out.p[~finite] = 0.0
        out.tau[~finite] = 0.0
        return None


@dataclass(frozen=True)
class PDSpec(ControllerSpec):
    attitude_poles: tuple[complex, ...] = (-20.0, -20.0)
    position_poles: tuple[complex, ...] = (-3.0, -3.0)

    kind: ClassVar[str] = "user-pd"
    name: ClassVar[str] = "PD"
    loops: ClassVar[tuple] = ((Loop.ATTITUDE, 2), (Loop.POSITION, 2))

    @property
    def label(self) -> str:
        return f"PD (attitude {pole_label(self.attitude_poles)}, position {pole_label(self.position_poles)})"

    def gains(self, params: QuadParams) -> PDGains:
        from flatctl.controllers import GainConvention

        dp, da = cascade_designs(self.position_poles, self.attitude_poles, params, GainConvention.PLANT, "PD")
        return PDGains(
            k_x=np.full(3, dp.gains[0]),
            k_v=np.full(3, dp.gains[1]),
            k_R=np.array([d.gains[0] for d in da]),
            k_w=np.array([d.gains[1] for d in da]),
            designs=(dp, *da),
        )

    def build_with(self, gains: PDGains, params: QuadParams, dt: float) -> PDController:
        return PDController(gains, params, dt)


def test_hover_is_an_equilibrium_of_the_user_controller():
    ctrl = PDSpec().build(P)
    cmd, _ = ctrl.step(VehicleState.hover([0.0, 0.0, 1.0]), FlatOutput.hover(np.array([0.0, 0.0, 1.0])), None)
    assert cmd.status == ControllerStatus.OK
    assert cmd.p == pytest.approx(P.m * P.g, rel=1e-14)
    np.testing.assert_allclose(cmd.tau, 0.0, atol=1e-14)


def test_user_controller_flies_the_helix_in_simulate_and_matches_its_linear_design():
    res = simulate(PDSpec().build(P), Helix(0.3), P, config=SimConfig(record=True))
    assert res.reason(0) == "ok" and res.delta[0] < 0.05
    # a position offset decays like the placed double pole -3 (error e(t) = e0 (1 + 3t) exp(-3 t))
    hold = Helix(0.0, radius=1.0, climb_rate=0.0, duration=3.0)  # w = 0: hover at (1, 0, 0)
    x0 = VehicleState(np.array([1.1, 0.0, 0.0]), np.zeros(3), np.eye(3), np.zeros(3))
    off = simulate(PDSpec(attitude_poles=(-60.0, -60.0)).build(P), hold, P, initial_state=x0)
    t = off.t
    e = off.recording.r[:, 0, 0] - 1.0
    want = 0.1 * (1 + 3 * t) * np.exp(-3 * t)
    assert np.max(np.abs(e - want)) < 5e-3  # the fast attitude loop makes the cascade nearly the design model


def test_user_spec_round_trips_and_runs_in_the_one_sweep_runner():
    spec = PDSpec(attitude_poles=(-15.0, -25.0))
    assert spec_from_dict(spec.to_dict()) == spec
    sweep = HelixSweep((0.0, 0.5), duration=3.0)
    sw = run_sweep([spec, PDSpec()], sweep, P, SimConfig(record=False))
    assert sw.shape == (2, 2) and sw.ok.all()
    one = simulate(PDSpec().build(P), sweep.helix([0.5]), P, config=SimConfig(record=False))
    assert one.delta[0] == sw.delta[1, 1]
    gains = stack_gains([spec.gains(P), PDSpec().gains(P)])
    assert gains.k_R.shape == (2, 3)


def test_user_controller_in_a_pole_study():
    grid = PoleGrid((10.0, 30.0), (0.7, 1.0))
    st = PoleStudy(PDSpec(), Loop.ATTITUDE, grid, HelixSweep((0.0, 0.5), duration=2.0), P)
    with pytest.raises(ValueError, match="linear=False"):
        run_study(st)
    res = run_study(st, linear=False)
    assert res.delta.shape == (2, 2, 2) and res.breaking_point.shape == (2, 2)
    assert st.spec_at(1, 0).attitude_poles == grid.poles(1, 0)
    one = simulate(st.spec_at(1, 0).build(P), st.sweep.helix([0.5]), P, config=st.config())
    assert one.delta[0] == res.delta[1, 0, 1]
