"""Wall time of a pole-placement study (issue: linearized loops and pole studies).

The 20 x 20 Mellinger attitude-pole grid (w_n 1 .. 300 rad/s, 20 damping ratios, plant gains,
position poles -5, -5) over the paper's full sweep w = 0, 0.1, ..., 2 rad/s (21 helices of
10 s): 8400 closed-loop runs, chunked batched simulations on this machine (LocalExecutor,
all numba threads), plus the hover linearization of the 400 grid points.  In the same run, a
seeded random 1 % of the runs is flown one at a time (one ``simulate`` call each) and scaled to
the 8400: the ratio is what batching buys.

Run: python -m analysis.benchmarks.poles_study
"""

from __future__ import annotations

from ._common import pin_blas, write

pin_blas()

import time  # noqa: E402

import numpy as np  # noqa: E402

from flatctl import QuadParams  # noqa: E402
from flatctl.controllers.specs import Loop, MellingerSpec  # noqa: E402
from flatctl.simulation import SimConfig, simulate  # noqa: E402
from flatctl.studies.poles import (  # noqa: E402
    DEFAULT_DAMPING,
    PoleGrid,
    PoleStudy,
    hover_linearization,
    run_study,
)

TARGET_S = 300.0
N_SAMPLE = 84  # 1 % of the runs


def main() -> None:
    study = PoleStudy(MellingerSpec(), Loop.ATTITUDE, PoleGrid.geometric(1.0, 300.0, 20, DEFAULT_DAMPING))
    # warm-up: compile / load the numba caches and build the CasADi model once
    warm = PoleStudy(MellingerSpec(), Loop.ATTITUDE, PoleGrid((10.0,), (1.0,)))
    run_study(warm, chunk_size=64)
    rows, data = [], {"runs": study.n_runs, "chunks": {}}
    for chunk in (1024, 2048):
        t0 = time.perf_counter()
        res = run_study(study, chunk_size=chunk, linear=False)
        total = time.perf_counter() - t0
        data["chunks"][str(chunk)] = {"total_s": total, "simulation_s": res.wall_time}
        rows.append(
            [
                f"{study.n_runs} runs, chunks of {chunk}",
                f"{total:.1f}",
                f"{study.n_runs / total:.0f}",
                f"{1e3 * total / study.n_runs:.2f}",
            ]
        )
    t0 = time.perf_counter()
    hover_linearization(study)
    lin = time.perf_counter() - t0
    data["hover_linearization_s"] = lin
    rows.append(
        [
            f"hover linearization of the {study.grid.shape[0] * study.grid.shape[1]} grid points",
            f"{lin:.1f}",
            "–",
            f"{1e3 * lin / 400:.2f} per point",
        ]
    )
    # the same runs one at a time: a seeded random sample of the grid's runs, scaled
    rng = np.random.default_rng(0)
    sample = rng.choice(study.n_runs, N_SAMPLE, replace=False)
    n_wn, n_z, n_om = study.shape
    t0 = time.perf_counter()
    for flat in sample:
        i, j, k = flat // (n_z * n_om), (flat // n_om) % n_z, flat % n_om
        simulate(
            study.spec_at(int(i), int(j)).build(study.params),
            study.sweep.helix(np.array(study.sweep.omegas[k])),
            QuadParams(),
            config=SimConfig(record=False),
        )
    single = (time.perf_counter() - t0) / N_SAMPLE
    best = min(v["total_s"] for v in data["chunks"].values())
    data["one_at_a_time_s_per_run"] = single
    data["one_at_a_time_scaled_s"] = single * study.n_runs
    data["one_at_a_time_over_batched"] = single * study.n_runs / best
    rows.append(
        [
            f"the same runs one simulate call each ({N_SAMPLE} random runs of the grid timed, scaled)",
            f"{single * study.n_runs:.0f}",
            f"{1 / single:.0f}",
            f"{1e3 * single:.2f}",
        ]
    )
    full = best + lin
    data["study_with_linearization_s"] = full
    notes = [
        f"The study as `run_study` runs it (best chunking, simulations and hover linearizations): {full:.1f} s "
        f"(target: under {TARGET_S:.0f} s); batched and chunked it is "
        f"{data['one_at_a_time_over_batched']:.0f} times faster than one simulate call per run.",
        "Runs that break stop being integrated, so the time depends on how many runs of the grid break "
        "(here most of the slow and the oversampled corners).",
        "Chunks: one batched simulate call each, vehicles on all numba threads (prange above 256 vehicles); "
        "about 0.35 MB of memory per run of a chunk (the reference's flat outputs at every control instant).",
        "The machine's load is not controlled: rerun the script for figures of your own machine.",
    ]
    write(
        "poles_study",
        "Pole-placement study: 20 x 20 attitude grid x 21-value helix sweep",
        "python -m analysis.benchmarks.poles_study",
        rows,
        ["what", "wall time [s]", "runs / s", "ms / run"],
        notes,
        data,
    )


if __name__ == "__main__":
    from analysis.benchmarks._common import parse_command_line

    parse_command_line("analysis.benchmarks.poles_study", __doc__)
    main()
