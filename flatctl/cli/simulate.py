"""``flatctl simulate``: one helix run of one controller configuration."""

from __future__ import annotations

from pathlib import Path

import click

from .options import PLANTS, build_params, params_options, parse_poles, plant_option

VARIANTS = ("corrected", "paper", "paper-fixed-sign")


def make_spec(controller, variant, position_poles, yaw_poles, attitude_poles, convention, midpoint_hold=False):
    """Typed controller spec from CLI strings."""
    from ..controllers import PAPER_POLES, GainConvention, SnapLaw
    from ..controllers.specs import MellingerSpec, SnapSpec

    if controller == "snap":
        import dataclasses

        laws = {"corrected": SnapLaw.CORRECTED, "paper": SnapLaw.PAPER, "paper-fixed-sign": SnapLaw.PAPER_FIXED_SIGN}
        law = dataclasses.replace(laws[variant], midpoint_hold=midpoint_hold)
        return SnapSpec(
            law=law,
            position_poles=parse_poles(position_poles, "--position-poles")
            if position_poles
            else PAPER_POLES.snap_position,
            yaw_poles=parse_poles(yaw_poles, "--yaw-poles") if yaw_poles else PAPER_POLES.snap_yaw,
        )
    if attitude_poles in (None, "complex"):
        att = PAPER_POLES.mellinger_attitude_complex
    elif attitude_poles == "real":
        att = PAPER_POLES.mellinger_attitude_real
    else:
        att = parse_poles(attitude_poles, "--attitude-poles")
    return MellingerSpec(
        attitude_poles=att,
        position_poles=parse_poles(position_poles, "--position-poles")
        if position_poles
        else PAPER_POLES.mellinger_position,
        convention=GainConvention(convention),
    )


@click.command("simulate")
@click.option("--controller", type=click.Choice(["snap", "mellinger"]), default="snap", show_default=True)
@click.option("--omega", type=float, default=0.5, show_default=True, help="Helix angular speed [rad/s].")
@click.option(
    "--variant",
    type=click.Choice(VARIANTS),
    default="corrected",
    show_default=True,
    help="Snap law: corrected (derived), paper (as printed), paper-fixed-sign (printed, jerk sign fixed).",
)
@click.option(
    "--midpoint-hold/--end-hold",
    default=False,
    show_default=True,
    help="Snap: hold the thrust of the middle of the control step (default: of its end, the paper's reading).",
)
@click.option(
    "--position-poles", default=None, help="Position poles, e.g. -10,-10,-10,-10 (Snap) or -5,-5 (Mellinger)."
)
@click.option("--yaw-poles", default=None, help="Snap yaw poles, e.g. -10,-10.")
@click.option(
    "--attitude-poles",
    default=None,
    help="Mellinger attitude poles: complex (-0.5±3j, default), real (-1,-1), or a list.",
)
@click.option(
    "--gains-convention",
    "convention",
    type=click.Choice(["plant", "monic"]),
    default="plant",
    show_default=True,
    help="Mellinger gains scaled by m, J (plant) or monic coefficients.",
)
@click.option(
    "--yaw",
    type=click.Choice(["constant", "tangent"]),
    default="constant",
    show_default=True,
    help="Yaw reference: psi_T = 0, or facing the direction of travel.",
)
@click.option("--duration", type=float, default=10.0, show_default=True, help="Helix duration T [s].")
@click.option("--dt-physics", type=float, default=0.001, show_default=True, help="RK4 step [s].")
@click.option("--max-error", type=float, default=2.0, show_default=True, help="Divergence threshold on |r - r_T| [m].")
@click.option(
    "--allocator",
    "allocator_name",
    type=click.Choice(["clamp", "torque-priority", "torque-priority-thrust", "optimal"]),
    default="clamp",
    show_default=True,
    help="Rotor allocation strategy (clamp: the paper's).",
)
@click.option(
    "--anti-windup",
    type=click.Choice(["none", "thrust", "thrust-and-rate"]),
    default="none",
    show_default=True,
    help="Snap: re-synchronize the stored thrust with what the rotors delivered.",
)
@plant_option
@click.option(
    "--backend",
    type=click.Choice(["numba", "c", "c-float"]),
    default="numba",
    show_default=True,
    help="Controller step: flatctl's numba kernels, or the generated C (compiled at first use) in double or float.",
)
@params_options
@click.option(
    "--save",
    type=click.Path(dir_okay=False, path_type=Path),
    default=None,
    help="Write the run to an .npz file (see SimResult.save for its keys).",
)
@click.option(
    "--plot",
    type=click.Path(dir_okay=False, path_type=Path),
    default=None,
    help="Write a summary figure (PNG and SVG beside it).",
)
def command(
    controller,
    omega,
    variant,
    midpoint_hold,
    position_poles,
    yaw_poles,
    attitude_poles,
    convention,
    yaw,
    duration,
    dt_physics,
    max_error,
    allocator_name,
    anti_windup,
    plant_name,
    backend,
    s_max,
    thrust_to_weight,
    bidirectional,
    save,
    plot,
) -> None:
    """Fly the paper's helix with one controller; print the max tracking error delta."""
    from ..simulation import DivergenceCriteria, SimConfig, simulate
    from ..trajectories import ConstantYaw, Helix, TangentYaw

    params = build_params(s_max, thrust_to_weight, bidirectional)
    try:
        spec = make_spec(controller, variant, position_poles, yaw_poles, attitude_poles, convention, midpoint_hold)
        ctrl = spec.build(params)
        if controller == "snap" and anti_windup != "none":
            from ..controllers import SnapAntiWindup, SnapController

            ctrl = SnapController(ctrl.gains, params, ctrl.law, ctrl.dt, anti_windup=SnapAntiWindup(anti_windup))
        reference = Helix(omega, duration=duration, yaw=TangentYaw() if yaw == "tangent" else ConstantYaw())
        from ..vehicle.allocation import ALLOCATORS

        plant = None if plant_name == "builtin" else PLANTS[plant_name]()
        config = SimConfig(
            dt_physics=dt_physics,
            plant=plant,
            allocator=ALLOCATORS[allocator_name],
            divergence=DivergenceCriteria(max_position_error=max_error),
            record=save is not None or plot is not None,
        )
    except (ValueError, TypeError) as exc:
        raise click.BadParameter(str(exc)) from exc
    if backend != "numba":
        from ..export import CompilerError, c_controller

        try:
            ctrl = c_controller(ctrl, "float" if backend == "c-float" else "double")
        except CompilerError as exc:
            raise click.UsageError(f"--backend {backend}: {str(exc).splitlines()[0]}") from exc
    result = simulate(ctrl, reference, params, config=config)
    click.echo(f"controller : {spec.label}" + ("" if backend == "numba" else f" [generated C, {ctrl.precision}]"))
    for d in ctrl.gains.designs:
        req = ", ".join(f"{z:.4g}" for z in d.requested)
        got = ", ".join(f"{z:.4g}" for z in d.realized)
        click.echo(f"  {d.loop}: requested [{req}] realized [{got}]")
    click.echo(f"helix      : omega = {omega:g} rad/s, T = {duration:g} s, yaw {yaw}")
    click.echo(
        f"vehicle    : s_max = {params.s_max:g} rad/s (T/W {params.thrust_to_weight:.3g}), "
        f"{'bidirectional' if params.bidirectional else 'unidirectional'} rotors"
    )
    click.echo(f"delta      : {result.delta[0]:.6e} m (max |r - r_T| over the control instants)")
    click.echo(f"status     : {result.reason(0)}")
    click.echo(
        f"saturation : rotors on a bound in {100 * result.saturation_fraction[0]:.1f} % of control steps "
        f"({config.allocator.name} allocation)"
    )
    meta = {
        "controller": spec.label,
        "omega": omega,
        "yaw": yaw,
        "s_max": params.s_max,
        "bidirectional": params.bidirectional,
        "command": "flatctl simulate",
        "backend": backend,
    }
    if save is not None:
        click.echo(f"saved      : {result.save(save, meta)}")
    if plot is not None:
        from ..plots import plot_run

        paths = plot_run(result, 0, plot, f"{spec.label}, omega = {omega:g} rad/s", params.s_max, params.bidirectional)
        click.echo(f"plot       : {', '.join(map(str, paths))}")
