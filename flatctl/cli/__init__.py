"""The ``flatctl`` command line (click).

Each subcommand lives in its own module of this package and exposes ``command``;
:data:`COMMANDS` lists them in the order ``flatctl --help`` shows, with the one-line help that
``flatctl --help`` prints.  A subcommand's module is imported only when that command runs (or its
own ``--help`` is asked for): ``flatctl --help`` imports click alone
(``tests/test_startup.py`` checks that each line here is the command's own short help).
"""

from __future__ import annotations

import importlib

import click

from .. import __version__

#: Subcommand -> its one-line help (the first sentence of its docstring, as click shortens it).
COMMANDS = {
    "params": "Print the quadcopter parameters (paper Table I, s_max) and derived figures.",
    "simulate": "Fly the paper's helix with one controller; print the max tracking error delta.",
    "reproduce": "Reproduce the paper: helix sweep, breaking points, figures, claims.",
    "poles": "Linearized loops, pole-placement studies and the cascade-hypothesis report.",
    "minsnap": "Minimum-snap reference through the waypoints in WAYPOINTS (CSV); print it, fly it, plot it.",
    "saturation": "Breaking point against s_max, allocation and rotor kind.",
    "validate": "Validate flatctl's plant against MuJoCo (the mujoco extra).",
    "derive": "Run the sympy derivations (python -m derivations ARGS...).",
    "export": "Export the generated controllers (C99 for a flight controller).",
}


class _LazyGroup(click.Group):
    """A group whose subcommands are imported when used; its help lists :data:`COMMANDS`."""

    def list_commands(self, ctx: click.Context) -> list[str]:
        return list(COMMANDS)

    def get_command(self, ctx: click.Context, cmd_name: str) -> click.Command | None:
        if cmd_name not in COMMANDS:
            return None
        return importlib.import_module(f"{__name__}.{cmd_name}").command

    def format_commands(self, ctx: click.Context, formatter: click.HelpFormatter) -> None:
        with formatter.section("Commands"):
            formatter.write_dl(list(COMMANDS.items()))


@click.group(cls=_LazyGroup, context_settings={"help_option_names": ["-h", "--help"], "max_content_width": 100})
@click.version_option(__version__, prog_name="flatctl")
def main() -> None:
    """flatctl: Euler-angle-free flatness-based quadcopter control (Snap and Mellinger)."""
