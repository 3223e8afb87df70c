"""Computed eigenvalues grouped into roots with multiplicities, within the eigensolver's error."""

from __future__ import annotations

import numpy as np
import pytest

from analysis._report import pole_text
from flatctl.controllers.gains import chain_design
from flatctl.controllers.specs import MellingerSpec, SnapSpec
from flatctl.linearization import group_roots, linearize, root_tolerance
from flatctl.linearization.roots import EPS, ROOT_SAFETY


@pytest.mark.parametrize("m", [2, 3, 4, 5, 6])
@pytest.mark.parametrize("lam", [-0.05, -1.0, -10.0, -300.0])
@pytest.mark.parametrize("b", [1.0, 1 / 0.0196, 1e-2])
def test_placed_repeated_root_is_one_root(m, lam, b):
    """A chain e^(m) = b u placed at lam x m comes back as m values spread by ~2 eps^(1/m) |lam|
    (not exactly equal): they are one root of multiplicity m at their mean, which is accurate to ~eps."""
    realized = np.array(chain_design(np.full(m, lam, dtype=complex), b, "test").realized)
    groups = group_roots(realized)
    assert len(groups) == 1
    g = groups[0]
    assert g.multiplicity == m and g.is_real and g.damping_ratio == 1.0
    assert g.spread <= root_tolerance(m, lam)
    assert abs(g.value - lam) <= 1e-10 * abs(lam)  # the mean of an m-fold cluster is well conditioned
    assert pole_text(realized) == f"{lam:.3g} ×{m}"


def test_tolerance_is_safety_eps_to_the_one_over_m():
    for m in (1, 2, 4):
        assert root_tolerance(m, -10.0) == pytest.approx(ROOT_SAFETY * EPS ** (1 / m) * 10.0)
    with pytest.raises(ValueError, match="multiplicity"):
        root_tolerance(0, -1.0)


def test_distinct_roots_are_not_merged():
    # 1e-3 apart: far beyond the double-root tolerance 4 sqrt(eps) |lam| ~ 6e-7 at -10
    assert [x.multiplicity for x in group_roots([-10.0, -10.01])] == [1, 1]
    # 1 % from a 4-fold root: beyond the 5-fold tolerance 4 eps^(1/5) |lam| ~ 3e-2 of the spread (0.08)
    g = group_roots([-10.0, -10.1, -10.0, -10.0, -10.0])
    assert [(round(x.value.real, 6), x.multiplicity) for x in g] == [(-10.1, 1), (-10.0, 4)]
    # within it, the five values are what a 5-fold root computes to: one root (the raw values stay in the data)
    assert [x.multiplicity for x in group_roots([-10.0, -10.01, -10.0, -10.0, -10.0])] == [5]
    # a genuine complex pair with a small imaginary part stays complex
    g = group_roots([-2 + 1e-3j, -2 - 1e-3j])
    assert len(g) == 2 and not g[0].is_real
    assert pole_text([-2 + 1e-3j, -2 - 1e-3j]) == "-2±0.001j"


def test_complex_pair_damping_and_text():
    g = group_roots([-0.5 + 3j, -0.5 - 3j])
    assert len(g) == 2 and g[0].value.conjugate() == g[1].value
    assert g[0].damping_ratio == pytest.approx(0.5 / np.hypot(0.5, 3.0))
    assert pole_text([-0.5 + 3j, -0.5 - 3j]) == "-0.5±3j"
    assert pole_text([-10 + 3j, -10 - 3j, -10 + 3j, -10 - 3j]) == "-10±3j ×2"


def test_closed_loop_spectra():
    # the Snap loop at hover: 3 axes x the 4th-order chain and the yaw pair, every eigenvalue -10
    ev = linearize(SnapSpec()).eigenvalues
    assert np.max(np.abs(ev.imag)) > 0  # the solver's noise is there ...
    assert pole_text(ev) == "-10 ×14"  # ... and is not printed
    # distinct eigenvalues of a Mellinger loop print apart, the x/y pairs once with ×2
    txt = pole_text(linearize(MellingerSpec((-20.0, -20.0))).eigenvalues)
    assert txt.startswith("-30.9 ×2, -20 ×2, -5 ×2") and "j ×2" in txt
