"""``flatctl params``: the parameter set, units and derived figures."""

from __future__ import annotations

import json

import click

from .options import build_params, params_options


@click.command("params")
@params_options
@click.option("--json", "as_json", is_flag=True, help="Print as JSON.")
def command(s_max, thrust_to_weight, bidirectional, as_json) -> None:
    """Print the quadcopter parameters (paper Table I, s_max) and derived figures."""
    params = build_params(s_max, thrust_to_weight, bidirectional)
    rows = params.describe()
    if as_json:
        click.echo(
            json.dumps({sym: {"value": val, "unit": unit, "meaning": what} for sym, val, unit, what in rows}, indent=2)
        )
        return
    from rich.console import Console
    from rich.table import Table

    table = Table(title="flatctl quadcopter parameters (Table I of the paper; s_max is flatctl's choice)")
    for col in ("symbol", "value", "unit", "meaning"):
        table.add_column(col)
    for row in rows:
        table.add_row(*row)
    Console().print(table)
