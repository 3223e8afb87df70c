"""``python -m analysis REPORT [OPTIONS]``: regenerate a report under ``reports/``."""

from __future__ import annotations

import importlib
import os
import sys

import click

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
    if prog and argv and argv[0] in REPORTS:
        importlib.import_module(REPORTS[argv[0]]).command.main(argv[1:], prog_name=prog)
    else:
        main.main(argv, prog_name="python -m analysis")


if __name__ == "__main__":
    run(sys.argv[1:])
