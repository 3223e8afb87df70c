"""
A custom trajectory
===================

Any reference that evaluates to :class:`~flatctl.trajectories.FlatOutput` at arbitrary times is a
:class:`~flatctl.trajectories.Trajectory`. Here: a horizontal figure eight (a Lissajous curve) at
1 m height, with its four derivatives in closed form, flown by the Snap controller.
"""

from dataclasses import dataclass

import matplotlib.pyplot as plt
import numpy as np

from flatctl import QuadParams
from flatctl.controllers import SnapController
from flatctl.plots import figure_style, legend_below, plot_components, plot_rotor_speeds
from flatctl.simulation import SimConfig, simulate
from flatctl.trajectories import FlatOutput, Trajectory


@dataclass(frozen=True)
class FigureEight(Trajectory):
    """x = a sin(w t), y = (a/2) sin(2 w t), z = height; yaw 0.

    Attributes
    ----------
    a : float
        Half-width [m].
    w : float
        Angular speed [rad/s].
    height : float
        [m].
    duration : float
        [s].
    """

    a: float = 1.0
    w: float = 0.8
    height: float = 1.0
    duration: float = 8.0

    def flat_output(self, t):
        t = np.asarray(t, dtype=float)
        a, w = self.a, self.w
        r = []
        for k in range(5):  # k-th derivative of sin(c t) is c^k sin(c t + k pi/2)
            x = a * w**k * np.sin(w * t + k * np.pi / 2)
            y = 0.5 * a * (2 * w) ** k * np.sin(2 * w * t + k * np.pi / 2)
            z = np.full_like(t, self.height if k == 0 else 0.0)
            r.append(np.stack([x, y, z], axis=-1))
        zero = np.zeros_like(t)
        return FlatOutput(*r, psi=zero, psi_dot=zero, psi_ddot=zero)


params = QuadParams()
reference = FigureEight()
# start on the reference at t = 0 with its velocity: a flat output is a full state
result = simulate(SnapController(), reference, params, config=SimConfig(duration=reference.duration, record=True))
print(f"delta = {result.delta[0]:.2e} m, status: {result.reason(0)}")

# %%
# The components against time and the rotor speeds the controller asked for:
with figure_style():
    fig = plt.figure(figsize=(10, 6))
    grid = fig.add_gridspec(3, 2)
    stack = [fig.add_subplot(grid[a, 0]) for a in range(3)]
    plot_components(stack, result, 0)
    ax = fig.add_subplot(grid[:, 1])
    plot_rotor_speeds(ax, result, 0, params.s_max)
    legend_below(fig, ncol=5)
    fig.suptitle("Figure eight flown by the Snap controller")
