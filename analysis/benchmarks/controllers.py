"""Controller step cost (issue: controllers).

Cost of one controller step for one vehicle (the public ``step`` on an unbatched state,
all validation included) and per vehicle in a batch of 1024 (``step`` on batched arrays),
for the Snap, Mellinger and Lee controllers; compared in the same run with a numpy
evaluation of the same generated kernels (what the controllers would cost without
compilation).

Run: python -m analysis.benchmarks.controllers
"""

from __future__ import annotations

from ._common import best_of, pin_blas, write

pin_blas()

import numpy as np  # noqa: E402

from flatctl import QuadParams, VehicleState, kernels, so3  # noqa: E402
from flatctl.controllers import (  # noqa: E402
    GainConvention,
    LeeController,
    MellingerController,
    SnapController,
    lee_gains,
    mellinger_gains,
)
from flatctl.trajectories import Helix  # noqa: E402

N = 1024


def _states(n, rng):
    R = so3.exp_map(0.2 * rng.standard_normal((n, 3)))
    return VehicleState(
        rng.standard_normal((n, 3)) * 0.1 + [1, 0, 0.5],
        0.3 * rng.standard_normal((n, 3)),
        R,
        0.2 * rng.standard_normal((n, 3)),
    )


def numpy_snap_map(state, ref, p):
    """The snap map kernel alone, evaluated with numpy on the batch (reference for compilation gains)."""
    R, w = state.R, state.omega
    return kernels.get("snap_map")(
        ref.r_ddddot[:, 0],
        ref.r_ddddot[:, 1],
        ref.r_ddddot[:, 2],
        ref.psi_ddot,
        np.full(len(R), p.m * p.g),
        np.zeros(len(R)),
        *(R[:, i, j] for i in range(3) for j in range(3)),
        w[:, 0],
        w[:, 1],
        w[:, 2],
        np.cos(ref.psi),
        np.sin(ref.psi),
        ref.psi_dot,
        p.m,
        p.J_x,
        p.J_y,
        p.J_z,
    )


def main() -> None:
    rng = np.random.default_rng(1)
    P = QuadParams()
    ref_b = Helix(rng.uniform(0, 2, N)).flat_output(np.array([3.0]))[0]
    ref_1 = Helix(0.7).flat_output(3.0)
    sb = _states(N, rng)
    s1 = sb.vehicle(0)
    rows, data = [], {}
    mellinger = MellingerController(mellinger_gains(convention=GainConvention.MONIC))
    lee = LeeController(lee_gains(convention=GainConvention.MONIC))
    controllers = (
        ("Snap (corrected)", SnapController()),
        ("Mellinger (monic, complex)", mellinger),
        ("Lee (monic, complex)", lee),
    )
    for name, ctrl in controllers:
        m1 = ctrl.initial_memory(1)
        mb = ctrl.initial_memory(N)
        t1 = best_of(lambda ctrl=ctrl, m1=m1: ctrl.step(s1, ref_1, m1), repeat=7, number=2000)
        tb = best_of(lambda ctrl=ctrl, mb=mb: ctrl.step(sb, ref_b, mb), repeat=7, number=50)
        data[name] = {"single_us": t1 * 1e6, "batch_per_vehicle_us": tb / N * 1e6}
        rows.append([name, f"{t1 * 1e6:.2f}", f"{tb / N * 1e6:.3f}", f"{tb * 1e3:.3f}"])
    tnp = best_of(lambda: numpy_snap_map(sb, ref_b, P), repeat=7, number=20)
    data["numpy_snap_map_only_batch_per_vehicle_us"] = tnp / N * 1e6
    notes = [
        "Single: `controller.step(state, reference, memory)` on one vehicle without a batch axis, including "
        "input validation and the construction of the Command and memory (target: at most 10 us; the issue "
        "quotes RotorPy's SE3 controller `update` at about 160 us).",
        f"Batch: one `step` on {N} vehicles; per-vehicle cost = batch time / {N} (target: at most 0.3 us).",
        f"For comparison in the same run: the generated snap map alone (one of the Snap step's three kernels), "
        f"evaluated with numpy on the {N}-batch without compilation, costs {tnp / N * 1e6:.3f} us per vehicle; "
        f"the whole compiled Snap step costs {data['Snap (corrected)']['batch_per_vehicle_us']:.3f} us "
        f"({data['Snap (corrected)']['batch_per_vehicle_us'] / (tnp / N * 1e6):.2f} x that one numpy kernel).",
    ]
    write(
        "controllers",
        "Controller step cost",
        "python -m analysis.benchmarks.controllers",
        rows,
        ["controller", "single vehicle, us / step", f"batch of {N}, us / vehicle", f"batch of {N}, ms / step"],
        notes,
        data,
    )


if __name__ == "__main__":
    main()
