"""Typed descriptions of controller configurations (what to build, not how).

A spec names a controller, its poles, gain convention and law; ``build(params)``
places the gains and returns the controller.  Experiments, studies and the CLI pass
specs around so every configuration has one label and one construction path.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

from ..vehicle.params import QuadParams
from .base import Controller
from .gains import (
    PAPER_POLES,
    GainConvention,
    mellinger_gains,
    snap_gains,
    stack_gains,
)
from .mellinger import MellingerController
from .snap import SnapController, SnapLaw

__all__ = ["ControllerSpec", "LeeSpec", "MellingerSpec", "SnapSpec", "build_batch", "pole_label"]


def pole_label(poles: Sequence[complex]) -> str:
    """Compact text of a pole set, e.g. ``-0.5±3j`` or ``-10 x4``."""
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


@dataclass(frozen=True)
class SnapSpec:
    """A Snap controller configuration."""

    law: SnapLaw = SnapLaw.CORRECTED  # type: ignore[attr-defined]
    position_poles: tuple[complex, ...] = PAPER_POLES.snap_position
    yaw_poles: tuple[complex, ...] = PAPER_POLES.snap_yaw

    @property
    def label(self) -> str:
        extra = ""
        if (self.position_poles, self.yaw_poles) != (PAPER_POLES.snap_position, PAPER_POLES.snap_yaw):
            extra = f", poles {pole_label(self.position_poles)} / {pole_label(self.yaw_poles)}"
        return f"Snap ({self.law.label}{extra})"

    def gains(self, params: QuadParams):
        return snap_gains(self.position_poles, self.yaw_poles)

    def build(self, params: QuadParams = QuadParams(), dt: float = 0.01) -> SnapController:
        return self.build_with(self.gains(params), params, dt)

    def build_with(self, gains, params: QuadParams, dt: float) -> SnapController:
        """The controller of this kind with the given (possibly stacked) gains."""
        return SnapController(gains, params, self.law, dt)

    @property
    def batch_key(self) -> tuple:
        """Specs that may share one batched controller have equal keys (the law is not per vehicle)."""
        return (SnapSpec, self.law)


@dataclass(frozen=True)
class _CascadeSpec:
    """Shared part of the cascaded controllers' specs (position loop -> attitude loop)."""

    attitude_poles: tuple[complex, ...] = PAPER_POLES.mellinger_attitude_complex
    position_poles: tuple[complex, ...] = PAPER_POLES.mellinger_position
    convention: GainConvention = GainConvention.PLANT

    _name = "cascade"

    @property
    def pole_kind(self) -> str:
        return "complex" if any(complex(p).imag != 0 for p in self.attitude_poles) else "real"

    @property
    def label(self) -> str:
        poles = pole_label(self.attitude_poles)
        pos = ""
        if self.position_poles != PAPER_POLES.mellinger_position:
            pos = f", position poles {pole_label(self.position_poles)}"
        return f"{self._name} ({self.pole_kind} attitude poles {poles}{pos}, {self.convention.value} gains)"

    def build(self, params: QuadParams = QuadParams(), dt: float = 0.01) -> Controller:
        return self.build_with(self.gains(params), params, dt)

    @property
    def batch_key(self) -> tuple:
        return (type(self),)


@dataclass(frozen=True)
class MellingerSpec(_CascadeSpec):
    """A Mellinger controller configuration."""

    _name = "Mellinger"

    def gains(self, params: QuadParams):
        return mellinger_gains(self.position_poles, self.attitude_poles, params, self.convention)

    def build_with(self, gains, params: QuadParams, dt: float) -> MellingerController:
        """The controller of this kind with the given (possibly stacked) gains."""
        return MellingerController(gains, params, dt)


@dataclass(frozen=True)
class LeeSpec(_CascadeSpec):
    """A Lee et al. (CDC 2010) geometric controller configuration (same pole design as Mellinger)."""

    _name = "Lee"

    def gains(self, params: QuadParams):
        from .lee import lee_gains

        return lee_gains(self.position_poles, self.attitude_poles, params, self.convention)

    def build_with(self, gains, params: QuadParams, dt: float):
        """The controller of this kind with the given (possibly stacked) gains."""
        from .lee import LeeController

        return LeeController(gains, params, dt)


def build_batch(specs: Sequence, params: QuadParams = QuadParams(), dt: float = 0.01) -> Controller:
    """One batched controller for N specs of one kind (per-vehicle gains, stacked).

    The specs must share their :attr:`batch_key` (the kind, and for the Snap controller the
    law); poles and gain conventions may differ per vehicle.
    """
    if not specs:
        raise ValueError("build_batch: need at least one spec")
    keys = {s.batch_key for s in specs}
    if len(keys) != 1:
        raise TypeError(
            "build_batch: all specs must be of one controller kind (and, for Snap, share the law); "
            f"got {len(keys)} different kinds"
        )
    return specs[0].build_with(stack_gains([s.gains(params) for s in specs]), params, dt)


#: Any controller configuration.
ControllerSpec = SnapSpec | MellingerSpec | LeeSpec
