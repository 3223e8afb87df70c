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
    with pytest.raises(ImportError, match=r"mujoco extra.*\.\[mujoco\]"):
        MuJoCoPlant()
    assert flatctl.plants.__all__


@pytest.mark.parametrize("args", [["paper", "--quick", "--plant", "mujoco"], ["validation", "--quick"]])
def test_report_commands_name_the_extra(no_mujoco, tmp_path, args):
    from analysis.__main__ import main

    result = CliRunner().invoke(main, [*args, "--out", str(tmp_path / "out")])
    assert result.exit_code == 2, result.output
    assert '.venv/bin/python -m pip install -c .ci/constraints.txt -e ".[mujoco]"' in result.output
    assert "Traceback" not in result.output
    assert not (tmp_path / "out").exists()
