"""Shared fixtures: seeded generators, Table I parameters, a private cache for C builds."""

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


@pytest.fixture(scope="module")
def private_c_cache(tmp_path_factory):
    """The compiled C libraries of a module's tests in a fresh cache folder (``FLATCTL_CACHE_DIR``)."""
    mp = pytest.MonkeyPatch()
    mp.setenv("FLATCTL_CACHE_DIR", str(tmp_path_factory.mktemp("flatctl-cache")))
    yield
    mp.undo()


def pytest_addoption(parser):
    parser.addoption(
        "--update",
        action="store_true",
        default=False,
        help="rewrite flatctl/_generated and reports/derivations from the derivations instead of diffing",
    )
