"""Wall time of the robustness study on 1 and 2 local Dask workers (and this process).

The study of ``python -m analysis robustness`` (``RobustnessSpec()``; ``--quick`` for its tiny
variant) is run three times in one process: with the LocalExecutor (this process, all numba
threads), and on a ``distributed.LocalCluster`` of 1 and of 2 worker processes (one thread each,
``NUMBA_NUM_THREADS`` = cores / workers, so that the workers do not oversubscribe the cores).  The
results are checked bit for bit against the local run, and the wall times and their ratios written
to reports/benchmarks/robustness.{md,json}.  The matched designs (hover linearizations) are
computed once before the timings (they are cached per process and the same for every executor).

Run: python -m analysis.benchmarks.robustness [--quick]
"""

from __future__ import annotations

from ._common import pin_blas, write

pin_blas()

import os  # noqa: E402
import sys  # noqa: E402
import time  # noqa: E402

import numpy as np  # noqa: E402

from flatctl.studies.executors import DaskExecutor  # noqa: E402
from flatctl.studies.robustness import STUDY_VEHICLES, RobustnessSpec, matched_designs, run_robustness  # noqa: E402


def _same(a, b) -> bool:
    if set(a.cells) != set(b.cells):
        return False
    for key, c in a.cells.items():
        d = b.cells[key]
        for name in ("delta", "status", "t_break", "first_saturation", "unbounded_ok"):
            if not np.array_equal(getattr(c, name), getattr(d, name), equal_nan=True):
                return False
    return True


def main(argv: list[str] | None = None) -> None:
    import argparse

    import distributed

    parser = argparse.ArgumentParser(
        prog="python -m analysis.benchmarks.robustness", description=__doc__,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )  # fmt: skip
    parser.add_argument("--quick", action="store_true", help="time the tiny study (RobustnessSpec.quick())")
    quick = parser.parse_args(argv).quick
    spec = RobustnessSpec.quick() if quick else RobustnessSpec()
    for v in spec.vehicles:
        matched_designs(STUDY_VEHICLES[v].params)
    cores = os.cpu_count() or 1
    load_before = os.getloadavg()
    t0 = time.perf_counter()
    local = run_robustness(spec)
    walls = {"local": time.perf_counter() - t0}
    same = {}
    for workers in (1, 2):
        threads = max(1, cores // workers)
        with distributed.LocalCluster(
            n_workers=workers,
            threads_per_worker=1,
            processes=True,
            dashboard_address=":0",
            silence_logs=50,
            env={"NUMBA_NUM_THREADS": str(threads), "OPENBLAS_NUM_THREADS": "1"},
        ) as cluster:
            ex = DaskExecutor(cluster.scheduler_address)
            with distributed.Client(cluster.scheduler_address) as client:  # warm the workers' numba caches
                client.run(lambda: __import__("flatctl.studies.robustness"))
            t0 = time.perf_counter()
            res = run_robustness(spec, ex)
            walls[f"dask-{workers}"] = time.perf_counter() - t0
            same[f"dask-{workers}"] = _same(local, res)
    load_after = os.getloadavg()
    rows = [
        ["this process (LocalExecutor, all numba threads)", f"{walls['local']:.1f}", "1.00", "-"],
        *[
            [f"LocalCluster, {w} worker(s) x 1 thread (NUMBA_NUM_THREADS = {max(1, cores // w)})",
             f"{walls[f'dask-{w}']:.1f}", f"{walls['local'] / walls[f'dask-{w}']:.2f}",
             "yes" if same[f"dask-{w}"] else "**no**"]
            for w in (1, 2)
        ],
    ]  # fmt: skip
    speedup = walls["dask-1"] / walls["dask-2"]
    notes = [
        f"The {'quick' if quick else 'full'} study: {local.runs} flights of {spec.duration:g} s (robustness study, "
        f"{len(spec.vehicles)} vehicle(s)); chunks of {spec.chunk_size} runs, all chunks of a pass in one executor map.",
        f"2 workers / 1 worker: {speedup:.2f}x faster (ideal {min(2, cores)}x on {cores} cores).",
        "bit-identical: every cell's delta, status, time of breaking, first saturation and rerun outcome equal the local run's.",
        f"Load average (1, 5, 15 min) before: {', '.join(f'{x:.2f}' for x in load_before)}; after: "
        f"{', '.join(f'{x:.2f}' for x in load_after)} (the machine is shared: rerun on a quiet machine for the record).",
    ]
    data = {
        "quick": quick,
        "runs": local.runs,
        "wall_s": walls,
        "speedup_2_over_1": speedup,
        "bit_identical": same,
        "load_before": load_before,
        "load_after": load_after,
    }
    write(
        "robustness",
        "Robustness study: wall time on 1 and 2 local Dask workers",
        "python -m analysis.benchmarks.robustness" + (" --quick" if quick else ""),
        rows,
        ["executor", "wall time [s]", "speed-up over this process", "bit-identical to local"],
        notes,
        data,
    )


if __name__ == "__main__":
    main(sys.argv[1:])
