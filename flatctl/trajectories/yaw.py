"""Yaw references for trajectories whose yaw is not part of the path itself.

The paper does not state the yaw reference of its helix experiment.  flatctl's
default is a constant ``psi_T = 0`` (:class:`ConstantYaw`); :class:`TangentYaw`
faces the horizontal direction of travel and winds through +-pi.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

__all__ = ["ConstantYaw", "TangentYaw", "YawReference"]


class YawReference:
    """Base class of yaw references (dispatch on type)."""


@dataclass(frozen=True)
class ConstantYaw(YawReference):
    """psi_T(t) = psi (default 0: i_B towards world x).

    Attributes
    ----------
    psi : float
        The constant yaw [rad] (finite).
    """

    psi: float = 0.0

    def __post_init__(self) -> None:
        if not math.isfinite(self.psi):
            raise ValueError(f"ConstantYaw.psi must be finite, got {self.psi!r}")


@dataclass(frozen=True)
class TangentYaw(YawReference):
    """psi_T faces the horizontal direction of travel (wrapped to (-pi, pi])."""
