"""``flatctl export c``: the generated C controllers, for a flight-controller build."""

from __future__ import annotations

from pathlib import Path

import click


@click.group("export")
def command() -> None:
    """Export the generated controllers (C99 for a flight controller)."""


@command.command("c")
@click.option(
    "--out",
    type=click.Path(file_okay=True, dir_okay=True, path_type=Path),
    required=True,
    help="Folder to write: new, empty, or holding a previous flatctl export (other files are left alone).",
)
@click.option(
    "--controller",
    "controllers",
    type=click.Choice(["snap", "mellinger", "lee"]),
    multiple=True,
    help="Controller(s) to export (repeatable; default: all three).",
)
@click.option(
    "--check/--no-check",
    default=False,
    show_default=True,
    help="Compile the exported sources with the system compiler (-std=c99 -Wall -Wextra -Werror -pedantic "
    "-Wdouble-promotion), in double and in float (-DFLATCTL_USE_FLOAT).",
)
def c(out: Path, controllers: tuple[str, ...], check: bool) -> None:
    """Write a header and a source per controller, the common header and a README (how to build them
    into a flight controller, e.g. a Crazyflie out-of-tree controller)."""
    from ..export import CONTROLLERS, CompilerError, OutputError, export_c
    from ..export.compiler import check_compiles, find_compiler
    from ..export.sources import check_destination

    chosen = tuple(dict.fromkeys(controllers)) or CONTROLLERS
    try:
        check_destination(out)
        if check:
            find_compiler()
    except OutputError as exc:
        raise click.UsageError(str(exc)) from None
    except CompilerError as exc:
        raise click.UsageError(f"--check: {exc}") from None
    try:
        written = export_c(out, chosen)
    except OutputError as exc:
        raise click.UsageError(str(exc)) from None
    click.echo(f"exported {', '.join(chosen)} to {out} ({len(written)} files: {', '.join(p.name for p in written)})")
    if check:
        files = [p.name for p in written if p.suffix == ".c"]
        for precision, defines in (("double", ()), ("float", ("-DFLATCTL_USE_FLOAT",))):
            try:
                check_compiles(out, files, defines)
            except CompilerError as exc:
                raise click.ClickException(str(exc)) from exc
            click.echo(f"compiles   : {', '.join(files)} in {precision} (-std=c99 -Wall -Wextra -Werror -pedantic)")
