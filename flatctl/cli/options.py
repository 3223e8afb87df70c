"""Options shared by the commands (strings -> typed values at the boundary, one spelling each).

* :func:`controller_options` / :func:`controller_spec`: ``--controller snap|mellinger|lee`` and
  its poles, law and gain options, parsed by the one parser
  :func:`flatctl.controllers.spec_from_options` (an option that does not apply to the chosen
  controller is an error);
* :func:`params_options` / :func:`build_params`: the vehicle (``--s-max``, ``--thrust-to-weight``,
  ``--bidirectional``);
* :func:`sim_options` / :func:`sim_settings`: ``--dt-control``, ``--dt-physics``,
  ``--max-error``, ``--plant``, ``--allocator``;
* :func:`dask_option` / :func:`make_executor`: ``--dask ADDRESS`` for the studies.

Every command takes the same names with the same meanings.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Iterable
from typing import TYPE_CHECKING

import click
from click.core import ParameterSource

from ..extras import install_hint
from .errors import BadInput

if TYPE_CHECKING:  # imported where used: ``flatctl --help`` imports neither numpy nor numba
    from ..vehicle.params import QuadParams

__all__ = [
    "CONTROLLERS",
    "LazyChoice",
    "PLANTS",
    "build_params",
    "controller_options",
    "controller_spec",
    "dask_option",
    "given",
    "make_executor",
    "make_plant",
    "params_options",
    "parse_float_list",
    "sim_options",
    "sim_settings",
]

CONTROLLERS = ("snap", "mellinger", "lee")
ALLOCATORS = ("clamp", "torque-priority", "torque-priority-thrust", "optimal")


class LazyChoice(click.Choice):
    """A :class:`click.Choice` whose choices are computed at first use (parsing, the command's ``--help``).

    ``flatctl --help`` lists the commands without building their options' choices, so a choice that needs
    a heavy import (the vehicle presets import numba) costs nothing until its command runs.

    Parameters
    ----------
    choices : callable
        Returns the allowed values (a sequence of str), called once.
    case_sensitive : bool
        As :class:`click.Choice`.
    """

    def __init__(self, choices: Callable[[], Iterable[str]], case_sensitive: bool = True) -> None:
        self._make_choices = choices
        self._choices: tuple[str, ...] | None = None
        self.case_sensitive = case_sensitive

    @property
    def choices(self) -> tuple[str, ...]:
        """The allowed values (computed at first access)."""
        if self._choices is None:
            self._choices = tuple(self._make_choices())
        return self._choices


def given(ctx: click.Context, names: Iterable[str]) -> set[str]:
    """The parameters among ``names`` that the user set (command line or environment), not defaults."""
    out = set()
    for name in names:
        src = ctx.get_parameter_source(name)
        if src in (ParameterSource.COMMANDLINE, ParameterSource.ENVIRONMENT):
            out.add(name)
    return out


# --------------------------------------------------------------------------- controller
def controller_options(default: str = "snap", controllers: tuple[str, ...] = CONTROLLERS) -> Callable:
    """``--controller`` and the options of its spec (see :func:`controller_spec`)."""

    def decorate(f: Callable) -> Callable:
        f = click.option(
            "--gains-convention",
            "convention",
            type=click.Choice(["plant", "monic"]),
            default="plant",
            show_default=True,
            help="Mellinger/Lee: gains scaled by m, J (plant) or the monic polynomial's coefficients (monic).",
        )(f)
        f = click.option(
            "--attitude-poles",
            default=None,
            help="Mellinger/Lee attitude poles: complex (-0.5±3j, default), real (-1,-1), or a list (-20,-20).",
        )(f)
        f = click.option("--yaw-poles", default=None, help="Snap yaw poles, e.g. -10,-10.")(f)
        f = click.option(
            "--position-poles",
            default=None,
            help="Position poles: 4 for Snap (-10,-10,-10,-10), 2 for Mellinger/Lee (-5,-5).",
        )(f)
        f = click.option(
            "--anti-windup",
            type=click.Choice(["none", "thrust", "thrust-and-rate"]),
            default="none",
            show_default=True,
            help="Snap: re-synchronize the stored thrust with what the rotors delivered.",
        )(f)
        f = click.option(
            "--midpoint-hold/--end-hold",
            default=False,
            show_default=True,
            help="Snap: hold the thrust of the middle of each control step (default: of its end).",
        )(f)
        f = click.option(
            "--variant",
            type=click.Choice(["corrected", "paper", "paper-fixed-sign"]),
            default="corrected",
            show_default=True,
            help="Snap law: corrected (derived), paper (as printed), paper-fixed-sign (printed, jerk sign fixed).",
        )(f)
        f = click.option("--controller", type=click.Choice(list(controllers)), default=default, show_default=True)(f)
        return f

    return decorate


_SPEC_OPTIONS = (
    "variant",
    "midpoint_hold",
    "anti_windup",
    "position_poles",
    "yaw_poles",
    "attitude_poles",
    "convention",
)


def controller_spec(ctx: click.Context, kwargs: dict):
    """The :class:`~flatctl.controllers.ControllerSpec` of the :func:`controller_options` in ``kwargs``.

    Pops those options from ``kwargs``; raises :class:`BadInput` (exit 2) on a bad value or an
    option that does not apply to the chosen controller.
    """
    from ..controllers.specs import spec_from_options

    controller = kwargs.pop("controller")
    values = {name: kwargs.pop(name) for name in _SPEC_OPTIONS}
    try:
        return spec_from_options(controller, **values, given=given(ctx, _SPEC_OPTIONS))
    except ValueError as exc:
        raise BadInput(str(exc)) from None


# --------------------------------------------------------------------------- vehicle
def params_options(f: Callable) -> Callable:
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


def build_params(
    s_max: float | None, thrust_to_weight: float | None, bidirectional: bool, base: QuadParams | None = None
) -> QuadParams:
    """The vehicle: ``base`` (default Table I) with the rotor options applied (raises :class:`BadInput`)."""
    from ..vehicle.params import QuadParams

    if s_max is not None and thrust_to_weight is not None:
        raise BadInput("give either --s-max or --thrust-to-weight, not both")
    try:
        params = QuadParams(bidirectional=bidirectional) if base is None else base.replace(bidirectional=bidirectional)
        if s_max is not None:
            params = params.replace(s_max=s_max)
        if thrust_to_weight is not None:
            params = params.with_thrust_to_weight(thrust_to_weight)
    except (ValueError, TypeError) as exc:
        flag = "--s-max" if s_max is not None else "--thrust-to-weight"
        raise BadInput(f"{flag}: {exc}") from None
    return params


# --------------------------------------------------------------------------- simulation
def _builtin_plant(dt_physics: float = 0.001):
    from ..simulation.plant import RK4Plant

    return RK4Plant(dt=dt_physics)


def _mujoco_plant(dt_physics: float = 0.001):
    from ..plants.mujoco import MuJoCoPlant, mujoco_available

    if not mujoco_available():
        raise BadInput(f"--plant mujoco needs the mujoco extra; install it {install_hint('mujoco')}")
    return MuJoCoPlant(dt=dt_physics)


#: ``--plant`` choices: name -> factory(dt_physics) of a :class:`~flatctl.simulation.plant.Plant`.
PLANTS = {"builtin": _builtin_plant, "mujoco": _mujoco_plant}


def make_plant(name: str, dt_physics: float = 0.001):
    """The plant named by ``--plant`` stepping at ``dt_physics`` [s] (raises :class:`BadInput`)."""
    if name not in PLANTS:
        raise BadInput(f"--plant: unknown plant {name!r}; choose from {', '.join(sorted(PLANTS))}")
    try:
        return PLANTS[name](dt_physics)
    except ValueError as exc:
        raise BadInput(f"--dt-physics: {exc}") from None


def sim_options(f: Callable) -> Callable:
    """``--dt-control``, ``--dt-physics``, ``--max-error``, ``--plant``, ``--allocator``."""
    f = click.option(
        "--allocator",
        "allocator_name",
        type=click.Choice(list(ALLOCATORS)),
        default="clamp",
        show_default=True,
        help="Rotor allocation strategy (clamp: the paper's).",
    )(f)
    f = click.option(
        "--plant",
        "plant_name",
        type=click.Choice(sorted(PLANTS)),
        default="builtin",
        show_default=True,
        help="Physics engine: flatctl's RK4 (builtin) or MuJoCo (the mujoco extra).",
    )(f)
    f = click.option(
        "--max-error",
        type=float,
        default=2.0,
        show_default=True,
        help="Divergence threshold on |r - r_T| [m] (a run beyond it has broken).",
    )(f)
    f = click.option(
        "--dt-physics",
        type=float,
        default=0.001,
        show_default=True,
        help="Physics step [s] of the plant (RK4 or MuJoCo); must divide --dt-control.",
    )(f)
    f = click.option(
        "--dt-control",
        type=float,
        default=0.01,
        show_default=True,
        help="Controller period Delta t [s] (the paper's 10 ms), in (0, 1].",
    )(f)
    return f


def sim_settings(kwargs: dict, duration: float | None = None, record: bool = False):
    """The :class:`~flatctl.simulation.SimConfig` of the :func:`sim_options` in ``kwargs`` (popped).

    Raises :class:`BadInput` naming the option on a bad value (before any simulation).
    """
    from ..simulation import DivergenceCriteria, SimConfig
    from ..vehicle.allocation import ALLOCATORS as ALLOC

    dt_control = kwargs.pop("dt_control")
    dt_physics = kwargs.pop("dt_physics")
    max_error = kwargs.pop("max_error")
    plant_name = kwargs.pop("plant_name")
    allocator = ALLOC[kwargs.pop("allocator_name")]
    if not (math.isfinite(dt_control) and 0 < dt_control <= 1.0):
        raise BadInput(f"--dt-control must be in (0, 1] s, got {dt_control!r}")
    if not (math.isfinite(dt_physics) and 0 < dt_physics <= dt_control):
        raise BadInput(f"--dt-physics must be in (0, --dt-control = {dt_control:g}] s, got {dt_physics!r}")
    n = dt_control / dt_physics
    if abs(n - round(n)) > 1e-9 * max(1.0, n):
        raise BadInput(f"--dt-physics ({dt_physics:g} s) must divide --dt-control ({dt_control:g} s)")
    if not (max_error > 0):
        raise BadInput(f"--max-error must be > 0 m (allowed range (0, inf]), got {max_error!r}")
    plant = make_plant(plant_name, dt_physics)
    try:
        return SimConfig(
            duration=duration,
            dt_control=dt_control,
            dt_physics=dt_physics,
            plant=plant,
            allocator=allocator,
            divergence=DivergenceCriteria(max_position_error=max_error),
            record=record,
        )
    except ValueError as exc:
        raise BadInput(str(exc)) from None


# --------------------------------------------------------------------------- executors
def dask_option(f: Callable) -> Callable:
    """``--dask ADDRESS``: run the study's batches on a Dask scheduler instead of this process."""
    f = click.option(
        "--dask-timeout",
        type=click.FloatRange(min=0, min_open=True),
        default=30.0,
        show_default=True,
        help="Seconds to wait for the scheduler, and for a worker when none is left.",
    )(f)
    return click.option(
        "--dask",
        "dask_address",
        default=None,
        metavar="ADDRESS",
        help="Run the batches on a Dask scheduler, e.g. tcp://host:8786 (the dask extra).",
    )(f)


def make_executor(dask_address: str | None, timeout: float = 30.0, debug: bool = False):
    """The executor of :func:`dask_option` (raises :class:`BadInput` on a malformed address);
    ``debug`` (``--debug``) lets dask.distributed's own log records through."""
    from ..studies.executors import DaskExecutor, LocalExecutor

    if not dask_address:
        return LocalExecutor()
    try:
        return DaskExecutor(dask_address, timeout=timeout, logs=debug)
    except ValueError as exc:
        raise BadInput(f"--dask: {exc}") from None


def parse_float_list(text: str, name: str) -> tuple[float, ...]:
    """``0.5,1,2`` or ``start:stop:step`` -> floats (raises :class:`BadInput` naming ``name``)."""
    try:
        if ":" in text:
            a, b, c = (float(x) for x in text.split(":"))
            if not (c > 0 and b >= a):
                raise ValueError
            n = int(round((b - a) / c)) + 1
            values = tuple(round(a + k * c, 10) for k in range(n))
        else:
            values = tuple(float(x) for x in text.split(",") if x.strip())
    except ValueError:
        raise BadInput(f"{name}: cannot read {text!r}; use a list 0.5,1,2 or start:stop:step") from None
    if not values:
        raise BadInput(f"{name}: no values in {text!r}; use a list 0.5,1,2 or start:stop:step")
    if not all(math.isfinite(v) for v in values):
        raise BadInput(f"{name}: values must be finite, got {text!r}")
    return values
