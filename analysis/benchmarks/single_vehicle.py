"""One vehicle, 10 s of flight: the simulator's Python loop against its compiled loop (issue 18).

A 10 s helix (w = 0.5 rad/s, the paper's 10 ms control period, 1 ms RK4 step, clamp allocation) is
flown by each built-in controller (Snap at the paper's poles; Mellinger and Lee at the paper's complex
attitude poles with monic gains, the reading under which both fly the whole 10 s: a run that breaks
stops early and would be timed short), with recording off and on, through the
Python loop (``SimConfig(compiled=False)``: Python around each control step) and the compiled loop
(``flatctl.simulation.compiled``: controller, allocation, plant and checks in one numba function).
Both are timed in this process, alternately, best of several rounds, after a warm-up (numba caches
loaded); the results are checked bit for bit (status, delta, final state, time series).  Writes
reports/benchmarks/single_vehicle.{md,json}.

Run: OPENBLAS_NUM_THREADS=1 python -m analysis.benchmarks.single_vehicle
"""

from __future__ import annotations

import sys

from ._common import parse_command_line, pin_blas, write

ROUNDS = 15  # alternating rounds (best of)


def _same(a, b) -> bool:
    import numpy as np

    fields = ("status", "t_break", "delta", "yaw_error_max", "saturation_fraction", "first_saturation")
    ok = all(np.array_equal(getattr(a, f), getattr(b, f), equal_nan=True) for f in fields)
    ok &= all(np.array_equal(getattr(a.final_state, f), getattr(b.final_state, f)) for f in ("r", "R"))
    if a.recording is not None:
        ok &= all(
            np.array_equal(getattr(a.recording, f), getattr(b.recording, f))
            for f in ("r", "R", "omega", "p_cmd", "tau_cmd", "s")
        )
    return bool(ok)


def main(argv: list[str] | None = None) -> None:
    parse_command_line("analysis.benchmarks.single_vehicle", __doc__, argv)
    pin_blas()
    import os
    import time

    from flatctl.controllers import GainConvention, LeeSpec, MellingerSpec, SnapSpec
    from flatctl.simulation import SimConfig, simulate
    from flatctl.trajectories import Helix

    ref = Helix(0.5, duration=10.0)
    monic = GainConvention.MONIC
    specs = [("Snap", SnapSpec()), ("Mellinger", MellingerSpec(convention=monic)), ("Lee", LeeSpec(convention=monic))]
    cases = [(name, spec.build()) for name, spec in specs]
    labels = {name: spec.label for name, spec in specs}
    load_before = os.getloadavg()
    rows, data = [], {"cases": []}
    for name, ctrl in cases:
        for record in (False, True):
            configs = {"python": SimConfig(record=record, compiled=False), "compiled": SimConfig(record=record)}
            results = {k: simulate(ctrl, ref, config=c) for k, c in configs.items()}  # warm-up
            best = {k: float("inf") for k in configs}
            for _ in range(ROUNDS):
                for k, c in configs.items():
                    t0 = time.perf_counter()
                    simulate(ctrl, ref, config=c)
                    best[k] = min(best[k], time.perf_counter() - t0)
            same = _same(results["python"], results["compiled"])
            if results["compiled"].status[0] != 0:
                raise SystemExit(f"{name}: the flight broke ({results['compiled'].reason(0)}); it would be timed short")
            ratio = best["python"] / best["compiled"]
            rows.append(
                [name, "on" if record else "off", f"{best['python'] * 1e3:.2f}", f"{best['compiled'] * 1e3:.2f}",
                 f"{ratio:.1f}", f"{best['compiled'] / 10000 * 1e6:.3f}", "yes" if same else "**no**"]
            )  # fmt: skip
            data["cases"].append(
                {"controller": name, "record": record, "python_s": best["python"], "compiled_s": best["compiled"],
                 "speedup": ratio, "bit_identical": same}
            )  # fmt: skip
    load_after = os.getloadavg()
    data |= {"rounds": ROUNDS, "load_before": load_before, "load_after": load_after, "steps": 10000}
    notes = [
        "10 s helix w = 0.5 rad/s, Delta t = 10 ms, 1 ms RK4 steps (10 000 vehicle-physics-steps), clamp allocation; "
        "every flight flies the whole 10 s (status ok): " + "; ".join(labels.values()) + ".",
        f"Best of {ROUNDS} alternating rounds per loop after one warm-up; wall time in this process.",
        "before = the Python loop (`SimConfig(compiled=False)`), after = the compiled loop (the default).",
        "bit-identical: status, times, delta, yaw error, saturation, final state (and, recorded, the time series).",
        f"Load average (1, 5, 15 min) before: {', '.join(f'{x:.2f}' for x in load_before)}; after: "
        f"{', '.join(f'{x:.2f}' for x in load_after)} (shared machine: rerun on a quiet one for the record).",
    ]
    write(
        "single_vehicle",
        "One vehicle, 10 s of flight: Python loop vs compiled loop",
        "OPENBLAS_NUM_THREADS=1 python -m analysis.benchmarks.single_vehicle",
        rows,
        ["controller", "recording", "Python loop [ms]", "compiled loop [ms]", "speed-up", "compiled [us / vehicle-step]",
         "bit-identical"],
        notes,
        data,
    )  # fmt: skip


if __name__ == "__main__":
    main(sys.argv[1:])
