"""Plants backed by third-party physics engines (optional extras).

:mod:`flatctl.plants.mujoco` — the quadcopter of Table I in MuJoCo (the ``mujoco`` extra, :func:`flatctl.extras.install_hint`).
:mod:`flatctl.plants.rotorpy` — adapters to RotorPy's simulator (the ``rotorpy`` extra): flatctl controllers in
RotorPy, RotorPy trajectories in flatctl.
The engines are imported lazily: importing this package never needs them.
"""

from .._lazy import lazy_exports

__getattr__, __dir__ = lazy_exports(
    __name__,
    {
        ".mujoco": ("MuJoCoIntegrator", "MuJoCoPlant", "mujoco_available", "quad_mjcf"),
    },
)

__all__ = ["MuJoCoIntegrator", "MuJoCoPlant", "mujoco_available", "quad_mjcf"]
