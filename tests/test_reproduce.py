"""The paper reproduction: report, data and figures consistent; runs reproducible; claims from data."""

from __future__ import annotations

import copy
import json
import re

import numpy as np
import pytest
from click.testing import CliRunner

from analysis.paper import FIGURES
from analysis.paper import command as paper_command
from flatctl.studies.claims import check_claims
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
    # the claims table shows each computed verdict
    for claim in data["claims"]:
        assert f"**{claim['verdict']}**" in readme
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


def test_claims_follow_the_data():
    run = run_paper(PaperExperiment(omegas=(0.0, 0.5, 1.0, 1.5)))
    before = {c.number: c.verdict for c in check_claims(run)}
    # make the complex-pole Mellinger (monic) 1000x worse: claim 1 must then hold for the corrected Snap
    # with monic gains, and claim 2 (complex poles greatly improve Mellinger) must fail for monic gains
    tampered = copy.copy(run)
    bounded = dict(run.bounded)
    sw = bounded["mellinger-complex-monic"]
    res = copy.copy(sw.result)
    object.__setattr__(res, "delta", sw.delta * 1e3)
    bounded["mellinger-complex-monic"] = type(sw)(sw.label, sw.omegas, res)
    object.__setattr__(tampered, "bounded", bounded)
    after = {c.number: c.verdict for c in check_claims(tampered)}
    assert before[2] != after[2] and "monic" not in after[2]
    assert re.search("corrected Snap with monic", after[1])
