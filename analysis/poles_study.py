"""Regenerate ``reports/poles/`` — the same as ``flatctl poles report`` (options pass through).

Run: python -m analysis.poles_study [--reuse] [--dask tcp://HOST:8786] [--out reports/poles]
"""

from __future__ import annotations

import sys

from flatctl.cli.poles import command


def main(argv: list[str] | None = None) -> None:
    command.main(["report", *(sys.argv[1:] if argv is None else argv)], prog_name="python -m analysis.poles_study")


if __name__ == "__main__":
    main()
