"""Linearized closed loops: the symbolic laws equal the numba kernels, the Jacobians equal finite
differences of the nonlinear closed loop, placed poles are realized, margins match closed forms."""

import math

import control
import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from flatctl import QuadParams, VehicleState, so3
from flatctl.controllers import SnapLaw, SnapMemory
from flatctl.controllers.specs import LeeSpec, MellingerSpec, SnapSpec
from flatctl.flatness import reference_inputs
from flatctl.linearization import BreakPoint, OperatingPoint, closed_loop_model, linearize, minimal_realization
from flatctl.studies.poles import pole_pair
from flatctl.trajectories import FlatOutput, Helix, TangentYaw
from flatctl.vehicle import dynamics
from tests.helpers import random_rotations

P = QuadParams()
SPECS = [
    MellingerSpec((-8.0, -15.0), (-3.0, -4.0)),
    LeeSpec(pole_pair(20.0, 0.5), (-2.0, -6.0)),
    SnapSpec(position_poles=(-3.0, -4.0, -5.0, -6.0), yaw_poles=(-2.0, -7.0)),
]
IDS = ["mellinger", "lee", "snap"]


def _random_reference(rng) -> FlatOutput:
    def v(scale):
        return scale * rng.standard_normal(3)

    return FlatOutput(v(1.0), v(1.0), v(2.0), v(3.0), v(5.0), rng.uniform(-3, 3), rng.normal(), rng.normal())


@pytest.mark.parametrize("spec", SPECS + [SnapSpec(law=SnapLaw.PAPER)], ids=IDS + ["snap-paper"])
def test_symbolic_law_equals_the_numba_step_at_random_states(spec, rng):
    """The generated law evaluated by CasADi and the numba kernel give the same command and memory."""
    model = closed_loop_model(spec, P)
    ctrl = spec.build(P)
    gains = spec.gains(P)
    snap = isinstance(spec, SnapSpec)
    rotations = random_rotations(rng, 40)
    checked = 0
    for k in range(40):
        ref = (
            _random_reference(rng)
            if k % 2
            else Helix(rng.uniform(0, 2), yaw=TangentYaw()).flat_output(np.array([rng.uniform(0, 10)]))[0]
        )
        r, v, w = rng.standard_normal(3), rng.standard_normal(3), rng.standard_normal(3)
        state = VehicleState(r, v, rotations[k], w)
        if snap:
            mem = SnapMemory(np.array([rng.uniform(2.0, 8.0)]), np.array([rng.normal()]))
            cmd, new = ctrl.step(state, ref, mem)
            p, tau, mn = model.step(r, v, rotations[k], w, [mem.p[0], mem.p_dot[0]], ref, gains)
            got = np.r_[p, tau, mn]
            want = np.r_[cmd.p, cmd.tau, new.p[0], new.p_dot[0]]
        else:
            cmd, _ = ctrl.step(state, ref, None)
            p, tau, _ = model.step(r, v, rotations[k], w, None, ref, gains)
            got, want = np.r_[p, tau], np.r_[cmd.p, cmd.tau]
        if cmd.status != 0:
            continue
        checked += 1
        np.testing.assert_allclose(got, want, rtol=1e-12, atol=1e-12 * max(1.0, float(np.abs(want).max())))
    assert checked >= 30


# ----------------------------------------------------------------------------- finite differences


def _jr_inv(theta):
    """Inverse right Jacobian of SO(3), closed form."""
    t = float(np.linalg.norm(theta))
    H = so3.hat(theta)
    c = 1.0 / 12.0 + t * t / 720.0 if t < 1e-4 else 1.0 / t**2 - (1 + math.cos(t)) / (2 * t * math.sin(t))
    return np.eye(3) + 0.5 * H + c * H @ H


def _numba_field(spec, fo, z, dt=0.01):
    """Nonlinear error dynamics with the numba controller evaluated continuously (independent of CasADi)."""
    ctrl = spec.build(P, dt)
    ri = reference_inputs(fo, P)
    E = so3.exp_map(z[6:9])
    state = VehicleState(fo.r + z[0:3], fo.r_dot + z[3:6], ri.R @ E, ri.omega + z[9:12])
    extra = []
    if isinstance(spec, SnapSpec):
        p, pd = float(ri.p) + z[12], float(ri.p_dot) + z[13]
        cmd, mem = ctrl.step(state, fo, SnapMemory(np.array([p]), np.array([pd])))
        thrust = p
        extra = [z[13], (mem.p_dot[0] - pd) / dt - float(ri.p_ddot)]
    else:
        cmd, _ = ctrl.step(state, fo, None)
        thrust = float(cmd.p)
    assert cmd.status == 0
    _, r_dd, _, w_d = dynamics.state_derivative(state, thrust, cmd.tau, P)
    theta_dot = _jr_inv(z[6:9]) @ (state.omega - E.T @ ri.omega)
    return np.concatenate([z[3:6], r_dd - fo.r_ddot, theta_dot, w_d - ri.alpha, extra])


def _numba_step(spec, fo, z, dt=0.01, substeps=200):
    """One control period of the sampled loop: numba controller + fine RK4, in error coordinates."""
    ctrl = spec.build(P, dt)
    ri = reference_inputs(fo, P)
    state = VehicleState(fo.r + z[0:3], fo.r_dot + z[3:6], ri.R @ so3.exp_map(z[6:9]), ri.omega + z[9:12])
    extra = []
    if isinstance(spec, SnapSpec):
        cmd, mem = ctrl.step(
            state, fo, SnapMemory(np.array([float(ri.p) + z[12]]), np.array([float(ri.p_dot) + z[13]]))
        )
        extra = [mem.p[0] - float(ri.p), mem.p_dot[0] - float(ri.p_dot)]
    else:
        cmd, _ = ctrl.step(state, fo, None)
    new = dynamics.integrate(state, float(cmd.p), cmd.tau, P, dt / substeps, substeps)
    theta = Rotation.from_matrix(ri.R.T @ new.R).as_rotvec()
    return np.concatenate([new.r - fo.r, new.r_dot - fo.r_dot, theta, new.omega - ri.omega, extra])


def _jacobian_fd(fn, n, h=1e-6):
    cols = []
    for i in range(n):
        e = np.zeros(n)
        e[i] = h
        cols.append((fn(e) - fn(-e)) / (2 * h))
    return np.stack(cols, axis=1)


POINTS = {
    "hover": OperatingPoint(FlatOutput.hover(np.array([0.4, -1.0, 2.0]), psi=0.7), "hover"),
    "helix": OperatingPoint.on(Helix(1.1, yaw=TangentYaw()), 3.3),
}


@pytest.mark.parametrize("where", list(POINTS))
@pytest.mark.parametrize("spec", SPECS, ids=IDS)
def test_continuous_linearization_equals_finite_differences_of_the_nonlinear_loop(spec, where):
    at = POINTS[where]
    lin = linearize(spec, P, at)
    n = len(lin.state_names)
    A_fd = _jacobian_fd(lambda z: _numba_field(spec, at.reference, z), n)
    A = np.asarray(lin.continuous.A)
    scale = float(np.abs(A).max())
    np.testing.assert_allclose(A, A_fd, rtol=1e-6, atol=1e-7 * scale)
    np.testing.assert_allclose(lin.forcing, _numba_field(spec, at.reference, np.zeros(n)), atol=1e-9 * scale)


@pytest.mark.parametrize("spec", SPECS, ids=IDS)
def test_sampled_linearization_equals_finite_differences_of_one_control_period(spec):
    at = POINTS["hover"]
    lin = linearize(spec, P, at)
    n = len(lin.state_names)
    A_fd = _jacobian_fd(lambda z: _numba_step(spec, at.reference, z), n)
    np.testing.assert_allclose(np.asarray(lin.sampled.A), A_fd, rtol=1e-6, atol=1e-7)
    assert lin.sampled.dt == pytest.approx(0.01)


def test_sampled_loop_tends_to_the_continuous_one_as_dt_shrinks():
    for spec in SPECS:
        lin = linearize(spec, P, dt=1e-4)
        np.testing.assert_allclose(
            np.sort_complex(lin.sampled_eigenvalues_s), np.sort_complex(lin.eigenvalues), rtol=2e-2, atol=2e-2
        )


# ----------------------------------------------------------------------------- placed poles


def test_plant_convention_snap_realizes_every_requested_pole():
    spec = SPECS[2]
    ev = linearize(spec, P).eigenvalues
    want = np.sort_complex(np.r_[np.tile(spec.position_poles, 3), spec.yaw_poles].astype(complex))
    np.testing.assert_allclose(np.sort_complex(ev), want, atol=1e-8)


@pytest.mark.parametrize("cls", [MellingerSpec, LeeSpec])
@pytest.mark.parametrize("attitude", [(-8.0, -15.0), pole_pair(12.0, 0.4)])
def test_plant_convention_attitude_loop_alone_realizes_the_requested_poles(cls, attitude):
    """With the position loop open (F_des held), the attitude eigenvalues are the requested ones x 3 axes."""
    lin = linearize(cls(attitude, (-5.0, -5.0)), P, open_loops=(BreakPoint.FORCE,))
    ev = lin.eigenvalues
    want = np.sort_complex(np.r_[np.tile(np.asarray(attitude, complex), 3), np.zeros(6)])
    np.testing.assert_allclose(np.sort_complex(ev), want, atol=1e-7)


@pytest.mark.parametrize("cls", [MellingerSpec, LeeSpec])
def test_cascade_characteristic_polynomial_has_the_closed_form(cls):
    """Vertical and yaw loops realize their poles; each lateral axis gives s^4 + a1 s^3 + a0 s^2 + a0 b1 s + a0 b0."""
    att, pos = pole_pair(9.0, 0.7), (-2.0, -5.0)
    a = np.real(np.poly(att))  # 1, a1, a0
    b = np.real(np.poly(pos))  # 1, b1, b0
    lateral = np.array([1.0, a[1], a[2], a[2] * b[1], a[2] * b[2]])
    want = np.polymul(np.polymul(a, b), np.polymul(lateral, lateral))
    got = np.real(np.poly(linearize(cls(att, pos), P).eigenvalues))
    np.testing.assert_allclose(got, want, rtol=1e-8)
    # the paper's poles in the plant convention: the same formula, unstable
    paper = linearize(cls((-1.0, -1.0), (-5.0, -5.0)), P)
    assert paper.max_real > 1.0 and paper.spectral_radius > 1.0


# ----------------------------------------------------------------------------- margins


def test_yaw_loop_margins_match_the_closed_form():
    """At hover the yaw loop is L(s) = (K_w s + K_R)/(J_z s^2): PM = atan(K_w w_c / K_R), no gain margin."""
    spec = MellingerSpec(pole_pair(15.0, 0.6))
    lin = linearize(spec, P)
    m = lin.margins(BreakPoint.TORQUE, 2)
    g = spec.gains(P)
    a1, a0 = g.K_omega[2] / P.J_z, g.K_R[2] / P.J_z
    wc = math.sqrt((a1**2 + math.sqrt(a1**4 + 4 * a0**2)) / 2)
    pm = math.degrees(math.atan2(a1 * wc, a0))
    assert m.gain_crossover == pytest.approx(wc, rel=1e-7)
    assert m.phase_margin == pytest.approx(pm, rel=1e-7)
    assert m.delay_margin == pytest.approx(math.radians(pm) / wc, rel=1e-7)
    assert math.isinf(m.gain_margin_up) and m.gain_margin_down == 0.0 and m.closed_loop_stable


def test_roll_loop_transfer_function_matches_the_cascade_closed_form():
    """L(s) = [K_w s + K_R + K_R (K_p s + K_v) / (m s^2)] / (J_x s^2) at the body-x torque."""
    spec = MellingerSpec(pole_pair(25.0, 0.8), (-3.0, -4.0))
    g = spec.gains(P)
    L = linearize(spec, P).loop(BreakPoint.TORQUE, 0)
    assert L.nstates == 4
    w = np.array([0.3, 1.0, 3.0, 10.0, 30.0, 100.0])
    s = 1j * w
    want = (g.K_omega[0] * s + g.K_R[0] + g.K_R[0] * (g.K_p[0] * s + g.K_v[0]) / (P.m * s**2)) / (P.J_x * s**2)
    got = np.asarray(control.frequency_response(L, w).complex).ravel()
    np.testing.assert_allclose(got, want, rtol=1e-8)


def test_sampled_yaw_loop_matches_the_zero_order_hold_closed_form():
    """L(z) = K_R T^2 (z + 1) / (2 J (z - 1)^2) + K_w T / (J (z - 1)) for the held torque on J theta'' = tau."""
    spec = MellingerSpec(pole_pair(15.0, 0.6))
    g = spec.gains(P)
    T = 0.01
    L = linearize(spec, P, dt=T).loop(BreakPoint.TORQUE, 2, sampled=True)
    w = np.array([0.5, 2.0, 10.0, 50.0, 200.0])
    z = np.exp(1j * w * T)
    want = g.K_R[2] * T**2 * (z + 1) / (2 * P.J_z * (z - 1) ** 2) + g.K_omega[2] * T / (P.J_z * (z - 1))
    got = np.asarray(control.frequency_response(L, w).complex).ravel()
    np.testing.assert_allclose(got, want, rtol=1e-8)
    # the hold costs phase: the sampled margin is below the continuous one
    assert (
        linearize(spec, P).margins(BreakPoint.TORQUE, 2).phase_margin
        > linearize(spec, P).margins(BreakPoint.TORQUE, 2, sampled=True).phase_margin
    )


def test_minimal_realization_keeps_the_transfer_function():
    rng = np.random.default_rng(3)
    A = np.diag([-1.0, -2.0, -3.0, -4.0, -5.0])
    B = np.array([[1.0], [1.0], [0.0], [1.0], [0.0]])  # states 3, 5 uncontrollable
    C = np.array([[1.0, 0.0, 1.0, 1.0, 1.0]])  # state 2 unobservable
    Q = np.linalg.qr(rng.standard_normal((5, 5)))[0]
    sys = control.ss(Q @ A @ Q.T, Q @ B, C @ Q.T, 0.0)
    red = minimal_realization(sys)
    assert red.nstates == 2
    w = np.geomspace(0.1, 100, 7)
    np.testing.assert_allclose(
        np.asarray(control.frequency_response(red, w).complex),
        np.asarray(control.frequency_response(sys, w).complex),
        rtol=1e-10,
    )


# ----------------------------------------------------------------------------- trajectories, bad input


def test_on_the_helix_lee_has_no_forcing_and_mellinger_lacks_the_reference_torque():
    at = OperatingPoint.on(Helix(1.0), 5.0)
    ri = reference_inputs(at.reference, P)
    lee = linearize(LeeSpec(pole_pair(20.0, 1.0)), P, at)
    mel = linearize(MellingerSpec(pole_pair(20.0, 1.0)), P, at)
    assert np.abs(lee.forcing).max() < 1e-12
    np.testing.assert_allclose(mel.forcing[:9], 0.0, atol=1e-12)
    np.testing.assert_allclose(mel.forcing[9:12], -ri.tau / np.array([P.J_x, P.J_y, P.J_z]), rtol=1e-10)


def test_initial_response_of_a_stable_loop_decays():
    lin = linearize(MellingerSpec(pole_pair(20.0, 1.0)), P)
    for sampled in (False, True):
        y = lin.initial_response({"dr_x": 0.1}, 5.0, sampled=sampled)
        x = np.asarray(y.outputs)[lin.state_names.index("dr_x")]
        assert x[0] == pytest.approx(0.1) and abs(x[-1]) < 1e-4


def test_bad_input_is_rejected_with_clear_errors():
    with pytest.raises(TypeError, match="MellingerSpec, LeeSpec or SnapSpec"):
        linearize(object(), P)
    with pytest.raises(ValueError, match="one instant"):
        OperatingPoint(Helix(1.0).flat_output(np.array([0.0, 1.0])), "two instants")
    lin = linearize(MellingerSpec(), P)
    with pytest.raises(ValueError, match="no break point SNAP"):
        lin.margins(BreakPoint.SNAP)
    with pytest.raises(ValueError, match="channel must be in"):
        lin.loop(BreakPoint.TORQUE, 3)
    with pytest.raises(ValueError, match="unknown state"):
        lin.initial_response({"x": 1.0}, 1.0)
    with pytest.raises(ValueError, match="dt must be finite"):
        linearize(MellingerSpec(), P, dt=0.0)


@pytest.mark.parametrize("sampled", [False, True])
def test_margins_of_a_coupled_trajectory_loop_match_a_brute_force_frequency_sweep(sampled):
    """On a helix instant the loop keeps all 14 states; margins() must still find the true crossover."""
    lin = linearize(SnapSpec(), P, OperatingPoint.on(Helix(1.0), 5.0))
    m = lin.margins(BreakPoint.TORQUE, 0, sampled)
    L = lin.loop(BreakPoint.TORQUE, 0, sampled, minimal=False)
    w = np.geomspace(1.0, 0.999 * math.pi / 0.01, 20_001)
    H = np.asarray(control.frequency_response(L, w).complex).ravel()
    k = np.flatnonzero(np.diff(np.sign(np.abs(H) - 1.0)))
    assert k.size == 1
    wc = w[k[0]]
    pm = math.degrees(np.angle(H[k[0]])) + 180.0
    pm = pm - 360.0 if pm > 180.0 else pm
    assert m.gain_crossover == pytest.approx(wc, rel=1e-3)
    assert m.phase_margin == pytest.approx(pm, abs=0.2)


def test_the_delayed_loop_without_delay_is_the_sampled_loop_and_predicts_delayed_flights():
    """ClosedLoop.delayed(0) is the sampled loop; with d periods of measurement delay its spectral radius
    says which flights (rotor bounds removed, so only the loop decides) diverge and which settle."""
    from flatctl.simulation import SimConfig, simulate
    from flatctl.studies.robustness import matched_designs
    from flatctl.vehicle import Effects, Sensing

    for spec in SPECS:
        lin = linearize(spec, P)
        np.testing.assert_array_equal(lin.delayed(0), np.asarray(lin.sampled.A))
        assert lin.delayed_spectral_radius(0) == pytest.approx(lin.spectral_radius, rel=1e-12)
        assert lin.delayed(2).shape == (12 * 3 + (2 if isinstance(spec, SnapSpec) else 0),) * 2
    spec = matched_designs(P)[1].spec  # Mellinger, monic gains: its loop loses stability between 1 and 2 periods
    lin = linearize(spec, P)
    free = P.replace(s_max=math.inf, bidirectional=True)
    radii = [lin.delayed_spectral_radius(d) for d in range(4)]
    assert min(radii) < 1 < max(radii)  # both outcomes are tested
    for d, rho in enumerate(radii):
        res = simulate(spec.build(P), Helix(0.3, duration=5.0), free, config=SimConfig(record=False),
                       effects=Effects(sensing=Sensing(delay_steps=d)))  # fmt: skip
        assert bool(res.ok[0]) == (rho < 1), (d, rho)
    with pytest.raises(ValueError, match="steps must be an integer >= 0"):
        lin.delayed(-1)


def test_static_compliance_is_the_closed_form_and_the_steady_error_of_a_mass_error():
    """Snap: k_2 / k_0 (its r'', r''' feedback is the model's); plant-gain cascade 1 / k_p; monic m / k_p.
    A controller mass f m leaves the unmodelled acceleration -g (1/f - 1) along z, so the hover error
    settles at -C g (1/f - 1) (no integral action in either law)."""
    from flatctl.controllers.gains import PAPER_POLES, GainConvention
    from flatctl.simulation import SimConfig, simulate
    from flatctl.vehicle import Effects, ModelError, model_params

    c = np.poly(PAPER_POLES.snap_position).real
    snap = SnapSpec()
    assert linearize(snap, P).static_compliance(0) == pytest.approx(c[2] / c[4], rel=1e-9)
    lee = LeeSpec((-20.0, -20.0), (-5.0, -5.0))
    assert linearize(lee, P).static_compliance(1) == pytest.approx(1 / 25.0, rel=1e-9)
    monic = MellingerSpec((-12.0, -12.0), (-4.0, -4.0), GainConvention.MONIC)
    assert linearize(monic, P).static_compliance(0) == pytest.approx(P.m / 16.0, rel=1e-9)
    f = 0.8
    for spec in (snap, lee):
        C = linearize(spec, P).static_compliance(2)
        e = Effects(model_error=ModelError(m=f))
        res = simulate(spec.build(model_params(P, e)), Helix(0.0, duration=8.0), P, config=SimConfig(record=True),
                       effects=e)  # fmt: skip
        e_z = res.recording.r[-1, 0, 2] - res.recording.r_T[-1, 0, 2]
        assert e_z == pytest.approx(-C * P.g * (1 / f - 1), rel=5e-3), spec  # the helix climb still settling
