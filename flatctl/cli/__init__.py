"""The ``flatctl`` command line (click).

Each subcommand lives in its own module of this package and exposes ``command``;
:data:`COMMANDS` lists them in the order ``flatctl --help`` shows.
"""

from __future__ import annotations

import importlib

import click

from .. import __version__

COMMANDS = ("params", "simulate", "reproduce", "poles", "minsnap", "saturation", "validate", "derive", "export")


@click.group(context_settings={"help_option_names": ["-h", "--help"], "max_content_width": 100})
@click.version_option(__version__, prog_name="flatctl")
def main() -> None:
    """flatctl: Euler-angle-free flatness-based quadcopter control (Snap and Mellinger)."""


for _name in COMMANDS:
    main.add_command(importlib.import_module(f"{__name__}.{_name}").command)
