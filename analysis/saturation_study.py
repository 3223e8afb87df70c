"""Rotor saturation study (issue 8): thin entry to ``flatctl saturation``.

Writes reports/saturation/ (README.md, figures, saturation.json) of this checkout.

Run: python -m analysis.saturation_study [--quick] [--quiet] [--out DIR]
"""

from __future__ import annotations

import sys
from pathlib import Path

from flatctl.cli.saturation import command

ROOT = Path(__file__).resolve().parents[1]


def main(argv: list[str] | None = None) -> None:
    args = sys.argv[1:] if argv is None else argv
    quick = "--quick" in args
    default = ROOT / "reports" / ("saturation-quick" if quick else "saturation")
    command.main(args=["--out", str(default), *args], prog_name="python -m analysis.saturation_study")


if __name__ == "__main__":
    main()
