"""Peak memory of a large batch with recording off: Python loop vs compiled loop (issue 18).

N = 16384 helices (w spread over [0.2, 1] rad/s), 10 s, Snap controller, recording off, each flown
in a fresh process (``python -c``, this tree on the path): the Python loop
(``SimConfig(compiled=False)``), which evaluates the reference at every control instant before the
run (N x 1001 instants of flat outputs), and the compiled loop, which evaluates it in chunks of
instants (``flatctl.simulation.compiled.ReferenceStream``).  The peak resident set size of each
process (``ru_maxrss``) and its resident size after the imports (before the run) are reported, and
the two runs' summaries compared (a digest of their bytes).  Writes reports/benchmarks/memory.{md,json}.

Run: OPENBLAS_NUM_THREADS=1 python -m analysis.benchmarks.memory [--n N]
"""

from __future__ import annotations

import sys

from ._common import ROOT, pin_blas, write

CHILD = r"""
import hashlib, json, resource, sys, time
import numpy as np
from flatctl.controllers import SnapController
from flatctl.simulation import SimConfig, simulate
from flatctl.trajectories import Helix
n, compiled = int(sys.argv[1]), sys.argv[2] == "compiled"
ref = Helix(np.linspace(0.2, 1.0, n), duration=10.0)
ctrl = SnapController()
simulate(ctrl, Helix(0.5, duration=0.02), config=SimConfig(record=False, compiled=compiled))  # load the caches
base = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
t0 = time.perf_counter()
res = simulate(ctrl, ref, config=SimConfig(record=False, compiled=compiled))
wall = time.perf_counter() - t0
h = hashlib.sha256()
for a in (res.status, res.t_break, res.delta, res.yaw_error_max, res.saturation_fraction, res.final_state.r):
    h.update(np.ascontiguousarray(a).tobytes())
peak = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
print(json.dumps({"peak_kib": peak, "base_kib": base, "wall_s": wall, "digest": h.hexdigest(), "ok": int(res.ok.sum())}))
"""


def main(argv: list[str] | None = None) -> None:
    import argparse

    parser = argparse.ArgumentParser(
        prog="python -m analysis.benchmarks.memory", description=__doc__,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )  # fmt: skip
    parser.add_argument("--n", type=int, default=16384, help="number of vehicles (default 16384)")
    args = parser.parse_args(argv)
    if args.n < 1:
        parser.error(f"--n must be >= 1, got {args.n}")
    pin_blas()
    import json
    import os
    import subprocess

    env = {**os.environ, "PYTHONPATH": str(ROOT) + os.pathsep + os.environ.get("PYTHONPATH", "")}
    load_before = os.getloadavg()
    runs = {}
    for loop in ("compiled", "python"):
        out = subprocess.run(
            [sys.executable, "-c", CHILD, str(args.n), loop], env=env, capture_output=True, text=True, check=True
        )
        runs[loop] = json.loads(out.stdout.strip().splitlines()[-1])
        print(loop, runs[loop], flush=True)
    load_after = os.getloadavg()
    same = runs["python"]["digest"] == runs["compiled"]["digest"]
    gib = 2.0**20  # KiB per GiB
    rows = [
        [name, f"{runs[k]['peak_kib'] / gib:.3f}", f"{runs[k]['base_kib'] / gib:.3f}",
         f"{(runs[k]['peak_kib'] - runs[k]['base_kib']) / gib:.3f}", f"{runs[k]['wall_s']:.1f}"]
        for name, k in (("Python loop (before)", "python"), ("compiled loop (after)", "compiled"))
    ]  # fmt: skip
    notes = [
        f"N = {args.n} helices, 10 s (1001 control instants), Snap, clamp, recording off; one fresh process per loop.",
        "peak = ru_maxrss of the process; after imports = ru_maxrss before the run (numba caches loaded by a 0.02 s "
        "flight of one vehicle); growth = the difference.",
        f"The summaries and final positions of the two runs are {'identical (same digest)' if same else '**different**'}.",
        f"Load average (1, 5, 15 min) before: {', '.join(f'{x:.2f}' for x in load_before)}; after: "
        f"{', '.join(f'{x:.2f}' for x in load_after)} (wall times from a shared machine).",
    ]
    write(
        "memory",
        f"Peak memory at N = {args.n}, 10 s, recording off: Python loop vs compiled loop",
        "OPENBLAS_NUM_THREADS=1 python -m analysis.benchmarks.memory" + ("" if args.n == 16384 else f" --n {args.n}"),
        rows,
        ["loop", "peak RSS [GiB]", "after imports [GiB]", "growth [GiB]", "wall time [s]"],
        notes,
        {"n": args.n, "runs": runs, "identical": same, "load_before": load_before, "load_after": load_after},
    )


if __name__ == "__main__":
    main(sys.argv[1:])
