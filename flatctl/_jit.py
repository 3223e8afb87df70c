"""numba-compiled generated kernels for the batched hot paths.

The kernels are the generated functions of ``flatctl/_generated`` bound to
:data:`flatctl._backends.MATH` and compiled with numba (cached on disk).  Division by
zero yields inf/nan (``error_model="numpy"``) so that the callers can turn singular
points into statuses; no fast-math, so results are IEEE-reproducible.
"""

from __future__ import annotations

import dataclasses
import math

import numba

from ._backends import MATH
from ._generated import control_laws, dynamics, flat_outputs, heading, snap_map, translational

JIT_OPTIONS = {"cache": True, "error_model": "numpy", "fastmath": False, "nogil": True}


def njit(fn=None, **extra):
    """numba.njit with flatctl's options (cache, numpy error model, no fast-math)."""
    options = {**JIT_OPTIONS, **extra}
    if fn is None:
        return lambda f: numba.njit(**options)(f)
    return numba.njit(**options)(fn)


@njit
def wrap(a):
    """Angle wrapped to (-pi, pi] [rad] (compiled; numpy twin: ``flatctl.so3.wrap_angle``)."""
    w = a - 2.0 * math.pi * math.floor((a + math.pi) / (2.0 * math.pi))
    if w <= -math.pi:
        w += 2.0 * math.pi
    return w


#: What numba compiles the generated kernels with: math's functions and the compiled wrap.
NUMBA = dataclasses.replace(MATH, name="numba", wrap=wrap)


def _compile(module, name: str, **extra):
    return njit(module.build(NUMBA)[name], **extra)


rigid_body_rhs = _compile(dynamics, "rigid_body_rhs")
#: The same, inlined into its caller (numba IR inlining): the structure-of-arrays RK4 of
#: ``flatctl.vehicle.dynamics.advance_soa`` loops over vehicles with it, and LLVM vectorizes that loop.
rigid_body_rhs_inline = _compile(dynamics, "rigid_body_rhs", inline="always")
mixer = _compile(dynamics, "mixer")
mixer_inverse = _compile(dynamics, "mixer_inverse")
mixer_x = _compile(dynamics, "mixer_x")
mixer_inverse_x = _compile(dynamics, "mixer_inverse_x")

#: Code of the "x" rotor layout in :attr:`flatctl.vehicle.params.ParamArrays.layout` ("+" is 0).
LAYOUT_X = 1


@njit(inline="always")
def mixer_of(layout, u_1, u_2, u_3, u_4, k_F, k_M, L):
    """Eq. (rotors) of a vehicle's rotor layout (code 0 "+", 1 "x"): (p, tau_x, tau_y, tau_z)."""
    if layout == LAYOUT_X:
        return mixer_x(u_1, u_2, u_3, u_4, k_F, k_M, L)
    return mixer(u_1, u_2, u_3, u_4, k_F, k_M, L)


@njit(inline="always")
def mixer_inverse_of(layout, p, tau_x, tau_y, tau_z, k_F, k_M, L):
    """Inverse of eq. (rotors) of a vehicle's rotor layout: (u_1, u_2, u_3, u_4)."""
    if layout == LAYOUT_X:
        return mixer_inverse_x(p, tau_x, tau_y, tau_z, k_F, k_M, L)
    return mixer_inverse(p, tau_x, tau_y, tau_z, k_F, k_M, L)


acceleration_jerk = _compile(translational, "acceleration_jerk")
acceleration_jerk_as_printed = _compile(translational, "acceleration_jerk_as_printed")
yaw_and_rate = _compile(heading, "yaw_and_rate")
heading_vector = _compile(heading, "heading_vector")
snap_map_kernel = _compile(snap_map, "snap_map")
body_frame = _compile(flat_outputs, "body_frame")
flat_output_rates = _compile(flat_outputs, "flat_output_rates")
flat_output_map = _compile(flat_outputs, "flat_output_map")
#: The control laws (``derivations/control_laws.py``); the controllers' batch loops call them.
#: Inlined into the batch loops (numba IR inlining), so that the per-vehicle array views they are
#: called with cost nothing (no call, no reference counting).
snap_law = _compile(control_laws, "snap_law", inline="always")
mellinger_law = _compile(control_laws, "mellinger_law", inline="always")
lee_law = _compile(control_laws, "lee_law", inline="always")
#: The motor-aware wrapper's laws (``flatctl.controllers.MotorAwareController``): the command through
#: the inverse of the rotor lag, and the lag model over one period.
motor_lead_law = _compile(control_laws, "motor_lead_law", inline="always")
motor_advance_law = _compile(control_laws, "motor_advance_law", inline="always")
