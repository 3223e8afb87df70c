"""Parameters: Table I defaults, derived figures, validation with clear errors."""

import math

import pytest

from flatctl import QuadParams
from flatctl.vehicle import stack_params


def test_table_one_defaults_and_derived_figures():
    p = QuadParams()
    assert (p.m, p.g, p.L, p.J_x, p.J_y, p.J_z, p.k_F, p.k_M) == (0.5, 9.81, 0.25, 0.0196, 0.0196, 0.0264, 3e-5, 1.1e-6)
    assert p.s_max == 300.0
    assert p.s_hover == pytest.approx(math.sqrt(0.5 * 9.81 / (4 * 3e-5)))
    assert p.thrust_to_weight == pytest.approx(4 * 3e-5 * 300**2 / (0.5 * 9.81))
    assert 2.19 < p.thrust_to_weight < 2.21


@pytest.mark.parametrize(
    "field,value,match",
    [
        ("m", -0.5, r"QuadParams\.m must be finite and > 0"),
        ("m", 0.0, r"QuadParams\.m must be finite and > 0"),
        ("g", float("nan"), r"QuadParams\.g must be finite"),
        ("J_x", float("inf"), r"QuadParams\.J_x must be finite"),
        ("k_F", -1e-5, r"QuadParams\.k_F"),
        ("J_z", 0.05, r"QuadParams\.J_z .* triangle inequality"),
        ("s_max", 100.0, r"QuadParams\.s_max = 100.0 rad/s cannot hold hover"),
        ("s_max", -1.0, r"QuadParams\.s_max must be > 0"),
    ],
)
def test_bad_parameters_name_the_field_and_range(field, value, match):
    with pytest.raises(ValueError, match=match):
        QuadParams(**{field: value})


def test_infinite_s_max_is_allowed_and_thrust_to_weight_roundtrip():
    assert math.isinf(QuadParams(s_max=math.inf).thrust_to_weight)
    p = QuadParams().with_thrust_to_weight(3.0)
    assert p.thrust_to_weight == pytest.approx(3.0)
    with pytest.raises(ValueError, match="thrust-to-weight ratio must be > 1"):
        QuadParams().with_thrust_to_weight(0.9)


def test_wrong_types_are_rejected():
    with pytest.raises(TypeError, match="QuadParams.m must be a real number"):
        QuadParams(m="heavy")
    with pytest.raises(TypeError, match="bidirectional must be a bool"):
        QuadParams(bidirectional=1)


def test_stack_params_broadcasts_and_checks_count():
    pa = stack_params(QuadParams(bidirectional=True), 3)
    assert pa.n == 3 and (pa.u_min == -(300.0**2)).all()
    with pytest.raises(ValueError, match="exactly 2 QuadParams"):
        stack_params([QuadParams()], 2)
