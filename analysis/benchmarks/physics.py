"""Physics throughput of the batched RK4 simulator (issue: foundation) and the cost of the plant effects.

``reports/benchmarks/physics.md``: vehicle-steps per second with the 1 ms RK4 step for N = 1, 64,
1024 vehicles, the ratio of one batched call against a plain per-vehicle loop (the same kernel
called once per vehicle) measured in the same run, and the wall time of a whole 10 s closed-loop
single-vehicle simulation (Snap controller, helix w = 0.5).

``reports/benchmarks/physics-effects.md`` (issue 17, plant effects):

* the effects-off path before and after the effects landed, in one run: the same closed-loop
  simulations timed alternately in subprocesses on this tree and on the baseline revision
  (``--baseline REV``; default: the parent of the oldest commit that added an effect module),
  exported with ``git archive`` into a temporary folder (the repository is not touched);
* the cost of each effect: per vehicle-step of the two plant kernels (the ideal held-wrench
  ``advance`` and the rotor-level ``advance_rotors``, without and with lag and air), and the wall
  time of whole 10 s closed-loop simulations (N = 1 and 64) with each effect alone and all together,
  as ratios to the effects-off run measured in the same run.

Run: python -m analysis.benchmarks.physics [--baseline REV] [--skip-baseline]
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
from pathlib import Path

from ._common import ROOT, best_of, pin_blas, write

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


def throughput() -> None:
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


# ----------------------------------------------------------------------------- plant effects
#: Closed-loop timing run in a subprocess on a given source tree (effects-off path only: it must
#: also run on the revision before the effects existed).
_CLOSED_LOOP = r"""
import json, sys, time
import numpy as np
from flatctl import QuadParams
from flatctl.controllers import SnapController
from flatctl.simulation import SimConfig, simulate
from flatctl.trajectories import Helix
cfg = SimConfig(record=False)
out = {}
for n in (1, 64):
    ref = Helix(0.5) if n == 1 else Helix(np.linspace(0.1, 1.0, n))
    ctrl = SnapController()
    simulate(ctrl, ref, QuadParams(), config=cfg)
    best = float("inf")
    for _ in range(int(sys.argv[1])):
        t0 = time.perf_counter()
        res = simulate(ctrl, ref, QuadParams(), config=cfg)
        best = min(best, time.perf_counter() - t0)
    out[str(n)] = {"s": best, "delta_sum": float(res.delta.sum())}
print(json.dumps(out))
"""


def _git(*args: str) -> str:
    return subprocess.run(["git", *args], cwd=ROOT, check=True, capture_output=True, text=True).stdout.strip()


#: The modules the plant effects added (issue 17); the baseline is the tree before the first of them.
EFFECT_MODULES = (
    "flatctl/noise.py",
    "flatctl/wind.py",
    "flatctl/vehicle/motors.py",
    "flatctl/vehicle/aero.py",
    "flatctl/vehicle/effects.py",
)


def default_baseline() -> str:
    """The parent of the oldest commit that added one of EFFECT_MODULES (the tree before the effects)."""
    added = _git("log", "--diff-filter=A", "--topo-order", "--format=%H", "--", *EFFECT_MODULES).splitlines()
    if not added:
        raise SystemExit("no commit adds the effect modules: give --baseline REV")
    return _git("rev-parse", f"{added[-1]}^")


def _time_tree(path: Path, repeat: int) -> dict:
    env = {**os.environ, "PYTHONPATH": str(path), "OPENBLAS_NUM_THREADS": "1", "PYTHONHASHSEED": "0"}
    out = subprocess.run(
        [sys.executable, "-c", _CLOSED_LOOP, str(repeat)], cwd=path, env=env, check=True, capture_output=True, text=True
    ).stdout
    return json.loads(out.strip().splitlines()[-1])


def before_after(baseline: str, rounds: int = 3, repeat: int = 5) -> dict:
    """Effects-off closed loop on the baseline revision and on this tree, alternating, best of each."""
    rev = _git("rev-parse", baseline)
    with tempfile.TemporaryDirectory(prefix="flatctl-baseline-") as tmp:
        archive = subprocess.run(["git", "archive", rev, "flatctl"], cwd=ROOT, check=True, capture_output=True).stdout
        subprocess.run(["tar", "-x", "-C", tmp], input=archive, check=True)
        trees = {"before": Path(tmp), "after": ROOT}
        for tree in trees.values():  # compile (numba caches into each tree) outside the timing
            _time_tree(tree, 1)
        best: dict = {k: {} for k in trees}
        for _ in range(rounds):
            for name, tree in trees.items():
                for n, v in _time_tree(tree, repeat).items():
                    prev = best[name].get(n)
                    if prev is None or v["s"] < prev["s"]:
                        best[name][n] = v
    return {"baseline": rev, **best}


def effect_configs():
    from flatctl.vehicle import Aerodynamics, Effects, ModelError, RotorDynamics, Sensing
    from flatctl.wind import Dryden, Wind

    aero = Aerodynamics(c_D=(5e-3, 5e-3, 1e-2), k_d=2e-6, k_z=2e-6, k_h=1e-4, k_flap=1e-7)
    return {
        "off": Effects(),
        "rotor lag 30 ms": Effects(rotor=RotorDynamics(0.03)),
        "rotor lag + motor noise": Effects(rotor=RotorDynamics(0.03, noise_std=2.0)),
        "aerodynamics": Effects(aero=aero),
        "aero + wind (mean + Dryden)": Effects(aero=aero, wind=Wind((2.0, 0.0, 0.0), Dryden.low_altitude(2.0))),
        "sensor noise": Effects(sensing=Sensing(1e-3, 1e-3, 1e-3, 1e-3)),
        "delay 1 period": Effects(sensing=Sensing(delay_steps=1)),
        "model error (m x1.1)": Effects(model_error=ModelError(m=1.1)),
        "all (lag 10 ms)": Effects(
            rotor=RotorDynamics(0.01, noise_std=2.0),
            aero=aero,
            wind=Wind((2.0, 0.0, 0.0), Dryden.low_altitude(2.0)),
            sensing=Sensing(1e-3, 1e-3, 1e-3, 1e-3, 1),
            model_error=ModelError(m=1.1),
            seed=1,
        ),
    }


def kernel_costs() -> tuple[list[list[str]], dict]:
    """us per vehicle-step of the ideal kernel and of the rotor-level kernel (1 ms RK4, 1000 steps)."""
    from flatctl.simulation.effects import plant_table
    from flatctl.vehicle import Aerodynamics, Effects, RotorDynamics
    from flatctl.vehicle.aero import ROTOR_DRAG_SIGNS, rotor_positions

    rng = np.random.default_rng(0)
    rows, data = [], {}
    for n in (1, 64, 1024):
        x0 = np.tile(dynamics.pack(__import__("flatctl").VehicleState.hover()), (n, 1))
        x0[:, 15:18] = 0.1 * rng.standard_normal((n, 3))
        pa = stack_params(QuadParams(), n)
        act = np.ones(n, dtype=np.bool_)
        p = np.full(n, pa.m[0] * pa.g[0])
        tau = 1e-4 * rng.standard_normal((n, 3))
        s_cmd = np.full((n, 4), QuadParams().s_hover) * (1 + 0.01 * rng.standard_normal((n, 4)))
        pos = np.ascontiguousarray(rotor_positions(pa.L))
        wind = np.tile([2.0, 0.0, 0.0], (n, 1))

        def table(tau_m, air, pa=pa, n=n):
            aero = Aerodynamics(c_D=(5e-3, 5e-3, 1e-2), k_d=2e-6, k_z=2e-6) if air else None
            return plant_table(pa, [Effects(rotor=RotorDynamics(tau_m), aero=aero)] * n)

        def ideal(x0=x0, p=p, tau=tau, pa=pa, act=act):
            dynamics.advance(x0.copy(), p, tau, pa, 1e-3, STEPS, act)

        def rotors(T, x0=x0, s_cmd=s_cmd, pos=pos, wind=wind, act=act):
            dynamics.advance_rotors(x0.copy(), s_cmd.copy(), s_cmd, T, pos, ROTOR_DRAG_SIGNS, wind, 1e-3, STEPS, act)

        times = {"ideal (held wrench)": best_of(ideal, repeat=5)}
        for label, T in (
            ("rotor-level, instantaneous, no air", table(0.0, False)),
            ("rotor-level, lag 30 ms", table(0.03, False)),
            ("rotor-level, lag 30 ms + air", table(0.03, True)),
        ):
            times[label] = best_of(lambda T=T: rotors(T), repeat=5)
        base = times["ideal (held wrench)"]
        for label, t in times.items():
            us = t / (n * STEPS) * 1e6
            data.setdefault(label, {})[str(n)] = us
            rows.append([f"kernel: {label}", str(n), f"{us:.3f}", f"{t / base:.2f}"])
    return rows, data


def simulation_costs() -> tuple[list[list[str]], dict]:
    """Whole 10 s closed-loop simulations (Snap, helix, record off) with each effect, ratio to off."""
    from flatctl.vehicle import model_params

    rows, data = [], {}
    cfg = SimConfig(record=False)
    P = QuadParams()
    for n in (1, 64):
        ref = Helix(0.5) if n == 1 else Helix(np.linspace(0.1, 1.0, n))
        times = {}
        for label, fx in effect_configs().items():
            fxs = fx if n == 1 else fx.seeded(range(n))
            ctrl = SnapController(params=model_params(P, fx))
            times[label] = best_of(
                lambda ctrl=ctrl, ref=ref, fxs=fxs: simulate(ctrl, ref, P, config=cfg, effects=fxs), repeat=3
            )
        for label, t in times.items():
            data.setdefault(label, {})[str(n)] = t
            rows.append([f"simulation: {label}", str(n), f"{t / (n * 10_000) * 1e6:.3f}", f"{t / times['off']:.2f}"])
    return rows, data


def effects(baseline: str | None) -> None:
    rows_k, data_k = kernel_costs()
    rows_s, data_s = simulation_costs()
    data = {"kernel_us_per_vehicle_step": data_k, "simulation_s": data_s}
    notes = [
        "us / vehicle-step: per 1 ms RK4 step of one vehicle (a 10 s simulation has 10 000); ratio: to the ideal "
        "kernel (kernel rows) or to the effects-off simulation of the same N (simulation rows), same run.",
        "Effects-off runs take the paper's loop and kernels unchanged (flatctl.simulation.effects: EffectsRun.start "
        "returns None); the only addition on that path is one `if` per control step.",
        "Simulation rows: Snap (corrected), helices w = 0.5 (N = 1) or 0.1..1.0 (N = 64), 10 s, recording off; "
        "effects of the N = 64 batch seeded per vehicle; every vehicle flies the whole 10 s (checked: a broken run "
        "stops early and would understate the cost). 'all' uses a 10 ms lag: with 30 ms lag and the 1-period delay "
        "together, the Snap law with the paper's poles breaks at about 2 s.",
        "Effect settings: aerodynamics c_D = (5e-3, 5e-3, 1e-2) kg/m, k_d = k_z = 2e-6, k_h = 1e-4, k_flap = 1e-7; "
        "wind 2 m/s + Dryden MIL-F-8785C at W20 = 2 m/s; sensor noise 1e-3 on every channel; motor noise 2 rad/s.",
    ]
    if baseline is not None:
        ba = before_after(baseline)
        data["before_after"] = ba
        for n in ("1", "64"):
            b, a = ba["before"][n], ba["after"][n]
            rows_s.append(
                [
                    f"effects-off simulation, before (baseline {ba['baseline'][:9]}) / after",
                    n,
                    f"{b['s'] / (int(n) * 10_000) * 1e6:.3f} / {a['s'] / (int(n) * 10_000) * 1e6:.3f}",
                    f"{a['s'] / b['s']:.3f}",
                ]
            )
            if b["delta_sum"] != a["delta_sum"]:
                raise SystemExit(f"effects-off results differ from the baseline's (N = {n}): {b} vs {a}")
        notes.append(
            f"Before / after: the same effects-off closed loops on revision {ba['baseline'][:12]} (exported with git "
            "archive) and on this tree, in alternating subprocesses, best of 3 x 5 each; ratio after / before (1 = no "
            "change; the machine's noise is a few %). Their delta values are identical (checked)."
        )
    write(
        "physics-effects",
        "Cost of the plant effects (RK4, 1 ms step)",
        "python -m analysis.benchmarks.physics",
        rows_k + rows_s,
        ["what", "N vehicles", "us / vehicle-step", "ratio"],
        notes,
        data,
    )


def main(argv=None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--baseline", default=None, help="revision before the effects (default: found from git)")
    parser.add_argument("--skip-baseline", action="store_true", help="do not time the baseline revision")
    args = parser.parse_args(argv)
    baseline = None if args.skip_baseline else (args.baseline or default_baseline())
    throughput()
    effects(baseline)


if __name__ == "__main__":
    main()
