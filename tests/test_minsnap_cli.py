"""``flatctl minsnap`` and the waypoint file format: output, one clear line for every bad input."""

import json
import os

import numpy as np
import pytest
from click.testing import CliRunner

from flatctl.cli import main
from flatctl.trajectories import (
    MAX_WAYPOINTS,
    FixedTotalTime,
    MinSnapProblem,
    PolynomialTrajectory,
    WaypointFileError,
    Waypoints,
    read_waypoints,
)

SQUARE = """# a square at 1 m, 1.5 s per side
t, x, y, z, psi
0,   0, 0, 1, 0
1.5, 1, 0, 1, 0.5
3,   1, 1, 1, 1.0
4.5, 0, 1, 1, 0.5
6,   0, 0, 1, 0
"""


def write(tmp_path, text, name="course.csv"):
    path = tmp_path / name
    path.write_text(text, encoding="utf-8")
    return path


def run(*args):
    return CliRunner().invoke(main, ["minsnap", *map(str, args)], catch_exceptions=False)


def assert_bad_input(result, *names):
    """Exit status 2, one line naming every parameter in ``names``, no traceback."""
    assert result.exit_code == 2, result.output
    assert "Traceback" not in result.output
    errors = [ln for ln in result.output.splitlines() if ln.startswith("Error")]
    assert len(errors) == 1, result.output
    for name in names:
        assert name in errors[0], (name, errors[0])
    return errors[0]


# ----------------------------------------------------------------------------- the file format
def test_reads_the_documented_format(tmp_path):
    text = "t,x,y,z,vx,ax,psi_dot\n0,0,0,1,,,\n1,1,0,1,0.5,,0.2\n2,2,0,1,,,\n"
    wp = read_waypoints(write(tmp_path, text))
    assert wp.n_points == 3
    np.testing.assert_array_equal(wp.times, [0, 1, 2])
    assert wp.velocity[1, 0] == 0.5 and np.isnan(wp.velocity[1, 1])
    assert wp.fixed(0, 1).tolist() == [0.0, 0.5, 0.0]  # ends at rest, the interior one given
    assert np.isnan(wp.fixed(0, 2)[1])
    assert wp.fixed(3, 1)[1] == pytest.approx(0.2)
    assert wp.lines.tolist() == [2, 3, 4]


def test_a_byte_order_mark_is_accepted(tmp_path):
    """Spreadsheets' "CSV UTF-8" starts with a BOM: the same course as without it."""
    path = tmp_path / "bom.csv"
    path.write_bytes(b"\xef\xbb\xbf" + SQUARE.encode())
    with_bom = read_waypoints(path)
    plain = read_waypoints(write(tmp_path, SQUARE))
    np.testing.assert_array_equal(with_bom.position, plain.position)
    np.testing.assert_array_equal(with_bom.times, plain.times)
    assert run(path).exit_code == 0


@pytest.mark.parametrize(
    ("text", "match"),
    [
        ("t,x,y,z\n0,0,0,1\n", "at least two waypoints, found 1"),
        ("t,x,y,z\n0,0,0,1\n0,0,0,1\n", "repeat the same point at the same time t = 0 s"),
        ("t,x,y,z\n0,0,0,1\n2,1,0,1\n2,2,0,1\n", "strictly increasing: lines 3 and 4 have t = 2 s then 2 s"),
        ("t,x,y,z\n0,0,0,1\n1,inf,0,1\n", ":3: column 'x': 'inf' is not finite"),
        ("t,x,y,z,vx\n0,0,0,1,\n1,1,0,1,nan\n", "'nan' is not finite \\(leave the cell empty"),
        ("t,x,y,z\n0,0,0,1\n1,one,0,1\n", ":3: column 'x': 'one' is not a number"),
        ("t,x,y\n0,0,0\n1,1,0\n", "missing required column\\(s\\) z"),
        ("t,x,y,z,w\n0,0,0,1,1\n1,1,0,1,1\n", "unknown column 'w'"),
        ("0,0,0,1\n1,1,0,1\n", "the first row must be the header"),
        ("t,x,y,z\n0,0,0,1\n1,1,0\n", ":3: 3 value\\(s\\) for 4 column\\(s\\)"),
        ("t,x,y,z\n0,0,0,1\n,1,0,1\n", "column 't' is empty"),
        ("# only a comment\n", "empty file"),
        ("t,x,y,z\n-1,0,0,1\n1,1,0,1\n", ":2: column 't': '-1' is negative; times must be >= 0 s"),
    ],
)
def test_bad_files_get_clear_errors(tmp_path, text, match):
    path = write(tmp_path, text)
    with pytest.raises(WaypointFileError, match=match):
        read_waypoints(path)
    assert_bad_input(run(path), "WAYPOINTS", str(path))


def test_invalid_utf8_is_named_with_line_and_column(tmp_path):
    path = tmp_path / "latin1.csv"
    path.write_bytes("t,x,y,z\n0,0,0,1\n# caf\xe9\n1,1,0,1\n".encode("latin-1"))
    with pytest.raises(WaypointFileError, match=r"latin1.csv:3: not UTF-8 text \(byte 0xe9 at column 6\)"):
        read_waypoints(path)
    assert_bad_input(run(path), "WAYPOINTS", ":3:")


def test_a_missing_file_and_a_folder(tmp_path):
    assert_bad_input(run(tmp_path / "nope.csv"), "WAYPOINTS", "nope.csv")
    assert_bad_input(run(tmp_path), "WAYPOINTS")


def test_too_many_waypoints_are_refused_at_the_first_extra_row(tmp_path):
    rows = "".join(f"{i},{i},0,1\n" for i in range(MAX_WAYPOINTS + 2))
    path = write(tmp_path, "t,x,y,z\n" + rows)
    with pytest.raises(WaypointFileError, match=f":{MAX_WAYPOINTS + 2}: more than {MAX_WAYPOINTS} waypoints"):
        read_waypoints(path)


def test_negative_times_are_refused_by_the_api():
    with pytest.raises(ValueError, match="times must be >= 0 s: waypoint 0 has t = -0.5 s"):
        Waypoints(np.array([[0, 0, 1], [1, 0, 1.0]]), times=np.array([-0.5, 1.0]))


def test_format_help_states_the_time_rules():
    out = CliRunner().invoke(main, ["minsnap", "--help"]).output
    assert "t >= 0, strictly increasing" in out and "UTF-8" in out
    assert f"at most {MAX_WAYPOINTS} waypoints" in out


# ----------------------------------------------------------------------------- solving and output
def test_prints_the_solution_and_saves_a_loadable_trajectory(tmp_path):
    out = tmp_path / "traj.json"
    result = run(write(tmp_path, SQUARE), "--save", out)
    assert result.exit_code == 0, result.output
    assert "kkt" in result.output and "durations  : 1.5, 1.5, 1.5, 1.5 s (total 6 s)" in result.output
    assert "inside" in result.output
    traj = PolynomialTrajectory.load(out)
    np.testing.assert_allclose(traj.flat_output(np.array([1.5, 3.0])).r, [[1, 0, 1], [1, 1, 1]], atol=1e-10)
    assert json.loads(out.read_text())["degree"] == 7


def test_times_option_overrides_and_is_checked(tmp_path):
    path = write(tmp_path, SQUARE)
    result = run(path, "--times", "2")
    assert "durations  : 2, 2, 2, 2 s (total 8 s)" in result.output
    assert "2 duration(s) for 4 segments" in assert_bad_input(run(path, "--times", "1,2"), "--times")
    assert "segment 2 duration must be finite and > 0" in assert_bad_input(run(path, "--times", "1,1,-1,1"), "--times")
    assert_bad_input(run(path, "--times", "a,b"), "--times")
    notimes = run(write(tmp_path, "x,y,z\n0,0,1\n1,0,1\n", "nt.csv"))
    assert "has no t column" in assert_bad_input(notimes, "WAYPOINTS", "--times")


def test_feasible_and_simulated(tmp_path):
    fast = "t,x,y,z\n0,0,0,1\n1.2,2,1,1.5\n2.2,4,-1,1\n3.4,6,0,1.5\n"
    path = write(tmp_path, fast)
    free = run(path, "--simulate", "snap")
    assert "OUTSIDE the range" in free.output
    feas = run(path, "--feasible", "--simulate", "snap", "--simulate", "mellinger", "--gains-convention", "monic")
    assert feas.exit_code == 0, feas.output
    assert "casadi-nlp (ipopt)" in feas.output and "dense check: the limits hold" in feas.output
    lines = [ln for ln in feas.output.splitlines() if ln.startswith("simulate")]
    assert len(lines) == 2 and all(", ok," in ln for ln in lines)


def test_infeasible_problem_exits_with_the_constraint(tmp_path):
    path = write(tmp_path, "t,x,y,z\n0,0,0,1\n0.7,2,1,1.5\n1.4,4,-1,1\n")
    result = run(path, "--feasible")
    assert result.exit_code == 1 and "Traceback" not in result.output
    assert "most violated constraint: rotor" in result.output and "lengthen the segment times" in result.output


@pytest.mark.parametrize("ext", ["png", "pdf", "svg"])
def test_plot_writes_the_format_its_extension_names(tmp_path, ext):
    fig = tmp_path / f"fig.{ext}"
    result = run(write(tmp_path, SQUARE), "--plot", fig)
    assert result.exit_code == 0, result.output
    head = fig.read_bytes()[:8]
    assert {"png": head.startswith(b"\x89PNG"), "pdf": head.startswith(b"%PDF"), "svg": b"<?xml" in head}[ext]
    assert sorted(p.name for p in tmp_path.iterdir()) == sorted(["course.csv", fig.name])  # nothing else


# ----------------------------------------------------------------------------- the error catalogue
# (arguments after the course file, parameters the one-line message must name)
BAD_OPTIONS = [
    (["--degree", "6"], ["--degree", "[7, 15]"]),
    (["--degree", "16"], ["--degree", "[7, 15]"]),
    (["--yaw-weight", "0"], ["--yaw-weight", "(0, inf)"]),
    (["--yaw-weight", "nan"], ["--yaw-weight"]),
    (["--speed", "-1", "--optimize-times"], ["--speed", "(0, inf) m/s"]),
    (["--optimize-times", "--rho", "-1"], ["--rho", "(0, inf)"]),
    (["--optimize-times", "--rho", "inf"], ["--rho", "(0, inf)"]),
    (["--rho", "1"], ["--rho", "--optimize-times"]),
    (["--min-time"], ["--min-time", "--feasible"]),
    (["--min-time", "--optimize-times", "--feasible"], ["--min-time", "--optimize-times"]),
    (["--margin", "0.1"], ["--margin", "--feasible"]),
    (["--tilt-max", "30", "--samples", "4"], ["--tilt-max", "--samples", "--feasible"]),
    (["--feasible", "--margin", "0.5"], ["--margin", "[0, 0.5)"]),
    (["--feasible", "--margin", "-0.1"], ["--margin", "[0, 0.5)"]),
    (["--feasible", "--margin", "0.45"], ["--margin", "hover"]),
    (["--feasible", "--tilt-max", "90"], ["--tilt-max", "(0, 90) deg"]),
    (["--feasible", "--tilt-max", "0"], ["--tilt-max", "(0, 90) deg"]),
    (["--feasible", "--body-rate-max", "0"], ["--body-rate-max", "(0, inf) rad/s"]),
    (["--feasible", "--thrust-min", "-1"], ["--thrust-min", "(0, inf) N"]),
    (["--feasible", "--thrust-max", "nan"], ["--thrust-max", "(0, inf) N"]),
    (["--feasible", "--thrust-min", "5", "--thrust-max", "4"], ["--thrust-min", "--thrust-max"]),
    (["--feasible", "--thrust-max", "1"], ["--thrust-max", "hover"]),
    (["--feasible", "--thrust-min", "100"], ["--thrust-min", "hover"]),
    (["--feasible", "--samples", "1"], ["--samples", "[2, inf)"]),
    (["--corridor", "0"], ["--corridor", "(0, inf) m"]),
    (["--corridor", "-inf"], ["--corridor", "(0, inf) m"]),
    (["--backend", "kkt", "--feasible"], ["--backend kkt", "casadi-nlp"]),
    (["--backend", "casadi-qp", "--optimize-times"], ["--backend casadi-qp", "casadi-nlp"]),
    (["--backend", "kkt", "--corridor", "0.5"], ["--backend kkt", "--corridor"]),
    (["--qp-solver", "qrqp"], ["--qp-solver", "kkt"]),
    (["--qp-solver", "qrqp", "--feasible"], ["--qp-solver", "casadi-nlp"]),
    (["--speed", "2"], ["--speed", "does not apply"]),
    (["--hold", "1"], ["--hold", "--simulate"]),
    (["--dt-physics", "0.002"], ["--dt-physics", "--simulate"]),
    (["--simulate", "snap", "--hold", "-1"], ["--hold", "[0, inf) s"]),
    (["--simulate", "snap", "--dt-physics", "0.003"], ["--dt-physics", "(0, 0.01]"]),
    (["--simulate", "snap", "--dt-physics", "0"], ["--dt-physics", "(0, 0.01]"]),
    (["--s-max", "-5"], ["--s-max"]),
    (["--s-max", "300", "--thrust-to-weight", "2"], ["--s-max", "--thrust-to-weight"]),
    (["--times", ""], ["--times"]),
]


@pytest.mark.parametrize(("args", "names"), BAD_OPTIONS, ids=[" ".join(a) for a, _ in BAD_OPTIONS])
def test_bad_options_end_in_one_line_naming_the_parameter(tmp_path, args, names):
    assert_bad_input(run(write(tmp_path, SQUARE), *args), *names)


def test_click_type_errors_name_the_parameter(tmp_path):
    result = run(write(tmp_path, SQUARE), "--degree", "seven")
    assert result.exit_code == 2 and "'--degree'" in result.output and "Traceback" not in result.output


@pytest.mark.parametrize(
    ("option", "name", "names"),
    [
        ("--save", "traj.csv", ["--save", "'.csv'", ".json"]),
        ("--save", "traj", ["--save", "no extension", ".json"]),
        ("--plot", "fig.gif", ["--plot", "'.gif'", ".png, .pdf, .svg"]),
    ],
)
def test_unknown_output_extensions_are_refused_before_the_solve(tmp_path, option, name, names):
    course = write(tmp_path, SQUARE)
    assert_bad_input(run(course, option, tmp_path / name), *names)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["course.csv"]


@pytest.mark.parametrize("option", ["--save", "--plot"])
def test_unusable_output_paths_are_refused_before_the_solve(tmp_path, option):
    course = write(tmp_path, SQUARE)
    afile = write(tmp_path, "x", "afile")
    ext = ".json" if option == "--save" else ".png"
    message = assert_bad_input(run(course, option, afile / f"x{ext}"), option, "is a file")
    assert "afile" in message
    folder = tmp_path / f"out{ext}"
    folder.mkdir()
    assert_bad_input(run(course, option, folder), option, "is a folder")
    if os.geteuid() != 0:  # root writes anywhere
        ro = tmp_path / "ro"
        ro.mkdir()
        ro.chmod(0o500)
        try:
            assert_bad_input(run(course, option, ro / f"x{ext}"), option, "not writable")
        finally:
            ro.chmod(0o700)


def test_the_output_check_comes_before_the_solve(tmp_path, monkeypatch):
    import flatctl.trajectories.minsnap as ms

    def boom(*a, **k):  # pragma: no cover - must not be reached
        raise AssertionError("solved before checking the output path")

    monkeypatch.setattr(ms, "solve", boom)
    assert_bad_input(run(write(tmp_path, SQUARE), "--plot", tmp_path / "f.bmp"), "--plot")


def test_a_repeated_point_with_optimized_times_fails_early_naming_the_waypoints(tmp_path):
    path = write(tmp_path, "x,y,z\n0,0,1\n1,0,1\n1,0,1\n2,1,1\n")
    message = assert_bad_input(run(path, "--optimize-times"), "WAYPOINTS", "waypoint 1", "waypoint 2")
    assert "line 3" in message and "line 4" in message and "same point" in message
    wp = read_waypoints(path)
    with pytest.raises(ValueError, match="waypoint 1 .* and waypoint 2 .* are the same point"):
        MinSnapProblem(wp, time_allocation=FixedTotalTime())
    # with fixed times it is a hover: solved
    assert run(path, "--times", "1").exit_code == 0
    # a loop back to the same point that must move through it is no duplicate
    looped = Waypoints(wp.position, velocity=np.array([[np.nan] * 3, [0.5, 0, 0], [0.5, 0, 0], [np.nan] * 3]))
    MinSnapProblem(looped, time_allocation=FixedTotalTime())


def test_over_determined_derivatives_are_bad_input(tmp_path):
    # degree 7: rest at the start and value, v, a, j fixed at waypoint 1 pin all 8 coefficients of segment 0
    # (and of segment 1, ending at rest), so the snap cannot also be continuous at waypoint 1
    path = write(tmp_path, "t,x,y,z,vx,ax,jx\n0,0,0,1,,,\n1,1,0,1,1,1,1\n2,2,0,1,,,\n")
    message = assert_bad_input(run(path), "WAYPOINTS")
    assert "fully determined" in message and "raise the degree" in message
    assert run(path, "--degree", "9").exit_code == 0


def test_a_failing_disk_is_one_line_exit_1(tmp_path, monkeypatch):
    def full(self, path):
        raise OSError(28, "No space left on device")

    monkeypatch.setattr(PolynomialTrajectory, "save", full)
    result = run(write(tmp_path, SQUARE), "--save", tmp_path / "t.json")
    assert result.exit_code == 1 and "Traceback" not in result.output
    assert [ln for ln in result.output.splitlines() if ln.startswith("Error")] == [
        "Error: [Errno 28] No space left on device"
    ]


def test_the_minsnap_report_bar_total_is_its_number_of_steps(tmp_path):
    from analysis.minsnap import N_STEPS, compute_and_write

    steps = []
    text = compute_and_write(tmp_path, lambda message=None: steps.append(message))
    assert len(steps) == N_STEPS and all(steps)  # every step names what it finished
    assert (tmp_path / "README.md").read_text() == text
