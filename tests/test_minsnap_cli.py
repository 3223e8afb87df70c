"""``flatctl minsnap`` and the waypoint file format: output, clear errors for bad files."""

import json

import numpy as np
import pytest
from click.testing import CliRunner

from flatctl.cli import main
from flatctl.trajectories import PolynomialTrajectory, WaypointFileError, read_waypoints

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
    path.write_text(text)
    return path


def run(*args):
    return CliRunner().invoke(main, ["minsnap", *map(str, args)], catch_exceptions=False)


def test_reads_the_documented_format(tmp_path):
    text = "t,x,y,z,vx,ax,psi_dot\n0,0,0,1,,,\n1,1,0,1,0.5,,0.2\n2,2,0,1,,,\n"
    wp = read_waypoints(write(tmp_path, text))
    assert wp.n_points == 3
    np.testing.assert_array_equal(wp.times, [0, 1, 2])
    assert wp.velocity[1, 0] == 0.5 and np.isnan(wp.velocity[1, 1])
    assert wp.fixed(0, 1).tolist() == [0.0, 0.5, 0.0]  # ends at rest, the interior one given
    assert np.isnan(wp.fixed(0, 2)[1])
    assert wp.fixed(3, 1)[1] == pytest.approx(0.2)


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
    ],
)
def test_bad_files_get_clear_errors(tmp_path, text, match):
    path = write(tmp_path, text)
    with pytest.raises(WaypointFileError, match=match):
        read_waypoints(path)
    result = run(path)
    assert result.exit_code == 2
    assert "WAYPOINTS" in result.output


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
    bad = run(path, "--times", "1,2")
    assert bad.exit_code == 2 and "2 duration(s) for 4 segments" in bad.output
    neg = run(path, "--times", "1,1,-1,1")
    assert neg.exit_code == 2 and "segment 2 duration must be finite and > 0" in neg.output
    notimes = run(write(tmp_path, "x,y,z\n0,0,1\n1,0,1\n", "nt.csv"))
    assert notimes.exit_code == 2 and "has no t column" in notimes.output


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
    assert result.exit_code == 1
    assert "most violated constraint: rotor" in result.output and "lengthen the segment times" in result.output


def test_option_combinations_are_checked(tmp_path):
    path = write(tmp_path, SQUARE)
    assert "needs --optimize-times" in run(path, "--rho", "1").output
    assert "--min-time needs --feasible" in run(path, "--min-time").output
    assert "use casadi-nlp" in run(path, "--backend", "kkt", "--feasible").output
    ignored = run(path, "--tilt-max", "30", "--margin", "0.1")
    assert ignored.exit_code == 2 and "--margin, --tilt-max set(s) a limit" in ignored.output
    assert "add --feasible" in ignored.output
    opt = run(path, "--optimize-times", "--rho", "5")
    assert opt.exit_code == 0 and "SnapTimeTradeoff" in opt.output


def test_plot_writes_png_and_svg(tmp_path):
    fig = tmp_path / "fig.png"
    result = run(write(tmp_path, SQUARE), "--simulate", "snap", "--plot", fig)
    assert result.exit_code == 0, result.output
    assert fig.stat().st_size > 10_000 and fig.with_suffix(".svg").exists()
