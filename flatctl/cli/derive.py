"""``flatctl derive``: regenerate flatctl/_generated/ and the derivation report."""

from __future__ import annotations

import importlib.util
import subprocess
import sys

import click

from ..extras import install_hint


@click.command("derive", context_settings={"ignore_unknown_options": True})
@click.argument("args", nargs=-1, type=click.UNPROCESSED)
def command(args) -> None:
    """Run the sympy derivations (python -m derivations ARGS...).

    Needs the `derive` extra (sympy).  Prints which
    generated files changed.
    """
    if importlib.util.find_spec("sympy") is None:
        raise click.UsageError(f"sympy is not installed; install the derive extra {install_hint('derive')}")
    if importlib.util.find_spec("derivations") is None:
        raise click.ClickException("the derivations package is not importable; run from a flatctl checkout")
    # a subprocess, not an import: flatctl itself never imports derivations/
    raise SystemExit(subprocess.call([sys.executable, "-m", "derivations", *args]))
