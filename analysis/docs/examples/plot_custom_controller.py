"""
A custom controller through the public API
==========================================

A user's controller subclasses :class:`~flatctl.controllers.Controller` (``initial_memory`` and
``step_into``) and is described by a :class:`~flatctl.controllers.ControllerSpec`; it then flies in
:func:`~flatctl.simulation.simulate` and in the sweep runner like Snap and Mellinger.

Here: a PD law on position whose attitude comes from the flat-output map
(:func:`~flatctl.flatness.reference_inputs`) of the commanded acceleration, gains placed from poles
with the cascade design Mellinger uses (:func:`~flatctl.controllers.cascade_designs`).
"""

from dataclasses import dataclass
from typing import ClassVar

import numpy as np

from flatctl import QuadParams
from flatctl.controllers import (
    Command,
    Controller,
    ControllerSpec,
    ControllerStatus,
    GainConvention,
    Loop,
    MellingerSpec,
    cascade_designs,
    model_arrays,
    pole_label,
)
from flatctl.flatness import reference_inputs
from flatctl.studies.sweep import HelixSweep, run_sweep
from flatctl.trajectories import FlatOutput


@dataclass(frozen=True, eq=False)
class PDGains:
    """Diagonal gains: position k_x [N/m], k_v [N s/m]; attitude k_R [N m], k_w [N m s]."""

    k_x: np.ndarray
    k_v: np.ndarray
    k_R: np.ndarray
    k_w: np.ndarray
    designs: tuple = ()


class PDController(Controller):
    """F = m (r''_T - (k_x e + k_v e') / m + g k); attitude and feedforward from the flat-output map."""

    def __init__(self, gains: PDGains, params: QuadParams, dt: float = 0.01) -> None:
        self.gains, self.vehicle, self.params, self.dt = gains, params, model_arrays(params), dt

    def initial_memory(self, n):
        return None

    def step_into(self, state, reference, memory, out: Command):
        g, m = self.gains, self.params.m[:, None]
        a = reference.r_ddot - (g.k_x * (state.r - reference.r) + g.k_v * (state.r_dot - reference.r_dot)) / m
        f = reference
        desired = reference_inputs(
            FlatOutput(f.r, f.r_dot, a, f.r_dddot, f.r_ddddot, f.psi, f.psi_dot, f.psi_ddot), self.vehicle
        )
        force = m * (a + np.array([0.0, 0.0, self.params.g[0]]))
        out.p[:] = np.einsum("ni,ni->n", force, state.R[:, :, 2])
        E = np.einsum("nki,nkj->nij", desired.R, state.R)  # R_d^T R
        e_R = 0.5 * np.stack([E[:, 2, 1] - E[:, 1, 2], E[:, 0, 2] - E[:, 2, 0], E[:, 1, 0] - E[:, 0, 1]], -1)
        out.tau[:] = desired.tau - g.k_R * e_R - g.k_w * (state.omega - desired.omega)
        out.status[:] = ControllerStatus.OK
        return None


@dataclass(frozen=True)
class PDSpec(ControllerSpec):
    attitude_poles: tuple = (-20.0, -20.0)
    position_poles: tuple = (-3.0, -3.0)

    kind: ClassVar[str] = "user-pd"
    name: ClassVar[str] = "PD"
    loops: ClassVar[tuple] = ((Loop.ATTITUDE, 2), (Loop.POSITION, 2))

    @property
    def label(self):
        return f"PD (attitude {pole_label(self.attitude_poles)}, position {pole_label(self.position_poles)})"

    def gains(self, params):
        dp, da = cascade_designs(self.position_poles, self.attitude_poles, params, GainConvention.PLANT, "PD")
        return PDGains(
            k_x=np.full(3, dp.gains[0]),
            k_v=np.full(3, dp.gains[1]),
            k_R=np.array([d.gains[0] for d in da]),
            k_w=np.array([d.gains[1] for d in da]),
            designs=(dp, *da),
        )

    def build_with(self, gains, params, dt):
        return PDController(gains, params, dt)


# %%
# The user's controller (two pole choices, one batch) and Mellinger in the one sweep runner, on the
# paper's helices (one call per controller kind: a batch flies one kind):
sweep = HelixSweep((0.0, 0.4, 0.8, 1.2), duration=10.0)
for specs in ([PDSpec(), PDSpec(attitude_poles=(-40.0, -40.0))], [MellingerSpec()]):
    result = run_sweep(specs, sweep, QuadParams())
    for row, spec in enumerate(specs):
        cells = ", ".join(f"{w:g}: {d:.2e} m" for w, d in zip(sweep.omegas, result.delta[row], strict=True))
        print(f"{spec.label}\n    delta at w [rad/s] = {cells}")
