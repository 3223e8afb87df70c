"""Measurements of the controller-step benchmark, run in a fresh process against one flatctl tree.

``python analysis/benchmarks/controllers_worker.py REPEAT`` prints one JSON line: per controller
(Snap corrected, Mellinger monic, Lee monic) the best time of one ``step`` on one vehicle [s] and
of one ``step`` on a batch of :data:`N` vehicles [s], and a digest of the batch's commands (so
the trees are seen to compute the same numbers).

It imports only flatctl's public API and numpy, so the benchmark can point ``PYTHONPATH`` at an
older tree (the "before" of a before/after comparison).  Run by
``python -m analysis.benchmarks.controllers``, not by hand.
"""

from __future__ import annotations

import hashlib
import json
import os
import sys
import timeit

for _var in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_var, "1")

import numpy as np  # noqa: E402

#: Vehicles of the batched step.
N = 1024


def cases():
    """The controllers, a batch of states and references (seeded), one vehicle's of each."""
    from flatctl import VehicleState, so3
    from flatctl.controllers import (
        GainConvention,
        LeeController,
        MellingerController,
        SnapController,
        lee_gains,
        mellinger_gains,
    )
    from flatctl.trajectories import Helix

    rng = np.random.default_rng(1)
    ref_b = Helix(rng.uniform(0, 2, N)).flat_output(np.array([3.0]))[0]
    ref_1 = Helix(0.7).flat_output(3.0)
    R = so3.exp_map(0.2 * rng.standard_normal((N, 3)))
    sb = VehicleState(
        rng.standard_normal((N, 3)) * 0.1 + [1, 0, 0.5],
        0.3 * rng.standard_normal((N, 3)),
        R,
        0.2 * rng.standard_normal((N, 3)),
    )
    controllers = {
        "Snap (corrected)": SnapController(),
        "Mellinger (monic, complex)": MellingerController(mellinger_gains(convention=GainConvention.MONIC)),
        "Lee (monic, complex)": LeeController(lee_gains(convention=GainConvention.MONIC)),
    }
    return controllers, sb, ref_b, sb.vehicle(0), ref_1


def timing(repeat: int) -> dict:
    """Best single and batched step times [s] per controller, and the batch commands' digest."""
    controllers, sb, ref_b, s1, ref_1 = cases()
    out = {}
    for name, ctrl in controllers.items():
        m1, mb = ctrl.initial_memory(1), ctrl.initial_memory(N)
        cmd, _ = ctrl.step(sb, ref_b, mb)  # warm-up (numba cache)
        ctrl.step(s1, ref_1, m1)
        digest = hashlib.sha256(np.ascontiguousarray(cmd.p).tobytes() + np.ascontiguousarray(cmd.tau).tobytes())
        single = min(timeit.repeat(lambda c=ctrl, m=m1: c.step(s1, ref_1, m), number=2000, repeat=repeat)) / 2000
        batch = min(timeit.repeat(lambda c=ctrl, m=mb: c.step(sb, ref_b, m), number=50, repeat=repeat)) / 50
        out[name] = {"single_s": single, "batch_s": batch, "digest": digest.hexdigest()[:16]}
    return out


if __name__ == "__main__":
    arg = sys.argv[1] if len(sys.argv) > 1 else "--help"
    if arg in ("-h", "--help") or not arg.isdigit():  # answers --help without measuring anything
        print(f"usage: python -m analysis.benchmarks.controllers_worker REPEAT\n\n{__doc__}")
        sys.exit(0 if arg in ("-h", "--help") else 2)
    print(json.dumps(timing(int(arg))))
