"""Measurements of the minimum-snap benchmark, run in a fresh process against one flatctl tree.

``python analysis/benchmarks/minsnap_worker.py timing 10,100,1000 REPEAT`` prints JSON with
the best end-to-end KKT solve time per number of waypoints and, when the tree has the
public KKT module (``flatctl.trajectories.minsnap.kkt``), the split into factorization,
triangular solves and the rest (set-up and result): the matrices ``solve`` factors (one per
channel group, or one block-diagonal matrix of all groups for a short course).

``python analysis/benchmarks/minsnap_worker.py instructions 10,100 CALLS``, run under
valgrind's callgrind with the instrumentation off at the start, counts the instructions of
``CALLS / P`` end-to-end solves per size (independent of the machine's load).

``python analysis/benchmarks/minsnap_worker.py memory FILE.csv`` runs ``flatctl minsnap
FILE.csv`` in this process and prints its peak resident memory.

It imports only flatctl's public API and numpy, so the benchmark can point ``PYTHONPATH``
at an older tree (the "before" of a before/after comparison).  Run by
``python -m analysis.benchmarks.minsnap``, not by hand.
"""

from __future__ import annotations

import contextlib
import hashlib
import io
import json
import os
import resource
import subprocess
import sys
import time

for _var in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_var, "1")

import numpy as np  # noqa: E402


def course(M: int, seed: int = 0):
    """A random course of M segments (seeded): steps of up to 1 m per axis, yaw, 0.8-1.6 s per segment."""
    from flatctl.trajectories import Waypoints

    rng = np.random.default_rng(seed)
    pos = np.cumsum(rng.uniform(-1.0, 1.0, (M + 1, 3)), axis=0) + [0.0, 0.0, 2.0]
    psi = np.cumsum(rng.uniform(-0.5, 0.5, M + 1))
    t = np.concatenate([[0.0], np.cumsum(rng.uniform(0.8, 1.6, M))])
    return Waypoints(pos, psi=psi, times=t)


def write_course_csv(path: str, n_waypoints: int, seed: int = 0) -> None:
    """The course of :func:`course` as a waypoint file (t, x, y, z, psi; exact floats)."""
    rng = np.random.default_rng(seed)
    M = n_waypoints - 1
    pos = np.cumsum(rng.uniform(-1.0, 1.0, (M + 1, 3)), axis=0) + [0.0, 0.0, 2.0]
    psi = np.cumsum(rng.uniform(-0.5, 0.5, M + 1))
    t = np.concatenate([[0.0], np.cumsum(rng.uniform(0.8, 1.6, M))])
    with open(path, "w", encoding="utf-8") as fh:
        fh.write("t,x,y,z,psi\n")
        for row in np.column_stack([t, pos, psi]).tolist():  # Python floats: repr is exact
            fh.write(",".join(map(repr, row)) + "\n")


def best(fn, repeat: int, number: int) -> float:
    """Best wall time [s per call] of ``number`` calls over ``repeat`` rounds, after one warm-up."""
    fn()
    out = float("inf")
    for _ in range(repeat):
        t0 = time.perf_counter()
        for _ in range(number):
            fn()
        out = min(out, (time.perf_counter() - t0) / number)
    return out


def timing(sizes: list[int], repeat: int) -> dict:
    from flatctl.trajectories import Backend, MinSnapProblem
    from flatctl.trajectories.minsnap import solve

    try:
        import scipy.sparse.linalg as spla

        from flatctl.trajectories.minsnap.kkt import kkt_matrix
    except ImportError:  # a tree before the minsnap subpackage: end to end only
        kkt_matrix = None
    try:  # a tree that factors a short course's channel groups as one block-diagonal matrix
        from flatctl.trajectories.minsnap.kkt import JOINT_MAX_SEGMENTS, joint_kkt
    except ImportError:
        joint_kkt = None
    out = {}
    for P in sizes:
        wp = course(P - 1)
        number = max(1, 2000 // P)
        res = solve(MinSnapProblem(wp), Backend.KKT)
        digest = hashlib.sha256(
            np.ascontiguousarray(res.control_points).tobytes()
            + np.array([res.cost, res.cost_position, res.cost_yaw, res.kkt_residual]).tobytes()
        ).hexdigest()
        row = {
            "end_to_end_s": best(lambda wp=wp: solve(MinSnapProblem(wp), Backend.KKT), repeat, number),
            "result_sha256": digest,
        }
        if kkt_matrix is not None:
            problem = MinSnapProblem(wp)
            T = np.array(problem.initial_durations)
            systems = []
            if joint_kkt is not None and problem.n_segments <= JOINT_MAX_SEGMENTS:  # what solve factors
                jk = joint_kkt(problem.constraint_set)
                K = jk.matrix_at(problem.terms_at(T))
                systems.append((K, np.ones((K.shape[0], jk.width))))
            else:
                for g in problem.channel_groups:
                    K = kkt_matrix(problem.structures[g.channels[0]], T)
                    systems.append((K, np.ones((K.shape[0], len(g.channels)))))

            def factor(systems=systems):
                return [spla.splu(K, permc_spec="NATURAL", diag_pivot_thresh=1.0) for K, _ in systems]

            lus = factor()

            def solves(systems=systems, lus=lus):
                for (K, rhs), lu in zip(systems, lus, strict=True):
                    x = lu.solve(rhs)
                    x += lu.solve(rhs - K @ x)

            row["factorization_s"] = best(factor, repeat, number)
            row["solves_s"] = best(solves, repeat, number)
            row["factorizations"] = len(systems)
        out[str(P)] = row
    return out


def instructions(sizes: list[int], calls: int) -> dict:
    """Run under ``valgrind --tool=callgrind --instr-atstart=no``: for each size, ``calls // P`` end-to-end KKT
    solves with the instrumentation on, dumped as ``wpP-N`` (the caller reads the dumps' totals)."""
    from flatctl.trajectories import Backend, MinSnapProblem
    from flatctl.trajectories.minsnap import solve

    def ctl(*args: str) -> None:
        subprocess.run(["callgrind_control", *args, str(os.getpid())], check=True, capture_output=True)

    out = {}
    for P in sizes:
        wp = course(P - 1)
        n = max(1, calls // P)
        for _ in range(3):
            solve(MinSnapProblem(wp), Backend.KKT)
        ctl("-z")
        ctl("-i", "on")
        for _ in range(n):
            solve(MinSnapProblem(wp), Backend.KKT)
        ctl("-i", "off")
        ctl("-d", f"wp{P}-{n}")
        out[str(P)] = n
    return out


def memory(path: str) -> dict:
    from flatctl.cli import main

    before = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
    with contextlib.redirect_stdout(io.StringIO()):
        try:
            main(["minsnap", path], standalone_mode=False)
        except SystemExit as exc:  # pragma: no cover - a failing command
            if exc.code:
                raise
    return {"rss_before_kB": before, "peak_rss_kB": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss}


if __name__ == "__main__":
    mode = sys.argv[1] if len(sys.argv) > 1 else "--help"
    if mode in ("-h", "--help"):  # answers --help without measuring anything
        print(
            "usage: python -m analysis.benchmarks.minsnap_worker "
            f"{{timing N,N,... REPEAT | instructions N,N,... CALLS | memory FILE.csv}}\n\n{__doc__}"
        )
        raise SystemExit(0)
    if mode == "timing":
        result = timing([int(v) for v in sys.argv[2].split(",")], int(sys.argv[3]))
    elif mode == "instructions":
        result = instructions([int(v) for v in sys.argv[2].split(",")], int(sys.argv[3]))
    elif mode == "memory":
        result = memory(sys.argv[2])
    else:
        raise SystemExit(f"unknown mode {mode!r}")
    print(json.dumps(result))
