"""Shared option parsing for the CLI (strings -> typed values at the boundary)."""

from __future__ import annotations

import click

from ..extras import install_hint
from ..vehicle.params import QuadParams


def parse_poles(text: str, name: str) -> tuple[complex, ...]:
    """Parse ``"-10,-10"`` or ``"-0.5+3j,-0.5-3j"`` into complex poles."""
    try:
        return tuple(complex(part.strip().replace(" ", "")) for part in text.split(",") if part.strip())
    except ValueError as exc:
        raise click.BadParameter(
            f"cannot read poles {text!r}: use e.g. -10,-10 or -0.5+3j,-0.5-3j", param_hint=name
        ) from exc


def params_options(f):
    """Options that modify the Table I parameters (s_max, thrust-to-weight, rotors)."""
    f = click.option(
        "--bidirectional/--unidirectional",
        default=False,
        help="Rotor speeds in [-s_max, s_max] (the paper's future-work vehicle) or [0, s_max].",
    )(f)
    f = click.option(
        "--thrust-to-weight",
        type=float,
        default=None,
        help="Set s_max from a thrust-to-weight ratio 4 k_F s_max^2/(m g) (> 1).",
    )(f)
    f = click.option(
        "--s-max",
        type=float,
        default=None,
        show_default="300",
        help="Rotor speed bound s_max [rad/s] (the paper does not give it).",
    )(f)
    return f


def build_params(s_max: float | None, thrust_to_weight: float | None, bidirectional: bool) -> QuadParams:
    if s_max is not None and thrust_to_weight is not None:
        raise click.UsageError("give either --s-max or --thrust-to-weight, not both")
    try:
        params = QuadParams(bidirectional=bidirectional)
        if s_max is not None:
            params = params.replace(s_max=s_max)
        if thrust_to_weight is not None:
            params = params.with_thrust_to_weight(thrust_to_weight)
    except (ValueError, TypeError) as exc:
        raise click.BadParameter(str(exc)) from exc
    return params


def _builtin_plant():
    from ..simulation.plant import RK4Plant

    return RK4Plant()


def _mujoco_plant():
    from ..plants.mujoco import MuJoCoPlant, mujoco_available

    if not mujoco_available():
        raise click.UsageError(f"--plant mujoco needs the mujoco extra; install it {install_hint('mujoco')}")
    return MuJoCoPlant()


#: ``--plant`` choices: name -> factory of a :class:`~flatctl.simulation.plant.Plant`.
PLANTS = {"builtin": _builtin_plant, "mujoco": _mujoco_plant}


def make_plant(name: str):
    """The plant named by ``--plant`` (raises click.UsageError when its extra is missing)."""
    if name not in PLANTS:
        raise click.BadParameter(
            f"unknown plant {name!r}; choose from {', '.join(sorted(PLANTS))}", param_hint="--plant"
        )
    return PLANTS[name]()


def plant_option(f):
    """``--plant``: which physics advances the vehicles (flatctl's RK4 by default)."""
    return click.option(
        "--plant",
        "plant_name",
        type=click.Choice(sorted(PLANTS)),
        default="builtin",
        show_default=True,
        help="Physics engine: flatctl's RK4 (builtin) or another plant.",
    )(f)
