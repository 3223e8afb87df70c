"""Nothing lost, nothing half, no traceback (issue 12): a lost Dask scheduler, saved numbers, killed reports."""

from __future__ import annotations

import csv
import logging
import math
import os
import socket
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from flatctl.controllers import SnapController
from flatctl.simulation import SimConfig, VehicleStatus, simulate
from flatctl.trajectories import Helix

ROOT = Path(__file__).resolve().parents[1]


def _env() -> dict[str, str]:
    env = dict(os.environ)
    env["PYTHONPATH"] = os.pathsep.join([str(ROOT), *filter(None, [env.get("PYTHONPATH")])])
    return env


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _wait_for_port(port: int, seconds: float) -> None:
    deadline = time.monotonic() + seconds
    while time.monotonic() < deadline:
        with socket.socket() as s:
            if s.connect_ex(("127.0.0.1", port)) == 0:
                return
        time.sleep(0.1)
    raise AssertionError(f"nothing listens on port {port} after {seconds} s")


# ----------------------------------------------------------------------------- Dask
_STUDY = """
import sys, time
from flatctl.studies.executors import DaskExecutor
def said(done, total):
    print("chunk", done, total, flush=True)
try:
    DaskExecutor(sys.argv[1], timeout=10).map(time.sleep, [0.4] * 40, progress=said)
except RuntimeError as exc:
    print("failed:", exc, flush=True)
"""


def test_a_scheduler_that_dies_mid_run_ends_in_one_line_without_tracebacks():
    pytest.importorskip("distributed")
    port = _free_port()
    address = f"tcp://127.0.0.1:{port}"
    quiet = {"stdout": subprocess.DEVNULL, "stderr": subprocess.DEVNULL}
    scheduler = subprocess.Popen(
        [sys.executable, "-m", "distributed.cli.dask_scheduler", "--host", "127.0.0.1", "--port", str(port),
         "--dashboard-address", ":0", "--no-show"], **quiet,
    )  # fmt: skip
    worker = None
    try:
        _wait_for_port(port, 60)
        worker = subprocess.Popen(
            [sys.executable, "-m", "distributed.cli.dask_worker", address, "--nworkers", "1", "--nthreads", "1",
             "--no-dashboard"], **quiet,
        )  # fmt: skip
        study = subprocess.Popen(
            [sys.executable, "-c", _STUDY, address],
            stdout=subprocess.PIPE,
            stderr=subprocess.PIPE,
            text=True,
            env=_env(),
        )
        first = study.stdout.readline()  # a chunk has run: the study is under way
        assert first.startswith("chunk 1 40"), first + study.stderr.read()
        scheduler.kill()
        out, err = study.communicate(timeout=90)
    finally:
        for p in (worker, scheduler):
            if p is not None:
                p.kill()
                p.wait()
    assert f"failed: lost the Dask scheduler at {address}" in out, out + err
    assert "Traceback" not in err and "distributed" not in err, err


def test_dask_log_records_are_dropped_only_while_the_executor_runs():
    from flatctl.studies.executors import _quiet_dask_logs

    seen = []

    class Keep(logging.Handler):
        def emit(self, record):
            seen.append(record.getMessage())

    handler = Keep()
    logger = logging.getLogger("distributed.client")
    logger.addHandler(handler)
    try:
        with _quiet_dask_logs():
            logger.error("during")
            logging.getLogger("distributed.new_module_of_the_run").error("new")  # created meanwhile
        logger.error("after")
    finally:
        logger.removeHandler(handler)
    assert seen == ["after"]
    from flatctl.cli.options import make_executor

    assert make_executor("tcp://127.0.0.1:8786", 1.0, debug=True).logs  # --debug keeps them
    assert not make_executor("tcp://127.0.0.1:8786", 1.0).logs


# ----------------------------------------------------------------------------- saved numbers
def test_the_csv_of_a_run_reads_back_to_the_same_numbers(tmp_path):
    res = simulate(SnapController(), Helix([0.5, 3.0], duration=2.0), config=SimConfig(duration=2.0, record=False))
    assert res.status[0] == VehicleStatus.OK and res.status[1] != VehicleStatus.OK  # empty and filled cells
    path = tmp_path / "r.csv"
    res.save(path)
    rows = list(csv.DictReader(path.open()))
    assert len(rows) == res.n == 2

    def number(text: str) -> float:
        return math.nan if text == "" else float(text)  # float() raises on "np.float64(...)"

    for i, row in enumerate(rows):
        assert int(row["vehicle"]) == i
        assert number(row["delta_m"]) == float(res.delta[i])  # exactly: repr round-trips
        assert row["status"] == VehicleStatus(int(res.status[i])).label and row["reason"] == res.reason(i)
        for column, values in (
            ("t_break_s", res.t_break),
            ("yaw_error_max_rad", res.yaw_error_max),
            ("saturation_fraction", res.saturation_fraction),
            ("first_saturation_s", res.first_saturation),
        ):
            want = float(values[i])
            got = number(row[column])
            assert got == want or (math.isnan(got) and math.isnan(want)), (column, row[column], want)
        assert int(row["controller_status"]) == int(res.controller_status[i])


# ----------------------------------------------------------------------------- a report stopped by a signal
def _children(pid: int) -> list[int]:
    try:
        return [int(c) for c in Path(f"/proc/{pid}/task/{pid}/children").read_text().split()]
    except OSError:
        return []


def _alive(pid: int) -> bool:
    try:
        return Path(f"/proc/{pid}/stat").read_text().split(")")[-1].split()[0] != "Z"
    except OSError:
        return False


@pytest.mark.skipif(not Path("/proc/self/task").is_dir(), reason="needs Linux /proc")
def test_sigterm_to_a_report_verb_stops_the_report_cleanly(tmp_path):
    import fcntl
    import signal

    from flatctl.io import ReportFolder

    out = tmp_path / "paper"
    flatctl = [sys.executable, "-c", "from flatctl.cli import main; main(prog_name='flatctl')"]
    proc = subprocess.Popen(
        [*flatctl, "reproduce", "--quick", "--quiet", "--out", str(out)],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        env=_env(),
    )
    report = []
    try:
        deadline = time.monotonic() + 120
        while not list(out.glob(".flatctl-staging-*")):  # the report has claimed its folder and started
            assert proc.poll() is None and time.monotonic() < deadline, proc.communicate()
            time.sleep(0.05)
        report = _children(proc.pid)  # python -m analysis paper
        assert len(report) == 1
        time.sleep(0.2)  # well before the quick run's end (seconds away): its figure workers have forked
        proc.send_signal(signal.SIGTERM)
        stdout, err = proc.communicate(timeout=120)
    finally:
        for pid in [*report, proc.pid]:
            if _alive(pid):
                os.kill(pid, signal.SIGKILL)
    assert proc.returncode == 128 + signal.SIGTERM, (stdout, err, sorted(p.name for p in out.iterdir()))
    assert "Traceback" not in err and err.strip().splitlines()[-1].startswith("Error: stopped by SIGTERM"), err
    assert not _alive(report[0])  # the report process went with flatctl
    fd = os.open(out, os.O_RDONLY)  # nothing holds the folder's lock (not even a forked figure worker)
    try:
        fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
    finally:
        os.close(fd)
    assert list(out.iterdir()) == []  # no staging folder, no half report, no marker
    with ReportFolder.claim(out, "paper"):  # a second run is not refused
        pass


def test_a_signal_during_the_install_of_a_report_waits_for_its_last_file():
    import signal

    from flatctl.io import _signals_held

    renamed = []
    with pytest.raises(KeyboardInterrupt):
        with _signals_held():
            signal.raise_signal(signal.SIGINT)  # Ctrl-C between two renames
            renamed.append("README.md")
    assert renamed == ["README.md"]
    assert signal.getsignal(signal.SIGINT) is signal.default_int_handler  # restored


# ----------------------------------------------------------------------------- poles report --reuse
def test_reuse_names_a_corrupt_study_file_and_recomputes_it(tmp_path):
    from analysis.poles import ReportConfig, build_report
    from flatctl.studies.poles import StudyResult

    out = tmp_path / "poles"
    build_report(out, ReportConfig.quick_config(), figures=False, warn=pytest.fail)
    files = sorted((out / "data").glob("*.npz"))
    assert len(files) >= 2
    bad = files[0]
    good = StudyResult.load(bad).delta
    bad.write_bytes(b"PK\x03\x04 not a whole zip")  # e.g. a copy cut short
    steps, warnings = [], []
    build_report(
        out, ReportConfig.quick_config(), reuse=True, progress=steps.append, figures=False, warn=warnings.append
    )
    assert len(warnings) == 1 and "\n" not in warnings[0]
    assert str(bad) in warnings[0] and "not a readable" in warnings[0] and f"recomputing the {bad.stem}" in warnings[0]
    assert {m for m in steps if "reused" in m} == {f"{f.stem} (reused)" for f in files[1:]}  # the others reused
    assert (StudyResult.load(bad).delta == good).all()  # recomputed, the same numbers


# ----------------------------------------------------------------------------- a short helix
def test_a_short_helix_says_what_it_asks_of_the_rotors():
    """simulate --duration 0.5 breaks as 'controller singular (zero thrust)': the time scaling packs the
    helix into 0.5 s, and its flat-output map asks some rotor to spin backwards; the output says so."""
    import re

    from click.testing import CliRunner

    from flatctl.cli import main

    def run(*args):
        res = CliRunner().invoke(main, ["simulate", "--duration", "0.5", *args], catch_exceptions=False)
        assert res.exit_code == 0, res.output
        return res.output

    short = run()
    assert "controller singular" in short
    m = re.search(r"demand     : the reference asks for rotor speeds from (\S+) to (\S+) rad/s, outside the rotors' "
                  r"\[0, 300\] rad/s .*peak snap (\S+) m/s\^4 over T = 0.5 s.*, and the run breaks", short)  # fmt: skip
    assert m, short
    s_lo, s_hi, snap = (float(g) for g in m.groups())
    assert s_lo < 0 < 300 < s_hi  # one rotor backwards, another beyond s_max
    # the peak snap of R w sigma_T: R w sigma''''(0) / T^3 = 1 * 0.5 * 840 / 0.125 at t = 0 (plus the climb's)
    assert snap == pytest.approx(math.hypot(0.5 * 840 / 0.5**3, 0.1 * 840 / 0.5**3), rel=1e-2)
    # rotors that give those speeds fly it: the break was the rotors', not the controller's
    strong = run("--bidirectional", "--s-max", "1000")
    assert "status     : ok" in strong and "demand" not in strong


def _quad(**kw):
    from flatctl import QuadParams

    return QuadParams(**kw)


def _divergence(**kw):
    from flatctl.simulation import DivergenceCriteria

    return DivergenceCriteria(**kw)


@pytest.mark.parametrize(
    "build, shown",
    [
        (lambda: _quad(m=np.float64(-1.0)), "got -1.0"),
        (lambda: _quad(s_max=np.float64(100.0)), "s_max = 100.0 rad/s"),
        (lambda: _divergence(min_k_B_z=np.float64(2)), "got 2.0"),
    ],
)
def test_a_numpy_scalar_in_a_message_reads_as_a_number(build, shown):
    with pytest.raises(ValueError) as err:
        build()
    assert shown in str(err.value) and "np.float64" not in str(err.value)
