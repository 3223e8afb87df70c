"""Nothing lost, nothing half, no traceback: output safety and the catalogue of bad inputs.

Every row of the catalogue asserts the exit status (2 for bad input, 1 for a failed
environment), that the message is one line naming the parameter, and that no traceback is shown.
"""

from __future__ import annotations

import fcntl
import json
import os
import socket
import subprocess
import sys
import threading
from pathlib import Path

import numpy as np
import pytest
from click.testing import CliRunner

from flatctl import VehicleState
from flatctl.cli import main
from flatctl.controllers import SnapAntiWindup, SnapController, SnapSpec, spec_from_options
from flatctl.io import MARKER, OutputError, ReportFolder, check_output_file
from flatctl.simulation import SimConfig, SimResult, VehicleStatus, simulate
from flatctl.studies.executors import DaskExecutor
from flatctl.trajectories import FlatOutput, Helix
from flatctl.trajectories.flat_output import Trajectory

ROOT = Path(__file__).resolve().parents[1]


def one_line_error(result) -> str:
    """The error line of a failed command (and check there is exactly one and no traceback)."""
    assert "Traceback" not in result.output, result.output
    lines = [ln for ln in result.output.splitlines() if ln.startswith("Error")]
    assert len(lines) == 1, result.output
    return lines[0]


# ----------------------------------------------------------------------------- the CLI catalogue
SIMULATE_BAD = [
    (["--duration", "0.004"], "--duration must be at least one control period"),
    (["--duration", "-1"], "--duration must be finite and > 0"),
    (["--duration", "1e12"], "--duration 1e+12 s needs about"),
    (["--omega", "1e308"], "--omega must be finite"),
    (["--omega", "nan"], "--omega must be finite"),
    (["--dt-control", "100"], "--dt-control must be in (0, 1]"),
    (["--dt-physics", "0.003"], "--dt-physics (0.003 s) must divide --dt-control"),
    (["--max-error", "0"], "--max-error must be > 0"),
    (["--controller", "snap", "--attitude-poles=5,5"], "--attitude-poles does not apply to the Snap controller"),
    (["--controller", "mellinger", "--yaw-poles=-10,-10"], "--yaw-poles does not apply to the Mellinger controller"),
    (["--controller", "mellinger", "--anti-windup", "thrust"], "--anti-windup does not apply to the Mellinger"),
    (["--controller", "lee", "--variant", "paper"], "--variant does not apply to the Lee controller"),
    (["--controller", "mellinger", "--midpoint-hold"], "--midpoint-hold does not apply"),
    (["--controller", "snap", "--gains-convention", "monic"], "--gains-convention does not apply to the Snap"),
    (["--position-poles", "-10,-10"], "--position-poles: the Snap position loop takes 4 poles, got 2"),
    (["--position-poles", "1,1,1,1"], "poles must be stable"),
    (["--yaw-poles", "abc"], "--yaw-poles: cannot read poles 'abc'"),
    (["--controller", "mellinger", "--attitude-poles=-1+2j,-1+2j"], "has no conjugate partner"),
    (["--s-max", "100"], "--s-max: QuadParams.s_max = 100"),
    (["--s-max", "400", "--thrust-to-weight", "3"], "give either --s-max or --thrust-to-weight"),
    (["--save", "run.txt"], "--save run.txt: unknown format '.txt'"),
    (["--plot", "run.jpeg"], "--plot run.jpeg: unknown format '.jpeg'"),
]


@pytest.mark.parametrize(("args", "message"), SIMULATE_BAD)
def test_simulate_bad_input_is_one_line_exit_2(args, message, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    res = CliRunner().invoke(main, ["simulate", *args])
    assert res.exit_code == 2, res.output
    assert message in one_line_error(res)
    assert list(tmp_path.iterdir()) == []  # nothing written


def test_output_paths_are_checked_before_the_run(tmp_path, monkeypatch):
    afile = tmp_path / "afile"
    afile.write_text("x")
    res = CliRunner().invoke(main, ["simulate", "--save", str(afile / "x.npz")])
    assert res.exit_code == 2 and "is a file, so nothing can be created under it" in one_line_error(res)
    ro = tmp_path / "ro"
    ro.mkdir()
    ro.chmod(0o555)
    real_access = os.access
    # root may write anywhere: answer as the kernel would for an ordinary user
    monkeypatch.setattr(os, "access", lambda p, mode: False if Path(p) == ro else real_access(p, mode))
    try:
        res = CliRunner().invoke(main, ["simulate", "--plot", str(ro / "p.png")])
        assert res.exit_code == 2 and "is not writable" in one_line_error(res)
        res = CliRunner().invoke(main, ["simulate", "--save", str(ro / "r.npz")])
        assert res.exit_code == 2 and "is not writable" in one_line_error(res)
    finally:
        ro.chmod(0o755)
    res = CliRunner().invoke(main, ["poles", "study", "--save", str(afile / "x.npz"), "--n-wn", "1"])
    assert res.exit_code == 2 and "--save" in one_line_error(res)


POLES_BAD = [
    (["study", "--duration", "0.001"], "--duration must be at least one control period"),
    (["study", "--zetas", ""], "--zetas: no values"),
    (["study", "--zetas", "0,1"], "--zetas must all be > 0"),
    (["study", "--omegas", "a:b"], "--omegas: cannot read"),
    (["study", "--wn-min", "5", "--wn-max", "1"], "--wn-min and --wn-max must satisfy"),
    (["study", "--controller", "snap", "--loop", "attitude"], "--loop attitude: the Snap controller has no such"),
    (["study", "--dask", "notanaddress"], "is not a Dask scheduler address"),
    (["study", "--save", "result.csv"], "--save result.csv: unknown format '.csv'"),
    (["study", "--out", "result.npz"], "No such option '--out'"),  # a file is --save, as in simulate and minsnap
    (["analyze", "--dt-control", "100"], "--dt-control must be in (0, 1]"),
    (["analyze", "--omega", "2"], "--omega and --t apply to --at helix only"),
    (["analyze", "--at", "helix", "--t", "99"], "--t must be in [0, 10] s"),
]


@pytest.mark.parametrize(("args", "message"), POLES_BAD)
def test_poles_bad_input_is_one_line_exit_2(args, message, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    res = CliRunner().invoke(main, ["poles", *args])
    assert res.exit_code == 2, res.output
    assert message in one_line_error(res)


def test_dask_failures_are_bounded_and_named():
    with pytest.raises(ValueError, match="not a Dask scheduler address"):
        DaskExecutor("notanaddress")
    with pytest.raises(RuntimeError, match=r"cannot reach the Dask scheduler at tcp://127\.0\.0\.1:1"):
        DaskExecutor("tcp://127.0.0.1:1", timeout=2).map(abs, [1])
    silent = socket.socket()
    silent.bind(("127.0.0.1", 0))
    silent.listen(4)
    accepted = []
    threading.Thread(target=lambda: accepted.append(silent.accept()), daemon=True).start()
    port = silent.getsockname()[1]
    with pytest.raises(RuntimeError, match="sent no Dask handshake within 1 s"):
        DaskExecutor(f"tcp://127.0.0.1:{port}", timeout=1).map(abs, [1])
    silent.close()
    distributed = pytest.importorskip("distributed")
    with distributed.LocalCluster(n_workers=0, processes=False, dashboard_address=":0", silence_logs=50) as cluster:
        with pytest.raises(RuntimeError, match="no Dask worker at .* for 1 s; 2 of 2 chunks did not run"):
            DaskExecutor(cluster.scheduler_address, timeout=1).map(abs, [1, 2])


# ----------------------------------------------------------------------------- the Python API
def test_api_refuses_what_it_cannot_fly():
    ctrl = SnapController()
    with pytest.raises(ValueError, match="state.R of vehicle 0 is not a rotation matrix.*det R = 8"):
        simulate(ctrl, Helix(0.5), initial_state=VehicleState(np.zeros(3), np.zeros(3), 2 * np.eye(3), np.zeros(3)))
    reflection = np.diag([1.0, 1.0, -1.0])
    with pytest.raises(ValueError, match="det R = -1"):
        simulate(ctrl, Helix(0.5), initial_state=VehicleState(np.zeros(3), np.zeros(3), reflection, np.zeros(3)))
    with pytest.raises(ValueError, match="whole number of control periods"):
        simulate(ctrl, Helix(0.5), config=SimConfig(duration=0.015))

    class FreeFall(Trajectory):
        duration = 1.0

        def flat_output(self, t):
            fo = FlatOutput.hover(np.zeros((*np.shape(t), 3)))
            return FlatOutput(fo.r, fo.r_dot, fo.r_ddot - [0, 0, 9.81], fo.r_dddot, fo.r_ddddot, fo.psi,
                              fo.psi_dot, fo.psi_ddot)  # fmt: skip

    with pytest.raises(ValueError, match="cannot be flown from t = 0"):
        simulate(ctrl, FreeFall())


def test_every_status_has_a_reason_and_saves(tmp_path):
    from flatctl.controllers import ControllerStatus

    res = simulate(SnapController(), Helix(0.5), config=SimConfig(duration=0.1, record=False))
    for code in ControllerStatus:
        res.controller_status[0] = code
        res.status[0] = VehicleStatus.CONTROLLER_SINGULAR
        res.t_break[0] = 0.05
        assert code.reason in res.reason(0)
    for suffix in (".npz", ".csv", ".json"):
        res.save(tmp_path / f"r{suffix}")
    back = SimResult.load(tmp_path / "r.npz")
    np.testing.assert_array_equal(back.delta, res.delta)
    assert back.reason(0) == res.reason(0)
    assert json.loads((tmp_path / "r.json").read_text())["vehicles"][0]["reason"] == res.reason(0)
    assert (tmp_path / "r.csv").read_text().splitlines()[0].startswith("vehicle,delta_m,status")
    with pytest.raises(ValueError, match="use .npz, .csv or .json"):
        res.save(tmp_path / "r.txt")
    (tmp_path / "bad.npz").write_bytes(b"not a zip")
    with pytest.raises(ValueError, match="not a readable flatctl simulation result"):
        SimResult.load(tmp_path / "bad.npz")


def test_spec_parser_refuses_options_that_do_not_apply():
    with pytest.raises(ValueError, match="--yaw-poles does not apply to the Lee controller"):
        spec_from_options("lee", yaw_poles="-1,-1", given={"yaw_poles"})
    assert spec_from_options("snap", anti_windup="thrust", given={"anti_windup"}) == SnapSpec(
        anti_windup=SnapAntiWindup.THRUST
    )
    with pytest.raises(ValueError, match="--anti-windup: unknown mode 'always'"):
        spec_from_options("snap", anti_windup="always")


# ----------------------------------------------------------------------------- output folders
def test_a_foreign_file_in_the_report_folder_survives(tmp_path):
    out = tmp_path / "rep"
    out.mkdir()
    (out / "thesis.tex").write_text("my thesis")
    with pytest.raises(OutputError, match="not empty and holds no flatctl report"):
        ReportFolder.check(out, "paper")
    # once the folder holds a report flatctl wrote, a foreign file next to it is left alone
    fresh = tmp_path / "fresh"
    with ReportFolder.claim(fresh, "paper") as folder, folder.staging() as tmp:
        (tmp / "README.md").write_text("v1")
        (tmp / "old.txt").write_text("only in v1")
    (fresh / "notes.md").write_text("mine")
    with ReportFolder.claim(fresh, "paper") as folder, folder.staging() as tmp:
        (tmp / "README.md").write_text("v2")
    assert (fresh / "README.md").read_text() == "v2"
    assert (fresh / "notes.md").read_text() == "mine"  # foreign: kept
    assert not (fresh / "old.txt").exists()  # its own file of the previous run: removed
    assert json.loads((fresh / MARKER).read_text())["files"] == ["README.md"]
    with pytest.raises(OutputError, match="holds a flatctl 'paper' report, not a 'poles' report"):
        ReportFolder.check(fresh, "poles")


def test_report_command_refuses_a_foreign_folder_before_any_work(tmp_path):
    from analysis.paper import command

    out = tmp_path / "p"
    out.mkdir()
    (out / "thesis.tex").write_text("x")
    res = CliRunner().invoke(command, ["--quick", "--quiet", "--out", str(out)])
    assert res.exit_code == 2 and "not empty and holds no flatctl report" in one_line_error(res)
    assert sorted(p.name for p in out.iterdir()) == ["thesis.tex"]
    res = CliRunner().invoke(command, ["--quick", "--quiet", "--out", "."])
    assert res.exit_code == 2  # the working folder is not empty


def test_a_second_writer_fails_at_once_and_a_killed_run_leaves_nothing_in_the_way(tmp_path):
    out = tmp_path / "rep"
    with ReportFolder.claim(out, "paper"):
        with pytest.raises(OutputError, match="another flatctl run is writing this report now"):
            with ReportFolder.claim(out, "paper"):
                pass
    # a lock held by another process (flock on the folder) is seen the same way
    fd = os.open(out, os.O_RDONLY)
    fcntl.flock(fd, fcntl.LOCK_EX)
    try:
        code = (
            "import sys; from flatctl.io import ReportFolder, OutputError\n"
            f"try:\n    ReportFolder.claim({str(out)!r}, 'paper').__enter__()\n"
            "except OutputError as e:\n    print(e); sys.exit(3)\n"
        )
        proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=60)
        assert proc.returncode == 3 and "another flatctl run" in proc.stdout
    finally:
        os.close(fd)
    stale = out / ".flatctl-staging-killed"
    stale.mkdir()
    (stale / "half.png").write_text("half")
    with ReportFolder.claim(out, "paper") as folder, folder.staging() as tmp:
        (tmp / "README.md").write_text("whole")
    assert not stale.exists() and (out / "README.md").read_text() == "whole"


def test_a_symlinked_out_stays_a_symlink(tmp_path):
    real = tmp_path / "real"
    real.mkdir()
    link = tmp_path / "link"
    link.symlink_to(real)
    with ReportFolder.claim(link, "paper") as folder, folder.staging() as tmp:
        (tmp / "README.md").write_text("r")
    assert link.is_symlink() and (real / "README.md").read_text() == "r"


def test_check_output_file_names_the_option(tmp_path):
    with pytest.raises(OutputError, match=r"--save .*x\.bin: unknown format '\.bin'"):
        check_output_file(tmp_path / "x.bin", "--save", (".npz",))
    with pytest.raises(OutputError, match="is a folder"):
        check_output_file(tmp_path, "--save")


def test_the_report_verbs_run_the_analysis_scripts():
    flatctl = str(Path(sys.executable).parent / "flatctl")
    proc = subprocess.run([flatctl, "reproduce", "--help"], capture_output=True, text=True, timeout=120, cwd=ROOT)
    assert proc.returncode == 0 and "Usage: flatctl reproduce [OPTIONS]" in proc.stdout
    proc = subprocess.run([flatctl, "poles", "report", "--help"], capture_output=True, text=True, timeout=120)
    assert proc.returncode == 0 and "Usage: flatctl poles report [OPTIONS]" in proc.stdout  # the subcommand's path
    bad = subprocess.run([flatctl, "reproduce", "--max-error", "-1"], capture_output=True, text=True, timeout=120)
    assert bad.returncode == 2 and "--max-error" in bad.stderr and "Traceback" not in bad.stderr


@pytest.mark.parametrize("name", ["paper", "poles", "saturation", "validation", "robustness"])
def test_every_long_report_command_spells_quick_quiet_and_out_alike(name):
    import importlib

    params = importlib.import_module(f"analysis.{name}").command.params
    by_name = {p.name: p.opts for p in params}
    assert by_name["quick"] == ["--quick"] and by_name["quiet"] == ["--quiet"] and by_name["out"] == ["--out"]


def test_quick_yaw_tangent_changes_the_data(tmp_path):
    """--yaw tangent reaches the runs (it used to fly psi_T = 0 under a tangent label)."""
    from flatctl.studies.paper import PaperExperiment, paper_configurations, run_paper
    from flatctl.trajectories import TangentYaw

    cfg = [c for c in paper_configurations() if c.key == "snap-corrected"]
    const = run_paper(PaperExperiment(omegas=(0.5,)), cfg)
    tangent = run_paper(PaperExperiment(omegas=(0.5,), yaw=TangentYaw()), cfg)
    assert const.bounded["snap-corrected"].delta[0] != tangent.bounded["snap-corrected"].delta[0]
    psi = tangent.bounded["snap-corrected"].result.recording.psi_T[:, 0]
    assert np.ptp(psi) > 1.0  # the reference yaw turns with the helix
