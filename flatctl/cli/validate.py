"""``flatctl validate``: the paper's sweep on flatctl's plant and on MuJoCo, compared (reports/validation/)."""

from __future__ import annotations

from pathlib import Path

import click


def _config_keys() -> list[str]:
    from ..experiments.paper import paper_configurations

    return [c.key for c in paper_configurations()]


@click.command("validate")
@click.option(
    "--out",
    type=click.Path(file_okay=False, path_type=Path),
    default=Path("reports/validation"),
    show_default=True,
    help="Report folder (replaced whole when the run completes).",
)
@click.option("--quick", is_flag=True, help="A few helix speeds (0, 0.5, 1, 1.5) instead of the paper's 21.")
@click.option(
    "--config",
    "configs",
    multiple=True,
    metavar="KEY",
    help="Fly only this configuration (repeatable; keys as in reports/paper, e.g. snap-corrected). Default: all.",
)
@click.option("--no-euler", is_flag=True, help="Skip the sweep with MuJoCo's default (semi-implicit Euler) integrator.")
def command(out: Path, quick: bool, configs: tuple[str, ...], no_euler: bool) -> None:
    """Validate flatctl's plant against MuJoCo: delta and breaking points on both, integration-error budget.

    Needs the optional extra: pip install "flatctl[mujoco]".
    """
    import dataclasses

    from rich.console import Console
    from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeElapsedColumn

    from ..plants.mujoco import mujoco_available

    if not mujoco_available():
        raise click.UsageError('flatctl validate needs MuJoCo: pip install "flatctl[mujoco]"')
    known = _config_keys()
    bad = [k for k in configs if k not in known]
    if bad:
        raise click.BadParameter(f"unknown configuration(s) {bad}; choose from {known}", param_hint="--config")

    from ..experiments.validation import ValidationExperiment, validate

    base = ValidationExperiment.quick() if quick else ValidationExperiment()
    experiment = dataclasses.replace(base, configurations=tuple(configs) or None, euler=not no_euler)
    n_steps = len(experiment.selected()) * len(experiment.plants()) + 2
    cmd = (
        "flatctl validate"
        + (" --quick" if quick else "")
        + "".join(f" --config {k}" for k in configs)
        + (" --no-euler" if no_euler else "")
        + (f" --out {out}" if out != Path("reports/validation") else "")
    )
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
            f"{len(experiment.omegas)} helix speeds x {len(experiment.selected())} configurations "
            f"x {len(experiment.plants())} plants",
            total=n_steps,
        )

        def step(what: str) -> None:
            bar.update(task, advance=1, description=f"done: {what}")

        summary = validate(out, experiment, command=cmd, progress=step)
    h = summary.headline
    console.print(
        f"largest relative difference in delta below the breaking points: [bold]{h.max_rel_diff:.2e}[/bold] "
        f"({h.max_rel_diff_at[0]}, w = {h.max_rel_diff_at[1]:g}); {h.n_outside_tolerance} of "
        f"{h.n_compared} runs outside the integration tolerance"
    )
    console.print(f"breaking points within one w step: [bold]{'yes' if h.breaking_points_agree else 'no'}[/bold]")
    console.print(f"report: {summary.out_dir / 'README.md'} ({summary.seconds:.1f} s)")
