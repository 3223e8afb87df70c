"""
A minimum-snap course flown by both controllers
===============================================

A loop through five waypoints with yaw (2 s per segment), solved by
:func:`~flatctl.trajectories.minimum_snap` and flown by the Snap and Mellinger controllers.
"""

import numpy as np

from flatctl import QuadParams
from flatctl.controllers import MellingerSpec, SnapSpec
from flatctl.plots import plot_minsnap
from flatctl.simulation import SimConfig, simulate
from flatctl.trajectories import Waypoints, minimum_snap

waypoints = Waypoints(
    position=np.array([[0, 0, 1], [1, 0.5, 1.2], [2, 0, 1], [1, -0.5, 0.8], [0, 0, 1]], dtype=float),
    psi=np.array([0.0, 0.5, 1.0, 0.5, 0.0]),
    times=np.array([0.0, 2.0, 4.0, 6.0, 8.0]),
)
course = minimum_snap(waypoints)
print(f"{waypoints.n_segments} segments, T = {course.total_time:g} s, cost J = {course.cost:.4g}")

params = QuadParams()
runs = []
for spec in (SnapSpec(), MellingerSpec()):
    sim = simulate(spec.build(params), course.trajectory, params, config=SimConfig(duration=course.total_time))
    print(f"{spec.label}: delta = {sim.delta[0]:.2e} m, {sim.reason(0)}")
    runs.append((spec.name, sim))

# %%
# The summary figure ``flatctl minsnap --plot`` draws (written to a PNG file, shown here):
import tempfile  # noqa: E402
from pathlib import Path  # noqa: E402

import matplotlib.image as mpimg  # noqa: E402
import matplotlib.pyplot as plt  # noqa: E402

with tempfile.TemporaryDirectory() as tmp:
    (png,) = plot_minsnap(course, Path(tmp) / "course.png", params, simulations=runs)
    fig, ax = plt.subplots(figsize=(10, 7))
    ax.imshow(mpimg.imread(png))
    ax.set_axis_off()
