"""The paper reproduction: report, data and figures consistent; runs reproducible (claims: test_claims.py)."""

from __future__ import annotations

import json

import numpy as np
import pytest
from click.testing import CliRunner

from analysis.paper import FIGURES
from analysis.paper import command as paper_command
from flatctl.studies.paper import PaperExperiment, run_paper


@pytest.fixture(scope="module")
def quick_report(tmp_path_factory):
    out = tmp_path_factory.mktemp("rep") / "paper"
    result = CliRunner().invoke(paper_command, ["--quick", "--quiet", "--out", str(out)])
    assert result.exit_code == 0, result.output
    return out


def test_report_data_and_figures_exist_and_agree(quick_report):
    out = quick_report
    readme = (out / "README.md").read_text()
    data = json.loads((out / "results.json").read_text())
    csv_rows = (out / "results.csv").read_text().strip().splitlines()
    assert data["command"] in readme
    for name in FIGURES:
        assert (out / "figures" / f"{name}.png").stat().st_size > 1000
        assert (out / "figures" / f"{name}.svg").exists()
        assert f"figures/{name}.png" in readme
    n_omega = len(data["experiment"]["omegas_rad_s"])
    assert len(csv_rows) == 1 + n_omega * len(data["configurations"])
    # every delta of the table appears in the README as printed from the JSON
    for cfg in data["configurations"]:
        for d, status, tb in zip(cfg["delta_m"], cfg["status"], cfg["t_break_s"], strict=True):
            cell = f"{d:.2e}" if status == "ok" else f"✗ {tb:.1f} s"
            assert cell in readme
    # the claims table shows each computed verdict, one per reading, in the order of the readings
    labels = [f"{r['snap_law']} Snap, {r['gain_convention']} gains" for r in data["readings"]]
    assert "| # | claim (section) | " + " | ".join(labels) + " |" in readme
    assert [c["number"] for c in data["claims"]] == list(range(6))
    for claim in data["claims"]:
        assert [r["reading"] for r in claim["readings"]] == data["readings"]
        verdicts = [r["verdict"] for r in claim["readings"]]
        assert set(verdicts) <= {"reproduced", "refuted", "inconclusive"}
        assert all(r["numbers"] and r["why"] for r in claim["readings"])
        row = next(line for line in readme.splitlines() if line.startswith(f"| {claim['number']} | "))
        assert row.endswith(" | ".join(f"**{v}**" for v in verdicts) + " |")
    # every criterion is stated in the report
    for crit in data["criteria"]["statements"]:
        assert f"| {crit['criterion']} | {crit['rule']} |" in readme
    # the breaking-point table marks the finite-horizon artefacts, and only them
    n_cfg = len(data["configurations"])
    table_lines = readme.split("## Breaking points")[1].splitlines()[4 : 4 + n_cfg]
    rows = {line.split(" | ")[0][2:]: line for line in table_lines}
    for cfg in data["configurations"]:
        cause = cfg["breaking_cause"]
        assert cause["finite_horizon_artefact"] == (
            cause["breaking_point_rad_s"] is not None
            and not cause["saturated_before_break"]
            and cause["hover_spectral_radius"] >= 1
        )
        assert (" †" in rows[cfg["label"]].split(" | ")[1]) == cause["finite_horizon_artefact"]
    assert not [p.name for p in out.iterdir() if p.name.startswith(".") and p.name != ".flatctl-report.json"]


def test_a_diverging_configuration_gives_a_breaking_point(quick_report):
    data = json.loads((quick_report / "results.json").read_text())
    paper = next(c for c in data["configurations"] if c["key"] == "snap-paper")
    assert paper["breaking_point_rad_s"] == 0.5  # the printed law breaks at the first w > 0 of the quick sweep
    assert paper["status"][0] == "ok" and paper["status"][1] != "ok"
    assert paper["t_break_s"][1] is not None


def test_runs_are_bit_identical():
    exp = PaperExperiment(omegas=(0.5, 1.0))
    a = run_paper(exp)
    b = run_paper(exp)
    for key in a.bounded:
        np.testing.assert_array_equal(a.bounded[key].delta, b.bounded[key].delta)
        np.testing.assert_array_equal(a.bounded[key].result.status, b.bounded[key].result.status)


def test_yaw_tangent_from_the_command_line_reaches_the_runs_and_the_report(quick_report, tmp_path):
    out = tmp_path / "paper-tangent"
    result = CliRunner().invoke(paper_command, ["--quick", "--quiet", "--yaw", "tangent", "--out", str(out)])
    assert result.exit_code == 0, result.output
    const = json.loads((quick_report / "results.json").read_text())
    tangent = json.loads((out / "results.json").read_text())
    omegas = tangent["experiment"]["omegas_rad_s"]
    assert omegas == const["experiment"]["omegas_rad_s"] and max(omegas) > 0
    assert tangent["experiment"]["yaw_reference"].startswith("facing the horizontal direction of travel")
    assert const["experiment"]["yaw_reference"].startswith("constant")
    assert "--yaw tangent" in tangent["command"] and "--yaw" not in const["command"]
    readme = (out / "README.md").read_text()
    assert "| yaw reference | facing the horizontal direction of travel" in readme
    for c, t in zip(const["configurations"], tangent["configurations"], strict=True):
        assert c["key"] == t["key"]
        moving = [i for i, w in enumerate(omegas) if w > 0 and c["status"][i] == t["status"][i] == "ok"]
        # the yaw turns with the helix: every flown run's delta changes (the Snap law tracks yaw too)
        assert all(c["delta_m"][i] != t["delta_m"][i] for i in moving), c["key"]
    assert any(
        c["status"][i] == "ok" for c in const["configurations"] for i, w in enumerate(omegas) if w > 0
    )  # something to compare
