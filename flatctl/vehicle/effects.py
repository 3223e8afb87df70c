"""Plant effects: the harsher world a vehicle can fly in, one typed configuration per effect.

:class:`Effects` bundles, per vehicle, every departure from the paper's ideal plant (exact
rotors, no air, exact state, exact model); each is off by default and a run with all of them off
is the paper's run, bit for bit (it takes the same code path):

================  =========================================================  ============================
effect            configuration                                              acts in
================  =========================================================  ============================
rotor dynamics    :class:`~flatctl.vehicle.motors.RotorDynamics`               the plant (rotor state)
aerodynamics      :class:`~flatctl.vehicle.aero.Aerodynamics`                  the plant (body wrench)
wind              :class:`~flatctl.wind.Wind` (mean + Dryden turbulence)        the plant (airspeed)
sensing           :class:`~flatctl.vehicle.sensing.Sensing`                    what the controller reads
model error       :class:`ModelError`                                        the controller and allocator
================  =========================================================  ============================

Give :func:`flatctl.simulation.simulate` one :class:`Effects` (every vehicle) or a sequence of N
(one per vehicle: a Monte Carlo over seeds or strengths is one batch; a batch equals the separate
runs bit for bit).  ``seed`` seeds the vehicle's random streams (:mod:`flatctl.noise`); vehicles
with the same seed fly through the same gusts and noise.

The vocabulary of a file (``flatctl simulate --effects FILE.toml``) is :meth:`Effects.from_dict`
(and :meth:`Effects.to_dict`): tables ``[rotor]``, ``[aero]``, ``[wind]`` (with ``[wind.dryden]``),
``[sensing]``, ``[model_error]`` and a top-level ``seed``; their keys are the dataclass fields.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass

from ..wind import TURBULENCE_W20, Dryden, Wind
from .aero import Aerodynamics
from .motors import RotorDynamics
from .params import QuadParams
from .sensing import Sensing

__all__ = ["Effects", "ModelError", "model_params"]


def _factor(name: str, value: object) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise TypeError(f"ModelError.{name} must be a real number (a factor of the plant's value), got {value!r}")
    if not (math.isfinite(value) and value > 0):
        raise ValueError(f"ModelError.{name} must be a finite factor > 0 (allowed range (0, inf)), got {value!r}")
    return float(value)


@dataclass(frozen=True)
class ModelError:
    """The controller's model as factors of the plant's parameters.

    The controller (its model of m, J, k_F, k_M, and gains placed on that model) and the
    allocator (which inverts eq. (rotors) with the model's k_F, k_M) believe
    ``m_model = m * plant m`` and so on; the plant flies with the true values.  ``s_max``, ``g``
    and ``L`` are shared.  E.g. ``ModelError(m=1.1)``: the controller thinks the vehicle 10 %
    heavier than it is.

    Attributes
    ----------
    m : float
        Mass factor [-], > 0.
    J : float or (float, float, float)
        Inertia factors [-] for J_x, J_y, J_z, > 0 (one number: all three; the model must
        still be a rigid body, see QuadParams).
    k_F, k_M : float
        Thrust and drag-torque constant factors [-], > 0.
    """

    m: float = 1.0
    J: float | tuple[float, float, float] = 1.0
    k_F: float = 1.0
    k_M: float = 1.0

    def __post_init__(self) -> None:
        object.__setattr__(self, "m", _factor("m", self.m))
        J = self.J
        if isinstance(J, (int, float)) and not isinstance(J, bool):
            J = (J, J, J)
        J = tuple(J)
        if len(J) != 3:
            raise ValueError(f"ModelError.J must be one factor or three (J_x, J_y, J_z), got {self.J!r}")
        object.__setattr__(self, "J", tuple(_factor(f"J[{i}]", v) for i, v in enumerate(J)))
        object.__setattr__(self, "k_F", _factor("k_F", self.k_F))
        object.__setattr__(self, "k_M", _factor("k_M", self.k_M))

    @property
    def active(self) -> bool:
        """False when the model is exact (every factor 1: no effect)."""
        return any(v != 1.0 for v in (self.m, *self.J, self.k_F, self.k_M))

    def model(self, params: QuadParams) -> QuadParams:
        """The controller's parameters for the plant ``params`` (validated: it must be able to hover)."""
        try:
            return params.replace(
                m=params.m * self.m,
                J_x=params.J_x * self.J[0],
                J_y=params.J_y * self.J[1],
                J_z=params.J_z * self.J[2],
                k_F=params.k_F * self.k_F,
                k_M=params.k_M * self.k_M,
            )
        except ValueError as exc:
            raise ValueError(f"ModelError {self.describe()} gives a controller model that is not valid: {exc}") from exc

    def describe(self) -> str:
        J = f"{self.J[0]:g}" if len(set(self.J)) == 1 else "(" + ", ".join(f"{v:g}" for v in self.J) + ")"
        return f"model error m x{self.m:g}, J x{J}, k_F x{self.k_F:g}, k_M x{self.k_M:g}"


_SECTIONS = {"rotor": RotorDynamics, "aero": Aerodynamics, "sensing": Sensing, "model_error": ModelError}


@dataclass(frozen=True)
class Effects:
    """Every plant effect of one vehicle (each None or inactive: off).

    Attributes
    ----------
    rotor : RotorDynamics or None
    aero : Aerodynamics or None
    wind : Wind or None
        Needs ``aero`` (the wind acts on the vehicle only through the airspeed of the
        aerodynamic model).
    sensing : Sensing or None
    model_error : ModelError or None
    seed : int
        Seed of the vehicle's random streams (motor noise, turbulence, sensor noise), >= 0.
    """

    rotor: RotorDynamics | None = None
    aero: Aerodynamics | None = None
    wind: Wind | None = None
    sensing: Sensing | None = None
    model_error: ModelError | None = None
    seed: int = 0

    def __post_init__(self) -> None:
        for name, kind in (
            ("rotor", RotorDynamics),
            ("aero", Aerodynamics),
            ("wind", Wind),
            ("sensing", Sensing),
            ("model_error", ModelError),
        ):
            value = getattr(self, name)
            if value is not None and not isinstance(value, kind):
                raise TypeError(f"Effects.{name} must be a {kind.__name__} or None, got {type(value).__name__}")
        if isinstance(self.seed, bool) or not isinstance(self.seed, int) or self.seed < 0:
            raise ValueError(f"Effects.seed must be an integer >= 0, got {self.seed!r}")
        if self.wind is not None and self.wind.active and not (self.aero is not None and self.aero.active):
            raise ValueError(
                "Effects.wind needs Effects.aero with a non-zero coefficient: the wind acts on the vehicle only "
                "through the airspeed of the aerodynamic model (frame and rotor drag)"
            )

    # ------------------------------------------------------------ what is on
    @property
    def rotor_on(self) -> bool:
        return self.rotor is not None and self.rotor.active

    @property
    def aero_on(self) -> bool:
        return self.aero is not None and self.aero.active

    @property
    def wind_on(self) -> bool:
        return self.wind is not None and self.wind.active

    @property
    def sensing_on(self) -> bool:
        return self.sensing is not None and self.sensing.active

    @property
    def model_error_on(self) -> bool:
        return self.model_error is not None and self.model_error.active

    @property
    def plant_level(self) -> tuple[type, ...]:
        """The active effects the plant itself must carry (rotor dynamics, aerodynamics, wind)."""
        return tuple(
            kind
            for kind, on in ((RotorDynamics, self.rotor_on), (Aerodynamics, self.aero_on), (Wind, self.wind_on))
            if on
        )

    @property
    def active(self) -> bool:
        """False when every effect is off (the paper's plant)."""
        return bool(self.plant_level) or self.sensing_on or self.model_error_on

    @property
    def random(self) -> bool:
        """True when an effect draws from the random streams that ``seed`` seeds (motor noise,
        Dryden turbulence, sensor noise); otherwise the seed changes nothing."""
        return (
            (self.rotor_on and self.rotor.noise_std > 0)
            or (self.wind_on and self.wind.turbulent)
            or (self.sensing_on and self.sensing.noisy)
        )

    def model_params(self, params: QuadParams) -> QuadParams:
        """The parameters to build this vehicle's controller with (``params`` unless a model error is on)."""
        return self.model_error.model(params) if self.model_error_on else params

    def replace(self, **changes: object) -> Effects:
        """A validated copy with some fields changed (e.g. ``seed``)."""
        return dataclasses.replace(self, **changes)

    def seeded(self, seeds: Sequence[int]) -> list[Effects]:
        """One copy per seed: the per-vehicle effects of a Monte Carlo batch."""
        return [self.replace(seed=int(s)) for s in seeds]

    def describe(self) -> list[str]:
        """One line per active effect (empty when all are off)."""
        lines = []
        if self.rotor_on:
            lines.append(self.rotor.describe())
        if self.aero_on:
            lines.append(self.aero.describe())
        if self.wind_on:
            lines.append(self.wind.describe())
        if self.sensing_on:
            lines.append(self.sensing.describe())
        if self.model_error_on:
            lines.append(self.model_error.describe())
        if self.random:
            lines.append(f"seed {self.seed}")
        return lines

    # ------------------------------------------------------------ vocabulary
    def to_dict(self) -> dict:
        """Plain data (the TOML vocabulary of :meth:`from_dict`); inactive effects are left out."""
        out: dict = {"seed": self.seed}
        for name in ("rotor", "aero", "sensing", "model_error"):
            value = getattr(self, name)
            if value is not None and value.active:
                out[name] = {
                    k: (list(v) if isinstance(v, tuple) else v)
                    for k, v in dataclasses.asdict(value).items()
                    if v is not None
                }
        if self.wind_on:
            w = {"mean": list(self.wind.mean)}
            if self.wind.turbulence is not None:
                t = self.wind.turbulence
                w["dryden"] = {"sigma": list(t.sigma), "length": list(t.length)}
                if t.airspeed is not None:
                    w["dryden"]["airspeed"] = t.airspeed
            out["wind"] = w
        return out

    @classmethod
    def from_dict(cls, data: Mapping, source: str = "effects") -> Effects:
        """Effects from plain data (a parsed TOML file), every key checked.

        Tables ``rotor``, ``aero``, ``sensing``, ``model_error`` take their dataclass's fields;
        ``wind`` takes ``mean`` and a table ``dryden`` with either ``sigma``, ``length`` (and
        optionally ``airspeed``) or MIL-F-8785C's ``w20`` (a speed [m/s] or light / moderate /
        severe) and optional ``altitude`` [m].  ``source`` names the file in errors.
        """
        if not isinstance(data, Mapping):
            raise ValueError(f"{source}: expected a table of effects, got {type(data).__name__}")
        allowed = {"seed", "wind", *_SECTIONS}
        unknown = sorted(set(data) - allowed)
        if unknown:
            raise ValueError(f"{source}: unknown key(s) {unknown}; allowed: {sorted(allowed)}")
        kwargs: dict = {}
        if "seed" in data:
            kwargs["seed"] = data["seed"]
        for name, kind in _SECTIONS.items():
            if name in data:
                kwargs[name] = _build(kind, data[name], f"{source} [{name}]")
        if "wind" in data:
            kwargs["wind"] = _wind(data["wind"], f"{source} [wind]")
        try:
            return cls(**kwargs)
        except (TypeError, ValueError) as exc:
            raise ValueError(f"{source}: {exc}") from exc


def _build(kind: type, table: object, where: str):
    if not isinstance(table, Mapping):
        raise ValueError(f"{where}: expected a table, got {table!r}")
    names = [f.name for f in dataclasses.fields(kind)]
    unknown = sorted(set(table) - set(names))
    if unknown:
        raise ValueError(f"{where}: unknown key(s) {unknown}; allowed: {names}")
    values = {k: (tuple(v) if isinstance(v, list) else v) for k, v in table.items()}
    try:
        return kind(**values)
    except (TypeError, ValueError) as exc:
        raise ValueError(f"{where}: {exc}") from exc


def _wind(table: object, where: str) -> Wind:
    if not isinstance(table, Mapping):
        raise ValueError(f"{where}: expected a table, got {table!r}")
    unknown = sorted(set(table) - {"mean", "dryden"})
    if unknown:
        raise ValueError(f"{where}: unknown key(s) {unknown}; allowed: ['dryden', 'mean']")
    turbulence = None
    if "dryden" in table:
        d = table["dryden"]
        w = f"{where[:-1]}.dryden]"
        if not isinstance(d, Mapping):
            raise ValueError(f"{w}: expected a table, got {d!r}")
        explicit, spec = {"sigma", "length", "airspeed"}, {"w20", "altitude", "airspeed"}
        unknown = sorted(set(d) - explicit - spec)
        if unknown:
            raise ValueError(f"{w}: unknown key(s) {unknown}; allowed: {sorted(explicit | spec)}")
        try:
            if "w20" in d:
                if set(d) & {"sigma", "length"}:
                    raise ValueError("give either w20 (and altitude) or sigma and length, not both")
                w20 = d["w20"]
                if isinstance(w20, str):
                    if w20 not in TURBULENCE_W20:
                        raise ValueError(f"w20 must be a speed [m/s] or one of {sorted(TURBULENCE_W20)}, got {w20!r}")
                    w20 = TURBULENCE_W20[w20]
                kw = {k: d[k] for k in ("altitude", "airspeed") if k in d}
                turbulence = Dryden.low_altitude(w20, **kw)
            else:
                missing = sorted({"sigma", "length"} - set(d))
                if missing:
                    raise ValueError(f"missing {missing} (or give w20)")
                turbulence = Dryden(d["sigma"], d["length"], d.get("airspeed"))
        except (TypeError, ValueError) as exc:
            raise ValueError(f"{w}: {exc}") from exc
    try:
        return Wind(tuple(table.get("mean", (0.0, 0.0, 0.0))), turbulence)
    except (TypeError, ValueError) as exc:
        raise ValueError(f"{where}: {exc}") from exc


def model_params(
    params: QuadParams | Sequence[QuadParams], effects: Effects | Sequence[Effects]
) -> QuadParams | list[QuadParams]:
    """The controller parameters for plant ``params`` under ``effects`` (one, or one per vehicle).

    Build the controller with these (``spec.build(model_params(params, effects))``) when a
    :class:`ModelError` is on; :func:`~flatctl.simulation.simulate` checks that it was.

    Parameters
    ----------
    params : QuadParams or sequence of QuadParams
        The plant's parameters: one set for all vehicles, or one per vehicle.
    effects : Effects or sequence of Effects
        The plant effects: one for all vehicles, or one per vehicle (a single entry pairs with
        every entry of the other argument).

    Returns
    -------
    QuadParams or list of QuadParams
        One set when both arguments are single (:meth:`Effects.model_params`), else one per
        vehicle: the controller's model (``params`` with the :class:`ModelError` applied, or
        ``params`` itself when none is on).

    Raises
    ------
    ValueError
        The two sequences have different lengths (neither being of length 1).
    """
    if isinstance(params, QuadParams) and isinstance(effects, Effects):
        return effects.model_params(params)
    plist = [params] if isinstance(params, QuadParams) else list(params)
    elist = [effects] if isinstance(effects, Effects) else list(effects)
    n = max(len(plist), len(elist))
    if len(plist) not in (1, n) or len(elist) not in (1, n):
        raise ValueError(f"model_params: {len(plist)} parameter sets and {len(elist)} effects do not pair up")
    plist = plist * n if len(plist) == 1 else plist
    elist = elist * n if len(elist) == 1 else elist
    return [e.model_params(p) for p, e in zip(plist, elist, strict=True)]
