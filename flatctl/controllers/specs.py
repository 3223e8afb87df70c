"""Typed descriptions of controller configurations (what to build, not how).

A spec names a controller kind, its poles, gain convention and law; ``build(params)``
places the gains and returns the controller.  Studies, reports and the command line pass
specs around so that every configuration has one label, one construction path and one
vocabulary:

* :meth:`ControllerSpec.with_poles` replaces the poles of one :class:`Loop` (pole studies);
* :meth:`ControllerSpec.to_dict` / :func:`spec_from_dict` round-trip a spec through JSON;
* :func:`spec_from_options` is the one parser from command-line strings (``flatctl simulate``,
  ``flatctl poles``, ``flatctl minsnap``), which refuses options that do not apply to the kind.

Users add a controller kind by subclassing :class:`ControllerSpec` as a frozen dataclass
(see ``tests/test_custom_controller.py``); :func:`build_batch` and the studies then work
with it unchanged.
"""

from __future__ import annotations

import dataclasses
from abc import ABC, abstractmethod
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from enum import Enum
from typing import Any, ClassVar

from ..vehicle.params import QuadParams
from .base import Controller
from .gains import (
    PAPER_POLES,
    GainConvention,
    mellinger_gains,
    snap_gains,
    stack_gains,
    validate_poles,
)
from .mellinger import MellingerController
from .snap import SnapAntiWindup, SnapController, SnapLaw

__all__ = [
    "ControllerSpec",
    "LeeSpec",
    "Loop",
    "MellingerSpec",
    "SnapSpec",
    "build_batch",
    "parse_poles",
    "pole_label",
    "spec_from_dict",
    "spec_from_options",
]


class Loop(Enum):
    """A loop whose poles a spec exposes (pole studies vary one)."""

    ATTITUDE = "attitude"
    POSITION = "position"
    YAW = "yaw"


def pole_label(poles: Sequence[complex]) -> str:
    """Compact text of a pole set, e.g. ``-0.5±3j`` or ``-10 x4``.

    Parameters
    ----------
    poles : sequence of complex
        The poles [1/s].

    Returns
    -------
    str
    """
    poles = [complex(p) for p in poles]
    if all(p == poles[0] for p in poles):
        p = poles[0]
        return f"{p.real:g} x{len(poles)}" if p.imag == 0 else f"{p:g} x{len(poles)}"
    out, used = [], [False] * len(poles)
    for i, p in enumerate(poles):
        if used[i]:
            continue
        used[i] = True
        if p.imag != 0:
            for j in range(i + 1, len(poles)):
                if not used[j] and abs(poles[j] - p.conjugate()) < 1e-12:
                    used[j] = True
                    out.append(f"{p.real:g}±{abs(p.imag):g}j")
                    break
            else:
                out.append(f"{p:g}")
        else:
            out.append(f"{p.real:g}")
    return ", ".join(out)


def parse_poles(text: str, name: str) -> tuple[complex, ...]:
    """Poles from text such as ``"-10,-10"`` or ``"-0.5+3j,-0.5-3j"``.

    Parameters
    ----------
    text : str
        Comma-separated real or complex numbers [1/s].
    name : str
        The option that gave them, for the message.

    Returns
    -------
    tuple of complex
        The poles [1/s] (not yet checked for stability: see
        :func:`~flatctl.controllers.validate_poles`).

    Raises
    ------
    ValueError
        Naming ``name`` and the expected form, when the text is not a list of numbers.
    """
    try:
        poles = tuple(complex(part.strip().replace(" ", "")) for part in text.split(",") if part.strip())
    except ValueError:
        raise ValueError(f"{name}: cannot read poles {text!r}; use e.g. -10,-10 or -0.5+3j,-0.5-3j") from None
    if not poles:
        raise ValueError(f"{name}: no poles in {text!r}; use e.g. -10,-10 or -0.5+3j,-0.5-3j")
    return poles


def _poles_to_json(poles: Sequence[complex]) -> list[list[float]]:
    return [[complex(p).real, complex(p).imag] for p in poles]


def _poles_from_json(items) -> tuple[complex, ...]:
    return tuple(complex(a, b) for a, b in items)


class ControllerSpec(ABC):
    """A controller configuration: kind, poles and options (subclasses are frozen dataclasses).

    Attributes
    ----------
    kind : str
        The vocabulary name (``"snap"``, ``"mellinger"``, ``"lee"``): ``--controller`` values
        and the ``kind`` of :meth:`to_dict`.
    name : str
        The human name in labels (``"Snap"``).
    loops : tuple of (Loop, int)
        The loops whose poles the spec exposes, with their number of poles.
    """

    kind: ClassVar[str]
    name: ClassVar[str]
    loops: ClassVar[tuple[tuple[Loop, int], ...]]
    _registry: ClassVar[dict[str, type[ControllerSpec]]] = {}

    def __init_subclass__(cls, **kwargs: Any) -> None:
        super().__init_subclass__(**kwargs)
        kind = cls.__dict__.get("kind")
        if isinstance(kind, str):
            ControllerSpec._registry[kind] = cls

    @property
    @abstractmethod
    def label(self) -> str:
        """One line naming the configuration (reports, tables)."""

    @property
    def short_label(self) -> str:
        """A few words naming the configuration without its poles and saturation options (groups
        configurations in study tables; default: the ``name``)."""
        return self.name

    @abstractmethod
    def gains(self, params: QuadParams) -> Any:
        """Place the gains for the vehicle model ``params`` (python-control)."""

    @abstractmethod
    def build_with(self, gains: Any, params: QuadParams, dt: float) -> Controller:
        """The controller of this kind with the given (possibly stacked) gains."""

    def build(self, params: QuadParams = QuadParams(), dt: float = 0.01) -> Controller:
        """The controller: gains placed for ``params``, period ``dt`` [s]."""
        return self.build_with(self.gains(params), params, dt)

    @property
    def batch_key(self) -> tuple:
        """Specs that may share one batched controller have equal keys (default: the kind)."""
        return (type(self),)

    #: The generated control law this kind runs (``SECTIONS["<law>_law"]`` of
    #: ``flatctl/_generated/control_laws.py``), from which :mod:`flatctl.linearization` builds
    #: its symbolic closed loop; None: no generated law (no linearization).
    generated_law: ClassVar[str | None] = None

    @property
    def law_options(self) -> dict[str, bool]:
        """The generated law's option flags by input name (default: none)."""
        return {}

    @property
    def model_key(self) -> ControllerSpec:
        """What a symbolic closed-loop model depends on: the kind and its law options, not the
        poles or gain convention (gains are a model input); equal keys share one model."""
        return type(self)()

    def poles(self, loop: Loop) -> tuple[complex, ...]:
        """The poles of ``loop`` [1/s]."""
        return tuple(getattr(self, self._pole_field(loop)))

    def with_poles(self, loop: Loop, poles: Sequence[complex]) -> ControllerSpec:
        """The same configuration with the poles of ``loop`` replaced (a pair fills a 4-pole loop twice).

        Raises
        ------
        ValueError
            If the kind has no such loop or the number of poles does not fit.
        """
        field = self._pole_field(loop)
        order = dict(self.loops)[loop]
        poles = tuple(complex(p) for p in poles)
        if len(poles) == 2 and order == 4:
            poles = poles + poles
        validate_poles(poles, order, f"{self.name} {loop.value} poles")
        return dataclasses.replace(self, **{field: poles})

    def _pole_field(self, loop: Loop) -> str:
        if loop not in dict(self.loops):
            have = ", ".join(lp.value for lp, _ in self.loops)
            raise ValueError(f"the {self.name} controller has no {loop.value} loop (its loops: {have})")
        return f"{loop.value}_poles"

    def to_dict(self) -> dict:
        """JSON-ready description; :func:`spec_from_dict` reads it back."""
        out: dict[str, Any] = {"kind": self.kind}
        for f in dataclasses.fields(self):  # type: ignore[arg-type]
            value = getattr(self, f.name)
            if f.name.endswith("_poles"):
                out[f.name] = _poles_to_json(value)
            elif isinstance(value, Enum):
                out[f.name] = value.value
            elif dataclasses.is_dataclass(value):
                out[f.name] = {g.name: getattr(value, g.name) for g in dataclasses.fields(value)}
            else:
                out[f.name] = value
        return out

    @classmethod
    def from_dict(cls, d: Mapping[str, Any]) -> ControllerSpec:
        """Inverse of :meth:`to_dict` for this class (see :func:`spec_from_dict`)."""
        kwargs: dict[str, Any] = {}
        for f in dataclasses.fields(cls):  # type: ignore[arg-type]
            if f.name not in d:
                continue
            value = d[f.name]
            default = f.default if f.default is not dataclasses.MISSING else None
            if f.name.endswith("_poles"):
                value = _poles_from_json(value)
            elif isinstance(default, Enum):
                value = type(default)(value)
            elif dataclasses.is_dataclass(default):
                value = type(default)(**value)
            kwargs[f.name] = value
        return cls(**kwargs)


def spec_from_dict(d: Mapping[str, Any]) -> ControllerSpec:
    """The spec of a :meth:`ControllerSpec.to_dict` dictionary (dispatch on its ``kind``).

    Parameters
    ----------
    d : mapping
        A dictionary written by ``to_dict`` (a ``kind`` and the spec's fields).

    Returns
    -------
    ControllerSpec
        The spec, of the class registered for the kind (user specs included).

    Raises
    ------
    ValueError
        If the kind is unknown.
    """
    kind = d.get("kind")
    cls = ControllerSpec._registry.get(kind)  # type: ignore[arg-type]
    if cls is None:
        raise ValueError(f"unknown controller kind {kind!r}; known: {', '.join(sorted(ControllerSpec._registry))}")
    return cls.from_dict(d)


@dataclass(frozen=True)
class SnapSpec(ControllerSpec):
    """A Snap controller configuration.

    Attributes
    ----------
    law : SnapLaw
        Which form of the law (default: the derived one).
    position_poles : tuple of 4 complex
        Poles of the 4th-order position error dynamics [1/s] (Table "Used poles": -10 x4).
    yaw_poles : tuple of 2 complex
        Poles of the yaw error dynamics [1/s] (-10 x2).
    anti_windup : SnapAntiWindup
        Re-synchronization of the stored thrust with the delivered one (flatctl's option).
    """

    law: SnapLaw = SnapLaw.CORRECTED  # type: ignore[attr-defined]
    position_poles: tuple[complex, ...] = PAPER_POLES.snap_position
    yaw_poles: tuple[complex, ...] = PAPER_POLES.snap_yaw
    anti_windup: SnapAntiWindup = SnapAntiWindup.NONE

    kind: ClassVar[str] = "snap"
    name: ClassVar[str] = "Snap"
    generated_law: ClassVar[str | None] = "snap"
    loops: ClassVar[tuple[tuple[Loop, int], ...]] = ((Loop.POSITION, 4), (Loop.YAW, 2))

    def __post_init__(self) -> None:
        if not isinstance(self.law, SnapLaw):
            raise TypeError(f"SnapSpec.law must be a SnapLaw, got {self.law!r}")
        if not isinstance(self.anti_windup, SnapAntiWindup):
            raise TypeError(
                f"SnapSpec.anti_windup must be a SnapAntiWindup (NONE, THRUST, THRUST_AND_RATE), got {self.anti_windup!r}"
            )

    @property
    def label(self) -> str:
        extra = ""
        if (self.position_poles, self.yaw_poles) != (PAPER_POLES.snap_position, PAPER_POLES.snap_yaw):
            extra = f", poles {pole_label(self.position_poles)} / {pole_label(self.yaw_poles)}"
        aw = "" if self.anti_windup is SnapAntiWindup.NONE else f", anti-windup {self.anti_windup.value}"
        return f"Snap ({self.law.label}{extra}){aw}"

    @property
    def short_label(self) -> str:
        """``Snap``, or ``Snap (<law>)`` for a law other than the default (anti-windup not named)."""
        return "Snap" if self.law == SnapSpec().law else f"Snap ({self.law.label})"

    def gains(self, params: QuadParams):
        return snap_gains(self.position_poles, self.yaw_poles)

    def build_with(self, gains, params: QuadParams, dt: float) -> SnapController:
        return SnapController(gains, params, self.law, dt, anti_windup=self.anti_windup)

    @property
    def law_options(self) -> dict[str, bool]:
        """The law's flags (feedforward terms, printed jerk sign, midpoint hold)."""
        law = self.law
        return {
            "snap_feedforward": law.snap_feedforward,
            "yaw_feedforward": law.yaw_feedforward,
            "jerk_sign_as_printed": law.jerk_sign_as_printed,
            "midpoint_hold": law.midpoint_hold,
        }

    @property
    def model_key(self) -> SnapSpec:
        """The law alone (anti-windup acts only on saturated rotors, outside the linear model)."""
        return SnapSpec(law=self.law)

    @property
    def batch_key(self) -> tuple:
        """Snap specs share a batch when law and anti-windup agree (they are not per vehicle)."""
        return (SnapSpec, self.law, self.anti_windup)

    def to_dict(self) -> dict:
        d = super().to_dict()
        if self.anti_windup is SnapAntiWindup.NONE:  # files written before the option stay byte-identical
            del d["anti_windup"]
        return d


@dataclass(frozen=True)
class _CascadeSpec(ControllerSpec):
    """Shared part of the cascaded controllers' specs (position loop -> attitude loop)."""

    attitude_poles: tuple[complex, ...] = PAPER_POLES.mellinger_attitude_complex
    position_poles: tuple[complex, ...] = PAPER_POLES.mellinger_position
    convention: GainConvention = GainConvention.PLANT

    loops: ClassVar[tuple[tuple[Loop, int], ...]] = ((Loop.ATTITUDE, 2), (Loop.POSITION, 2))

    def __post_init__(self) -> None:
        if not isinstance(self.convention, GainConvention):
            raise TypeError(
                f"{type(self).__name__}.convention must be a GainConvention (PLANT or MONIC), got {self.convention!r}"
            )

    @property
    def pole_kind(self) -> str:
        """``"complex"`` or ``"real"``: the attitude poles requested."""
        return "complex" if any(complex(p).imag != 0 for p in self.attitude_poles) else "real"

    @property
    def label(self) -> str:
        poles = pole_label(self.attitude_poles)
        pos = ""
        if self.position_poles != PAPER_POLES.mellinger_position:
            pos = f", position poles {pole_label(self.position_poles)}"
        return f"{self.name} ({self.pole_kind} attitude poles {poles}{pos}, {self.convention.value} gains)"

    @property
    def short_label(self) -> str:
        """E.g. ``Mellinger complex, plant``: the attitude pole kind and the gain convention."""
        return f"{self.name} {self.pole_kind}, {self.convention.value}"


@dataclass(frozen=True)
class MellingerSpec(_CascadeSpec):
    """A Mellinger controller configuration (attitude poles, position poles, gain convention).

    Attributes
    ----------
    attitude_poles : tuple of complex
        Attitude loop poles [1/s], the same on the three body axes (default: the paper's complex
        set, -0.5 +- 3j).
    position_poles : tuple of complex
        Position loop poles [1/s] (default -5, -5).
    convention : GainConvention
        Reading of the gains: ``PLANT`` (scaled by m and J, the default) or ``MONIC``.
    """

    kind: ClassVar[str] = "mellinger"
    name: ClassVar[str] = "Mellinger"
    generated_law: ClassVar[str | None] = "mellinger"

    def gains(self, params: QuadParams):
        return mellinger_gains(self.position_poles, self.attitude_poles, params, self.convention)

    def build_with(self, gains, params: QuadParams, dt: float) -> MellingerController:
        return MellingerController(gains, params, dt)


@dataclass(frozen=True)
class LeeSpec(_CascadeSpec):
    """A Lee et al. (CDC 2010) geometric controller configuration (same pole design as Mellinger).

    Attributes
    ----------
    attitude_poles : tuple of complex
        Attitude loop poles [1/s], the same on the three body axes (default: the paper's complex
        set, -0.5 +- 3j).
    position_poles : tuple of complex
        Position loop poles [1/s] (default -5, -5).
    convention : GainConvention
        Reading of the gains: ``PLANT`` (scaled by m and J, the default) or ``MONIC``.
    """

    kind: ClassVar[str] = "lee"
    name: ClassVar[str] = "Lee"
    generated_law: ClassVar[str | None] = "lee"

    def gains(self, params: QuadParams):
        from .lee import lee_gains

        return lee_gains(self.position_poles, self.attitude_poles, params, self.convention)

    def build_with(self, gains, params: QuadParams, dt: float):
        from .lee import LeeController

        return LeeController(gains, params, dt)


def build_batch(specs: Sequence[ControllerSpec], params: QuadParams = QuadParams(), dt: float = 0.01) -> Controller:
    """One batched controller for N specs of one kind (per-vehicle gains, stacked).

    The specs must share their :attr:`~ControllerSpec.batch_key` (the kind, and for the Snap
    controller the law and anti-windup); poles and gain conventions may differ per vehicle.
    Gains are placed once per distinct spec.

    Parameters
    ----------
    specs : sequence of ControllerSpec
        One per vehicle, of one kind.
    params : QuadParams
        The vehicle the gains are placed for.
    dt : float
        Control period [s].

    Returns
    -------
    Controller
        One controller for the batch of ``len(specs)`` vehicles.
    """
    if not specs:
        raise ValueError("build_batch: need at least one spec")
    keys = {s.batch_key for s in specs}
    if len(keys) != 1:
        raise TypeError(
            "build_batch: all specs must be of one controller kind (and, for Snap, share the law and "
            f"anti-windup); got {len(keys)} different kinds"
        )
    placed: dict[ControllerSpec, Any] = {}
    gains = [placed[s] if s in placed else placed.setdefault(s, s.gains(params)) for s in specs]
    if len(placed) == 1:
        return specs[0].build_with(gains[0], params, dt)
    return specs[0].build_with(stack_gains(gains), params, dt)


# --------------------------------------------------------------------------- the one parser of strings

#: ``--variant`` names of the Snap law (midpoint hold is the separate ``--midpoint-hold``).
SNAP_VARIANTS = {
    "corrected": SnapLaw.CORRECTED,  # type: ignore[attr-defined]
    "paper": SnapLaw.PAPER,  # type: ignore[attr-defined]
    "paper-fixed-sign": SnapLaw.PAPER_FIXED_SIGN,  # type: ignore[attr-defined]
}

#: Named attitude pole sets of the paper's Table "Used poles" (``--attitude-poles real|complex``).
ATTITUDE_POLE_SETS = {
    "complex": PAPER_POLES.mellinger_attitude_complex,
    "real": PAPER_POLES.mellinger_attitude_real,
}

#: Which options apply to which kind (option name -> kinds).
_APPLIES = {
    "variant": ("snap",),
    "midpoint_hold": ("snap",),
    "anti_windup": ("snap",),
    "yaw_poles": ("snap",),
    "attitude_poles": ("mellinger", "lee"),
    "convention": ("mellinger", "lee"),
}
_FLAGS = {
    "variant": "--variant",
    "midpoint_hold": "--midpoint-hold",
    "anti_windup": "--anti-windup",
    "yaw_poles": "--yaw-poles",
    "attitude_poles": "--attitude-poles",
    "convention": "--gains-convention",
    "position_poles": "--position-poles",
}


def spec_from_options(
    controller: str,
    *,
    variant: str = "corrected",
    midpoint_hold: bool = False,
    anti_windup: str = "none",
    position_poles: str | None = None,
    yaw_poles: str | None = None,
    attitude_poles: str | None = None,
    convention: str = "plant",
    given: frozenset[str] | set[str] = frozenset(),
) -> ControllerSpec:
    """The one parser from command-line strings to a spec (every command uses it).

    Parameters
    ----------
    controller : {"snap", "mellinger", "lee"}
    variant, midpoint_hold, anti_windup, yaw_poles : Snap only
    attitude_poles, convention : Mellinger and Lee only
    position_poles : str, optional
        4 poles (Snap) or 2 (Mellinger, Lee); default Table "Used poles".
    given : set of str
        Names of the options the user set explicitly; one that does not apply to
        ``controller`` is an error (not silently ignored).

    Returns
    -------
    ControllerSpec
        SnapSpec, MellingerSpec or LeeSpec.

    Raises
    ------
    ValueError
        Naming the option and what is allowed.
    """
    cls = ControllerSpec._registry.get(controller)
    if cls is None:
        raise ValueError(f"--controller: unknown controller {controller!r}; choose from snap, mellinger, lee")
    for name in sorted(given):
        kinds = _APPLIES.get(name)
        if kinds is not None and controller not in kinds:
            raise ValueError(
                f"{_FLAGS[name]} does not apply to the {cls.name} controller (it applies to {', '.join(kinds)})"
            )
    if controller == "snap":
        if variant not in SNAP_VARIANTS:
            raise ValueError(f"--variant: unknown Snap law {variant!r}; choose from {', '.join(SNAP_VARIANTS)}")
        law = dataclasses.replace(SNAP_VARIANTS[variant], midpoint_hold=bool(midpoint_hold))
        try:
            aw = SnapAntiWindup(anti_windup)
        except ValueError:
            choices = ", ".join(a.value for a in SnapAntiWindup)
            raise ValueError(f"--anti-windup: unknown mode {anti_windup!r}; choose from {choices}") from None
        spec: ControllerSpec = SnapSpec(law=law, anti_windup=aw)
        if yaw_poles:
            spec = spec.with_poles(Loop.YAW, parse_poles(yaw_poles, "--yaw-poles"))
    else:
        try:
            conv = GainConvention(convention)
        except ValueError:
            raise ValueError(f"--gains-convention: unknown convention {convention!r}; choose plant or monic") from None
        spec = cls(convention=conv)  # type: ignore[call-arg]
        if attitude_poles:
            att = ATTITUDE_POLE_SETS.get(attitude_poles) or parse_poles(attitude_poles, "--attitude-poles")
            spec = _with_poles(spec, Loop.ATTITUDE, att, "--attitude-poles")
    if position_poles:
        spec = _with_poles(spec, Loop.POSITION, parse_poles(position_poles, "--position-poles"), "--position-poles")
    return spec


def _with_poles(spec: ControllerSpec, loop: Loop, poles: Sequence[complex], flag: str) -> ControllerSpec:
    order = dict(spec.loops)[loop]
    if len(poles) != order:
        raise ValueError(f"{flag}: the {spec.name} {loop.value} loop takes {order} poles, got {len(poles)}")
    try:
        return spec.with_poles(loop, poles)
    except ValueError as exc:
        raise ValueError(f"{flag}: {exc}") from None
