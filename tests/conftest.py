"""Shared fixtures: seeded generators, Table I parameters."""

from __future__ import annotations

import numpy as np
import pytest

from flatctl import QuadParams


@pytest.fixture
def rng() -> np.random.Generator:
    return np.random.default_rng(20261213)


@pytest.fixture
def params() -> QuadParams:
    return QuadParams()


def pytest_addoption(parser):
    parser.addoption(
        "--update",
        action="store_true",
        default=False,
        help="rewrite flatctl/_generated and reports/derivations from the derivations instead of diffing",
    )
