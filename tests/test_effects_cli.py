"""``flatctl simulate`` with plant effects: flags, the TOML file, one clear line for bad input."""

from __future__ import annotations

import re

import numpy as np
import pytest
from click.testing import CliRunner

from flatctl.cli import main
from flatctl.plants.mujoco import mujoco_available

SHORT = ("--duration", "2")


def run(*args):
    return CliRunner().invoke(main, ["simulate", *SHORT, *map(str, args)], catch_exceptions=False)


def delta(result) -> float:
    return float(re.search(r"delta\s+: (\S+) m", result.output).group(1))


def error_line(result) -> str:
    lines = [ln for ln in result.output.splitlines() if ln.startswith("Error")]
    assert len(lines) == 1, result.output
    assert "Traceback" not in result.output
    return lines[0]


def test_no_effect_options_give_the_paper_run():
    plain = run()
    assert plain.exit_code == 0 and "effect" not in plain.output and "vehicle    : paper" in plain.output


def test_flags_and_the_toml_file_describe_the_same_run(tmp_path):
    flags = run(
        "--motor-time-constant", 0.02, "--delay-steps", 1, "--position-noise", 0.001, "--mass-error", 1.05, "--seed", 3
    )
    assert flags.exit_code == 0, flags.output
    assert "rotor lag tau_m = 20 ms" in flags.output and "model error m x1.05" in flags.output
    path = tmp_path / "fx.toml"
    path.write_text(
        "seed = 3\n[rotor]\ntau_m = 0.02\n[sensing]\nposition_std = 0.001\ndelay_steps = 1\n[model_error]\nm = 1.05\n"
    )
    file = run("--effects", path)
    assert file.exit_code == 0 and delta(file) == delta(flags)
    override = run("--effects", path, "--motor-time-constant", 0.0)  # a flag overrides the file
    assert "rotor lag" not in override.output


def test_save_records_the_effects(tmp_path):
    import json

    out = tmp_path / "run.npz"
    res = run(
        "--vehicle",
        "hummingbird",
        "--aero",
        "--motor-time-constant",
        "vehicle",
        "--wind",
        "1,0,0",
        "--turbulence",
        "light",
        "--save",
        out,
    )
    assert res.exit_code == 0, res.output
    with np.load(out) as z:
        meta = json.loads(str(z["metadata"]))
        assert z["rec_s_rotor"].shape[1:] == (1, 4) and z["rec_wind"].shape[-1] == 3
    assert meta["user"]["vehicle"] == "hummingbird"
    assert meta["effects"][0]["rotor"]["tau_m"] == 0.005
    assert meta["effects"][0]["wind"]["mean"] == [1.0, 0.0, 0.0]


@pytest.mark.parametrize(
    ("args", "pieces"),
    [
        (("--motor-time-constant", "-0.1"), ["--motor-time-constant:", "allowed range [0, inf)"]),
        (("--motor-time-constant", "fast"), ["--motor-time-constant:", "'vehicle'"]),
        (("--delay-steps", "-1"), ["--delay-steps:", ">= 0"]),
        (("--position-noise", "-1"), ["--position-noise:", "allowed range [0, inf)"]),
        (("--mass-error", "0"), ["--mass-error:", "allowed range (0, inf)"]),
        (("--seed", "-3"), ["--seed:", ">= 0"]),
        (("--seed", "3"), ["--seed:", "none is on"]),  # no random effect: the seed would change nothing
        (("--seed", "3", "--mass-error", "1.05", "--delay-steps", "1"), ["--seed:", "none is on"]),
        (("--wind", "1,2"), ["--wind:", "3 finite numbers"]),
        (("--wind", "2,0,0"), ["--wind and --turbulence need aerodynamics"]),
        (("--turbulence", "strong", "--aero", "--vehicle", "crazyflie"), ["--turbulence:", "light, moderate, severe"]),
        (("--turbulence", "light", "--aero", "--vehicle", "crazyflie"), ["--turbulence needs a mean wind"]),
        (("--motor-noise", "5"), ["--motor-noise needs a rotor lag"]),
        (("--aero",), ["--aero:", "paper vehicle has no published aerodynamic"]),
        (("--mass-error", "3"), ["controller model that is not valid", "s_max"]),
        (("--vehicle", "x500"), ["'--vehicle'"]),
    ],
)
def test_bad_values_are_one_line_naming_the_option_exit_2(args, pieces):
    res = run(*args)
    assert res.exit_code == 2
    line = error_line(res)
    for piece in pieces:
        assert piece in line, line


def test_bad_files_are_one_line(tmp_path):
    cases = {
        "[rotr]\ntau_m = 0.01\n": "unknown key(s) ['rotr']",
        "[rotor]\ntau = 0.01\n": "[rotor]: unknown key(s) ['tau']",
        "[rotor]\ntau_m = -1\n": "allowed range [0, inf)",
        "[wind]\nmean = [1, 0, 0]\n[aero]\nc_D = 0.01\n[wind.dryden]\nw20 = 'gale'\n": "w20 must be a speed",
        "[rotor\n": "is not valid TOML",
    }
    for i, (text, piece) in enumerate(cases.items()):
        path = tmp_path / f"bad{i}.toml"
        path.write_text(text)
        res = run("--effects", path)
        assert res.exit_code == 2 and piece in error_line(res), res.output
    res = run("--effects", tmp_path / "missing.toml")
    assert res.exit_code == 2 and "no such file" in error_line(res)


@pytest.mark.skipif(not mujoco_available(), reason="needs the mujoco extra")
def test_an_effect_the_plant_cannot_carry_is_an_error():
    res = run("--plant", "mujoco", "--motor-time-constant", "0.02")
    assert res.exit_code == 2 and "mujoco plant cannot carry RotorDynamics" in error_line(res)
    ok = run("--plant", "mujoco", "--delay-steps", "1", "--mass-error", "1.1")
    assert ok.exit_code == 0, ok.output
