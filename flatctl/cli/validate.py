"""``flatctl validate``: flatctl's plant against MuJoCo (``python -m analysis validation``)."""

from .reports import report_verb

command = report_verb("validate", "validation", "Validate flatctl's plant against MuJoCo (the mujoco extra).")
