"""Physics throughput of the batched RK4 simulator (issue: foundation).

Vehicle-steps per second with the 1 ms RK4 step for N = 1, 64, 1024 vehicles, the
ratio of one batched call against a plain per-vehicle loop (the same kernel called
once per vehicle) measured in the same run, and the wall time of a whole 10 s
closed-loop single-vehicle simulation (Snap controller, helix w = 0.5).

Run: python -m analysis.benchmarks.physics
"""

from __future__ import annotations

from ._common import best_of, pin_blas, write

pin_blas()

import numpy as np  # noqa: E402

from flatctl import QuadParams  # noqa: E402
from flatctl.controllers import SnapController  # noqa: E402
from flatctl.simulation import SimConfig, simulate  # noqa: E402
from flatctl.trajectories import Helix  # noqa: E402
from flatctl.vehicle import dynamics, stack_params  # noqa: E402

STEPS = 1000  # RK4 steps of 1 ms per measurement (1 s of flight)
NAIVE_STEPS = 20


def naive_rk4(x, p, tau, params, dt, steps):
    """A plain per-vehicle RK4 in numpy on the same generated kernel (no compilation)."""
    from flatctl import kernels

    rhs = kernels.get("rigid_body_rhs")

    def f(x):
        d = rhs(*x[6:15], *x[15:18], p, *tau, params.m, params.g, params.J_x, params.J_y, params.J_z)
        return np.concatenate([x[3:6], d[0:3], d[3:12], d[12:15]])

    for _ in range(steps):
        k1 = f(x)
        k2 = f(x + dt / 2 * k1)
        k3 = f(x + dt / 2 * k2)
        k4 = f(x + dt * k3)
        x = x + dt / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
    return x


def main() -> None:
    rng = np.random.default_rng(0)
    rows, data = [], {"per_vehicle_step_us": {}, "loop_over_batch_ratio": {}}
    for n in (1, 64, 1024):
        x0 = np.tile(dynamics.pack(__import__("flatctl").VehicleState.hover()), (n, 1))
        x0[:, 15:18] = 0.1 * rng.standard_normal((n, 3))
        p = np.full(n, 5.0)
        tau = 1e-3 * rng.standard_normal((n, 3))
        pa = stack_params(QuadParams(), n)
        act = np.ones(n, dtype=np.bool_)

        def batched(x0=x0, p=p, tau=tau, pa=pa, act=act):
            dynamics.advance(x0.copy(), p, tau, pa, 1e-3, STEPS, act)

        def per_vehicle(x0=x0, p=p, tau=tau, act=act, n=n):
            x = x0.copy()
            one = stack_params(QuadParams(), 1)
            for i in range(n):
                dynamics.advance(x[i : i + 1], p[i : i + 1], tau[i : i + 1], one, 1e-3, STEPS, act[i : i + 1])

        def naive(x0=x0, p=p, tau=tau, n=n):
            for i in range(n):
                naive_rk4(x0[i], p[i], tau[i], QuadParams(), 1e-3, NAIVE_STEPS)

        tb = best_of(batched, repeat=5)
        tn = best_of(naive, repeat=1) / NAIVE_STEPS * STEPS
        tl = best_of(per_vehicle, repeat=3 if n > 64 else 5)
        us = tb / (n * STEPS) * 1e6
        data["per_vehicle_step_us"][str(n)] = us
        data["loop_over_batch_ratio"][str(n)] = tl / tb
        data.setdefault("naive_numpy_over_batch_ratio", {})[str(n)] = tn / tb
        rows.append(
            [
                str(n),
                f"{us:.3f}",
                f"{n * STEPS / tb:.3g}",
                f"{tl / (n * STEPS) * 1e6:.3f}",
                f"{tl / tb:.2f}",
                f"{tn / (n * STEPS) * 1e6:.1f}",
                f"{tn / tb:.0f}",
            ]
        )

    ctrl = SnapController()
    cfg = SimConfig(record=False)
    t_sim = best_of(lambda: simulate(ctrl, Helix(0.5), QuadParams(), config=cfg), repeat=5)
    cfg_rec = SimConfig(record=True)
    t_rec = best_of(lambda: simulate(ctrl, Helix(0.5), QuadParams(), config=cfg_rec), repeat=5)
    data["single_vehicle_10s_closed_loop_s"] = t_sim
    data["single_vehicle_10s_closed_loop_recorded_s"] = t_rec
    notes = [
        f"Whole 10 s closed-loop single-vehicle simulation (Snap, helix w = 0.5, 1000 controller steps, "
        f"10 000 RK4 steps of 1 ms): {t_sim * 1e3:.1f} ms without recording, {t_rec * 1e3:.1f} ms recording "
        "every time series (target: under 100 ms; the issue quotes RotorPy at about 1.9 s for the same 10 s).",
        "Per-vehicle loop: the same compiled kernel called once per vehicle from Python (what a simulator "
        "without a batch axis does); ratio = loop time / batched time.",
        f"Naive numpy loop: a plain per-vehicle RK4 in numpy on the same generated right-hand side, no "
        f"compilation (timed over {NAIVE_STEPS} steps and scaled).",
        f"Batches of {dynamics.PARALLEL_THRESHOLD} vehicles or more run on all numba threads (prange); "
        "smaller ones serially.",
        "Target: under 0.5 us per vehicle-step at N = 1024.",
    ]
    write(
        "physics",
        "Physics throughput (RK4, 1 ms step)",
        "python -m analysis.benchmarks.physics",
        rows,
        [
            "N vehicles",
            "batched us / vehicle-step",
            "vehicle-steps / s",
            "per-vehicle loop us / vehicle-step",
            "loop / batched",
            "naive numpy loop us / vehicle-step",
            "naive / batched",
        ],
        notes,
        data,
    )


if __name__ == "__main__":
    main()
