"""The project as a user meets it: one version, metadata files, scripts that answer --help without
side effects, derivations that never write into an installed package."""

from __future__ import annotations

import os
import re
import shutil
import subprocess
import sys
import tomllib
from pathlib import Path

import pytest

import flatctl

ROOT = Path(__file__).resolve().parents[1]
BENCHMARKS = sorted(p.stem for p in (ROOT / "analysis" / "benchmarks").glob("*.py") if not p.stem.startswith("_"))


def test_the_version_is_defined_once():
    meta = tomllib.loads((ROOT / "pyproject.toml").read_text())
    assert "version" not in meta["project"] and "version" in meta["project"]["dynamic"]
    assert meta["tool"]["setuptools"]["dynamic"]["version"] == {"attr": "flatctl.__version__"}
    from importlib.metadata import version

    assert version("flatctl") == flatctl.__version__  # the installed metadata comes from the same line
    cff = (ROOT / "CITATION.cff").read_text()
    assert re.search(r"^version: (\S+)$", cff, re.M).group(1) == flatctl.__version__
    assert f"## [{flatctl.__version__}]" in (ROOT / "CHANGELOG.md").read_text()


def test_license_is_the_bsd3_text_pyproject_names():
    text = (ROOT / "LICENSE").read_text()
    assert text.startswith("BSD 3-Clause License")
    assert "Neither the name of the copyright holder nor the names of its" in text
    meta = tomllib.loads((ROOT / "pyproject.toml").read_text())
    assert meta["project"]["license"] == "BSD-3-Clause"


def test_citation_names_the_paper():
    cff = (ROOT / "CITATION.cff").read_text()
    assert "Quadcopter Tracking Using Euler-Angle-Free Flatness-Based Control" in cff
    assert "El Asslouj" in cff and "Rastgoftar" in cff


def _tree_state(folder: Path) -> dict[str, int]:
    return {str(p): p.stat().st_mtime_ns for p in folder.rglob("*")} if folder.exists() else {}


@pytest.mark.parametrize("name", BENCHMARKS)
def test_benchmark_help_runs_nothing(name):
    before = _tree_state(ROOT / "reports" / "benchmarks")
    out = subprocess.run(
        [sys.executable, "-m", f"analysis.benchmarks.{name}", "--help"],
        cwd=ROOT,
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert out.returncode == 0, out.stderr
    assert out.stdout.startswith(f"usage: python -m analysis.benchmarks.{name}")
    assert _tree_state(ROOT / "reports" / "benchmarks") == before


def test_derivations_outside_a_checkout_refuse_the_default_folders(tmp_path):
    """An installed copy of derivations/ (no pyproject.toml beside it) must not write into site-packages."""
    shutil.copytree(ROOT / "derivations", tmp_path / "derivations", ignore=shutil.ignore_patterns("__pycache__"))
    env = {k: v for k, v in os.environ.items() if k != "PYTHONPATH"}
    run = subprocess.run(
        [sys.executable, "-m", "derivations", "--no-report"],
        cwd=tmp_path,
        env=env,
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert run.returncode == 2
    assert run.stderr.strip().count("\n") == 0 and "--out required" in run.stderr
    assert sorted(p.name for p in tmp_path.iterdir()) == ["derivations"]
    assert not (tmp_path / "flatctl").exists() and not (tmp_path / "reports").exists()
