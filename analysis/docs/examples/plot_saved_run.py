"""
Reading a saved run
===================

:meth:`SimResult.save <flatctl.simulation.SimResult.save>` writes a run (``.npz``: everything;
``.csv`` and ``.json``: summaries), ``flatctl simulate --save run.npz`` does the same from the
command line, and :meth:`SimResult.load <flatctl.simulation.SimResult.load>` reads it back with
its recording and configuration.
"""

import tempfile
from pathlib import Path

import matplotlib.pyplot as plt
import numpy as np

from flatctl import QuadParams
from flatctl.controllers import MellingerSpec
from flatctl.plots import figure_style, legend_right, plot_rotor_speeds
from flatctl.simulation import SimConfig, SimResult, simulate
from flatctl.trajectories import Helix

params = QuadParams()
run = simulate(MellingerSpec().build(params), Helix(np.array([0.5, 1.5])), params, config=SimConfig(record=True))

with tempfile.TemporaryDirectory() as tmp:
    path = run.save(Path(tmp) / "run.npz")
    back = SimResult.load(path)

print(f"vehicles: {back.n}; delta [m]: {back.delta}; status: {[back.reason(i) for i in range(back.n)]}")
assert np.array_equal(back.delta, run.delta) and np.array_equal(back.recording.s, run.recording.s)

# %%
# The rotor speeds of the second vehicle (w = 1.5 rad/s) up to its break:
with figure_style():
    fig, ax = plt.subplots(figsize=(8, 3.5))
    plot_rotor_speeds(ax, back, 1, params.s_max)
    ax.set_title(f"loaded run, vehicle 1: {back.reason(1)}")
    legend_right(ax)
