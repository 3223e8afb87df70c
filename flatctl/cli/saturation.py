"""``flatctl saturation``: the rotor-saturation study and its report (reports/saturation/)."""

from __future__ import annotations

from pathlib import Path

import click


@click.command("saturation")
@click.option(
    "--out",
    type=click.Path(file_okay=False, path_type=Path),
    default=None,
    help="Report folder, replaced whole [default: reports/saturation, or reports/saturation-quick with --quick].",
)
@click.option("--quick", is_flag=True, help="A small grid (3 s_max, omega step 0.2, 3 controllers, 3 allocations).")
@click.option("--quiet", is_flag=True, help="Do not print one line per batch.")
def command(out, quick, quiet) -> None:
    """Breaking point omega* of Snap and Mellinger against s_max (T/W 1.3 to 5) for the clamp,
    torque-priority and optimal allocations, with and without Snap anti-windup, for unidirectional,
    bidirectional and unbounded rotors; writes README.md, figures and saturation.json.

    The full study simulates about 23 000 ten-second flights (about 2 minutes on one core).
    """
    from ..studies import saturation, saturation_report

    spec = saturation.quick_spec() if quick else saturation.SaturationStudySpec()
    if out is None:
        out = Path("reports") / ("saturation-quick" if quick else "saturation")
    study = saturation.run(spec, None if quiet else click.echo)
    readme = saturation_report.write_report(study, out)
    k = spec.default_index
    clamp = spec.allocators[0]
    click.echo(f"\nbreaking point omega* [rad/s] at s_max = {spec.s_max[k]:g} rad/s, unidirectional rotors:")
    for case in spec.cases:
        best = study.best_allocator(case)
        click.echo(
            f"  {case.label:<30} {clamp.name}: {study.sweep(case, clamp).breaking[k].text:>5}   "
            f"best ({best.name}): {study.sweep(case, best).breaking[k].text:>5}"
        )
    click.echo(f"wall time of the study: {study.wall_times['total']:.1f} s")
    click.echo(f"report: {readme}")
