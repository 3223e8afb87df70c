"""``flatctl reproduce``: the paper's experiment, every figure, the report (reports/paper/)."""

from __future__ import annotations

from pathlib import Path

import click

from ._options import PLANTS, plant_option


@click.command("reproduce")
@click.option(
    "--out",
    type=click.Path(file_okay=False, path_type=Path),
    default=Path("reports/paper"),
    show_default=True,
    help="Report folder (replaced whole when the run completes).",
)
@click.option("--quick", is_flag=True, help="A few helix speeds (0, 0.5, 1, 1.5) instead of the paper's 21.")
@click.option(
    "--yaw",
    type=click.Choice(["constant", "tangent"]),
    default="constant",
    show_default=True,
    help="Helix yaw reference: psi_T = 0, or facing the direction of travel.",
)
@click.option(
    "--max-error",
    type=float,
    default=2.0,
    show_default=True,
    help="Divergence threshold on |r - r_T| [m] (a run beyond it has broken).",
)
@plant_option
def command(out: Path, quick: bool, yaw: str, max_error: float, plant_name: str) -> None:
    """Reproduce the paper: helix sweep, breaking points, figures and the claims table."""
    import dataclasses

    from rich.console import Console
    from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeElapsedColumn

    from ..experiments.paper import PaperExperiment, paper_configurations
    from ..experiments.paper_report import reproduce
    from ..simulation import DivergenceCriteria, SimConfig
    from ..trajectories import ConstantYaw, TangentYaw

    base = PaperExperiment.quick() if quick else PaperExperiment()
    try:
        config = SimConfig(
            plant=PLANTS[plant_name](), divergence=DivergenceCriteria(max_position_error=max_error), record=True
        )
    except ValueError as exc:
        raise click.BadParameter(str(exc)) from exc
    experiment = dataclasses.replace(base, config=config, yaw=TangentYaw() if yaw == "tangent" else ConstantYaw())
    n_steps = 2 * len(paper_configurations()) + 1
    cmd = "flatctl reproduce" + (" --quick" if quick else "")
    cmd += f" --out {out}" if out != Path("reports/paper") else ""
    cmd += f" --plant {plant_name}" if plant_name != "builtin" else ""
    cmd += f" --yaw {yaw}" if yaw != "constant" else ""
    cmd += f" --max-error {max_error:g}" if max_error != 2.0 else ""
    console = Console()
    with Progress(
        TextColumn("{task.description}"),
        BarColumn(),
        MofNCompleteColumn(),
        TimeElapsedColumn(),
        console=console,
        transient=False,
    ) as bar:
        task = bar.add_task(
            f"{len(experiment.omegas)} helix speeds x {len(paper_configurations())} configurations", total=n_steps
        )

        def step(what: str) -> None:
            bar.update(task, advance=1, description=f"done: {what}")

        summary = reproduce(out, experiment, command=cmd, progress=step)
    for c in summary.claims:
        console.print(f"claim {c.number}: [bold]{c.verdict}[/bold] — {c.claim}")
    console.print(f"report: {summary.out_dir / 'README.md'} ({summary.seconds:.1f} s)")
