"""Start-up of the command line (issue 18): cold ``flatctl --help`` and ``flatctl simulate``, before and after.

``reports/benchmarks/startup.md``: the wall time of a fresh process running

* ``flatctl --help`` (lists the commands; imports no numba, numpy or python-control since issue 18),
* ``flatctl simulate`` (one helix with the default options: Snap, w = 0.5 rad/s, T = 10 s),
* ``flatctl simulate --controller mellinger`` (python-control places its poles: the import it costs),

on this tree ("after") and on the baseline revision ("before", ``--baseline REV``, default the revision
before issue 18) exported with ``git archive`` into a temporary folder (the repository is not touched).
Each command runs once per tree first (numba compiles into that tree's cache, Python writes its bytecode:
the figures are a warm cache, cold process), then the trees alternate, best of ``--repeat`` each.
The simulate outputs of the two trees are compared (identical text: same gains, same delta), and the
heavy modules each command imported are listed (``sys.modules`` at exit).

Run: python -m analysis.benchmarks.startup [--baseline REV] [--repeat K]
"""

from __future__ import annotations

import argparse
import json
import os
import resource
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from ._common import ROOT, pin_blas, write

pin_blas()

#: The revision before issue 18 (the merge of issue 17).
BASELINE = "5e44c95"
#: The commands timed, by name: arguments of ``flatctl``.
COMMANDS = {
    "flatctl --help": ["--help"],
    "flatctl simulate": ["simulate"],
    "flatctl simulate --controller mellinger": ["simulate", "--controller", "mellinger"],
}
#: Top-level packages whose import a command should not pay for unless it uses them.
HEAVY = ("numpy", "numba", "scipy.signal", "scipy.stats", "control", "matplotlib", "casadi", "sympy", "dask")

#: What a fresh process runs: the console script ``flatctl`` (``flatctl.cli:main``), and at exit the
#: heavy modules it imported on stderr's last line.
_SCRIPT = r"""
import atexit, json, sys
HEAVY = {heavy!r}
atexit.register(lambda: print(json.dumps(sorted(m for m in HEAVY if m in sys.modules)), file=sys.stderr))
from flatctl.cli import main
sys.argv[0] = "flatctl"
sys.exit(main())
"""


def _cpu() -> float:
    """CPU time [s] (user + system) of the finished child processes so far."""
    usage = resource.getrusage(resource.RUSAGE_CHILDREN)
    return usage.ru_utime + usage.ru_stime


def _run(tree: Path, args: list[str]) -> tuple[float, float, str, list[str]]:
    """Wall and CPU time [s] of one fresh process, its stdout and the heavy modules it imported."""
    env = {**os.environ, "PYTHONPATH": str(tree), "OPENBLAS_NUM_THREADS": "1"}
    code = _SCRIPT.format(heavy=HEAVY)
    c0, t0 = _cpu(), time.perf_counter()
    proc = subprocess.run([sys.executable, "-c", code, *args], cwd=tree, env=env, capture_output=True, text=True)
    wall, cpu = time.perf_counter() - t0, _cpu() - c0
    if proc.returncode != 0:
        raise RuntimeError(f"flatctl {' '.join(args)} failed in {tree}:\n{proc.stderr}")
    return wall, cpu, proc.stdout, json.loads(proc.stderr.strip().splitlines()[-1])


def export_tree(rev: str, dest: Path, paths: tuple[str, ...] = ("flatctl",)) -> Path:
    """``git archive REV PATHS`` extracted into ``dest`` (the repository and its worktree untouched).

    Parameters
    ----------
    rev : str
        A git revision of this repository.
    dest : Path
        An existing (empty) folder.
    paths : tuple of str
        The top-level folders and files to export.

    Returns
    -------
    Path
        ``dest``.
    """
    archive = subprocess.run(["git", "archive", rev, *paths], cwd=ROOT, check=True, capture_output=True).stdout
    subprocess.run(["tar", "-x", "-C", str(dest)], input=archive, check=True)
    return dest


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(
        prog="python -m analysis.benchmarks.startup",
        description=__doc__,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    parser.add_argument("--baseline", default=BASELINE, help=f"revision measured as 'before' (default {BASELINE})")
    parser.add_argument("--repeat", type=int, default=7, help="fresh processes per command and tree (default 7)")
    args = parser.parse_args(argv)
    if args.repeat < 1:
        parser.error("--repeat: must be >= 1")
    rev = subprocess.run(
        ["git", "rev-parse", "--short", args.baseline], cwd=ROOT, check=True, capture_output=True, text=True
    ).stdout.strip()
    load_before = os.getloadavg()
    with tempfile.TemporaryDirectory(prefix="flatctl-startup-") as tmp:
        trees = {"before": export_tree(rev, Path(tmp)), "after": ROOT}
        outputs, imported = {}, {}
        for name, cmd in COMMANDS.items():  # warm-up: numba cache and bytecode of each tree
            for label, tree in trees.items():
                _, _, outputs[name, label], imported[name, label] = _run(tree, cmd)
        times = {(name, label): [] for name in COMMANDS for label in trees}
        cpus = {(name, label): [] for name in COMMANDS for label in trees}
        for _ in range(args.repeat):
            for name, cmd in COMMANDS.items():
                for label, tree in trees.items():
                    wall, cpu, _, _ = _run(tree, cmd)
                    times[name, label].append(wall)
                    cpus[name, label].append(cpu)
    load_after = os.getloadavg()
    best = {key: min(v) for key, v in times.items()}
    best_cpu = {key: min(v) for key, v in cpus.items()}
    same = {name: outputs[name, "before"] == outputs[name, "after"] for name in COMMANDS if name != "flatctl --help"}
    rows = [
        [
            f"`{name}`",
            f"{best[name, 'before']:.3f}",
            f"{best[name, 'after']:.3f}",
            f"{best[name, 'after'] / best[name, 'before']:.2f}",
            f"{best_cpu[name, 'before']:.3f}",
            f"{best_cpu[name, 'after']:.3f}",
            ", ".join(imported[name, "before"]) or "-",
            ", ".join(imported[name, "after"]) or "-",
        ]
        for name in COMMANDS
    ]
    notes = [
        f"Before = revision {rev} (`git archive` into a temporary folder), after = this tree; fresh processes "
        f"(`python -c 'from flatctl.cli import main; main()' ARGS`, the console script's code), warm numba cache and "
        f"bytecode, the trees alternating, best of {args.repeat} each; wall time including interpreter start.",
        "Simulate outputs identical before and after (gains, realized poles, delta): "
        + ", ".join(f"`{n}` {'yes' if s else 'NO'}" for n, s in same.items())
        + ".",
        f"Load average (1, 5, 15 min) at start {', '.join(f'{x:.2f}' for x in load_before)}, at end "
        f"{', '.join(f'{x:.2f}' for x in load_after)} on {os.cpu_count()} cores (other jobs share the machine; "
        "best-of-k is the least disturbed run); CPU: user + system time of the process, less sensitive to the load.",
        "Imported: the heavy packages in `sys.modules` at exit of the command.",
    ]
    write(
        "startup",
        "Start-up: cold `flatctl --help` and `flatctl simulate` (issue 18)",
        "python -m analysis.benchmarks.startup",
        rows,
        [
            "command",
            "before [s]",
            "after [s]",
            "after / before",
            "CPU before [s]",
            "CPU after [s]",
            "imported before",
            "imported after",
        ],  # fmt: skip
        notes,
        {
            "baseline": rev,
            "repeat": args.repeat,
            "best_s": {f"{n}|{label}": best[n, label] for n in COMMANDS for label in trees},
            "all_s": {f"{n}|{label}": times[n, label] for n in COMMANDS for label in trees},
            "best_cpu_s": {f"{n}|{label}": best_cpu[n, label] for n in COMMANDS for label in trees},
            "imported": {f"{n}|{label}": imported[n, label] for n in COMMANDS for label in trees},
            "same_output": same,
            "load_average": {"start": list(load_before), "end": list(load_after)},
        },
    )


if __name__ == "__main__":
    main(sys.argv[1:])
