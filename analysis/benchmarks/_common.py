"""Timing helpers and the benchmark report writer (one markdown + JSON file per benchmark)."""

from __future__ import annotations

import json
import os
import tempfile
import time
from collections.abc import Callable
from pathlib import Path

from flatctl.machine import machine

ROOT = Path(__file__).resolve().parents[2]
OUT = ROOT / "reports" / "benchmarks"


def pin_blas() -> None:
    """One BLAS thread (a threaded dense solve ran 5x slower on 2 cores)."""
    for var in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
        os.environ.setdefault(var, "1")


def best_of(fn: Callable[[], object], repeat: int = 5, number: int = 1) -> float:
    """Best wall time of ``number`` calls [s per call], over ``repeat`` rounds (after one warm-up)."""
    fn()
    best = float("inf")
    for _ in range(repeat):
        t0 = time.perf_counter()
        for _ in range(number):
            fn()
        best = min(best, (time.perf_counter() - t0) / number)
    return best


def write(
    name: str,
    title: str,
    command: str,
    table: list[list[str]],
    header: list[str],
    notes: list[str],
    data: dict,
    with_machine: bool = True,
) -> Path:
    """Write reports/benchmarks/<name>.md and <name>.json atomically.

    ``with_machine=False`` for a deterministic report (no timings): no machine description, so
    regenerating it on another machine leaves git clean.
    """
    OUT.mkdir(parents=True, exist_ok=True)
    info = machine() if with_machine else None
    lines = [f"# {title}", "", f"Measured by `{command}` (all figures from one run).", ""]
    if info is not None:
        lines += [
            f"Machine: {info['cpu']}, {info['cores']} cores; Python {info['python']}, numpy {info['numpy']}, "
            f"numba {info['numba']} ({info['numba_threads']} threads); "
            f"OPENBLAS_NUM_THREADS={info['OPENBLAS_NUM_THREADS']}.",
            "",
        ]
    lines += [
        "| " + " | ".join(header) + " |",
        "|" + "---|" * len(header),
    ]
    lines += ["| " + " | ".join(row) + " |" for row in table]
    lines += [""] + [f"- {n}" for n in notes] + [""]
    for suffix, text in (
        (".md", "\n".join(lines)),
        (".json", json.dumps({"machine": info, **data} if info else data, indent=2, sort_keys=True)),
    ):
        fd, tmp = tempfile.mkstemp(dir=OUT, prefix=".tmp-", suffix=suffix)
        with os.fdopen(fd, "w") as fh:
            fh.write(text + "\n")
        os.chmod(tmp, 0o644)
        os.replace(tmp, OUT / f"{name}{suffix}")
    print("\n".join(lines))
    return OUT / f"{name}.md"
