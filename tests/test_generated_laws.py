"""The generated control laws: equal to their sympy definition, their sections compose to them,
named tables, statuses and thresholds shared with the C code."""

from __future__ import annotations

import itertools
import math
import re

import numpy as np
import pytest

from flatctl import QuadParams, kernels
from flatctl._backends import MATH
from flatctl._generated import control_laws as gen
from flatctl.controllers import ControllerStatus
from flatctl.controllers._common import MODEL_COLUMNS, gain_columns
from flatctl.controllers.base import NONFINITE_MEMORY, NONFINITE_REFERENCE, NONFINITE_STATE, model_arrays, model_table
from tests.helpers import random_rotations

sp = pytest.importorskip("sympy", reason="the derive extra (sympy) is needed for the symbolic definitions")

from derivations import control_laws  # noqa: E402
from derivations.lawgen import compose  # noqa: E402

LAWS = {law.name: law for law in control_laws.laws()}


def _inputs(law, rng) -> dict[str, float]:
    """Seeded inputs: R a rotation, memory thrust near hover, everything else O(1)."""
    R = random_rotations(rng, 1)[0]
    values = {}
    for g in law.groups:
        for name, *_ in g.components():
            if name.startswith("R_") and len(name) == 4:
                values[name] = float(R[int(name[2]), int(name[3])])
            elif name in ("m", "g", "J_x", "J_y", "J_z", "dt"):
                values[name] = {"m": 0.5, "g": 9.81, "J_x": 0.0196, "J_y": 0.0196, "J_z": 0.0264, "dt": 0.01}[name]
            elif name == "p":
                values[name] = rng.uniform(2.0, 8.0)
            elif name.startswith(("K_", "k_")):
                values[name] = rng.uniform(0.5, 20.0)
            else:
                values[name] = rng.uniform(-2.0, 2.0)
    return values


def _grouped(law, values):
    args = []
    for g in law.groups:
        comps = [values[n] for n, *_ in g.components()]
        args.append(comps[0] if g.shape == () else np.array(comps).reshape(g.shape))
    return args


@pytest.mark.parametrize("name", sorted(LAWS))
def test_generated_law_equals_its_symbolic_definition(name, rng):
    """Every output of every option combination equals the composed sympy law (30 digits)."""
    law = LAWS[name]
    fn = kernels.get(law.function, MATH)
    for options in control_laws.option_sets(law):
        exact = compose(law, options)
        for _ in range(2):
            values = _inputs(law, rng)
            got = fn(*_grouped(law, values), *options.values())
            subs = {sp.Symbol(k, real=True): sp.Float(v, 40) for k, v in values.items()}
            for out in law.outputs:
                want = float(sp.N(exact[out.name].xreplace(subs), 30))
                value = getattr(got, out.name)
                assert value == pytest.approx(want, rel=1e-11, abs=1e-11 * max(1.0, abs(want))), (
                    name,
                    options,
                    out.name,
                )


@pytest.mark.parametrize("name", sorted(LAWS))
def test_sections_compose_to_the_law_bit_for_bit(name, rng):
    """Calling the sections in order (what the linearization does) gives the composed law's numbers."""
    law = LAWS[name]
    fn = kernels.get(law.function, MATH)
    for options in control_laws.option_sets(law):
        values = _inputs(law, rng)
        composed = fn(*_grouped(law, values), *options.values())
        env = dict(values) | options
        for section, inputs, _outputs in gen.SECTIONS[law.function]:
            env |= kernels.get(section, MATH)(**{k: env[k] for k in inputs})._asdict()
        for out in law.outputs:
            assert env[out.name] == getattr(composed, out.name), (name, out.name)


def test_snap_options_are_the_law_variants(rng):
    """The options do what their names say: the feedforward terms add exactly r''''_T and
    psi''_T to the desired snap and yaw acceleration; the midpoint hold is p at dt/2."""
    fn = kernels.get("snap_law", MATH)
    law = LAWS["snap"]
    values = _inputs(law, rng)
    args = _grouped(law, values)
    base = dict(snap_feedforward=False, yaw_feedforward=False, jerk_sign_as_printed=False, midpoint_hold=False)
    loops = kernels.get("snap_loops", MATH)
    name, inputs, _ = gen.SECTIONS["snap_law"][0]
    assert name == "snap_loops"

    def run(**flags):
        return loops(**{k: flags[k] if k in flags else values[k] for k in inputs})

    plain = run(snap_feedforward=False, yaw_feedforward=False, jerk_sign_as_printed=False)
    ff = run(snap_feedforward=True, yaw_feedforward=True, jerk_sign_as_printed=False)
    for a in "xyz":
        assert getattr(ff, f"snap_des_{a}") == getattr(plain, f"snap_des_{a}") + values[f"r_ddddot_T_{a}"]
    assert ff.psi_ddot_des == plain.psi_ddot_des + values["psi_ddot_T"]
    end = fn(*args, **(base | {"midpoint_hold": False}))
    mid = fn(*args, **(base | {"midpoint_hold": True}))
    p, pd, dt = values["p"], values["p_dot"], values["dt"]
    assert end.p_cmd == end.p_next
    assert mid.p_cmd == pytest.approx(p + 0.5 * pd * dt + 0.125 * end.p_ddot * dt * dt, rel=1e-15)
    assert mid.p_next == end.p_next  # the hold changes what is commanded, not the memory


def test_gain_and_model_tables_are_named_by_the_generated_law():
    """Columns of the gain tables come from the law's gain groups; the model table's from its names."""
    assert list(gain_columns("snap")) == ["K_1", "K_2", "K_3", "K_4", "K_5", "K_6"]
    assert gain_columns("snap")["K_6"] == 13
    assert list(gain_columns("mellinger")) == ["K_p", "K_v", "K_R", "K_omega"]
    assert list(gain_columns("lee")) == ["k_x", "k_v", "k_R", "k_Omega"]
    distinct = QuadParams(m=0.7, g=9.7, J_x=0.011, J_y=0.012, J_z=0.013, k_F=2e-5, k_M=1e-6, L=0.3)
    row = model_table(model_arrays(distinct))[0]
    for col, name in enumerate(MODEL_COLUMNS):
        assert row[col] == getattr(distinct, name)


def test_c_status_codes_and_thresholds_are_the_python_ones():
    """The C enum and threshold macros are generated from the same values the Python controllers use."""
    header = gen.__file__.rsplit("/", 1)[0] + "/c/flatctl_common.h"
    text = open(header, encoding="utf-8").read()
    codes = {m.group(1): int(m.group(2)) for m in re.finditer(r"FLATCTL_(\w+) = (\d+),", text)}
    want = {s.name: int(s) for s in ControllerStatus}
    want |= {"NONFINITE_STATE": NONFINITE_STATE, "NONFINITE_REFERENCE": NONFINITE_REFERENCE}
    want |= {"NONFINITE_MEMORY": NONFINITE_MEMORY}
    assert codes == want
    for name, (value, _) in control_laws.THRESHOLDS.items():
        assert getattr(gen, name) == value
        m = re.search(rf"#define FLATCTL_{name} FLATCTL_R\(([^)]*)\)", text)
        assert m is not None and float(m.group(1)) == value


def test_laws_use_the_checked_building_blocks_and_no_restated_law():
    """The inlined building blocks are exactly their generated kernels (same statements), and the
    CasADi closed loop holds no restated law."""
    from derivations.codegen import kernel_statements
    from derivations.lawgen import Choose, Inline

    def inlines(statements):
        for st in statements:
            if isinstance(st, Inline):
                yield st
            elif isinstance(st, Choose):
                yield from inlines(st.if_true)
                yield from inlines(st.if_false)

    seen = set()
    for law in LAWS.values():
        for sec in law.sections:
            for st in inlines(sec.statements):
                module = kernels._module_of()[st.kernel.name]
                source = open(gen.__file__.rsplit("/", 1)[0] + f"/{module}.py", encoding="utf-8").read()
                for target, text, _ in kernel_statements(st.kernel):
                    assert f"{target} = {text}" in source, (st.kernel.name, target)
                seen.add(st.kernel.name)
    assert seen == {"yaw_and_rate", "acceleration_jerk", "acceleration_jerk_as_printed", "snap_map", "body_frame"} | {
        "flat_output_rates",
        "flat_output_map",
    }
    import flatctl.linearization.closed_loop as symbolic

    assert not any(n.endswith("_law") for n in vars(symbolic) if n.startswith("_"))


def test_ordered_expressions_print_their_order_and_c_follows_python():
    """add/mul fix the evaluation order; the C expression has the same tree; powers as numba's."""
    from derivations.lawgen import add, c_expression, mul, neg, ordered_python, sub

    a, b, c, d = sp.symbols("a b c d", real=True)
    e = add(mul(neg(a), sub(b, c)), neg(mul(d, add(a, b))), mul(sp.Float(0.5), a, b, b))
    py = ordered_python(e)
    assert py == "-a*(b - c) - d*(a + b) + 0.5*a*b*b"
    assert c_expression(py) == "-a*(b - c) - d*(a + b) + FLATCTL_R(0.5)*a*b*b"
    assert c_expression("x**3") == "(x*(x*x))"
    assert c_expression("x**(-2)") == "(FLATCTL_R(1.0)/(x*x))"
    assert c_expression("1/m") == "FLATCTL_R(1.0)/m"
    vals = {"a": 0.3, "b": -1.7, "c": 2.9, "d": 0.11}
    assert (
        eval(py, {}, vals)
        == -vals["a"] * (vals["b"] - vals["c"])
        - vals["d"] * (vals["a"] + vals["b"])
        + 0.5 * vals["a"] * vals["b"] * vals["b"]
    )


def test_wrap_matches_the_compiled_one(rng):
    from flatctl import _jit

    for a in itertools.chain(rng.uniform(-20, 20, 200), [math.pi, -math.pi, 3 * math.pi, 0.0]):
        assert MATH.wrap(float(a)) == _jit.wrap(float(a))
        assert -math.pi < MATH.wrap(float(a)) <= math.pi
