"""Pole-placement studies: pole pairs, chunked batched runs, Dask equals local, persistence, CLI, report."""

import json
import math

import control
import numpy as np
import pytest
from click.testing import CliRunner

from flatctl import QuadParams
from flatctl.cli import main
from flatctl.controllers import PAPER_POLES
from flatctl.controllers.specs import LeeSpec, Loop, MellingerSpec, SnapSpec
from flatctl.simulation import SimConfig, simulate
from flatctl.studies.cascade import Matching, real_partner, settling_time
from flatctl.studies.executors import DaskExecutor
from flatctl.studies.poles import PoleGrid, PoleStudy, StudyResult, pole_pair, run_study
from flatctl.studies.sweep import NO_BREAK, HelixSweep, run_sweep
from flatctl.trajectories import Helix

P = QuadParams()
SHORT = HelixSweep(omegas=(0.0, 0.6, 1.2), duration=2.0)
GRID = PoleGrid((6.0, 25.0), (0.4, 1.5))


@pytest.mark.parametrize("wn,zeta", [(3.0, 0.2), (10.0, 0.999), (7.0, 1.0), (2.0, 3.0)])
def test_pole_pair_is_the_root_pair_of_the_second_order_polynomial(wn, zeta):
    pair = np.array(pole_pair(wn, zeta))
    np.testing.assert_allclose(
        np.sort_complex(pair), np.sort_complex(np.roots([1, 2 * zeta * wn, wn**2])), rtol=1e-6, atol=1e-6
    )
    assert np.all(pair.imag == 0) == (zeta >= 1)
    np.testing.assert_allclose(abs(pair[0] * pair[1]), wn**2, rtol=1e-12)


def test_pole_pair_and_grids_reject_bad_values():
    with pytest.raises(ValueError, match="natural_frequency must be finite and > 0"):
        pole_pair(0.0, 0.5)
    with pytest.raises(ValueError, match="damping_ratio must be finite and > 0"):
        pole_pair(1.0, -0.1)
    with pytest.raises(ValueError, match="damping_ratios must be finite and > 0"):
        PoleGrid((1.0,), (0.5, math.nan))
    with pytest.raises(ValueError, match="Mellinger controller has no YAW loop"):
        PoleStudy(MellingerSpec(), Loop.YAW, GRID)
    with pytest.raises(ValueError, match="Snap controller has no ATTITUDE loop"):
        PoleStudy(SnapSpec(), Loop.ATTITUDE, GRID)
    with pytest.raises(ValueError, match="chunk_size must be >= 1"):
        run_study(PoleStudy(MellingerSpec(), Loop.ATTITUDE, GRID), chunk_size=0)


def test_spec_at_replaces_only_the_studied_loop():
    st = PoleStudy(SnapSpec(), Loop.POSITION, GRID)
    s = st.spec_at(1, 0)
    assert s.position_poles == pole_pair(25.0, 0.4) * 2 and s.yaw_poles == PAPER_POLES.snap_yaw
    m = PoleStudy(LeeSpec(), Loop.POSITION, GRID).spec_at(0, 1)
    assert m.position_poles == pole_pair(6.0, 1.5) and m.attitude_poles == PAPER_POLES.mellinger_attitude_complex


def _study(kind=MellingerSpec):
    return PoleStudy(kind(), Loop.ATTITUDE, GRID, SHORT, P)


def test_study_equals_one_simulation_per_run_and_does_not_depend_on_chunking():
    st = _study()
    big = run_study(st, chunk_size=1000, linear=False)
    small = run_study(st, chunk_size=5, linear=False)
    for name in ("delta", "status", "t_break", "saturation_fraction"):
        np.testing.assert_array_equal(getattr(big, name), getattr(small, name))
    i, j, k = 1, 0, 2
    one = simulate(
        st.spec_at(i, j).build(P),
        SHORT.helix(np.array(SHORT.omegas[k])),
        P,
        config=SimConfig(duration=2.0, record=False),
    )
    assert one.delta[0] == big.delta[i, j, k] and one.status[0] == big.status[i, j, k]


def test_breaking_point_is_the_smallest_sweep_value_that_broke(tmp_path):
    st = _study()
    res = run_study(st, linear=False)
    status = np.zeros_like(res.status)
    status[0, 0, 2] = 1
    status[0, 1, 1:] = 3
    status[1, 1, 1] = 1  # broke at 0.6 but not at 1.2: still 0.6
    fake = StudyResult(
        st,
        res.delta,
        status,
        res.t_break,
        res.saturation_fraction,
        res.first_saturation,
        res.controller_status,
        res.hover_max_real,
        res.hover_spectral_radius,
        res.separation,
    )
    np.testing.assert_array_equal(fake.breaking_point, [[1.2, 0.6], [NO_BREAK, 0.6]])
    assert np.isnan(fake.delta_at(1.2)[0, 0]) and fake.delta_at(0.0)[0, 0] == res.delta[0, 0, 0]
    back = StudyResult.load(fake.save(tmp_path / "s.npz"))
    np.testing.assert_array_equal(back.status, status)
    assert back.study == st


def test_hover_linearization_of_the_grid_matches_the_hurwitz_condition():
    """Mellinger, position -5, -5: hover is stable iff w_n > 5 (zeta + 1/zeta) (Routh-Hurwitz)."""
    grid = PoleGrid((8.0, 11.0, 30.0), (0.5, 1.0, 2.0))
    res = run_study(PoleStudy(MellingerSpec(), Loop.ATTITUDE, grid, HelixSweep((0.0,), duration=0.5)))
    wn = np.asarray(grid.natural_frequencies)[:, None]
    z = np.asarray(grid.damping_ratios)[None, :]
    np.testing.assert_array_equal(res.hover_max_real < 0, wn > 5 * (z + 1 / z))
    np.testing.assert_allclose(
        res.separation, np.minimum(z * wn, wn * (z - np.sqrt(np.maximum(z**2 - 1, 0)))) / 5.0, rtol=1e-7
    )  # acker splits the repeated pole at zeta = 1 by ~1e-8


def test_dask_cluster_gives_the_same_numbers_as_the_local_executor():
    distributed = pytest.importorskip("distributed")
    st = _study(LeeSpec)
    local = run_study(st, chunk_size=4, linear=False)
    with distributed.LocalCluster(
        n_workers=1, threads_per_worker=2, processes=True, dashboard_address=":0", silence_logs=50
    ) as cluster:
        remote = run_study(st, DaskExecutor(cluster.scheduler_address), chunk_size=4, linear=False)
        specs = [MellingerSpec((-10.0, -30.0)), MellingerSpec(pole_pair(30.0, 0.6))]
        cfg = SimConfig(record=False)
        sw_remote = run_sweep(specs, SHORT, P, cfg, executor=DaskExecutor(cluster.scheduler_address), chunk_size=2)
    for name in ("delta", "status", "t_break", "saturation_fraction", "first_saturation", "controller_status"):
        np.testing.assert_array_equal(getattr(local, name), getattr(remote, name))
    sw_local = run_sweep(specs, SHORT, P, cfg)
    for name in ("delta", "status", "t_break", "saturation_fraction", "first_saturation"):
        np.testing.assert_array_equal(getattr(sw_local, name), getattr(sw_remote, name))
    assert remote.executor.startswith("dask")
    with pytest.raises(ValueError, match="scheduler address"):
        DaskExecutor("")


def test_matched_partners_have_the_matched_property():
    for z in (0.2, 0.5, 0.8):
        nf = real_partner(12.0, z, Matching.NATURAL_FREQUENCY)
        assert nf.real_wn == 12.0 and nf.real_zeta == 1.0
        st = real_partner(12.0, z, Matching.SETTLING_TIME)
        want = control.step_info(control.tf([st.real_wn**2], [1, 2 * st.real_wn, st.real_wn**2]))["SettlingTime"]
        assert want == pytest.approx(settling_time(12.0, z), rel=1e-3)
        se = real_partner(12.0, z, Matching.SLOWEST_EIGENVALUE)
        assert se.real_slowest == pytest.approx(se.complex_slowest, rel=1e-12)
    with pytest.raises(ValueError, match=r"must lie in \(0, 1\)"):
        real_partner(12.0, 1.2, Matching.NATURAL_FREQUENCY)


# ----------------------------------------------------------------------------- CLI and report


def test_cli_analyze_prints_eigenvalues_and_margins():
    out = CliRunner().invoke(main, ["poles", "analyze", "--controller", "mellinger", "--attitude-poles=-20,-20"])
    assert out.exit_code == 0, out.output
    assert "separation : 4" in out.output and "torque_x" in out.output and "force_x" in out.output
    bad = CliRunner().invoke(main, ["poles", "analyze", "--controller", "snap", "--attitude-poles=-20,-20"])
    assert bad.exit_code == 2 and "--attitude-poles does not apply to the Snap controller" in bad.output


def test_cli_study_writes_a_loadable_result(tmp_path):
    path = tmp_path / "study.npz"
    args = [
        "poles",
        "study",
        "--controller",
        "snap",
        "--loop",
        "yaw",
        "--wn-min",
        "5",
        "--wn-max",
        "20",
        "--n-wn",
        "2",
        "--zetas",
        "0.5,1",
        "--omegas",
        "0:1:0.5",
        "--duration",
        "1",
        "--no-linear",
        "--save",
        str(path),
    ]
    out = CliRunner().invoke(main, args)
    assert out.exit_code == 0, out.output
    res = StudyResult.load(path)
    assert res.delta.shape == (2, 2, 3) and res.study.loop is Loop.YAW
    bad = CliRunner().invoke(main, ["poles", "study", "--loop", "yaw"])
    assert bad.exit_code == 2 and "--loop yaw: the Mellinger controller has no such loop" in bad.output


def test_report_pipeline_writes_readme_and_data(tmp_path):
    """The --quick report: every section is produced, numbers are consistent with the stored data."""
    from analysis.poles import ReportConfig, build_report, n_steps

    out, config, steps = tmp_path / "poles", ReportConfig.quick_config(), []
    readme = build_report(out, config, progress=steps.append, figures=False)
    assert len(steps) == n_steps(config)  # the progress bar's total is the number of steps reported
    text = readme.read_text()
    for heading in ("## Verdict", "## 1.", "## 2.", "## 3.", "## 4.", "## 5.", "## 6.", "**Conclusion"):
        assert heading in text
    summary = json.loads((out / "data" / "summary.json").read_text())
    res = StudyResult.load(out / "data" / "mellinger_attitude.npz")
    bp = np.minimum(res.breaking_point, summary["feasibility_limit"])
    assert summary["grids"]["mellinger_attitude"]["best"] == float(bp.max())
    assert f"best breaking point {summary['grids']['mellinger_attitude']['best']:.3g} rad/s" in text
    # the paper's complex poles in the monic reading realize real poles (as the table says)
    lin = summary["linear"]["Mellinger, paper complex, monic"]
    assert all(abs(z[1]) < 1e-9 for z in lin["designs"][1]["realized"])


def test_sweep_of_the_paper_sets_matches_the_known_behaviour():
    """Plant-scaled paper poles break at small w; monic complex poles track (brief's measurements)."""
    sweep = HelixSweep(omegas=(0.5,), duration=10.0)
    cfg = SimConfig(record=False)
    out = run_sweep([MellingerSpec(PAPER_POLES.mellinger_attitude_real), MellingerSpec()], sweep, P, cfg)
    assert np.all(out.status != 0)
    from flatctl.controllers import GainConvention

    mon = run_sweep(MellingerSpec(convention=GainConvention.MONIC), sweep, P, cfg)
    assert mon.status[0] == 0 and mon.delta[0] < 1e-3
    assert (
        simulate(
            MellingerSpec(convention=GainConvention.MONIC).build(P), Helix(0.5), P, config=SimConfig(record=False)
        ).delta[0]
        == mon.delta[0]
    )
