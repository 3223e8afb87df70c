"""``python -m analysis REPORT [OPTIONS]``: regenerate a report under ``reports/``.

A report stopped by SIGTERM, SIGHUP or SIGINT (Ctrl-C, or passed on by ``flatctl reproduce``
and the other report verbs) cleans up as on any failure: the first such signal raises in the
main thread (:class:`Stopped`, or KeyboardInterrupt for SIGINT), so the report's staging
folder is removed, its forked figure workers are stopped and its folder's lock is released;
the report folder keeps its previous content (:meth:`flatctl.io.ReportFolder.install` holds
the signals while it renames the new files into place).  Further signals are ignored while the
cleanup runs (Ctrl-C reaches flatctl and the report at once); SIGKILL still ends it at once.
"""

from __future__ import annotations

import importlib
import os
import signal
import sys

import click

#: The signals that stop a report cleanly.
STOP_SIGNALS = tuple(getattr(signal, name) for name in ("SIGTERM", "SIGINT", "SIGHUP") if hasattr(signal, name))


class Stopped(SystemExit):
    """The report was stopped by a signal (exit status 128 + its number)."""

    def __init__(self, signum: int) -> None:
        super().__init__(128 + signum)
        self.signum = signum


def stop_cleanly_on_signals() -> None:
    """Turn the first :data:`STOP_SIGNALS` signal into an exception in this process's main thread.

    A process forked from this one (a figure worker) keeps the default action: it ends at once.
    """
    main_pid = os.getpid()

    def stop(signum, frame) -> None:
        if os.getpid() != main_pid:
            signal.signal(signum, signal.SIG_DFL)
            os.kill(os.getpid(), signum)
            return
        for sig in STOP_SIGNALS:
            signal.signal(sig, signal.SIG_IGN)  # the cleanup runs to its end
        if signum == signal.SIGINT:
            raise KeyboardInterrupt
        raise Stopped(signum)

    for sig in STOP_SIGNALS:
        signal.signal(sig, stop)


#: Report name -> module of analysis/ that defines its ``command``.
REPORTS = {
    "paper": "analysis.paper",
    "poles": "analysis.poles",
    "saturation": "analysis.saturation",
    "validation": "analysis.validation",
    "minsnap": "analysis.minsnap",
    "robustness": "analysis.robustness",
    "rotorpy": "analysis.rotorpy",
}


class _Reports(click.Group):
    def list_commands(self, ctx):
        return [*REPORTS, "all"]

    def get_command(self, ctx, name):
        if name == "all":
            return _all
        if name not in REPORTS:
            return None
        return importlib.import_module(REPORTS[name]).command


@click.group(cls=_Reports, context_settings={"help_option_names": ["-h", "--help"], "max_content_width": 100})
def main() -> None:
    """Regenerate flatctl's reports (each is written only into its own folder under reports/)."""


@click.command("all")
@click.option("--quiet", is_flag=True, help="No progress bars.")
@click.pass_context
def _all(ctx: click.Context, quiet: bool) -> None:
    """Every report with its defaults, one after the other (validation needs the mujoco extra)."""
    for name in REPORTS:
        click.echo(f"== {name}")
        command = importlib.import_module(REPORTS[name]).command
        command.main(["--quiet"] if quiet else [], prog_name=f"python -m analysis {name}", standalone_mode=False)


def run(argv: list[str]) -> None:
    """Entry point; a flatctl report verb sets FLATCTL_ANALYSIS_PROG so usage lines name it."""
    prog = os.environ.pop("FLATCTL_ANALYSIS_PROG", None)
    stop_cleanly_on_signals()
    try:
        if prog and argv and argv[0] in REPORTS:
            importlib.import_module(REPORTS[argv[0]]).command.main(argv[1:], prog_name=prog)
        else:
            main.main(argv, prog_name="python -m analysis")
    except Stopped as exc:
        name = signal.Signals(exc.signum).name
        click.echo(f"Error: stopped by {name}; a report is written whole or not at all", err=True)
        raise


if __name__ == "__main__":
    run(sys.argv[1:])
