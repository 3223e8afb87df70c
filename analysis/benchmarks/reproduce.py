"""The main job (issue 18): wall time of ``flatctl reproduce``, warm and on a fresh clone, before and after.

``reports/benchmarks/reproduce.md``: the wall time of ``flatctl reproduce --quiet --out DIR`` (the paper's
report: 22 sweeps of 21 helix runs, linearizations, matched-bandwidth pairs, claims, 7 figures in PNG and
SVG) in a fresh process,

* **warm**: on this tree ("after") and on the baseline revision ("before", ``--baseline REV``, default the
  revision before issue 18, exported with ``git archive`` into a temporary folder), each run once first
  (numba's cache and Python's bytecode filled), then alternating, best of ``--repeat``;
* **first run**: on a fresh copy of each tree (no ``__pycache__``: numba compiles every kernel it uses,
  as on a fresh clone), alternating, best of ``--repeat-first``.

Every run writes into the same temporary path, so the reports of the two trees are compared byte for
byte (``results.json``, ``results.csv``, ``README.md``, every figure): the table says whether they are
identical.  ``NUMBA_CACHE_DIR`` is removed from the environment of the runs (a fresh clone caches into
its own ``__pycache__`` folders).

Run: python -m analysis.benchmarks.reproduce [--baseline REV] [--repeat K] [--repeat-first K]
"""

from __future__ import annotations

import argparse
import hashlib
import os
import resource
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from ._common import ROOT, pin_blas, write
from .startup import BASELINE, export_tree

pin_blas()

#: What the trees need to run ``flatctl reproduce`` (``analysis_root`` looks for pyproject.toml).
TREE = ("flatctl", "analysis", "pyproject.toml")

_SCRIPT = "import sys; from flatctl.cli import main; sys.argv[0] = 'flatctl'; sys.exit(main())"


def _digests(folder: Path) -> dict[str, str]:
    return {
        p.relative_to(folder).as_posix(): hashlib.sha256(p.read_bytes()).hexdigest()
        for p in sorted(folder.rglob("*"))
        if p.is_file() and not p.name.startswith(".")
    }


def _cpu() -> float:
    """CPU time [s] (user + system) of the finished child processes so far."""
    usage = resource.getrusage(resource.RUSAGE_CHILDREN)
    return usage.ru_utime + usage.ru_stime


def _run(tree: Path, out: Path) -> tuple[float, float, dict[str, str]]:
    """Wall and CPU time [s] of one ``flatctl reproduce`` (its processes), and the digests of what it wrote."""
    shutil.rmtree(out, ignore_errors=True)
    env = {k: v for k, v in os.environ.items() if k != "NUMBA_CACHE_DIR"}
    env.update(PYTHONPATH=str(tree), OPENBLAS_NUM_THREADS="1")
    c0, t0 = _cpu(), time.perf_counter()
    proc = subprocess.run(
        [sys.executable, "-c", _SCRIPT, "reproduce", "--quiet", "--out", str(out)],
        cwd=tree,
        env=env,
        capture_output=True,
        text=True,
    )
    wall, cpu = time.perf_counter() - t0, _cpu() - c0
    if proc.returncode != 0:
        raise RuntimeError(f"flatctl reproduce failed in {tree}:\n{proc.stdout}\n{proc.stderr}")
    return wall, cpu, _digests(out)


def _fresh_copy(source: str | Path, dest: Path) -> Path:
    """A tree without caches: ``git archive`` of a revision, or a copy of this tree without ``__pycache__``."""
    shutil.rmtree(dest, ignore_errors=True)
    dest.mkdir(parents=True)
    if isinstance(source, Path):
        for name in TREE:
            src = source / name
            if src.is_dir():
                shutil.copytree(src, dest / name, ignore=shutil.ignore_patterns("__pycache__"))
            else:
                shutil.copy2(src, dest / name)
        return dest
    return export_tree(source, dest, TREE)


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(
        prog="python -m analysis.benchmarks.reproduce",
        description=__doc__,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    parser.add_argument("--baseline", default=BASELINE, help=f"revision measured as 'before' (default {BASELINE})")
    parser.add_argument("--repeat", type=int, default=3, help="warm runs per tree (default 3)")
    parser.add_argument("--repeat-first", type=int, default=1, help="first runs per tree (default 1)")
    args = parser.parse_args(argv)
    if args.repeat < 1 or args.repeat_first < 1:
        parser.error("--repeat and --repeat-first: must be >= 1")
    rev = subprocess.run(
        ["git", "rev-parse", "--short", args.baseline], cwd=ROOT, check=True, capture_output=True, text=True
    ).stdout.strip()
    load_before = os.getloadavg()
    times: dict[str, list[float]] = {}
    cpus: dict[str, list[float]] = {}
    digests: dict[str, dict[str, str]] = {}
    with tempfile.TemporaryDirectory(prefix="flatctl-reproduce-") as tmp:
        tmp_path = Path(tmp)
        out = tmp_path / "paper"
        warm = {"before": _fresh_copy(rev, tmp_path / "before"), "after": ROOT}
        sources = {"before": rev, "after": ROOT}
        for label, tree in warm.items():  # fill the caches
            _, _, digests[label] = _run(tree, out)
        for _ in range(args.repeat):
            for label, tree in warm.items():
                wall, cpu, _ = _run(tree, out)
                times.setdefault(f"warm|{label}", []).append(wall)
                cpus.setdefault(f"warm|{label}", []).append(cpu)
        for _ in range(args.repeat_first):
            for label, source in sources.items():
                tree = _fresh_copy(source, tmp_path / f"fresh-{label}")
                wall, cpu, digests[f"fresh-{label}"] = _run(tree, out)
                times.setdefault(f"first|{label}", []).append(wall)
                cpus.setdefault(f"first|{label}", []).append(cpu)
                shutil.rmtree(tree, ignore_errors=True)
    load_after = os.getloadavg()
    best = {k: min(v) for k, v in times.items()}
    best_cpu = {k: min(v) for k, v in cpus.items()}
    differ = sorted(f for f in digests["before"] if digests["before"].get(f) != digests["after"].get(f))
    differ += sorted(set(digests["after"]) - set(digests["before"]))
    fresh_same = digests["fresh-after"] == digests["after"] and digests["fresh-before"] == digests["before"]
    rows = [
        [
            what,
            f"{best[f'{key}|before']:.2f}",
            f"{best[f'{key}|after']:.2f}",
            f"{best[f'{key}|after'] / best[f'{key}|before']:.2f}",
            f"{best_cpu[f'{key}|before']:.2f}",
            f"{best_cpu[f'{key}|after']:.2f}",
        ]
        for what, key in (("warm (caches filled)", "warm"), ("first run (fresh copy, empty numba cache)", "first"))
    ]
    notes = [
        f"Before = revision {rev} (`git archive` of {', '.join(TREE)}), after = this tree; `flatctl reproduce "
        f"--quiet --out TMP` in a fresh process, trees alternating; warm best of {args.repeat}, first run best of "
        f"{args.repeat_first} (a fresh copy each time).",
        "Reports of the two trees byte for byte (results.json, results.csv, README.md, every PNG and SVG): "
        + ("identical" if not differ else "DIFFERENT: " + ", ".join(differ))
        + f"; a fresh copy writes the same bytes as a warm tree: {'yes' if fresh_same else 'NO'}.",
        f"Load average (1, 5, 15 min) at start {', '.join(f'{x:.2f}' for x in load_before)}, at end "
        f"{', '.join(f'{x:.2f}' for x in load_after)} on {os.cpu_count()} cores (other jobs share the machine; "
        "best-of-k is the least disturbed run). CPU: user + system time of the run's processes (the figure "
        "workers included), less sensitive to the load than the wall time; wall < CPU when the figures are drawn "
        "on two cores.",
    ]
    write(
        "reproduce",
        "The main job: `flatctl reproduce`, warm and first run (issue 18)",
        "python -m analysis.benchmarks.reproduce",
        rows,
        ["run", "before [s]", "after [s]", "after / before", "CPU before [s]", "CPU after [s]"],
        notes,
        {
            "baseline": rev,
            "repeat": args.repeat,
            "repeat_first": args.repeat_first,
            "best_s": best,
            "all_s": times,
            "best_cpu_s": best_cpu,
            "all_cpu_s": cpus,
            "identical_reports": not differ,
            "different_files": differ,
            "fresh_copy_same_bytes": fresh_same,
            "load_average": {"start": list(load_before), "end": list(load_after)},
        },
    )


if __name__ == "__main__":
    main(sys.argv[1:])
