"""The motor-aware wrapper: its generated laws (lag inverse and lag model) equal their sympy
definition, solve the lag exactly and are deadbeat through it; the generated C equals Python bit
for bit in double and within the first-order rounding bound in float."""

from __future__ import annotations

import math

import numpy as np
import pytest

from flatctl import QuadParams, kernels
from flatctl._backends import MATH
from flatctl.controllers import (
    ControllerStatus,
    LeeSpec,
    MellingerSpec,
    MotorAwareController,
    MotorAwareSpec,
    SnapController,
    SnapSpec,
)
from flatctl.controllers.motor import _advance_kernel, _lead_kernel
from flatctl.export import CompilerError, c_controller, find_compiler
from flatctl.simulation import SimConfig, simulate
from flatctl.trajectories import Helix
from flatctl.vehicle.effects import Effects
from flatctl.vehicle.motors import RotorDynamics
from tests.float_bound import FloatBound

P = QuadParams()
DT = 0.01
TAU = 0.05
E = math.exp(-DT / TAU)
GROUPS = {
    "motor_lead_law": [("p_des", ()), ("tau_des", (3,)), ("p_k", ()), ("tau_k", (3,)), ("e_m", ())],
    "motor_advance_law": [("p_a", ()), ("tau_a", (3,)), ("p_k", ()), ("tau_k", (3,)), ("e_m", ())],
}


def _wrenches(rng, n):
    """Seeded wrenches: thrust around hover [N], torques O(0.1) N m."""
    return rng.uniform(2.0, 9.0, n), rng.uniform(-0.2, 0.2, (n, 3))


@pytest.fixture(scope="module")
def compiler():
    try:
        return find_compiler()
    except CompilerError as exc:  # pragma: no cover - CI has gcc
        pytest.skip(f"no C compiler: {exc}")


#: The C builds of this module go to a private cache (tests/conftest.py).
pytestmark = pytest.mark.usefixtures("private_c_cache")


# ----------------------------------------------------------------------------- the generated laws


def test_generated_wrapper_laws_equal_their_symbolic_definition(rng):
    sp = pytest.importorskip("sympy", reason="the derive extra (sympy) is needed for the symbolic definitions")
    from derivations import control_laws
    from derivations.lawgen import compose

    for law in control_laws.wrapper_laws():
        fn = kernels.get(law.function, MATH)
        for options in control_laws.option_sets(law):
            exact = compose(law, options)
            values = {s: rng.uniform(-2.0, 2.0) for s in law.input_scalars()}
            values["e_m"] = E
            args = []
            for g in law.groups:
                comps = [values[s] for s in g.scalars]
                args.append(comps[0] if g.shape == () else np.array(comps))
            got = fn(*args, *options.values())
            subs = {sp.Symbol(k, real=True): sp.Float(v, 40) for k, v in values.items()}
            for out in law.outputs:
                want = float(sp.N(exact[out.name].xreplace(subs), 30))
                assert getattr(got, out.name) == pytest.approx(want, rel=1e-13, abs=1e-15), (law.name, out.name)


def test_lag_model_is_the_first_order_step_response(rng):
    """Advanced k periods under a constant allocated wrench, the lag model is the closed form
    w_a + (w_0 - w_a) exp(-k dt / tau_m) (to rounding)."""
    p_a, tau_a = _wrenches(rng, 5)
    delivered = np.column_stack(_wrenches(rng, 5))
    w0 = delivered.copy()
    for k in range(1, 41):
        nxt = np.empty_like(delivered)
        _advance_kernel(delivered, E, p_a, tau_a, nxt)
        delivered = nxt
        w_a = np.column_stack([p_a, tau_a])
        exact = w_a + (w0 - w_a) * math.exp(-k * DT / TAU)
        np.testing.assert_allclose(delivered, exact, rtol=0, atol=1e-13 * k)


def test_command_is_deadbeat_through_the_lag_model(rng):
    """Unsaturated (allocated = commanded), the lag model delivers the wrapped controller's wrench
    after one period; with the thrust only, the torque command is the wrapped one."""
    p_des, tau_des = _wrenches(rng, 64)
    delivered = np.column_stack(_wrenches(rng, 64))
    status = np.zeros(64, dtype=np.int8)
    for torque in (True, False):
        p, tau, wanted = p_des.copy(), tau_des.copy(), np.empty((64, 4))
        _lead_kernel(delivered, status, E, torque, p, tau, wanted)
        np.testing.assert_array_equal(wanted, np.column_stack([p_des, tau_des]))
        nxt = np.empty_like(delivered)
        _advance_kernel(delivered, E, p, tau, nxt)
        np.testing.assert_allclose(nxt[:, 0], p_des, rtol=1e-14)
        if torque:
            np.testing.assert_allclose(nxt[:, 1:], tau_des, rtol=0, atol=1e-14)
        else:
            np.testing.assert_array_equal(tau, tau_des)


@pytest.mark.parametrize("backend", ["numba", "c", "c-float"])
def test_first_command_and_zero_commands_pass_unchanged(backend, rng, request):
    """Before the first command (NaN: the lag model has not started) and on a zero command (a
    status) the command passes unchanged; the first period holds the lag model at the allocated
    wrench: in the numba kernels and in the generated C (``started`` flag)."""
    if backend == "numba":
        ctrl = MotorAwareController(SnapController(dt=DT), TAU)
    else:
        request.getfixturevalue("compiler")
        from flatctl.export.c_backend import CMotorAwareController

        ctrl = CMotorAwareController(SnapController(dt=DT), TAU, precision={"c": "double", "c-float": "float"}[backend])
    p_des, tau_des = _wrenches(rng, 4)
    delivered = np.column_stack(_wrenches(rng, 4))
    delivered[0] = np.nan  # before the first command
    status = np.array([0, int(ControllerStatus.ZERO_THRUST), 0, 0], dtype=np.int8)
    p, tau, wanted = p_des.copy(), tau_des.copy(), np.empty((4, 4))
    ctrl._lead(delivered, status, p, tau, wanted)
    through = np.float32 if backend == "c-float" else np.float64  # what the C computes in: inputs rounded to it
    assert np.array_equal(p[:2], p_des[:2].astype(through)) and np.array_equal(tau[:2], tau_des[:2].astype(through))
    assert not np.any(p[2:] == p_des[2:])
    np.testing.assert_array_equal(wanted, np.column_stack([p_des, tau_des]))
    nxt = ctrl._advance(delivered, p, tau)
    np.testing.assert_array_equal(nxt[0], np.r_[p[0], tau[0]])  # the first period: held at the command
    assert np.isfinite(nxt).all()


def test_c_wrapper_refuses_a_wrapped_controller_of_another_precision(compiler):
    from flatctl.export.c_backend import CMotorAwareController

    inner = c_controller(SnapController(), "float")
    with pytest.raises(ValueError, match="built in float, the wrapper in double"):
        CMotorAwareController(inner, TAU)


# ----------------------------------------------------------------------------- the generated C


def _lag_run(ctrl, effects, duration=3.0):
    return simulate(ctrl, Helix(0.5, duration=duration), P, config=SimConfig(record=True), effects=effects)


@pytest.mark.parametrize("spec", [SnapSpec(), LeeSpec(), MellingerSpec()], ids=["snap", "lee", "mellinger"])
@pytest.mark.parametrize("torque", [True, False], ids=["wrench", "thrust-only"])
def test_c_motor_aware_flies_like_python_bit_for_bit(compiler, spec, torque):
    """A 3 s helix through a 50 ms rotor lag: the C wrapper (around the C controller) commands the
    same thrust and torque as the numba one at every control instant, to the last bit."""
    from flatctl.export.c_backend import CMotorAwareController

    ctrl = MotorAwareSpec(spec, TAU, torque=torque).build(P, DT)
    effects = Effects(rotor=RotorDynamics(tau_m=TAU))
    c = c_controller(ctrl)
    assert isinstance(c, CMotorAwareController) and type(c.inner).__name__.startswith("C")
    a, b = _lag_run(ctrl, effects), _lag_run(c, effects)
    np.testing.assert_array_equal(b.recording.p_cmd, a.recording.p_cmd)
    np.testing.assert_array_equal(b.recording.tau_cmd, a.recording.tau_cmd)
    np.testing.assert_array_equal(b.recording.r, a.recording.r)
    assert np.any(a.recording.p_cmd != _lag_run(ctrl.inner, effects).recording.p_cmd)  # the wrapper acted


@pytest.mark.parametrize("law", sorted(GROUPS))
def test_c_float_wrapper_is_within_the_first_order_rounding_bound(compiler, law, rng):
    """|C float - Python double| <= u sum_k w_k |dy/de_k| (tests/float_bound.py), the inputs and
    e_m rounded to float as the backend passes them."""
    from flatctl.export.c_backend import CMotorAwareController

    n = 300
    p_in, tau_in = _wrenches(rng, n)
    delivered = np.column_stack(_wrenches(rng, n))
    py = MotorAwareController(SnapController(dt=DT), TAU)
    cf = CMotorAwareController(SnapController(dt=DT), TAU, precision="float")
    status = np.zeros(n, dtype=np.int8)
    if law == "motor_lead_law":
        want_p, want_tau, got_p, got_tau = p_in.copy(), tau_in.copy(), p_in.copy(), tau_in.copy()
        py._lead(delivered, status, want_p, want_tau, np.empty((n, 4)))
        cf._lead(delivered, status, got_p, got_tau, np.empty((n, 4)))
        want, got = np.column_stack([want_p, want_tau]), np.column_stack([got_p, got_tau])
        options = {"lead_torque": True}
        outputs = ["p_c", "tau_c_x", "tau_c_y", "tau_c_z"]
    else:
        want, got = py._advance(delivered, p_in, tau_in), cf._advance(delivered, p_in, tau_in)
        options, outputs = {}, ["p_k_next", "tau_k_next_x", "tau_k_next_y", "tau_k_next_z"]
    bound = FloatBound(law, GROUPS[law], options, outputs)
    worst = 0.0
    for i in range(n):
        y, b = bound(np.r_[p_in[i], tau_in[i], delivered[i], E])
        np.testing.assert_allclose(y, want[i], rtol=1e-14, atol=1e-15)  # the traced law is the law
        err = np.abs(got[i] - want[i])
        assert np.all(err <= b), (i, err / b)
        worst = max(worst, float(np.max(err / b)))
    assert worst > 1e-3  # float did round: the comparison is not vacuous


def test_c_configure_computes_the_decay_of_the_python_wrapper(compiler):
    from flatctl.export.c_backend import motor_decay

    for tau in (0.005, 0.03, 0.072, 1.0):
        assert motor_decay(tau, DT) == MotorAwareController(SnapController(dt=DT), tau)._e
        assert motor_decay(tau, DT, "float") == pytest.approx(math.exp(-DT / tau), rel=2.0**-23)
    assert motor_decay(0.0, DT) == 0.0


def test_c_controller_of_a_wrapped_user_controller_is_a_clear_type_error(compiler):
    class Mine(SnapController):
        pass

    with pytest.raises(TypeError, match="MotorAwareController around one of them"):
        c_controller(MotorAwareController(Mine(), TAU))


# ----------------------------------------------------------------------------- command line


def test_cli_simulate_motor_aware_in_numba_and_c(compiler):
    """``--motor-aware plant`` flies the wrapper at the plant's tau_m; the C backend gives the same delta."""
    from click.testing import CliRunner

    from flatctl.cli import main

    base = ["simulate", "--duration", "2", "--motor-time-constant", "0.05"]
    lines = {}
    for extra in ([], ["--motor-aware", "plant"], ["--motor-aware", "0.05", "--backend", "c"]):
        res = CliRunner().invoke(main, base + extra)
        assert res.exit_code == 0, res.output
        lines[" ".join(extra)] = next(ln for ln in res.output.splitlines() if ln.startswith("delta"))
        if extra:
            assert "motor-aware (tau = 50 ms)" in res.output
    assert lines["--motor-aware plant"] == lines["--motor-aware 0.05 --backend c"] != lines[""]


@pytest.mark.parametrize(
    "args, message",
    [
        (["--motor-aware", "plant"], "--motor-aware plant needs a rotor lag in the plant"),
        (["--motor-aware", "-0.01"], "--motor-aware must be a time constant tau_m >= 0 s or 'plant'"),
        (["--motor-aware", "nan"], "--motor-aware must be a time constant tau_m >= 0 s or 'plant'"),
        (
            ["--motor-aware", "plant", "--motor-time-constant", "0.03", "--effects", "UPDOWN"],
            "separate up/down constants",
        ),
    ],
)
def test_cli_motor_aware_bad_values_are_one_line_exit_2(tmp_path, args, message):
    from click.testing import CliRunner

    from flatctl.cli import main

    toml = tmp_path / "updown.toml"
    toml.write_text("[rotor]\ntau_m = 0.03\ntau_up = 0.02\ntau_down = 0.04\n", encoding="utf-8")
    args = [str(toml) if a == "UPDOWN" else a for a in args]
    if "--effects" in args:
        args = [a for a in args if a not in ("--motor-time-constant", "0.03")]
    res = CliRunner().invoke(main, ["simulate", "--duration", "1", *args])
    assert res.exit_code == 2, res.output
    assert message in res.output and len(res.output.strip().splitlines()) == 1, res.output
