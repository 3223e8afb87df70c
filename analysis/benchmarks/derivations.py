"""Derivations and generated kernels (issue: derivations).

* wall time of ``python -m derivations`` (all topics, code generation and report), into
  temporary folders;
* cost per vehicle of the generated kernels for one vehicle (Python floats) and for a
  batch of 1024 (numpy arrays), against ``sympy.lambdify`` of the same expressions
  (math and numpy modules) measured in the same run; plus the numba-compiled kernels
  that the controllers call.

Run: python -m analysis.benchmarks.derivations   (needs the derive extra, sympy)
"""

from __future__ import annotations

import subprocess
import sys
import tempfile
import time

from ._common import ROOT, best_of, pin_blas, write

pin_blas()

import numpy as np  # noqa: E402
import sympy as sp  # noqa: E402

import derivations  # noqa: E402, F401
from derivations import flat_outputs, snap_map  # noqa: E402
from flatctl import _jit, kernels  # noqa: E402
from flatctl._backends import MATH, NUMPY  # noqa: E402
from tests.helpers import random_rotations  # noqa: E402

N = 1024


def _inputs(kernel, rng, n):
    R = random_rotations(rng, n)
    psi = rng.uniform(-np.pi, np.pi, n)
    fixed = {"m": 0.5, "g": 9.81, "J_x": 0.0196, "J_y": 0.0196, "J_z": 0.0264, "k_F": 3e-5, "k_M": 1.1e-6, "L": 0.25}
    cols = []
    for a in kernel.inputs:
        name = a.name
        if name.startswith("R_") and len(name) == 4:
            cols.append(R[:, int(name[2]), int(name[3])])
        elif name == "c_psi":
            cols.append(np.cos(psi))
        elif name == "s_psi":
            cols.append(np.sin(psi))
        elif name == "psi":
            cols.append(psi)
        elif name in fixed:
            cols.append(np.full(n, fixed[name]))
        elif name == "p":
            cols.append(rng.uniform(3, 7, n))
        else:
            cols.append(rng.uniform(-1, 1, n))
    return cols


def main() -> None:
    with tempfile.TemporaryDirectory() as tmp:
        t0 = time.perf_counter()
        subprocess.run(
            [sys.executable, "-m", "derivations", "--out", f"{tmp}/gen", "--report", f"{tmp}/rep"],
            check=True,
            cwd=ROOT,
            capture_output=True,
        )
        t_derive = time.perf_counter() - t0
    rng = np.random.default_rng(3)
    rows, data = [], {"python_m_derivations_s": t_derive, "kernels": {}}
    for kernel, jit in (
        (next(k for k in snap_map.kernels() if k.name == "snap_map"), _jit.snap_map_kernel),
        (next(k for k in flat_outputs.kernels() if k.name == "flat_output_map"), _jit.flat_output_map),
    ):
        syms = [a.symbol for a in kernel.inputs]
        exprs = kernel.expressions()
        lam_math = sp.lambdify(syms, exprs, modules="math")
        lam_np = sp.lambdify(syms, exprs, modules="numpy")
        gen_math = kernels.get(kernel.name, MATH)
        gen_np = kernels.get(kernel.name, NUMPY)
        cols = _inputs(kernel, rng, N)
        one = [float(c[0]) for c in cols]
        t_gen1 = best_of(lambda g=gen_math, a=one: g(*a), number=2000)
        t_lam1 = best_of(lambda f=lam_math, a=one: f(*a), number=200)
        t_jit1 = best_of(lambda f=jit, a=one: f(*a), number=5000)
        t_genb = best_of(lambda g=gen_np, a=cols: g(*a), number=20) / N
        t_lamb = best_of(lambda f=lam_np, a=cols: f(*a), number=5) / N
        d = {
            "generated_float_us": t_gen1 * 1e6,
            "lambdify_float_us": t_lam1 * 1e6,
            "numba_float_us": t_jit1 * 1e6,
            "generated_numpy_batch_us_per_vehicle": t_genb * 1e6,
            "lambdify_numpy_batch_us_per_vehicle": t_lamb * 1e6,
        }
        data["kernels"][kernel.name] = d
        rows.append(
            [
                kernel.name,
                f"{t_gen1 * 1e6:.1f}",
                f"{t_lam1 * 1e6:.1f}",
                f"{t_lam1 / t_gen1:.1f}",
                f"{t_jit1 * 1e6:.2f}",
                f"{t_genb * 1e6:.3f}",
                f"{t_lamb * 1e6:.3f}",
                f"{t_lamb / t_genb:.1f}",
            ]
        )
    notes = [
        f"`python -m derivations` (six topics: derivation, exact checks of the paper, code generation, report): "
        f"{t_derive:.1f} s wall time (target: under 30 s).",
        "Generated: the checked-in kernel (common-subexpression eliminated) bound to math (floats) or numpy "
        "(batch); lambdify: `sympy.lambdify` of the same output expressions, default options (no CSE).",
        "numba: the generated kernel compiled by numba, as the controllers call it (one vehicle, floats; the "
        "call overhead from Python dominates).",
    ]
    write(
        "derivations",
        "Derivations and generated kernels",
        "python -m analysis.benchmarks.derivations",
        rows,
        [
            "kernel",
            "generated, floats, us / call",
            "lambdify, floats, us / call",
            "lambdify / generated",
            "numba, floats, us / call",
            f"generated numpy, batch {N}, us / vehicle",
            f"lambdify numpy, batch {N}, us / vehicle",
            "lambdify / generated (batch)",
        ],
        notes,
        data,
    )


if __name__ == "__main__":
    from analysis.benchmarks._common import parse_command_line

    parse_command_line("analysis.benchmarks.derivations", __doc__)
    main()
