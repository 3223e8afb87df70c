"""
A pole study
============

Fly a grid of Mellinger attitude pole pairs (natural frequency x damping ratio) over a short
helix sweep and map the breaking point; the hover linearization of each grid point comes with it.
The full study of the report (``flatctl poles report``) is a 20 x 20 grid over 21 helices.
"""

import matplotlib.pyplot as plt
import numpy as np

from flatctl.controllers import Loop, MellingerSpec
from flatctl.plots import figure_style
from flatctl.studies.poles import PoleGrid, PoleStudy, run_study
from flatctl.studies.sweep import HelixSweep

grid = PoleGrid.geometric(2.0, 60.0, 6, (0.3, 0.6, 1.0))
study = PoleStudy(MellingerSpec(), Loop.ATTITUDE, grid, HelixSweep((0.0, 0.5, 1.0, 1.5), duration=10.0))
result = run_study(study)
print(f"{study.n_runs} runs; largest real part at hover [1/s]:\n{np.round(result.hover_max_real, 2)}")

# %%
# Breaking point of each grid point (``inf``: no run of the sweep broke):
bp = np.where(np.isinf(result.breaking_point), np.nan, result.breaking_point)
with figure_style():
    fig, ax = plt.subplots(figsize=(6, 4))
    for j, zeta in enumerate(grid.damping_ratios):
        ax.semilogx(grid.natural_frequencies, bp[:, j], "o-", label=f"zeta = {zeta:g}")
    ax.set_xticks(grid.natural_frequencies, [f"{w:.3g}" for w in grid.natural_frequencies], minor=False)
    ax.set_xticks([], minor=True)
    ax.set_xlabel("attitude natural frequency w_n [rad/s]")
    ax.set_ylabel("breaking point omega* [rad/s]")
    ax.set_title("Mellinger attitude poles (missing: no break up to 1.5 rad/s)")
    ax.legend(loc="upper left", bbox_to_anchor=(1.01, 1.0))
