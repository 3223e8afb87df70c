"""Controllers: the Snap and Mellinger controllers and gains from poles."""

from .base import Command, Controller, ControllerStatus
from .gains import (
    PAPER_POLES,
    GainConvention,
    LoopDesign,
    MellingerGains,
    PoleSet,
    SnapGains,
    mellinger_gains,
    snap_gains,
    stack_gains,
    validate_poles,
)
from .lee import LeeController, LeeGains, lee_gains
from .mellinger import MellingerController
from .snap import SnapAntiWindup, SnapController, SnapLaw, SnapMemory

__all__ = [
    "PAPER_POLES",
    "Command",
    "Controller",
    "ControllerStatus",
    "GainConvention",
    "LeeController",
    "LeeGains",
    "LoopDesign",
    "MellingerController",
    "MellingerGains",
    "PoleSet",
    "SnapAntiWindup",
    "SnapController",
    "SnapGains",
    "SnapLaw",
    "SnapMemory",
    "lee_gains",
    "mellinger_gains",
    "snap_gains",
    "stack_gains",
    "validate_poles",
]
