"""``flatctl simulate``: one helix run of one controller configuration."""

from __future__ import annotations

import math
from pathlib import Path

import click

from .effects import build_effects, effects_options
from .errors import BadInput, debug_option, guarded
from .options import controller_options, controller_spec, params_options, sim_options, sim_settings

#: ``--save`` formats (SimResult.save) and ``--plot`` formats (matplotlib).
SAVE_FORMATS = (".npz", ".csv", ".json")
PLOT_FORMATS = (".png", ".pdf", ".svg")
#: Largest memory a run may ask for before it starts [bytes] (a clear error instead of an OOM).
MEMORY_LIMIT = 8 * 2**30


def _check_run_size(duration: float, dt_control: float, record: bool) -> None:
    """Refuse a run whose arrays would not fit: the reference at every control instant (and the recording)."""
    steps = duration / dt_control
    per_step = 8 * (3 * 5 + 3) + (8 * (3 * 4 + 9 + 3 * 4 + 1 + 4) + 4 + 1 if record else 0)
    need = (steps + 1) * per_step
    if not math.isfinite(need) or need > MEMORY_LIMIT:
        raise BadInput(
            f"--duration {duration:g} s needs about {need / 2**30:.3g} GiB at --dt-control {dt_control:g} s "
            f"(the reference at every control instant{' and the recording' if record else ''}); the limit is "
            f"{MEMORY_LIMIT / 2**30:g} GiB: shorten --duration"
        )


def rotor_demand(reference, params, dt: float) -> str | None:
    """What ``reference`` asks of the rotors, when it is more than they give; else None.

    The flat-output map (:func:`flatctl.trajectories.feasibility.check_feasibility`, no margin)
    at every control instant gives the rotor speeds [rad/s] that fly the reference exactly.  A
    short ``--duration`` compresses the helix's time scaling sigma_T(t) = T sigma(t/T): the
    snap grows as 1/T^3, and below T of about 2 s the rotors of the paper's vehicle would have to
    spin backwards or beyond s_max at the start, so no controller can follow it.
    """
    import numpy as np

    from ..trajectories.feasibility import FeasibilityLimits, check_feasibility

    n = int(min(max(round(reference.duration / dt), 1), 100_000)) + 1
    chk = check_feasibility(reference, FeasibilityLimits(params, margin=0.0), n)
    if not chk.rotor_range_violation > 0:
        return None
    lo = -params.s_max if params.bidirectional else 0.0
    outside = np.any((chk.s < lo) | (chk.s > params.s_max), axis=1)
    snap = float(np.max(np.linalg.norm(reference.flat_output(chk.t).r_ddddot, axis=-1)))
    return (
        f"the reference asks for rotor speeds from {chk.s_min:.4g} to {chk.s_max:.4g} rad/s, outside the rotors' "
        f"[{lo:g}, {params.s_max:g}] rad/s in {100 * outside.mean():.0f} % of the flight (first at "
        f"t = {chk.t[np.argmax(outside)]:.3g} s; peak snap {snap:.3g} m/s^4 over T = {reference.duration:g} s, "
        "growing as 1/T^3): more than the rotors give, so they saturate"
    )


def _motor_aware(spec, value: str, effects):
    """``--motor-aware``: the spec wrapped in :class:`~flatctl.controllers.MotorAwareSpec` (raises BadInput)."""
    from ..controllers import MotorAwareSpec

    if value == "plant":
        if effects.rotor is None:
            raise BadInput("--motor-aware plant needs a rotor lag in the plant (--motor-time-constant or --effects)")
        if effects.rotor.tau_up is not None or effects.rotor.tau_down is not None:
            raise BadInput(
                "--motor-aware plant: the plant's rotors have separate up/down constants and the wrapper models "
                "one; give --motor-aware a time constant [s]"
            )
        tau = effects.rotor.tau_m
    else:
        try:
            tau = float(value)
        except ValueError:
            tau = math.nan
        if not (math.isfinite(tau) and tau >= 0):
            raise BadInput(f"--motor-aware must be a time constant tau_m >= 0 s or 'plant', got {value!r}")
    return MotorAwareSpec(spec, tau)


@click.command("simulate")
@controller_options()
@click.option(
    "--omega",
    type=float,
    default=0.5,
    show_default=True,
    help="Helix angular speed w [rad/s] (finite; |w| up to 100).",
)
@click.option(
    "--yaw",
    type=click.Choice(["constant", "tangent"]),
    default="constant",
    show_default=True,
    help="Yaw reference: psi_T = 0, or facing the direction of travel.",
)
@click.option("--duration", type=float, default=10.0, show_default=True, help="Helix duration T [s].")
@sim_options
@click.option(
    "--backend",
    type=click.Choice(["numba", "c", "c-float"]),
    default="numba",
    show_default=True,
    help="Controller step: flatctl's numba kernels, or the generated C (compiled at first use) in double or float.",
)
@params_options
@effects_options
@click.option(
    "--motor-aware",
    default=None,
    help="Pass the controller's commands through the inverse of a rotor lag tau_m [s] >= 0, or 'plant' "
    "(the plant's --motor-time-constant); see flatctl.controllers.MotorAwareController.",
)
@click.option(
    "--save",
    type=click.Path(path_type=Path),
    default=None,
    help="Write the run: .npz (everything; SimResult.load reads it back), .csv (per-vehicle summary) or .json.",
)
@click.option(
    "--plot",
    type=click.Path(path_type=Path),
    default=None,
    help="Write a summary figure: .png, .pdf or .svg.",
)
@debug_option
@click.pass_context
def command(ctx: click.Context, **kwargs) -> None:
    """Fly the paper's helix with one controller; print the max tracking error delta."""
    from ..io import check_output_file
    from ..simulation import simulate
    from ..trajectories import ConstantYaw, Helix, TangentYaw

    debug, backend = kwargs.pop("debug"), kwargs.pop("backend")
    save, plot = kwargs.pop("save"), kwargs.pop("plot")
    omega, yaw, duration = kwargs.pop("omega"), kwargs.pop("yaw"), kwargs.pop("duration")
    motor_aware = kwargs.pop("motor_aware")
    spec = controller_spec(ctx, kwargs)
    rotors = kwargs.pop("s_max"), kwargs.pop("thrust_to_weight"), kwargs.pop("bidirectional")
    plant_name = kwargs["plant_name"]
    record = save is not None or plot is not None
    if not (math.isfinite(duration) and duration > 0):
        raise BadInput(f"--duration must be finite and > 0 s, got {duration!r}")
    config = sim_settings(kwargs, duration=duration, record=record)
    setup = build_effects(kwargs, *rotors, plant_name)  # the effect options are what is left
    params, model = setup.params, setup.model_params
    if motor_aware is not None:
        spec = _motor_aware(spec, motor_aware, setup.effects)
    if not (math.isfinite(omega) and abs(omega) <= 100.0):
        raise BadInput(f"--omega must be finite with |w| <= 100 rad/s, got {omega!r}")
    if duration < config.dt_control:
        raise BadInput(
            f"--duration must be at least one control period (--dt-control = {config.dt_control:g} s), got {duration!r}"
        )
    _check_run_size(duration, config.dt_control, record)
    for path, option, formats in ((save, "--save", SAVE_FORMATS), (plot, "--plot", PLOT_FORMATS)):
        if path is not None:
            guarded(debug, lambda p=path, o=option, f=formats: check_output_file(p, o, f))

    def run():
        ctrl = spec.build(model, config.dt_control)
        if backend != "numba":
            from ..export import CompilerError, c_controller

            try:
                ctrl = c_controller(ctrl, "float" if backend == "c-float" else "double")
            except CompilerError as exc:
                raise BadInput(f"--backend {backend}: {str(exc).splitlines()[0]}") from None
        reference = Helix(omega, duration=duration, yaw=TangentYaw() if yaw == "tangent" else ConstantYaw())
        return ctrl, reference, simulate(ctrl, reference, params, config=config, effects=setup.effects)

    ctrl, reference, result = guarded(debug, run)
    click.echo(f"controller : {spec.label}" + ("" if backend == "numba" else f" [generated C, {ctrl.precision}]"))
    for d in ctrl.gains.designs:
        req = ", ".join(f"{z:.4g}" for z in d.requested)
        got = ", ".join(f"{z:.4g}" for z in d.realized)
        click.echo(f"  {d.loop}: requested [{req}] realized [{got}]")
    click.echo(f"helix      : omega = {omega:g} rad/s, T = {duration:g} s, yaw {yaw}")
    click.echo(
        f"vehicle    : {setup.vehicle}, s_max = {params.s_max:g} rad/s (T/W {params.thrust_to_weight:.3g}), "
        f"{'bidirectional' if params.bidirectional else 'unidirectional'} rotors, '{params.layout}' layout"
    )
    click.echo(f"plant      : {config.physics.describe()}")
    for line in setup.describe():
        click.echo(f"effect     : {line}")
    click.echo(f"delta      : {result.delta[0]:.6e} m (max |r - r_T| over the control instants)")
    click.echo(f"status     : {result.reason(0)}")
    saturated = result.status[0] != 0 or result.saturation_fraction[0] > 0  # else the rotors did not run short
    demand = rotor_demand(reference, params, config.dt_control) if saturated else None
    if demand is not None:
        ideal = " (the ideal vehicle, without the effects)" if setup.effects.active else ""
        broke = ", and the run breaks" if result.status[0] != 0 else ""
        click.echo(f"demand     : {demand}{ideal}{broke}")
    click.echo(
        f"saturation : rotors on a bound in {100 * result.saturation_fraction[0]:.1f} % of control steps "
        f"({config.allocator.name} allocation)"
    )
    meta = {
        "controller": spec.label,
        "spec": spec.to_dict(),
        "omega": omega,
        "yaw": yaw,
        "s_max": params.s_max,
        "bidirectional": params.bidirectional,
        "layout": params.layout,
        "command": "flatctl simulate",
        "backend": backend,
    }
    if setup.effects.active or setup.vehicle != "paper":
        meta.update(vehicle=setup.vehicle, effects=setup.effects.to_dict())
    if save is not None:
        click.echo(f"saved      : {guarded(debug, lambda: result.save(save, meta))}")
    if plot is not None:
        from ..plots import plot_run

        title = f"{spec.label}, omega = {omega:g} rad/s"
        paths = guarded(debug, lambda: plot_run(result, 0, plot, title, params.s_max, params.bidirectional))
        click.echo(f"plot       : {', '.join(map(str, paths))}")
