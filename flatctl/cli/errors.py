"""How every command of flatctl (and ``analysis/``) fails: one line, a stated exit status, no traceback.

* :class:`BadInput` — something the user gave is wrong (an option, a file, an output path):
  ``Error: <one line naming the parameter and what is allowed>``, exit status 2, raised
  before the work starts;
* :class:`EnvironmentFailure` — the environment failed (disk, network, a Dask scheduler, a
  missing compiler): one line, exit status 1;
* :func:`guarded` runs a command body and turns the library's typed errors into those two
  (``--debug`` shows the traceback as well).
"""

from __future__ import annotations

import sys
import traceback
from collections.abc import Callable
from typing import TypeVar

import click

from ..io import OutputError

__all__ = ["BadInput", "EnvironmentFailure", "debug_option", "guarded"]

T = TypeVar("T")


class BadInput(click.ClickException):
    """Bad input: one line naming the parameter and the allowed range, exit status 2."""

    exit_code = 2

    def show(self, file=None) -> None:
        click.echo(f"Error: {self.format_message()}", err=True, file=file)


class EnvironmentFailure(BadInput):
    """The environment failed (disk, network, scheduler, compiler): one line, exit status 1."""

    exit_code = 1


def _one_line(exc: BaseException) -> str:
    text = str(exc).strip()
    return text.splitlines()[0] if text else type(exc).__name__


def guarded(debug: bool, fn: Callable[[], T]) -> T:
    """Run ``fn``; bad input (ValueError, TypeError, OutputError) -> :class:`BadInput`, a failed
    environment (OSError, RuntimeError, ImportError, TimeoutError) -> :class:`EnvironmentFailure`."""
    try:
        return fn()
    except (click.ClickException, click.exceptions.Exit, click.Abort, KeyboardInterrupt):
        raise
    except (OutputError, ValueError, TypeError) as exc:
        if debug:
            traceback.print_exc(file=sys.stderr)
        raise BadInput(_one_line(exc)) from None
    except (OSError, RuntimeError, ImportError, TimeoutError) as exc:
        if debug:
            traceback.print_exc(file=sys.stderr)
        raise EnvironmentFailure(_one_line(exc)) from None


def debug_option(f: Callable) -> Callable:
    """``--debug``: show the traceback of an error."""
    return click.option("--debug", is_flag=True, help="Show the traceback of an error.")(f)
