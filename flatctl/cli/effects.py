"""Plant-effect options of ``flatctl simulate``: flags for the common effects, a TOML file for all.

Options (every one off by default; the run is then the paper's):

=========================  ==================================================================
``--vehicle NAME``         paper (default, Table I), crazyflie, hummingbird (:mod:`flatctl.vehicle.presets`)
``--layout +|x``           rotor layout (default: the vehicle's; the paper's is "+", the others "x")
``--effects FILE.toml``    the whole set, :meth:`flatctl.vehicle.effects.Effects.from_dict` vocabulary
``--motor-time-constant``  rotor lag tau_m [s] >= 0, or ``vehicle`` (the vehicle's published value)
``--motor-noise``          motor speed noise [rad/s] >= 0 per control period (needs a lag)
``--aero``                 the vehicle's published aerodynamic coefficients (RotorPy's model)
``--wind VX,VY,VZ``        mean wind [m/s], world frame (needs aerodynamics)
``--turbulence LEVEL``     Dryden (MIL-F-8785C, low altitude at 10 ft): light, moderate, severe, or W20 [m/s]
``--position-noise`` ...   sensor noise: position [m], velocity [m/s], attitude [rad], rates [rad/s]
``--delay-steps D``        measurement delay, whole control periods >= 0
``--mass-error F``         the controller's mass as a factor of the plant's (> 0)
``--inertia-error F``      the controller's inertia as a factor of the plant's (> 0)
``--seed N``               seed of the random streams (>= 0)
=========================  ==================================================================

A flag overrides the same value of the file.  A file looks like::

    seed = 7
    [rotor]
    tau_m = 0.03            # or tau_up / tau_down [s]; noise_std [rad/s]
    [aero]
    c_D = [0.005, 0.005, 0.01]
    k_d = 1.19e-4
    k_z = 2.32e-4
    [wind]
    mean = [2.0, 0.0, 0.0]
    [wind.dryden]
    w20 = "light"           # or sigma = [...], length = [...] (and airspeed)
    [sensing]
    position_std = 0.01
    delay_steps = 1
    [model_error]
    m = 1.1
    J = 0.9                 # or [f_x, f_y, f_z]; k_F, k_M

``[aero] from_vehicle = true`` and ``[rotor] from_vehicle = true`` take the chosen vehicle's
published values (other keys of the table then override them).
"""

from __future__ import annotations

import copy
import tomllib
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING

import click

from .errors import BadInput
from .options import PLANTS, LazyChoice, build_params

if TYPE_CHECKING:  # imported where used: ``flatctl --help`` imports neither numpy nor numba
    from ..vehicle.effects import Effects
    from ..vehicle.params import QuadParams

__all__ = ["EffectsSetup", "build_effects", "effects_options"]

_FLOAT_FLAGS = {
    # option: (dest, section, key, unit)
    "--motor-noise": ("motor_noise", "rotor", "noise_std", "rad/s"),
    "--position-noise": ("position_noise", "sensing", "position_std", "m"),
    "--velocity-noise": ("velocity_noise", "sensing", "velocity_std", "m/s"),
    "--attitude-noise": ("attitude_noise", "sensing", "attitude_std", "rad"),
    "--rate-noise": ("rate_noise", "sensing", "rate_std", "rad/s"),
}


def _vehicle_names() -> list[str]:
    from ..vehicle.presets import VEHICLES

    return sorted(VEHICLES)


def effects_options(f):
    """Add the plant-effect options (see the module docstring) to a click command."""
    opts = [
        click.option(
            "--vehicle",
            type=LazyChoice(_vehicle_names),
            default="paper",
            show_default=True,
            help="Vehicle parameters: the paper's Table I, or a published vehicle.",
        ),
        click.option(
            "--layout",
            type=click.Choice(["+", "x"]),
            default=None,
            help="Rotor layout: + (arms along the body axes, the paper's) or x (arms at 45 degrees); "
            "default: the vehicle's (paper +, crazyflie and hummingbird x).",
        ),
        click.option(
            "--effects",
            "effects_file",
            type=click.Path(dir_okay=False, path_type=Path),
            default=None,
            help="TOML file with the plant effects (rotor, aero, wind, sensing, model_error, seed).",
        ),
        click.option(
            "--motor-time-constant",
            default=None,
            help="Rotor lag tau_m [s] (>= 0), or 'vehicle' for the vehicle's published value.",
        ),
        click.option("--motor-noise", type=float, default=None, help="Motor speed noise [rad/s] per control period."),
        click.option("--aero", is_flag=True, default=False, help="The vehicle's published aerodynamic coefficients."),
        click.option("--wind", default=None, help="Mean wind VX,VY,VZ [m/s], world frame (needs aerodynamics)."),
        click.option(
            "--turbulence",
            default=None,
            help="Dryden turbulence (MIL-F-8785C at 10 ft): light, moderate, severe, or the 20 ft wind W20 [m/s].",
        ),
        click.option("--position-noise", type=float, default=None, help="Position sensor noise [m]."),
        click.option("--velocity-noise", type=float, default=None, help="Velocity sensor noise [m/s]."),
        click.option("--attitude-noise", type=float, default=None, help="Attitude sensor noise [rad]."),
        click.option("--rate-noise", type=float, default=None, help="Body-rate sensor noise [rad/s]."),
        click.option("--delay-steps", type=int, default=None, help="Measurement delay [control periods] (>= 0)."),
        click.option("--mass-error", type=float, default=None, help="Controller's mass / plant's mass (> 0)."),
        click.option("--inertia-error", type=float, default=None, help="Controller's inertia / plant's inertia (> 0)."),
        click.option("--seed", type=int, default=None, help="Seed of the noise and turbulence streams (>= 0)."),
    ]
    for opt in reversed(opts):
        f = opt(f)
    return f


@dataclass(frozen=True)
class EffectsSetup:
    """What the options describe: the plant's parameters, the controller's, and the effects."""

    vehicle: str
    params: QuadParams
    model_params: QuadParams
    effects: Effects

    def describe(self) -> list[str]:
        return self.effects.describe()


def _bad(option: str, message: str) -> BadInput:
    return BadInput(f"{option}: {message}")


def _check(option: str, build) -> object:
    """Build a piece with one flag's value; a bad value is an error naming the flag."""
    try:
        return build()
    except (TypeError, ValueError) as exc:
        raise _bad(option, str(exc)) from exc


def _load(path: Path) -> dict:
    if not path.is_file():
        raise _bad("--effects", f"no such file: {path}")
    try:
        with path.open("rb") as fh:
            return tomllib.load(fh)
    except tomllib.TOMLDecodeError as exc:
        raise _bad("--effects", f"{path} is not valid TOML: {exc}") from exc


def build_effects(options: dict, s_max, thrust_to_weight, bidirectional, plant_name: str) -> EffectsSetup:
    """Parse and check every effect option before any work (click errors: one line, exit 2)."""
    from ..vehicle.effects import Effects, ModelError
    from ..vehicle.motors import RotorDynamics
    from ..vehicle.presets import VEHICLES
    from ..vehicle.sensing import Sensing
    from ..wind import TURBULENCE_W20, Dryden, Wind

    preset = VEHICLES[options["vehicle"]]
    base = preset.params if options.get("layout") is None else preset.params.replace(layout=options["layout"])
    params = build_params(s_max, thrust_to_weight, bidirectional, base=base)
    source = "effect options"
    data: dict = {}
    if options["effects_file"] is not None:
        data = copy.deepcopy(_load(options["effects_file"]))
        source = f"--effects {options['effects_file']}"

    def table(name: str) -> dict:
        t = data.setdefault(name, {})
        if not isinstance(t, dict):
            raise _bad("--effects", f"{source}: [{name}] must be a table")
        return t

    # the vehicle's published values, asked for in the file
    for name, attr in (("rotor", "rotor"), ("aero", "aero")):
        t = data.get(name)
        if isinstance(t, dict) and t.pop("from_vehicle", False):
            pub = _check("--effects", lambda attr=attr: getattr(preset, attr))
            base = {"tau_m": pub.tau_m} if name == "rotor" else {"c_D": list(pub.c_D), "k_d": pub.k_d, "k_z": pub.k_z, "k_h": pub.k_h, "k_flap": pub.k_flap}  # fmt: skip
            data[name] = {**base, **t}

    # flags override the file
    tau = options["motor_time_constant"]
    if tau is not None:
        if tau == "vehicle":
            value = _check("--motor-time-constant", lambda: preset.rotor.tau_m)
        else:
            try:
                value = float(tau)
            except ValueError:
                raise _bad(
                    "--motor-time-constant", f"must be a number of seconds >= 0 or 'vehicle', got {tau!r}"
                ) from None
            _check("--motor-time-constant", lambda: RotorDynamics(tau_m=value))
        t = table("rotor")
        t.pop("tau_up", None)
        t.pop("tau_down", None)
        t["tau_m"] = value
    for option, (dest, section, key, _unit) in _FLOAT_FLAGS.items():
        value = options[dest]
        if value is not None:
            if section == "rotor":
                _check(option, lambda value=value: RotorDynamics(tau_m=1.0, noise_std=value))
            else:
                _check(option, lambda key=key, value=value: Sensing(**{key: value}))
            table(section)[key] = value
    if options["delay_steps"] is not None:
        d = options["delay_steps"]
        _check("--delay-steps", lambda: Sensing(delay_steps=d))
        table("sensing")["delay_steps"] = d
    if options["aero"]:
        pub = _check("--aero", lambda: preset.aero)
        data["aero"] = {"c_D": list(pub.c_D), "k_d": pub.k_d, "k_z": pub.k_z, "k_h": pub.k_h, "k_flap": pub.k_flap}
    if options["wind"] is not None:
        try:
            mean = [float(v) for v in options["wind"].split(",")]
        except ValueError:
            raise _bad("--wind", f"must be VX,VY,VZ in m/s, got {options['wind']!r}") from None
        _check("--wind", lambda: Wind(tuple(mean)))
        table("wind")["mean"] = mean
    if options["turbulence"] is not None:
        level = options["turbulence"]
        if level in TURBULENCE_W20:
            w20 = TURBULENCE_W20[level]
        else:
            try:
                w20 = float(level)
            except ValueError:
                raise _bad(
                    "--turbulence", f"must be light, moderate, severe or a 20 ft wind speed [m/s] >= 0, got {level!r}"
                ) from None
        _check("--turbulence", lambda: Dryden.low_altitude(w20))
        wind = table("wind")
        dryden = wind.get("dryden") if isinstance(wind.get("dryden"), dict) else {}
        wind["dryden"] = {"w20": w20, **{k: dryden[k] for k in ("altitude", "airspeed") if k in dryden}}
    for option, dest, key in (("--mass-error", "mass_error", "m"), ("--inertia-error", "inertia_error", "J")):
        value = options[dest]
        if value is not None:
            _check(option, lambda key=key, value=value: ModelError(**{key: value}))
            table("model_error")[key] = value
    if options["seed"] is not None:
        seed = options["seed"]
        _check("--seed", lambda: Effects(seed=seed))
        data["seed"] = seed
    data = {k: v for k, v in data.items() if v != {}}
    if (options["wind"] is not None or options["turbulence"] is not None) and "aero" not in data:
        raise click.UsageError(
            "--wind and --turbulence need aerodynamics (--aero, or an [aero] table in --effects): "
            "the wind acts on the vehicle only through the airspeed of the aerodynamic model"
        )
    if options["motor_noise"] and not data.get("rotor", {}).get("tau_m", data.get("rotor", {}).get("tau_up")):
        raise click.UsageError("--motor-noise needs a rotor lag: add --motor-time-constant > 0 (or [rotor] tau_m)")
    if options["turbulence"] is not None and not any(data.get("wind", {}).get("mean", [0.0])):
        if "airspeed" not in data.get("wind", {}).get("dryden", {}):
            raise click.UsageError(
                "--turbulence needs a mean wind (--wind VX,VY,VZ) or [wind.dryden] airspeed: the Dryden spectra "
                "are turned into time by the mean airspeed (frozen turbulence)"
            )

    try:
        effects = Effects.from_dict(data, source)
    except ValueError as exc:
        raise click.UsageError(str(exc)) from exc
    if options["seed"] is not None and not effects.random:
        raise _bad(
            "--seed",
            "seeds the random effects only (sensor noise --position/velocity/attitude/rate-noise, "
            "--turbulence, --motor-noise), and none is on; drop --seed or turn one on",
        )
    try:
        model = effects.model_params(params)
        if plant_name in PLANTS:
            PLANTS[plant_name]().check_effects(effects.plant_level)
        if effects.rotor_on and params.bidirectional and effects.rotor.up != effects.rotor.down:
            raise ValueError("tau_up != tau_down needs unidirectional rotors (drop --bidirectional)")
    except (TypeError, ValueError) as exc:
        raise click.UsageError(str(exc)) from exc
    return EffectsSetup(preset.name, params, model, effects)
