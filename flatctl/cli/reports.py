"""Report verbs (``flatctl reproduce``, ``saturation``, ``validate``, ``poles report``): entry points to ``analysis/``.

The reports are rendered by the scripts in the checkout's ``analysis/`` folder (the library
computes, ``analysis/`` renders; flatctl never imports it).  A report verb runs
``python -m analysis VERB ARGS...`` in a subprocess with every option passed through
(``--help`` included), so the two spellings are one command.  analysis/ is not installed
with the package: these verbs need a source checkout, and say so otherwise.

SIGTERM, SIGINT and SIGHUP sent to flatctl are passed on to the report process, and flatctl
waits for it and exits with its status: the report's own cleanup runs (its staging folder is
removed, its figure workers stopped, its folder's lock released; ``analysis/__main__.py``),
instead of a report process left running without its parent.  (Replacing flatctl by the
report process, ``os.execv``, would do the same outside Python, but would also replace a
Python program that calls :func:`flatctl.cli.main`.)
"""

from __future__ import annotations

import contextlib
import os
import signal
import subprocess
import sys
import threading
from collections.abc import Sequence
from pathlib import Path

import click

__all__ = ["analysis_root", "report_verb", "run_forwarding_signals"]

#: The signals passed on to the report process.
FORWARDED = tuple(getattr(signal, name) for name in ("SIGTERM", "SIGINT", "SIGHUP") if hasattr(signal, name))


def run_forwarding_signals(argv: Sequence[str], env: dict[str, str] | None = None) -> int:
    """Run ``argv``, pass :data:`FORWARDED` signals on to it, wait for it; its exit status.

    A child ended by a signal gives 128 + the signal's number (as a shell reports it).  The
    handlers are installed before the child starts (a signal in between is passed on once it
    has) and restored after; outside the main thread the child runs without forwarding.
    """
    pending: list[int] = []
    child: subprocess.Popen | None = None

    def forward(signum, frame) -> None:
        if child is None:
            pending.append(signum)
            return
        with contextlib.suppress(ProcessLookupError):
            child.send_signal(signum)

    previous = {}
    if threading.current_thread() is threading.main_thread():
        for sig in FORWARDED:
            previous[sig] = signal.signal(sig, forward)
    try:
        child = subprocess.Popen(list(argv), env=env)
        for sig in pending[:1]:
            forward(sig, None)
        code = child.wait()
    finally:
        for sig, old in previous.items():
            signal.signal(sig, signal.SIG_DFL if old is None else old)
    return code if code >= 0 else 128 - code


def analysis_root() -> Path | None:
    """The checkout holding ``analysis/`` beside this package, or None (an installed copy)."""
    root = Path(__file__).resolve().parents[2]
    return root if (root / "analysis" / "__main__.py").is_file() and (root / "pyproject.toml").is_file() else None


def report_verb(name: str, verb: str, summary: str) -> click.Command:
    """A click command ``name`` that runs ``python -m analysis VERB`` with the same arguments."""

    @click.command(
        name,
        context_settings={"ignore_unknown_options": True, "allow_extra_args": True, "help_option_names": []},
        add_help_option=False,
        help=f"{summary}  Same as `python -m analysis {verb}`; `flatctl {name} --help` lists the options.",
        short_help=summary,
    )
    @click.argument("args", nargs=-1, type=click.UNPROCESSED)
    def command(args: tuple[str, ...]) -> None:
        root = analysis_root()
        if root is None:
            raise click.UsageError(
                f"flatctl {name} renders a report with the scripts in a flatctl source checkout (analysis/), "
                "which this installation does not have; run it from a clone of the repository"
            )
        env = dict(os.environ)
        env["PYTHONPATH"] = os.pathsep.join([str(root), *filter(None, [env.get("PYTHONPATH")])])
        env["FLATCTL_ANALYSIS_PROG"] = click.get_current_context().command_path  # e.g. "flatctl poles report"
        raise SystemExit(run_forwarding_signals([sys.executable, "-m", "analysis", verb, *args], env=env))

    return command
