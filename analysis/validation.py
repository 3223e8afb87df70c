"""Thin entry: the plant validation report (reports/validation/), same as ``flatctl validate``.

Run: ``python -m analysis.validation`` (add ``--quick`` for a preview); needs ``flatctl[mujoco]``.
"""

from __future__ import annotations

import sys

from flatctl.cli.validate import command

if __name__ == "__main__":
    command.main(args=sys.argv[1:], prog_name="flatctl validate")
