"""Whole-simulation cost per vehicle-physics-step against the batch size N (issue 18).

N helices (w spread over [0.2, 1] rad/s, every vehicle flies to the end; Snap controller, clamp
allocation, 10 ms control period, 1 ms RK4 steps, recording off) are simulated through the Python
loop (``SimConfig(compiled=False)``) and the compiled loop, alternately, best of a few rounds after a
warm-up.  The unit is the one of ``analysis/benchmarks/physics.py``: one 1 ms RK4 step of one vehicle;
here it carries everything else of the simulation too (reference, controller, allocation, checks).
The two loops' summaries and final states are checked bit for bit.  Writes
reports/benchmarks/batch.{md,json}.

Run: OPENBLAS_NUM_THREADS=1 python -m analysis.benchmarks.batch
"""

from __future__ import annotations

import sys

from ._common import parse_command_line, pin_blas, write

#: (N, simulated duration [s], rounds): long enough per call that call overheads do not dominate.
SIZES = ((1, 10.0, 9), (64, 10.0, 5), (1024, 2.0, 3), (4096, 2.0, 3), (16384, 1.0, 3))


def main(argv: list[str] | None = None) -> None:
    parse_command_line("analysis.benchmarks.batch", __doc__, argv)
    pin_blas()
    import os
    import time

    import numba
    import numpy as np

    from flatctl.controllers import SnapController
    from flatctl.simulation import SimConfig, simulate
    from flatctl.trajectories import Helix

    ctrl = SnapController()
    load_before = os.getloadavg()
    rows, data = [], {"sizes": []}
    for n, duration, rounds in SIZES:
        ref = Helix(np.linspace(0.2, 1.0, n) if n > 1 else 0.5, duration=duration)
        configs = {"python": SimConfig(record=False, compiled=False), "compiled": SimConfig(record=False)}
        res = {k: simulate(ctrl, ref, config=c, n=n) for k, c in configs.items()}  # warm-up
        best = {k: float("inf") for k in configs}
        for _ in range(rounds):
            for k, c in configs.items():
                t0 = time.perf_counter()
                simulate(ctrl, ref, config=c, n=n)
                best[k] = min(best[k], time.perf_counter() - t0)
        same = all(
            np.array_equal(getattr(res["python"], f), getattr(res["compiled"], f), equal_nan=True)
            for f in ("status", "t_break", "delta", "yaw_error_max", "saturation_fraction")
        ) and np.array_equal(res["python"].final_state.r, res["compiled"].final_state.r)
        steps = n * round(duration / 0.001)
        us = {k: best[k] / steps * 1e6 for k in best}
        rows.append(
            [str(n), f"{duration:g}", f"{us['python']:.4f}", f"{us['compiled']:.4f}", f"{us['python'] / us['compiled']:.2f}",
             f"{best['python']:.3f}", f"{best['compiled']:.3f}", "yes" if same else "**no**"]
        )  # fmt: skip
        data["sizes"].append(
            {"n": n, "duration_s": duration, "rounds": rounds, "python_us_per_vehicle_step": us["python"],
             "compiled_us_per_vehicle_step": us["compiled"], "python_s": best["python"], "compiled_s": best["compiled"],
             "bit_identical": bool(same), "ok": int(res["compiled"].ok.sum())}
        )  # fmt: skip
        print(rows[-1], flush=True)
    load_after = os.getloadavg()
    data |= {"load_before": load_before, "load_after": load_after, "numba_threads": numba.config.NUMBA_NUM_THREADS}
    notes = [
        "Snap controller, helices w in [0.2, 1] rad/s (N = 1: w = 0.5), Delta t = 10 ms, 1 ms RK4, clamp, recording off.",
        "us per vehicle-physics-step = wall time / (N x simulated duration / 1 ms): the whole simulation (reference, "
        "controller, allocation, checks, RK4) per 1 ms RK4 step of one vehicle.",
        "before = the Python loop (`SimConfig(compiled=False)`), after = the compiled loop; best of the rounds, "
        "alternating, after a warm-up; bit-identical: summaries and final positions equal.",
        f"numba threads: {numba.config.NUMBA_NUM_THREADS}.  Load average (1, 5, 15 min) before: "
        f"{', '.join(f'{x:.2f}' for x in load_before)}; after: {', '.join(f'{x:.2f}' for x in load_after)} "
        "(shared machine: rerun on a quiet one for the record).",
    ]
    write(
        "batch",
        "Whole-simulation cost per vehicle-physics-step vs N: Python loop vs compiled loop",
        "OPENBLAS_NUM_THREADS=1 python -m analysis.benchmarks.batch",
        rows,
        ["N", "simulated [s]", "Python loop [us/vehicle-step]", "compiled loop [us/vehicle-step]", "speed-up",
         "Python loop [s]", "compiled loop [s]", "bit-identical"],
        notes,
        data,
    )  # fmt: skip


if __name__ == "__main__":
    main(sys.argv[1:])
