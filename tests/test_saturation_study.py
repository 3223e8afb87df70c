"""The saturation study: breaking-point logic, batched grid = single runs, the paper's claim, the report."""

import json
import math

import numpy as np
import pytest
from click.testing import CliRunner

from analysis.saturation import render
from flatctl import QuadParams
from flatctl.controllers.gains import PAPER_POLES, GainConvention
from flatctl.controllers.snap import SnapAntiWindup, SnapLaw
from flatctl.controllers.specs import LeeSpec, MellingerSpec, SnapSpec
from flatctl.simulation import SimConfig, VehicleStatus, simulate
from flatctl.studies import saturation
from flatctl.studies.saturation import ControllerCase, SaturationStudySpec
from flatctl.studies.sweep import NO_BREAK, HelixSweep, breaking_point
from flatctl.trajectories import Helix
from flatctl.vehicle import BoundedLeastSquares, Clamp

P = QuadParams()
OK, POS, FLIP = VehicleStatus.OK, VehicleStatus.POSITION_ERROR, VehicleStatus.FLIPPED
W = [0.0, 0.1, 0.2, 0.3, 0.4]


# --------------------------------------------------------------------------- breaking point
def test_breaking_point_definitions():
    none = breaking_point(W, np.array([OK] * 5))
    assert none.omega_star == NO_BREAK == math.inf and not none.broke and none.monotone and none.text == "none"
    bp = breaking_point(
        W,
        np.array([OK, OK, POS, FLIP, POS]),
        np.array([np.nan, np.nan, 4.0, 3.0, 2.0]),
        np.array([np.nan, 1.0, 3.5, 1.0, np.nan]),
    )
    assert bp.broke and bp.omega_star == 0.2 and bp.status is POS and bp.t_break == 4.0 and bp.last_ok == 0.1
    assert bp.monotone and bp.recovered == () and bp.saturated_before_break
    nm = breaking_point(
        W,
        np.array([OK, POS, OK, POS, OK]),
        np.array([np.nan, 2.0, np.nan, 1.0, np.nan]),
        np.array([np.nan, 2.5, np.nan, np.nan, np.nan]),
    )
    assert nm.omega_star == 0.1 and not nm.monotone and nm.recovered == (0.2, 0.4) and nm.text == "0.1*"
    assert not nm.saturated_before_break  # first saturation after the break
    first = breaking_point(W, np.array([FLIP, OK, OK, OK, OK]))
    assert first.omega_star == 0.0 and first.last_ok is None and not first.monotone
    with pytest.raises(ValueError, match="same shape"):
        breaking_point(W, np.zeros(3))


# --------------------------------------------------------------------------- spec validation
def test_spec_rejects_bad_input():
    with pytest.raises(ValueError, match="default s_max"):
        SaturationStudySpec(s_max=(250.0, 350.0))
    with pytest.raises(ValueError, match="increasing"):
        SaturationStudySpec(omegas=(0.0, 0.2, 0.1))
    with pytest.raises(ValueError, match="cannot hold hover"):
        SaturationStudySpec(s_max=(150.0, 300.0))
    with pytest.raises(ValueError, match="distinct"):
        SaturationStudySpec(allocators=(Clamp(), Clamp()))
    with pytest.raises(TypeError, match="must be a ControllerSpec"):
        ControllerCase("lee")
    with pytest.raises(TypeError, match="SnapAntiWindup"):
        SnapSpec(anti_windup="thrust")
    assert saturation.s_max_grid((2.2, 5.0))[0] == pytest.approx(300.0, rel=1e-3)
    assert 300.0 in saturation.s_max_grid((1.3, 5.0))


def test_default_study_covers_the_issue():
    spec = SaturationStudySpec()
    tw = [spec.thrust_to_weight(s) for s in spec.s_max]
    assert tw[0] == pytest.approx(1.3) and tw[-1] == pytest.approx(5.0)
    assert spec.omegas[0] == 0.0 and spec.omegas[-1] == 2.0 and len(spec.omegas) == 21
    labels = {c.label for c in spec.cases}
    assert {
        "Snap",
        "Mellinger complex, plant",
        "Mellinger complex, monic",
        "Mellinger real, plant",
        "Mellinger real, monic",
        "Snap + AW thrust",
        "Snap + AW thrust-and-rate",
    } == labels
    names = {a.name for a in spec.allocators}
    assert {"clamp", "torque-priority", "optimal"} <= names
    assert spec.rotor_kinds == (False, True)


# --------------------------------------------------------------------------- a tiny study
SNAP = ControllerCase(SnapSpec())
MEL = ControllerCase(MellingerSpec(convention=GainConvention.MONIC))
SNAP_AW = ControllerCase(SnapSpec(anti_windup=SnapAntiWindup.THRUST))


def test_case_labels_are_the_specs_own():
    assert (SNAP.label, SNAP_AW.label, MEL.label) == ("Snap", "Snap + AW thrust", "Mellinger complex, monic")
    assert ControllerCase(SnapSpec(law=SnapLaw.PAPER)).controller == f"Snap ({SnapLaw.PAPER.label})"
    lee = ControllerCase(LeeSpec(attitude_poles=PAPER_POLES.mellinger_attitude_real))
    assert lee.label == "Lee real, plant" and lee.anti_windup is MEL.anti_windup is SnapAntiWindup.NONE


def tiny_spec() -> SaturationStudySpec:
    return SaturationStudySpec(
        omegas=(0.0, 1.3, 1.4),
        s_max=(260.0, 300.0),
        cases=(SNAP, MEL, SNAP_AW),
        allocators=(Clamp(), BoundedLeastSquares()),
        approach_omegas=(1.3, 1.35, 1.4),
        unbounded_omegas=(1.3, 1.4),
    )


@pytest.fixture(scope="module")
def study():
    return saturation.run(tiny_spec())


def test_grid_batch_equals_single_runs(study):
    sw = study.sweep(SNAP, BoundedLeastSquares(), True)
    for j, s_max in enumerate(sw.s_max):
        for i, om in enumerate(sw.omegas):
            single = simulate(
                SNAP.spec.build(P, 0.01),
                Helix(om),
                P.replace(s_max=s_max, bidirectional=True),
                config=SimConfig(allocator=BoundedLeastSquares(), record=False),
            )
            assert single.delta[0] == sw.delta[j, i]
            assert single.status[0] == sw.status[j, i]


def test_the_papers_claim_on_the_tiny_grid(study):
    # the derived Snap law tracks its reference almost exactly, so with the clamp it breaks at the first
    # sweep speed whose reference itself needs rotor speeds outside [0, s_max] (the flat-output map's
    # feasibility limit), saturated first; without rotor bounds it tracks that speed
    clamp = study.sweep(SNAP, Clamp())
    spec = study.spec
    limit = HelixSweep(spec.omegas, duration=spec.duration).feasibility_limit(P)
    bp = clamp.at(300.0)
    assert bp.omega_star == limit and bp.saturated_before_break
    assert bp.last_ok == max(w for w in spec.omegas if w < limit)
    ub = next(s for s in study.unbounded if s.case == SNAP and s.bidirectional)
    assert math.isinf(ub.s_max[0]) and not ub.breaking[0].broke
    assert np.all(ub.saturation_fraction == 0)
    # the smaller rotor bound never breaks later
    assert clamp.breaking[0].omega_star <= clamp.breaking[1].omega_star
    assert clamp.at(260.0).broke


def test_traces_are_recorded_at_the_breaking_point(study):
    tr = [t for t in study.traces if t.case == SNAP]
    assert tr[0].allocator == Clamp() and tr[0].omega == study.sweep(SNAP, Clamp()).at(300.0).omega_star
    assert tr[0].result.recording is not None and tr[0].result.status[0] != VehicleStatus.OK
    best = study.best_allocator(SNAP)
    assert study.sweep(SNAP, best).at(300.0).omega_star >= study.sweep(SNAP, Clamp()).at(300.0).omega_star


def test_report_is_rendered_from_the_data(study, tmp_path):
    out = tmp_path / "saturation"
    out.mkdir()
    readme = render(study, out)
    text = readme.read_text()
    for fig in (
        "breaking_point_vs_s_max.png",
        "rotor_speeds_at_breaking_point.png",
        "delta_approach.png",
        "unbounded_rotors.png",
    ):
        assert (out / fig).stat().st_size > 1000 and f"({fig})" in text
    data = json.loads((out / "saturation.json").read_text())
    assert len(data["sweeps"]) == len(study.sweeps)
    for js, sw in zip(data["sweeps"], study.sweeps, strict=True):
        assert js["controller"] == sw.case.label and js["allocator"] == sw.allocator.name
        assert [b["omega_star"] for b in js["breaking"]] == [b.omega_star if b.broke else None for b in sw.breaking]
        assert js["status"] == sw.status.tolist()
    # the breaking-point table shows each sweep's computed omega* at the default s_max
    k = study.spec.default_index
    for sw in study.sweeps:
        if sw.allocator == Clamp() and not sw.bidirectional:
            cell = sw.breaking[k].text
            assert any(line.startswith(f"| {sw.case.label} |") and f"| {cell} |" in line for line in text.splitlines())
    assert "wall_time" not in json.dumps(data) and " s on " not in text  # no timings in reports


def test_cli_runs_the_study_and_writes_the_report(tmp_path, monkeypatch):
    from analysis.saturation import command

    studies, steps = [], []
    run = saturation.run

    def counted(spec, progress, executor):
        studies.append(run(spec, lambda m: (steps.append(m), progress(m)), executor))
        return studies[-1]

    monkeypatch.setattr(saturation, "quick_spec", tiny_spec)
    monkeypatch.setattr(saturation, "run", counted)
    res = CliRunner().invoke(command, ["--quick", "--quiet", "--out", str(tmp_path / "r")])
    assert res.exit_code == 0, res.output
    assert len(steps) == tiny_spec().n_batches  # the progress bar's total is the number of batches reported
    # the summary prints the computed breaking points: the derived Snap law with the clamp breaks at
    # the flat-output map's feasibility limit at the default s_max (see test_the_papers_claim_on_the_tiny_grid)
    (study,) = studies
    spec, k = study.spec, study.spec.default_index
    limit = HelixSweep(spec.omegas, duration=spec.duration).feasibility_limit(P.replace(s_max=spec.s_max[k]))
    bp = study.sweep(SNAP, Clamp()).breaking[k]
    assert bp.omega_star == limit
    clamp = f"{Clamp().name}:"
    (line,) = [ln for ln in res.output.splitlines() if clamp in ln and ln.split(clamp)[0].strip() == SNAP.label]
    assert line.split(clamp)[1].split()[0] == bp.text
    assert (tmp_path / "r" / "README.md").exists()
