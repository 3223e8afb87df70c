"""Report verbs (``flatctl reproduce``, ``saturation``, ``validate``, ``poles report``): entry points to ``analysis/``.

The reports are rendered by the scripts in the checkout's ``analysis/`` folder (the library
computes, ``analysis/`` renders; flatctl never imports it).  A report verb runs
``python -m analysis VERB ARGS...`` in a subprocess with every option passed through
(``--help`` included), so the two spellings are one command.  analysis/ is not installed
with the package: these verbs need a source checkout, and say so otherwise.
"""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import click

__all__ = ["analysis_root", "report_verb"]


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
        env["FLATCTL_ANALYSIS_PROG"] = f"flatctl {name}"
        raise SystemExit(subprocess.call([sys.executable, "-m", "analysis", verb, *args], env=env))

    return command
