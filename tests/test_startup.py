"""Start-up (issue 18): a command imports what it uses, facts on ``sys.modules`` in fresh processes (no timings).

* ``import flatctl.cli`` and ``flatctl --help`` import no numba, numpy, python-control, SciPy or matplotlib;
* ``flatctl simulate`` (default options) imports no matplotlib, python-control, scipy.signal, Dask,
  CasADi or sympy;
* the lazy package exports resolve every name of ``__all__`` to the object of its submodule;
* the gains of a unit-input-gain chain (the Snap loops, the MONIC reading), computed without
  python-control, are bit for bit python-control's Ackermann placement and its ``StateSpace.poles``;
  python-control still places every other loop;
* the paper's sweeps that share a batch give, bit for bit, the results of one batch per sweep.
"""

from __future__ import annotations

import importlib
import json
import os
import pkgutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

import flatctl

ROOT = Path(__file__).resolve().parents[1]

#: Prints the listed modules present in sys.modules when the process ends (after click's SystemExit).
_PROBE = r"""
import atexit, json, sys
WATCH = {watch!r}
atexit.register(lambda: print("MODULES=" + json.dumps(sorted(m for m in WATCH if m in sys.modules))))
{body}
"""

NEVER_FOR_HELP = ("numba", "numpy", "control", "scipy", "scipy.signal", "matplotlib", "casadi", "sympy", "dask")
NEVER_FOR_SIMULATE = ("matplotlib", "control", "scipy.signal", "scipy.stats", "dask", "casadi", "sympy")


def _imported(body: str, watch: tuple[str, ...]) -> list[str]:
    env = {**os.environ, "PYTHONPATH": str(ROOT), "OPENBLAS_NUM_THREADS": "1"}
    proc = subprocess.run(
        [sys.executable, "-c", _PROBE.format(watch=watch, body=body)],
        cwd=ROOT,
        env=env,
        capture_output=True,
        text=True,
        timeout=600,
    )
    line = [x for x in proc.stdout.splitlines() if x.startswith("MODULES=")]
    assert line, f"probe failed:\n{proc.stdout}\n{proc.stderr}"
    return json.loads(line[-1].removeprefix("MODULES="))


def _cli(*args: str) -> str:
    return f"import sys\nfrom flatctl.cli import main\nsys.argv = ['flatctl', *{list(args)!r}]\nmain()\n"


def test_import_cli_imports_nothing_heavy():
    assert _imported("import flatctl.cli", NEVER_FOR_HELP) == []


def test_help_imports_nothing_heavy():
    assert _imported(_cli("--help"), NEVER_FOR_HELP) == []


def test_help_imports_no_subcommand_and_lists_each_commands_own_short_help():
    from flatctl.cli import COMMANDS

    subcommands = tuple(f"flatctl.cli.{name}" for name in COMMANDS)
    assert _imported(_cli("--help"), subcommands) == []
    for name, line in COMMANDS.items():
        command = importlib.import_module(f"flatctl.cli.{name}").command
        assert command.get_short_help_str(limit=300) == line, name


def test_simulate_imports_neither_plotting_nor_python_control():
    imported = _imported(_cli("simulate"), NEVER_FOR_SIMULATE + ("numba",))
    assert "numba" in imported  # the probe sees the simulation's own imports
    assert [m for m in imported if m != "numba"] == []


def test_mellinger_gains_still_import_python_control():
    assert _imported(_cli("simulate", "--controller", "mellinger"), ("control",)) == ["control"]


def _packages() -> list[str]:
    names = ["flatctl"]
    for info in pkgutil.walk_packages(flatctl.__path__, "flatctl."):
        if info.ispkg and not info.name.startswith("flatctl._"):
            names.append(info.name)
    return names


@pytest.mark.parametrize("name", _packages())
def test_package_exports_resolve(name):
    """Every name of a package's ``__all__`` is an attribute, the object its submodule defines."""
    package = importlib.import_module(name)
    for attr in getattr(package, "__all__", ()):
        value = getattr(package, attr)
        home = getattr(value, "__module__", None)
        if home is not None and home.startswith(name + "."):
            assert getattr(importlib.import_module(home), attr, value) is value
    submodules = {m.name for m in pkgutil.iter_modules(package.__path__)}
    assert not set(getattr(package, "__all__", ())) & submodules - {"linearize"}, (
        f"{name}: an export named like a submodule (an import of the submodule would shadow a lazy export)"
    )


def _random_poles(rng: np.random.Generator, order: int) -> np.ndarray:
    poles = list(-rng.uniform(0.01, 200.0, size=order))
    kind = rng.integers(3)
    if kind == 1 and order >= 2:  # a conjugate pair
        im = rng.uniform(0.01, 80.0)
        poles[0], poles[1] = complex(poles[0], im), complex(poles[0], -im)
    elif kind == 2:  # repeated, as the paper's -10 x 4
        poles = [poles[0]] * order
    return np.array(poles, dtype=complex)


def test_unit_gain_chain_is_python_controls_ackermann_bit_for_bit():
    """K = coefficients of prod(s - lambda_i) and numpy's eigvals: python-control's acker and poles, same bits."""
    control = pytest.importorskip("control")
    from flatctl.controllers.gains import chain_design, validate_poles

    rng = np.random.default_rng(18)
    for _ in range(400):
        order = int(rng.integers(1, 7))
        poles = validate_poles(_random_poles(rng, order), order, "poles")
        design = chain_design(poles, 1.0, "test")
        A = np.diag(np.ones(order - 1), 1)
        B = np.zeros((order, 1))
        B[-1, 0] = 1.0
        K = np.real_if_close(np.atleast_2d(control.acker(A, B, poles)), tol=1e6).astype(float)
        realized = np.sort_complex(control.ss(A - B @ K, B, np.eye(order), np.zeros((order, 1))).poles())
        assert np.array(design.gains).tobytes() == K.ravel().tobytes()
        assert np.array(design.realized, dtype=complex).tobytes() == realized.tobytes()
        # and the gains place the poles: the closed loop's characteristic polynomial is prod(s - lambda_i)
        np.testing.assert_allclose(np.poly(A - B @ K), np.real(np.poly(poles)), rtol=1e-12)


def test_other_loops_are_placed_by_python_control():
    """The Mellinger plant-convention loops (input gain 1/m, 1/J_i) go through control.acker."""
    from unittest import mock

    control = pytest.importorskip("control")
    from flatctl.controllers.gains import mellinger_gains, snap_gains

    with mock.patch.object(control, "acker", wraps=control.acker) as acker:
        snap_gains()
        assert acker.call_count == 0
        mellinger_gains()
        assert acker.call_count == 4  # position, and attitude about x, y, z


def test_shared_batches_give_the_results_of_one_batch_per_sweep():
    from flatctl.studies.paper import PaperExperiment, paper_flights
    from flatctl.studies.sweep import fly_all, fly_shared, share_batches

    experiment = PaperExperiment.quick()
    flights = [f for _, _, f in paper_flights(experiment)]
    batches = share_batches(flights)
    assert len(batches) < len(flights)
    assert sorted(m for b in batches for m in b.members) == list(range(len(flights)))
    calls = []
    shared = fly_shared(flights, progress=lambda done, total: calls.append((done, total)))
    assert calls == [(k + 1, len(flights)) for k in range(len(flights))]
    for one, both in zip(fly_all(flights), shared, strict=True):
        assert one.n == both.n
        for name in ("status", "t_break", "controller_status", "delta", "yaw_error_max", "saturation_fraction"):
            assert getattr(one, name).tobytes() == getattr(both, name).tobytes(), name
        for name in ("r", "r_dot", "R", "omega"):
            assert getattr(one.final_state, name).tobytes() == getattr(both.final_state, name).tobytes(), name
        assert (one.recording is None) == (both.recording is None)
        if one.recording is not None:
            for name in one.recording.__dataclass_fields__:
                a, b = getattr(one.recording, name), getattr(both.recording, name)
                assert (a is None and b is None) or a.tobytes() == b.tobytes(), name


def test_a_figure_worker_failure_is_raised_not_lost(tmp_path):
    from analysis.paper import FigureWorker

    done = tmp_path / "done"
    FigureWorker([done.touch]).wait()
    assert done.exists()  # the job ran (in a forked worker on Linux with 2 cores, else here)
    # forked, the failure comes back at wait(); with one core the job runs (and raises) at construction
    with pytest.raises((RuntimeError, ZeroDivisionError), match="ZeroDivisionError|division by zero"):
        FigureWorker([lambda: 1 / 0]).wait()
