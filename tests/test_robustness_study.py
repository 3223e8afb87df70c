"""The robustness study and what it stands on: per-run effects in the one runner, motor-aware
controllers, matched bandwidth, the study's cells and verdicts, Dask equals local for every study."""

from __future__ import annotations

import math

import numpy as np
import pytest
from click.testing import CliRunner

from flatctl import QuadParams
from flatctl.controllers import LeeSpec, MellingerSpec, MotorAwareController, MotorAwareSpec, SnapSpec
from flatctl.controllers.gains import GainConvention
from flatctl.simulation import SimConfig, simulate
from flatctl.studies.executors import DaskExecutor
from flatctl.studies.robustness import (
    STUDY_VEHICLES,
    Axis,
    RobustnessSpec,
    level_effects,
    matched_designs,
    run_robustness,
)
from flatctl.studies.sweep import Flights, HelixSweep, fly, fly_all, run_sweep
from flatctl.trajectories import Helix
from flatctl.vehicle import Effects, ModelError, RotorDynamics, Sensing, model_params

P = QuadParams()
SHORT = HelixSweep(omegas=(0.3, 0.9), duration=2.0)
CFG = SimConfig(record=False)


def _tiny() -> RobustnessSpec:
    return RobustnessSpec(
        vehicles=("paper",),
        levels={
            Axis.MOTOR_LAG: (0.0, 0.04),
            Axis.DELAY: (0.0,),
            Axis.NOISE: (0.0, 1.0),
            Axis.WIND: (0.0,),
            Axis.MASS_ERROR: (1.0,),
            Axis.INERTIA_ERROR: (1.0,),
        },
        omegas=(0.0, 1.0),
        omega_ref=1.0,
        seeds=3,
        sweep_seeds=2,
        claim_seeds=0,
        duration=2.0,
        chunk_size=16,
    )


# ----------------------------------------------------------------------------- the runner
def test_per_run_effects_and_models_equal_separate_simulations():
    effects = [
        Effects(sensing=Sensing(position_std=0.003), seed=3),
        Effects(model_error=ModelError(m=1.2, J=0.8)),
        Effects(rotor=RotorDynamics(0.03)),
        Effects(),
    ]
    specs = [MellingerSpec((-12.0, -12.0), (-3.0, -3.0))] * 4
    omegas = [0.3, 0.9, 0.9, 0.3]
    batch = fly(specs, omegas, SHORT, P, CFG, effects=effects, chunk_size=3)
    for i, (e, w) in enumerate(zip(effects, omegas, strict=True)):
        ctrl = specs[i].build(model_params(P, e))  # the gains are placed on the controller's model
        one = simulate(ctrl, SHORT.helix(np.array([w])), P, config=SimConfig(duration=2.0, record=False), effects=e)
        assert one.delta[0] == batch.delta[i] and one.status[0] == batch.status[i]
    # one Effects for all is the same as N copies; a sweep with effects per row is a grid
    a = fly(SnapSpec(), omegas, SHORT, P, CFG, effects=effects[2])
    b = fly(SnapSpec(), omegas, SHORT, P, CFG, effects=[effects[2]] * 4)
    np.testing.assert_array_equal(a.delta, b.delta)
    sw = run_sweep(SnapSpec(), SHORT, P, CFG, effects=effects[:2])
    assert sw.delta.shape == (2, 2)
    with pytest.raises(ValueError, match="3 effects for 4 runs"):
        fly(SnapSpec(), omegas, SHORT, P, CFG, effects=effects[:3])


def test_fly_all_is_fly_of_each_set():
    f1 = Flights.of(SnapSpec(), [0.3, 0.9], SHORT, P, CFG)
    f2 = Flights.of(LeeSpec(), [0.9], SHORT, P, CFG, effects=Effects(rotor=RotorDynamics(0.02)))
    r1, r2 = fly_all([f1, f2], chunk_size=1)
    np.testing.assert_array_equal(r1.delta, fly(SnapSpec(), [0.3, 0.9], SHORT, P, CFG).delta)
    np.testing.assert_array_equal(r2.delta, fly(LeeSpec(), [0.9], SHORT, P, CFG, effects=f2.effects).delta)


# ----------------------------------------------------------------------------- motor-aware controllers
def test_motor_aware_without_lag_is_the_controller_bit_for_bit():
    for spec in (SnapSpec(), MellingerSpec()):
        base = simulate(spec.build(P), Helix(0.6, duration=3.0), P, config=SimConfig(record=True))
        ma = simulate(MotorAwareSpec(spec, 0.0).build(P), Helix(0.6, duration=3.0), P, config=SimConfig(record=True))
        np.testing.assert_array_equal(ma.recording.r, base.recording.r)
        np.testing.assert_array_equal(ma.recording.p_cmd, base.recording.p_cmd)


def test_the_deadbeat_command_carries_the_lag_model_to_the_wanted_wrench():
    """w_k+1 = w_c + (w_k - w_c) e equals what the wrapped controller asked for, exactly (algebra)."""
    tau, dt = 0.04, 0.01
    ctrl = MotorAwareController(SnapSpec().build(P), tau)
    e = math.exp(-dt / tau)
    delivered = np.array([[4.9, 0.01, -0.02, 0.003]])
    from flatctl.controllers.base import Command
    from flatctl.simulation.simulator import initial_state_on
    from flatctl.vehicle.params import stack_params

    ref = Helix(np.array([0.7])).flat_output(np.array([2.0]))[0]
    state = initial_state_on(ref, stack_params(P, 1))
    mem0 = ctrl.initial_memory(1)
    mem0 = type(mem0)(mem0.inner, delivered, mem0.wanted)
    out = Command.empty(1)
    mem = ctrl.step_into(state, ref, mem0, out)
    w_c = np.r_[out.p, out.tau[0]]
    np.testing.assert_allclose(w_c + (delivered[0] - w_c) * e, mem.wanted[0], rtol=1e-12, atol=1e-15)
    nxt = ctrl.observe_actuation(mem, out.p, out.tau, out.p, out.tau)  # unsaturated: allocated = command
    np.testing.assert_allclose(nxt.delivered[0], mem.wanted[0], rtol=1e-12, atol=1e-15)


def test_motor_aware_recovers_snap_under_a_rotor_lag_that_breaks_it():
    e = Effects(rotor=RotorDynamics(0.07))
    ref = Helix(0.5)
    plain = simulate(SnapSpec().build(P), ref, P, config=CFG, effects=e)
    ma = simulate(MotorAwareSpec(SnapSpec(), 0.07).build(P), ref, P, config=CFG, effects=e)
    ideal = simulate(SnapSpec().build(P), ref, P, config=CFG)
    assert not plain.ok[0] and ma.ok[0]
    assert ma.delta[0] < 10 * ideal.delta[0]
    assert MotorAwareSpec(SnapSpec(), 0.07).to_dict()["inner"]["kind"] == "snap"
    with pytest.raises(ValueError, match="tau must be finite and >= 0"):
        MotorAwareSpec(SnapSpec(), -1.0)


# ----------------------------------------------------------------------------- matched bandwidth
@pytest.mark.parametrize("vehicle", ["paper", "crazyflie"])
def test_matched_designs_have_snaps_closed_loop_bandwidth(vehicle):
    designs = matched_designs(STUDY_VEHICLES[vehicle].params)
    snap = designs[0]
    # (s + 10)^4: |T(jw)| = 10^4 / (w^2 + 100)^2 = 1/sqrt(2) at w = 10 sqrt(2^(1/4) - 1)
    assert snap.bandwidth == pytest.approx(10.0 * math.sqrt(2**0.25 - 1.0), rel=1e-9)
    for d in designs:
        assert d.bandwidth == pytest.approx(snap.bandwidth, rel=1e-8), d.key
        assert d.max_real < 0
    by = {d.key: d for d in designs}
    assert by["mellinger-monic"].spec.convention is GainConvention.MONIC
    att, pos = by["lee"].spec.attitude_poles, by["lee"].spec.position_poles
    assert att[0] == pytest.approx(4.0 * pos[0])
    # the plant reading realizes its poles exactly, so its scale does not depend on the vehicle
    assert by["mellinger-plant"].scale == pytest.approx(matched_designs(P)[2].scale, rel=1e-9)


# ----------------------------------------------------------------------------- the study
def test_level_effects_are_the_stated_configurations():
    sv = STUDY_VEHICLES["paper"]
    assert level_effects(Axis.MOTOR_LAG, 0.0, sv) == Effects()
    assert level_effects(Axis.MASS_ERROR, 1.0, sv) == Effects()
    assert level_effects(Axis.MOTOR_LAG, 0.04, sv).rotor.tau_m == 0.04
    noise = level_effects(Axis.NOISE, 2.0, sv, seed=5)
    assert noise.seed == 5 and noise.sensing.position_std == pytest.approx(2 * 0.0005 * math.sqrt(50))
    wind = level_effects(Axis.WIND, 4.0, sv, seed=2)
    assert wind.aero == sv.aero and wind.wind.mean == (4.0, 0.0, 0.0) and wind.wind.turbulent
    assert level_effects(Axis.WIND, 0.0, sv).aero_on and not level_effects(Axis.WIND, 0.0, sv).wind_on
    real = level_effects(Axis.REALISTIC, 0.0, sv, seed=1)
    assert real.rotor_on and real.aero_on and real.wind_on and real.sensing_on and real.model_error_on


def test_the_study_cells_verdicts_and_reruns():
    spec = _tiny()
    res = run_robustness(spec)
    c = res.cell("paper", Axis.NOISE, 1.0, "snap")
    assert c.delta.shape == (3, 2) and c.sweep_rows == 2
    # seeds beyond the sweep seeds fly only omega_ref
    assert c.status[2, 0] == -1 and c.status[2, 1] >= 0
    med, p95, broken, n = c.stats(1.0)
    assert n == 3 and med <= p95
    # the effect-free levels of every axis are the same runs
    a = res.cell("paper", Axis.MOTOR_LAG, 0.0, "lee")
    b = res.cell("paper", Axis.NOISE, 0.0, "lee")
    np.testing.assert_array_equal(a.delta[0], b.delta[0])
    # a deterministic cell is one run per speed, equal to a direct simulation of it
    d = res.cell("paper", Axis.MOTOR_LAG, 0.04, "mellinger-plant")
    spec_mp = next(x.spec for x in res.designs["paper"] if x.key == "mellinger-plant")
    one = simulate(
        spec_mp.build(P), Helix(1.0, duration=2.0), P, config=CFG, effects=Effects(rotor=RotorDynamics(0.04))
    )
    assert d.delta[0, 1] == one.delta[0]
    # a breaking seed was flown again without rotor bounds
    for key, cell in res.cells.items():
        for i in range(cell.sweep_rows):
            assert (cell.unbounded_ok[i] >= 0) == cell.breaking(i).broke, key
    r = res.ranking("paper", Axis.MOTOR_LAG, 0.0, "lee")
    assert r.both >= 0 and isinstance(r.holds, bool)
    assert res.bounds("paper", Axis.NOISE, 1.0, "snap").seeds == 2
    assert res.runs > 0 and len(res.lag_mismatch) == 1 and res.lag_mismatch[0].thrust_rms > 0


def test_why_snap_degrades_and_the_ideal_plant_check():
    """Drag and a wrong mass through each loop's static compliance, the delayed loops, the Snap remedies
    on those cells, and no verdict against a design that cannot fly even in the ideal plant."""
    spec = RobustnessSpec(
        vehicles=("crazyflie",),
        levels={
            Axis.MOTOR_LAG: (0.0,),
            Axis.DELAY: (0.0, 1.0),
            Axis.NOISE: (0.0,),
            Axis.WIND: (0.0,),
            Axis.MASS_ERROR: (0.8, 1.0),
            Axis.INERTIA_ERROR: (1.0,),
        },
        omegas=(0.0, 0.6),
        omega_ref=0.6,
        seeds=1,
        sweep_seeds=1,
        claim_seeds=0,
        duration=3.0,
    )
    res = run_robustness(spec)
    v = "crazyflie"
    # the matched monic Mellinger's sampled hover loop is unstable: nothing is judged against it
    monic, lee = res.ideal(v, "mellinger-monic"), res.ideal(v, "lee")
    assert monic.spectral_radius > 1 and not monic.flies and lee.flies
    r = res.ranking(v, Axis.MASS_ERROR, 0.8, "mellinger-monic")
    assert not r.judged and not r.holds
    assert not res.bounds(v, Axis.DELAY, 1.0, "mellinger-monic").judged
    assert res.ranking(v, Axis.MASS_ERROR, 0.8, "lee").judged
    # drag alone and the mass error: the hover loop driven by the measured unmodelled acceleration
    # reproduces the flights of the designs that fly
    cases = {(d.controller, d.axis, d.level): d for d in res.disturbance}
    assert set(cases) == {(c, a, lv) for c in ("snap", "mellinger-monic", "mellinger-plant", "lee")
                          for a, lv in ((Axis.WIND, 0.0), (Axis.MASS_ERROR, 0.8))}  # fmt: skip
    for c in ("snap", "mellinger-plant", "lee"):
        for a, lv in ((Axis.WIND, 0.0), (Axis.MASS_ERROR, 0.8)):
            d = cases[c, a, lv]
            assert not d.broke and d.accel_rms > 0
            assert d.predicted == pytest.approx(d.delta, rel=0.05) and d.residual < 0.15, d
    assert cases["snap", Axis.MASS_ERROR, 0.8].compliance == pytest.approx(0.06, rel=1e-9)
    # under a mass error the unmodelled acceleration is about g (1/f - 1) (the climb adds a little)
    assert cases["snap", Axis.MASS_ERROR, 0.8].accel_rms == pytest.approx(9.81 * 0.25, rel=0.05)
    loops = {(d.controller, d.steps): d for d in res.delay_loops}
    assert set(loops) == {(c, 1) for c in ("snap", "mellinger-monic", "mellinger-plant", "lee")}
    assert loops["snap", 1].radius < 1 < loops["mellinger-monic", 1].radius
    assert 0 <= loops["snap", 1].saturated_share <= 1
    # the Snap remedies fly the drag, mass-error and delay cells; without a lag the motor-aware wrapper is Snap
    assert "snap-aw-thrust" in spec.controllers_of(Axis.WIND, 0.0)
    assert "snap-aw-thrust" not in spec.controllers_of(Axis.WIND, 2.0) + spec.controllers_of(Axis.NOISE)
    for a, lv in ((Axis.WIND, 0.0), (Axis.MASS_ERROR, 0.8), (Axis.DELAY, 1.0)):
        np.testing.assert_array_equal(res.cell(v, a, lv, "snap-ma").delta, res.cell(v, a, lv, "snap").delta)
        assert res.cell(v, a, lv, "snap-aw-thrust").delta.shape == (1, 2)


def test_dask_gives_every_study_the_same_bits():
    distributed = pytest.importorskip("distributed", reason="the dask extra")
    from flatctl.studies import saturation
    from flatctl.studies.paper import PaperExperiment, run_paper

    spec = _tiny()
    sat = saturation.SaturationStudySpec(
        omegas=(0.4, 1.2), s_max=(300.0,), cases=saturation.DEFAULT_CASES[:1],
        allocators=saturation.DEFAULT_ALLOCATORS[:1], rotor_kinds=(False,), approach_omegas=(0.4,),
        unbounded_omegas=(1.2,), duration=2.0,
    )  # fmt: skip
    exp = PaperExperiment(omegas=(0.5, 1.4), duration=2.0, config=SimConfig(record=False))
    local = run_robustness(spec)
    local_paper, local_sat = run_paper(exp), saturation.run(sat)
    with distributed.LocalCluster(
        n_workers=2, threads_per_worker=1, processes=True, dashboard_address=":0", silence_logs=50
    ) as cluster:
        ex = DaskExecutor(cluster.scheduler_address)
        remote = run_robustness(spec, ex)
        remote_paper, remote_sat = run_paper(exp, executor=ex), saturation.run(sat, executor=ex)
    assert remote.executor.startswith("dask")
    assert set(remote.cells) == set(local.cells)
    for key, cell in local.cells.items():
        other = remote.cells[key]
        for name in ("delta", "status", "t_break", "first_saturation", "unbounded_ok"):
            np.testing.assert_array_equal(getattr(cell, name), getattr(other, name), err_msg=str(key))
    for key in local_paper.bounded:
        for which in ("bounded", "unbounded"):
            a, b = getattr(local_paper, which)[key], getattr(remote_paper, which)[key]
            np.testing.assert_array_equal(a.delta, b.delta)
            np.testing.assert_array_equal(a.status, b.status)
    for a, b in zip(local_sat.sweeps, remote_sat.sweeps, strict=True):
        np.testing.assert_array_equal(a.delta, b.delta)
        np.testing.assert_array_equal(a.status, b.status)


def test_report_command_quick_writes_its_folder(tmp_path, monkeypatch):
    import dataclasses

    import analysis.robustness as report

    spec = dataclasses.replace(_tiny(), claim_seeds=1, claim_omegas=(0.5, 1.4), claim_duration=2.0)
    monkeypatch.setattr(report.RobustnessSpec, "quick", classmethod(lambda cls: spec))
    out = tmp_path / "rob"
    res = CliRunner().invoke(report.command, ["--quick", "--out", str(out), "--quiet"])
    assert res.exit_code == 0, res.output
    readme = (out / "README.md").read_text()
    assert "Verdicts (computed from the data)" in readme and "matched" in readme
    assert (out / "robustness.json").is_file() and (out / "delta_paper.png").is_file()
    import json

    data = json.loads((out / "robustness.json").read_text())
    assert data["paper_claims"][0]["claims"][1]["readings"]  # the claim checker's verdicts, per reading
    # the checker at every strength of every effect (the effect-free ones share one flight)
    assert {(c["axis"], c["level"]) for c in data["paper_claims"]} == {
        (a.value, float(lv)) for a in spec.axes() for lv in spec.levels_of(a)
    }
    assert data["disturbance"] and "ideal" in data
    assert "claim checker" in readme and "Where Snap degrades without a motor lag" in readme
    assert "wall" not in readme.lower()  # committed reports carry no timings
