"""What every report script shares: the output folder, progress, numbers, tables, the command line.

* :func:`write_report` claims a report folder (:class:`flatctl.io.ReportFolder`: new, empty,
  or one this report wrote; locked while it runs) *before* the work starts and installs
  what the report function wrote into its staging folder at the end;
* :func:`json_number` (:func:`flatctl.io.json_number`, re-exported) is the one encoding of
  floats in every report's JSON (NaN -> null, +-inf -> "inf"/"-inf", so the files are strict JSON);
* :func:`table` renders a Markdown table;
* :func:`pole_text` prints computed poles or eigenvalues: each root once with its
  multiplicity, within the eigensolver's error (:func:`flatctl.linearization.group_roots`);
* :func:`report_options` gives every report command the same ``--out``, ``--quiet`` and
  ``--debug`` options, and :func:`run_command` turns an expected failure into one line
  (:mod:`flatctl.cli.errors`: exit 2 for bad input, 1 for a failed environment).

Committed reports carry no timings and no machine description, so regenerating one on any
machine leaves git clean; wall times are the business of ``reports/benchmarks/``.
"""

from __future__ import annotations

from collections.abc import Callable, Iterator, Sequence
from contextlib import AbstractContextManager, contextmanager
from pathlib import Path

import click

from flatctl.cli.errors import BadInput, guarded
from flatctl.io import OutputError, ReportFolder, json_number
from flatctl.linearization import group_roots

__all__ = [
    "ROOT",
    "default_out",
    "json_number",
    "pole_text",
    "report_options",
    "run_command",
    "table",
    "write_report",
]

#: The repository root (analysis/ is not installed: it always lives in the checkout).
ROOT = Path(__file__).resolve().parents[1]


def default_out(name: str) -> Path:
    """``reports/<name>`` of this checkout."""
    return ROOT / "reports" / name


def pole_text(values: Sequence[complex], digits: int = 3) -> str:
    """Poles or eigenvalues as a reader expects them: ``-10 ×4``, ``-0.5±3j``, ``-38.9, -12.1``.

    The computed values are grouped by :func:`flatctl.linearization.group_roots`: m values
    within 4 eps^(1/m) |lambda| of their mean are one m-fold root (the spread of an m-fold root
    computed in double precision is about 2 eps^(1/m) |lambda|), printed once with ``×m``; a
    complex root is printed with its conjugate as ``a±bj``; ``digits`` significant digits.
    Reports keep the raw values in their data files.
    """
    groups = group_roots(values)
    parts = []
    for g in groups:
        z = g.value
        if z.imag < 0 and any(
            h.value.imag > 0 and abs(h.value - z.conjugate()) <= max(g.tolerance, h.tolerance) for h in groups
        ):
            continue  # printed with its conjugate
        if z.imag == 0:
            txt = f"{z.real:.{digits}g}"
        elif z.imag > 0:
            txt = f"{z.real:.{digits}g}±{z.imag:.{digits}g}j"
        else:
            txt = f"{z.real:.{digits}g}{z.imag:+.{digits}g}j"
        parts.append(txt + (f" ×{g.multiplicity}" if g.multiplicity > 1 else ""))
    return ", ".join(parts)


def table(header: Sequence[str], rows: Sequence[Sequence[object]]) -> list[str]:
    """Lines of a Markdown table."""
    lines = ["| " + " | ".join(str(h) for h in header) + " |", "|" + "---|" * len(header)]
    lines += ["| " + " | ".join(str(c) for c in row) + " |" for row in rows]
    return lines


@contextmanager
def write_report(out: Path, kind: str) -> Iterator[Callable[[], AbstractContextManager[Path]]]:
    """Claim ``out`` for a ``kind`` report now; yield ``staging()`` to use when writing at the end.

    Usage::

        with write_report(out, "paper") as staging:
            run = expensive_work()
            with staging() as tmp:
                write_files(tmp)         # installed into out when the block ends
    """
    try:
        with ReportFolder.claim(out, kind) as folder:
            yield folder.staging
    except OutputError as exc:
        raise BadInput(str(exc)) from None


def report_options(default: str, quick_default: str | None = None) -> Callable:
    """``--out`` (default ``reports/<default>``; with ``--quick``, ``reports/<quick_default>``), ``--quiet``, ``--debug``."""

    def decorate(f: Callable) -> Callable:
        f = click.option("--debug", is_flag=True, help="Show the traceback of an error.")(f)
        f = click.option("--quiet", is_flag=True, help="No progress bar.")(f)
        text = f"Report folder [default: reports/{default}"
        text += f", or reports/{quick_default} with --quick]" if quick_default else "]"
        text += (
            ". Written only if new, empty, or holding this report (flatctl's marker file); "
            "only the report's own files are replaced."
        )
        return click.option("--out", type=click.Path(path_type=Path), default=None, help=text)(f)

    return decorate


def run_command(debug: bool, fn: Callable[[], object]) -> object:
    """Run ``fn``; an expected failure becomes one line (:func:`flatctl.cli.errors.guarded`)."""
    return guarded(debug, fn)
