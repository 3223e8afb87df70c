"""flatctl without the optional MuJoCo extra: imports work, the plant fails early with the install hint."""

from __future__ import annotations

import sys

import pytest
from click.testing import CliRunner


@pytest.fixture
def no_mujoco(monkeypatch):
    """Hide the mujoco package (None in sys.modules makes every import of it fail)."""
    monkeypatch.setitem(sys.modules, "mujoco", None)


def test_flatctl_imports_and_reports_the_missing_extra(no_mujoco):
    import flatctl.plants
    from flatctl.plants.mujoco import MuJoCoPlant, mujoco_available, quad_mjcf

    assert not mujoco_available()
    assert "<freejoint" in quad_mjcf()  # the MJCF generator is pure Python
    with pytest.raises(ImportError, match=r"flatctl\[mujoco\]"):
        MuJoCoPlant()
    assert flatctl.plants.__all__


@pytest.mark.parametrize("args", [["reproduce", "--quick", "--plant", "mujoco"], ["validate", "--quick"]])
def test_cli_names_the_extra(no_mujoco, tmp_path, args):
    from flatctl.cli import main

    result = CliRunner().invoke(main, [*args, "--out", str(tmp_path / "out")])
    assert result.exit_code == 2, result.output
    assert 'pip install "flatctl[mujoco]"' in result.output
    assert not (tmp_path / "out").exists()
