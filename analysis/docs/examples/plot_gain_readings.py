"""
Comparing gain readings
=======================

The paper's table gives Mellinger's poles but not whether its gains are scaled by the mass and
inertia. :class:`~flatctl.controllers.GainConvention` offers both readings; the same poles give
different gains, different realized poles and different breaking points.
"""

import matplotlib.pyplot as plt
import numpy as np

from flatctl import QuadParams
from flatctl.controllers import GainConvention, MellingerSpec, mellinger_gains
from flatctl.plots import figure_style, legend_right
from flatctl.studies.sweep import HelixSweep, run_sweep

params = QuadParams()
for convention in GainConvention:
    gains = mellinger_gains(attitude_poles=(-0.5 + 3j, -0.5 - 3j), params=params, convention=convention)
    print(f"{convention.value}:")
    for design in gains.designs:
        print(f"    {design.loop}: requested {np.round(design.requested, 3)}, realized {np.round(design.realized, 3)}")

# %%
# Both readings on the paper's helix sweep (delta: the maximum tracking error of each run):
sweep = HelixSweep(tuple(np.round(np.arange(0.0, 1.61, 0.2), 10)))
specs = [MellingerSpec(convention=c) for c in GainConvention]
result = run_sweep(specs, sweep, params)
with figure_style():
    fig, ax = plt.subplots(figsize=(8, 4))
    for row, spec in enumerate(specs):
        ok = result.ok[row]
        ax.semilogy(np.asarray(sweep.omegas)[ok], result.delta[row][ok], "o-", label=f"{spec.convention.value} gains")
    ax.set_xlabel("helix angular speed w [rad/s]")
    ax.set_ylabel("delta = max |r - r_T| [m]")
    ax.set_title("Mellinger, paper's complex attitude poles (missing: broke)")
    legend_right(ax)
