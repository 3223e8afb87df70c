"""Experiments built on the simulator: helix sweeps and the paper reproduction."""

from .sweep import SweepResult, breaking_point, run_sweep

__all__ = ["SweepResult", "breaking_point", "run_sweep"]
