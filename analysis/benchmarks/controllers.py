"""Controller step cost (issue: controllers).

Cost of one controller step for one vehicle (the public ``step`` on an unbatched state,
all validation included) and per vehicle in a batch of 1024 (``step`` on batched arrays),
for the Snap, Mellinger and Lee controllers, on this tree and on the revision before the
control laws were generated (``BASELINE``), in one run; compared with a numpy evaluation of
the generated snap map (what the controllers would cost without compilation).

Run: python -m analysis.benchmarks.controllers
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import tempfile
from pathlib import Path

from ._common import ROOT, best_of, pin_blas, write

pin_blas()

import numpy as np  # noqa: E402

from flatctl import QuadParams, kernels  # noqa: E402

from .controllers_worker import N  # noqa: E402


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


#: Revision measured as "before": main just before the control laws were generated from one
#: symbolic source (issue 14), whose batched step must stay within 10 % of this one.
BASELINE = "717fafe"
ROUNDS = 5
WORKER = Path(__file__).with_name("controllers_worker.py")


def _worker(tree: Path, repeat: int) -> dict:
    env = dict(os.environ, PYTHONPATH=str(tree), OPENBLAS_NUM_THREADS="1")
    out = subprocess.run(
        [sys.executable, str(WORKER), str(repeat)], env=env, check=True, capture_output=True, text=True
    )
    return json.loads(out.stdout.strip().splitlines()[-1])


def main(baseline: str = BASELINE) -> None:
    from .controllers_worker import cases
    from .startup import export_tree

    load_before = os.getloadavg()
    with tempfile.TemporaryDirectory(prefix="flatctl-bench-") as tmp:
        trees = {"after": ROOT, "before": export_tree(baseline, Path(tmp), ("flatctl",))}
        for tree in trees.values():  # fill each tree's numba cache before timing
            _worker(tree, 1)
        runs = {k: [] for k in trees}
        for _ in range(ROUNDS):  # the trees alternate, so a change of load hits both
            for k, tree in trees.items():
                runs[k].append(_worker(tree, 5))
    load_after = os.getloadavg()
    names = list(runs["after"][0])
    best = {
        (k, name, f): min(r[name][f] for r in runs[k]) for k in runs for name in names for f in ("single_s", "batch_s")
    }
    same = {name: runs["after"][0][name]["digest"] == runs["before"][0][name]["digest"] for name in names}
    controllers, sb, ref_b, _s1, _ref_1 = cases()
    tnp = best_of(lambda: numpy_snap_map(sb, ref_b, QuadParams()), repeat=7, number=20)
    rows, data = [], {"baseline": baseline, "rounds": ROUNDS, "controllers": {}}
    for name in names:
        b1, a1 = best[("before", name, "single_s")], best[("after", name, "single_s")]
        bb, ab = best[("before", name, "batch_s")], best[("after", name, "batch_s")]
        data["controllers"][name] = {
            "single_us": {"before": b1 * 1e6, "after": a1 * 1e6},
            "batch_per_vehicle_us": {"before": bb / N * 1e6, "after": ab / N * 1e6},
            "batch_after_over_before": ab / bb,
            "same_commands": same[name],
        }
        rows.append(
            [
                name,
                f"{a1 * 1e6:.2f}",
                f"{b1 * 1e6:.2f}",
                f"{ab / N * 1e6:.3f}",
                f"{bb / N * 1e6:.3f}",
                f"{ab / bb:.2f}",
                "yes" if same[name] else "no",
            ]
        )
    data["numpy_snap_map_only_batch_per_vehicle_us"] = tnp / N * 1e6
    data["load_average"] = {"start": list(load_before), "end": list(load_after)}
    snap = data["controllers"]["Snap (corrected)"]["batch_per_vehicle_us"]["after"]
    notes = [
        f"Before = revision {baseline} (`git archive` of flatctl: the hand-written laws, before the generated "
        "ones of issue 14), after = this tree; each measured in a fresh process "
        f"(`analysis/benchmarks/controllers_worker.py`), the two alternating for {ROUNDS} rounds, best of all; "
        "'same commands': the batch's commands of the two trees are equal bit for bit.",
        "Single: `controller.step(state, reference, memory)` on one vehicle without a batch axis, including "
        "input validation and the construction of the Command and memory (target: at most 10 us; the issue "
        "quotes RotorPy's SE3 controller `update` at about 160 us).",
        f"Batch: one `step` on {N} vehicles; per-vehicle cost = batch time / {N} (target: at most 0.3 us; "
        "issue 14: the generated laws within 10 % of the hand-written ones, after / before <= 1.10).",
        f"For comparison in the same run: the generated snap map alone (one of the Snap step's three kernels), "
        f"evaluated with numpy on the {N}-batch without compilation, costs {tnp / N * 1e6:.3f} us per vehicle; "
        f"the whole compiled Snap step costs {snap:.3f} us ({snap / (tnp / N * 1e6):.2f} x that one numpy kernel).",
        f"Load average (1, 5, 15 min) at start {', '.join(f'{x:.2f}' for x in load_before)}, at end "
        f"{', '.join(f'{x:.2f}' for x in load_after)} on {os.cpu_count()} cores.",
    ]
    write(
        "controllers",
        "Controller step cost, before and after the generated laws",
        "python -m analysis.benchmarks.controllers",
        rows,
        [
            "controller",
            "single vehicle, us / step (after)",
            "(before)",
            f"batch of {N}, us / vehicle (after)",
            "(before)",
            "batch after / before",
            "same commands",
        ],
        notes,
        data,
    )


if __name__ == "__main__":
    from analysis.benchmarks._common import parse_command_line

    parse_command_line("analysis.benchmarks.controllers", __doc__)
    main()
