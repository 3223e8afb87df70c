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
