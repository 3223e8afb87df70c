"""Minimum-snap solve time and memory (issues 7, 12, 18), before and after in one run.

* KKT path (``solve(MinSnapProblem(waypoints), Backend.KKT)``, end to end: problem set-up,
  constraints, assembly, factorization, solves, the result with its residual and cost) on
  random courses (seeded) of 10, 100 and 1000 waypoints, for this tree ("after") and for
  :data:`BASELINE` ("before", extracted with ``git archive``).  Each measurement runs in a
  fresh process (``minsnap_worker.py``); the two trees alternate for :data:`ROUNDS` rounds
  and the best time counts, so both see the same machine load.  Both trees' results are
  hashed: equal hashes mean bit-identical control points, costs and residuals.
* The split of this tree's KKT time: the SuperLU factorizations alone, the triangular solves
  with one refinement step, and the rest (set-up and result).
* The CasADi QP path (OSQP) at the same sizes and its agreement with the KKT solution, and a
  rotor-feasible solve (CasADi NLP, IPOPT) of a 10-segment zigzag.
* Instructions per end-to-end KKT solve of both trees (valgrind's callgrind, when installed):
  a count the machine's load does not move, unlike the wall times.
* Memory: peak resident memory of ``flatctl minsnap FILE`` (read, solve, the dense rotor
  check) in a fresh process on waypoint files of 10, 1 000, 10 000 and 100 000 rows, and the
  bytes each extra waypoint costs between sizes; the baseline only up to
  :data:`BASELINE_MEMORY_MAX` rows (an older baseline needs up to ~100 kB per waypoint: 11 GB
  at 100 000; the report estimates a skipped size from the baseline's measured bytes per waypoint).

Run: OPENBLAS_NUM_THREADS=1 python -m analysis.benchmarks.minsnap [--baseline REV]
"""

from __future__ import annotations

from ._common import ROOT, best_of, pin_blas, write

pin_blas()

import argparse  # noqa: E402
import io  # noqa: E402
import json  # noqa: E402
import os  # noqa: E402
import re  # noqa: E402
import shutil  # noqa: E402
import subprocess  # noqa: E402
import sys  # noqa: E402
import tarfile  # noqa: E402
import tempfile  # noqa: E402
import time  # noqa: E402
from pathlib import Path  # noqa: E402

import numpy as np  # noqa: E402

from flatctl.trajectories import (  # noqa: E402
    Backend,
    FeasibilityLimits,
    MinSnapProblem,
    QPSolver,
    Waypoints,
    check_feasibility,  # noqa: E402
)
from flatctl.trajectories.minsnap import solve  # noqa: E402
from flatctl.trajectories.minsnap.kkt import JOINT_MAX_SEGMENTS  # noqa: E402

from .minsnap_worker import course, write_course_csv  # noqa: E402

#: The "before" tree: main at the start of the small-problem set-up work (issue 18, second round).
BASELINE = "5e44c95"
WAYPOINTS = (10, 100, 1000)
MEMORY_WAYPOINTS = (1000, 10_000, 100_000)
BASELINE_MEMORY_MAX = 10_000
MEMORY_REFERENCE = 10  # waypoints of the smallest run (the command's fixed memory)
ROUNDS = 5
#: Sizes and solves (per size: INSTRUCTION_CALLS // waypoints) of the instruction counts.
INSTRUCTION_WAYPOINTS = (10, 100)
INSTRUCTION_CALLS = 2000
REPEAT = 7
WORKER = Path(__file__).with_name("minsnap_worker.py")


def extract(rev: str, into: Path) -> Path:
    """The ``flatctl`` package of git revision ``rev`` in a folder (for PYTHONPATH)."""
    data = subprocess.run(
        ["git", "-C", str(ROOT), "archive", "--format=tar", rev, "flatctl"], check=True, capture_output=True
    ).stdout
    with tarfile.open(fileobj=io.BytesIO(data)) as tar:
        tar.extractall(into, filter="data")
    return into


def worker(tree: Path, *args: str) -> dict:
    env = dict(os.environ, PYTHONPATH=str(tree), OPENBLAS_NUM_THREADS="1")
    out = subprocess.run([sys.executable, str(WORKER), *args], env=env, check=True, capture_output=True, text=True)
    return json.loads(out.stdout.strip().splitlines()[-1])


def zigzag(M: int = 10, T: float = 0.95) -> Waypoints:
    """An aggressive 10-segment zigzag: 2 m forward and 2 m sideways per segment."""
    i = np.arange(M + 1)
    pos = np.stack([2.0 * i, np.where(i % 2 == 1, 1.0, -1.0) * (i > 0) * (i < M), 1.0 + 0.5 * (i % 3)], 1)
    return Waypoints(pos, times=T * i)


def timings(after: Path, before: Path) -> dict:
    sizes = ",".join(map(str, WAYPOINTS))
    runs: dict[str, list[dict]] = {"after": [], "before": []}
    for _ in range(ROUNDS):
        runs["after"].append(worker(after, "timing", sizes, str(REPEAT)))
        runs["before"].append(worker(before, "timing", sizes, str(REPEAT)))
    out = {}
    for which, rounds in runs.items():
        out[which] = {}
        for P in map(str, WAYPOINTS):
            rows = [r[P] for r in rounds]
            out[which][P] = {k: min(r[k] for r in rows) for k in rows[0] if k.endswith("_s")}
            digests = {r["result_sha256"] for r in rows}
            if len(digests) != 1:
                raise RuntimeError(f"{which}: the {P}-waypoint result differs between runs")
            out[which][P]["result_sha256"] = digests.pop()
            if "factorizations" in rows[0]:
                out[which][P]["factorizations"] = rows[0]["factorizations"]
    return out


def instruction_counts(tree: Path, folder: Path) -> dict | None:
    """Instructions per end-to-end KKT solve (valgrind callgrind) per number of waypoints; None without valgrind."""
    if shutil.which("valgrind") is None or shutil.which("callgrind_control") is None:
        return None
    out_file = folder / f"callgrind-{tree.name}.out"
    env = dict(os.environ, PYTHONPATH=str(tree), OPENBLAS_NUM_THREADS="1")
    cmd = ["valgrind", "--tool=callgrind", "--instr-atstart=no", f"--callgrind-out-file={out_file}"]
    cmd += [
        sys.executable,
        str(WORKER),
        "instructions",
        ",".join(map(str, INSTRUCTION_WAYPOINTS)),
        str(INSTRUCTION_CALLS),
    ]
    subprocess.run(cmd, env=env, check=True, capture_output=True)
    out = {}
    for dump in folder.glob(f"{out_file.name}.*"):
        text = dump.read_text()
        name = re.search(r"^desc: Trigger: .*dump wp(\d+)-(\d+)\s*$", text, re.M)
        total = re.search(r"^totals: (\d+)", text, re.M)
        if name and total:
            out[name.group(1)] = int(total.group(1)) / int(name.group(2))
    return out


def peak_memory(tree: Path, folder: Path, n_waypoints: int) -> int:
    """Peak resident memory [kB] of ``flatctl minsnap`` on a file of ``n_waypoints`` rows."""
    path = folder / f"course-{n_waypoints}.csv"
    if not path.exists():
        write_course_csv(str(path), n_waypoints)
    return int(worker(tree, "memory", str(path))["peak_rss_kB"])


def memory(after: Path, before: Path, folder: Path) -> dict:
    """Peak memory per file size, and the bytes each extra waypoint costs between consecutive sizes."""
    out: dict[str, dict] = {}
    for which, tree, sizes in (
        ("after", after, MEMORY_WAYPOINTS),
        ("before", before, [P for P in MEMORY_WAYPOINTS if P <= BASELINE_MEMORY_MAX]),
    ):
        ref = peak_memory(tree, folder, MEMORY_REFERENCE)
        peaks = {P: peak_memory(tree, folder, P) for P in sizes}
        out[which] = {"peak_kB": {str(MEMORY_REFERENCE): ref, **{str(P): v for P, v in peaks.items()}}}
        out[which]["bytes_per_waypoint"] = {
            f"{a}-{b}": (peaks[b] - peaks[a]) * 1024 / (b - a) for a, b in zip(sizes[:-1], sizes[1:], strict=True)
        }
    return out


def casadi_rows() -> dict:
    out = {}
    for P in WAYPOINTS:
        wp = course(P - 1)
        kkt = solve(MinSnapProblem(wp), Backend.KKT)
        qp = solve(MinSnapProblem(wp), Backend.CASADI_QP, QPSolver.OSQP)
        out[str(P)] = {
            "casadi_qp_s": best_of(lambda wp=wp: solve(MinSnapProblem(wp), Backend.CASADI_QP, QPSolver.OSQP), repeat=3),
            "cost_rel_diff": abs(qp.cost - kkt.cost) / kkt.cost,
            "coef_rel_diff": float(
                np.max(np.abs(qp.control_points - kkt.control_points)) / np.max(np.abs(kkt.control_points))
            ),
            "unknowns": 4 * (P - 1) * (kkt.problem.degree + 1),
        }
    return out


def feasible_zigzag() -> dict:
    wp = zigzag()
    free = solve(MinSnapProblem(wp), Backend.KKT)
    free_check = check_feasibility(free.trajectory, FeasibilityLimits(margin=0.0, heading_margin=0.0))
    walls = []
    for _ in range(3):
        t0 = time.perf_counter()
        feas = solve(MinSnapProblem(wp, feasibility=FeasibilityLimits()))
        walls.append(time.perf_counter() - t0)
    return {
        "wall_s": min(walls),
        "iterations": feas.iterations,
        "refinements": feas.refinements,
        "constraint_points": feas.constraint_points,
        "unconstrained_rotor_speeds": [free_check.s_min, free_check.s_max],
        "feasible_rotor_speeds": [feas.feasibility.s_min, feas.feasibility.s_max],
        "dense_check_ok": feas.feasibility.ok,
    }


def _estimate_kB(mem: dict, P: int) -> float:
    """Peak memory [kB] at P waypoints extrapolated from the largest size run, at its last bytes per waypoint."""
    sizes = sorted(int(k) for k in mem["peak_kB"])
    last = list(mem["bytes_per_waypoint"].values())[-1]
    return mem["peak_kB"][str(sizes[-1])] + last * (P - sizes[-1]) / 1024


def _kb(x: float) -> str:
    return f"{x / 1024:.1f} kB"


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(prog="python -m analysis.benchmarks.minsnap", description=__doc__.split("\n")[0])
    parser.add_argument("--baseline", default=BASELINE, help=f"git revision of the 'before' tree (default {BASELINE})")
    args = parser.parse_args(argv)
    load_start = os.getloadavg()
    with tempfile.TemporaryDirectory(prefix="flatctl-minsnap-bench-") as tmp:
        before = extract(args.baseline, Path(tmp) / "before")
        after = ROOT
        times = timings(after, before)
        counts = {"after": instruction_counts(after, Path(tmp)), "before": instruction_counts(before, Path(tmp))}
        mem = memory(after, before, Path(tmp))
    qp = casadi_rows()
    feas = feasible_zigzag()
    load_end = os.getloadavg()

    rows = []
    identical = {}
    for P in map(str, WAYPOINTS):
        a, b, c = times["after"][P], times["before"][P], qp[P]
        identical[P] = a["result_sha256"] == b["result_sha256"]
        rest = a["end_to_end_s"] - a["factorization_s"] - a["solves_s"]
        rows.append(
            [
                P,
                str(c["unknowns"]),
                f"{b['end_to_end_s'] * 1e3:.3f}",
                f"{a['end_to_end_s'] * 1e3:.3f}",
                f"{b['end_to_end_s'] / a['end_to_end_s']:.2f}",
                f"{rest * 1e3:.3f}",
                f"{a['factorization_s'] * 1e3:.3f}",
                f"{a['solves_s'] * 1e3:.3f}",
                "yes" if identical[P] else "NO",
                f"{c['casadi_qp_s'] * 1e3:.1f}",
                f"{c['cost_rel_diff']:.1e}",
                f"{c['coef_rel_diff']:.1e}",
            ]
        )
    header = [
        "waypoints",
        "unknowns",
        "KKT before [ms]",
        "KKT after [ms]",
        "speed-up",
        "after: set-up and result [ms]",
        "after: factorizations [ms]",
        "after: solves [ms]",
        "bit-identical",
        "CasADi QP [ms]",
        "QP cost rel. diff",
        "QP coef. rel. diff",
    ]
    ma, mb = mem["after"], mem["before"]
    skipped = [P for P in MEMORY_WAYPOINTS if str(P) not in mb["peak_kB"]]
    first = f"{MEMORY_WAYPOINTS[0]}-{MEMORY_WAYPOINTS[1]}"
    last = f"{MEMORY_WAYPOINTS[-2]}-{MEMORY_WAYPOINTS[-1]}"
    notes = [
        f"Before: git revision {args.baseline}; after: this tree.  KKT end to end: `solve(MinSnapProblem(waypoints), "
        f"Backend.KKT)` for x, y, z and yaw (degree 7, continuity up to snap, rest at both ends), best of "
        f"{ROUNDS} x {REPEAT} rounds in fresh processes, the two trees alternating.  Bit-identical: the SHA-256 of "
        "the control points, costs and equality residual agree between the trees.",
        "Split of the after time: factorizations = the SuperLU factorizations alone (x, y, z share one KKT matrix, yaw "
        f"has its own; up to {JOINT_MAX_SEGMENTS} segments both are factored as one block-diagonal matrix), solves = "
        "the triangular solves with one refinement step, set-up and result = the rest (problem, constraints, KKT "
        "assembly, trajectory, residual, cost).",
        f"Targets (issue 18): 10 waypoints <= 0.5 ms by KKT, 100 unchanged or better.  Machine load (1-minute "
        f"average) {load_start[0]:.2f} at the start, {load_end[0]:.2f} at the end.",
        "Memory of `flatctl minsnap FILE` (read, KKT solve, dense rotor check at 120 points per segment; peak "
        "resident memory of a fresh process): after "
        + ", ".join(f"{int(P):,} rows {v / 1024:.0f} MB" for P, v in ma["peak_kB"].items())
        + "; before "
        + ", ".join(f"{int(P):,} rows {v / 1024:.0f} MB" for P, v in mb["peak_kB"].items())
        + (
            f" ({', '.join(f'{P:,}' for P in skipped)} rows not run: about "
            + ", ".join(f"{_estimate_kB(mb, P) / 1024**2:.1f} GB" for P in skipped)
            + " at its bytes per waypoint)"
            if skipped
            else ""
        )
        + f".  Bytes per extra waypoint from {MEMORY_WAYPOINTS[0]:,} to {MEMORY_WAYPOINTS[1]:,} rows: before "
        f"{_kb(mb['bytes_per_waypoint'][first])}, after {_kb(ma['bytes_per_waypoint'][first])}; after, from "
        f"{MEMORY_WAYPOINTS[-2]:,} to {MEMORY_WAYPOINTS[-1]:,} rows: {_kb(ma['bytes_per_waypoint'][last])}.",
        f"Rotor-feasible solve, 10 segments (zigzag, 0.95 s per 2.2 m segment; unconstrained rotor speeds "
        f"{feas['unconstrained_rotor_speeds'][0]:.0f}..{feas['unconstrained_rotor_speeds'][1]:.0f} rad/s, feasible "
        f"{feas['feasible_rotor_speeds'][0]:.0f}..{feas['feasible_rotor_speeds'][1]:.0f} rad/s, margin 5 %): "
        f"{feas['wall_s']:.2f} s wall (best of 3), {feas['iterations']} IPOPT iterations, {feas['refinements']} "
        f"refinement(s), {feas['constraint_points']} constraint points; dense re-check "
        f"{'passes' if feas['dense_check_ok'] else 'FAILS'}.",
        "CasADi QP: `Backend.CASADI_QP` with OSQP (polishing on), the conic solver built on every call, best of 3.",
    ]
    if counts["after"] and counts["before"]:
        notes.insert(
            3,
            "Instructions per end-to-end KKT solve (valgrind callgrind, independent of the machine's load; "
            f"{INSTRUCTION_CALLS} / waypoints solves after a warm-up): "
            + "; ".join(
                f"{P} waypoints before {counts['before'][str(P)] / 1e6:.2f} M, after {counts['after'][str(P)] / 1e6:.2f} M"
                f" ({counts['before'][str(P)] / counts['after'][str(P)]:.2f}x fewer)"
                for P in INSTRUCTION_WAYPOINTS
            )
            + ".",
        )
    data = {
        "baseline": args.baseline,
        "kkt": times,
        "bit_identical": identical,
        "memory": mem,
        "instructions_per_solve": counts,
        "casadi_qp": qp,
        "feasible_10_segments": feas,
        "load_average_1min": {"start": load_start[0], "end": load_end[0]},
    }
    write(
        "minsnap",
        "Minimum-snap solve time and memory",
        "OPENBLAS_NUM_THREADS=1 python -m analysis.benchmarks.minsnap",
        rows,
        header,
        notes,
        data,
    )


if __name__ == "__main__":
    from analysis.benchmarks._common import parse_command_line

    parse_command_line("analysis.benchmarks.minsnap", __doc__)
    main()
