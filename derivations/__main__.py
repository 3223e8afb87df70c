"""``python -m derivations``: regenerate flatctl/_generated/ and the derivation report."""

from __future__ import annotations

import argparse
import filecmp
import shutil
import sys
import tempfile
import time
from pathlib import Path

from . import GENERATED_DIR, REPORT_DIR, generate_all
from .report import write_report

#: Generated files: Python modules at the top, the C sources (and their README) in c/.
PATTERNS = ("*.py", "c/*.h", "c/*.c", "c/*.md")


def generated_files(folder: Path) -> list[str]:
    """Relative names of the generated files in ``folder`` (the ones ``python -m derivations`` owns)."""
    return sorted(str(p.relative_to(folder)) for pat in PATTERNS for p in folder.glob(pat))


def _install(tmp: Path, dest: Path) -> list[str]:
    """Replace the generated files of ``dest`` by those of ``tmp``; return the changed names."""
    dest.mkdir(parents=True, exist_ok=True)
    new = set(generated_files(tmp))
    old = set(generated_files(dest))
    changed = []
    for name in sorted(new):
        target = dest / name
        target.parent.mkdir(parents=True, exist_ok=True)
        if not target.exists() or not filecmp.cmp(tmp / name, target, shallow=False):
            changed.append(name)
        part = target.with_name(target.name + ".tmp")
        shutil.copyfile(tmp / name, part)
        part.replace(target)
    for name in sorted(old - new):
        (dest / name).unlink()
        changed.append(f"{name} (removed)")
    return changed


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m derivations", description=__doc__)
    parser.add_argument(
        "--out", type=Path, default=GENERATED_DIR, help="folder for the generated kernels (default: flatctl/_generated)"
    )
    parser.add_argument(
        "--report",
        type=Path,
        default=REPORT_DIR,
        help="folder for the derivation report (default: reports/derivations)",
    )
    parser.add_argument("--no-report", action="store_true", help="do not write the report")
    args = parser.parse_args(argv)
    start = time.perf_counter()
    with tempfile.TemporaryDirectory(prefix="flatctl-derive-") as tmp_name:
        tmp = Path(tmp_name)
        results = generate_all(tmp / "generated")
        changed = _install(tmp / "generated", args.out)
        if not args.no_report:
            write_report(results, args.report)
    elapsed = time.perf_counter() - start
    n_checks = sum(len(r.checks) for r in results)
    n_differs = sum(1 for r in results for c in r.checks if c.verdict != "agrees")
    for r in results:
        print(f"{r.module}: {', '.join(r.files)}  ({len(r.checks)} checks of the paper)")
    if changed:
        print(f"regenerated into {args.out}: {', '.join(changed)}")
    else:
        print(f"{args.out}: up to date (no file changed)")
    if not args.no_report:
        print(f"report: {args.report / 'README.md'} ({n_checks} checks, {n_differs} where the paper differs)")
    print(f"done in {elapsed:.1f} s")
    return 0


if __name__ == "__main__":
    sys.exit(main())
