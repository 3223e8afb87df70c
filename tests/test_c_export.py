"""The generated C controllers: export (output safety, strict compiles, no heap / globals / I/O),
C against the Python controllers (double: 1e-12; float: the first-order rounding bound of
tests/float_bound.py), singular inputs, and the C backend flying the paper's helix."""

from __future__ import annotations

import json
import platform
import re
import shutil
import subprocess

import numpy as np
import pytest
from click.testing import CliRunner

from flatctl import QuadParams
from flatctl.cli import main
from flatctl.controllers import (
    GainConvention,
    SnapController,
)
from flatctl.controllers.specs import LeeSpec, MellingerSpec, SnapSpec
from flatctl.export import MARKER, CompilerError, OutputError, c_controller, export_c, find_compiler, source_dir
from flatctl.export.compiler import STRICT_FLAGS, check_compiles
from flatctl.simulation import SimConfig, simulate
from flatctl.trajectories import Helix
from tests.c_cases import CONTROLLERS, flat_inputs, law_groups, random_inputs, singular_cases, step
from tests.float_bound import FloatBound

try:
    COMPILER = find_compiler()
except CompilerError as exc:  # pragma: no cover - CI has gcc
    pytest.skip(f"no C compiler: {exc}", allow_module_level=True)

P = QuadParams()
N = 1000


#: The C builds of this module go to a private cache (tests/conftest.py).
pytestmark = pytest.mark.usefixtures("private_c_cache")


# ----------------------------------------------------------------------------- export


def test_export_writes_headers_sources_readme_and_marker(tmp_path):
    out = tmp_path / "fc"
    written = export_c(out)
    names = sorted(p.name for p in written)
    controllers = ("lee", "mellinger", "snap", "motor_aware")  # the motor-aware wrapper comes with every export
    want = ["README.md", "flatctl_common.h"] + [f"flatctl_{c}.{e}" for c in controllers for e in "ch"]
    assert names == sorted(want)
    assert sorted(p.name for p in out.iterdir()) == sorted([*want, MARKER])
    for p in written:
        assert p.read_text() == (source_dir() / p.name).read_text()
    marker = json.loads((out / MARKER).read_text())
    assert sorted(marker["files"]) == sorted(want) and marker["kind"] == "c-export"
    readme = (out / "README.md").read_text()
    for field in ("controllerOutOfTree", "setpoint->position", "sensors->gyro", "attitudeQuaternion", "thrustSi"):
        assert field in readme, field
    header = (out / "flatctl_snap.h").read_text()
    assert "flatctl_snap_step(" in header and "Made with sympy" in header


@pytest.mark.parametrize("precision", ["double", "float"])
def test_exported_c_compiles_strictly_and_uses_no_heap_globals_or_io(tmp_path, precision):
    out = tmp_path / "fc"
    export_c(out)
    defines = ("-DFLATCTL_USE_FLOAT",) if precision == "float" else ()
    check_compiles(out, ["flatctl_snap.c", "flatctl_mellinger.c", "flatctl_lee.c", "flatctl_motor_aware.c"], defines)
    for name in ("snap", "mellinger", "lee", "motor_aware"):
        text = (out / f"flatctl_{name}.c").read_text()
        includes = {ln.split()[1] for ln in text.splitlines() if ln.startswith("#include")}
        assert includes == {f'"flatctl_{name}.h"'}
    common = (out / "flatctl_common.h").read_text()
    assert {ln.split()[1] for ln in common.splitlines() if ln.startswith("#include")} == {"<math.h>"}
    nm = shutil.which("nm")
    if nm is None:
        pytest.skip("nm (binutils) not available to read the object's symbols")
    allowed = {"sqrt", "atan2", "cos", "sin", "fabs", "floor", "sincos", "exp"}  # sincos: gcc fuses cos(x), sin(x)
    if precision == "float":
        allowed = {f + "f" for f in allowed}
    entry = {"snap": "flatctl_snap_step", "mellinger": "flatctl_mellinger_step", "lee": "flatctl_lee_step"}
    entry["motor_aware"] = "flatctl_motor_aware_lead"
    for name in ("snap", "mellinger", "lee", "motor_aware"):
        obj = tmp_path / f"{name}.o"
        subprocess.run(
            [*COMPILER, *STRICT_FLAGS, "-O2", *defines, "-c", str(out / f"flatctl_{name}.c"), "-o", str(obj)],
            check=True,
        )
        listing = subprocess.run([nm, str(obj)], capture_output=True, text=True, check=True).stdout
        rows = [ln.split() for ln in listing.splitlines() if ln.strip()]
        data = [r[-1] for r in rows if len(r) == 3 and r[1] in "BbDdCGgSs"]  # writable data: a global
        assert not data, f"{name}: writable global or static data {data}"
        undefined = {r[1] for r in rows if len(r) == 2 and r[0] == "U"}
        extra = {u for u in undefined - allowed if not u.startswith("__")}
        assert not extra, f"{name}: calls outside <math.h>: {sorted(extra)}"
        assert any(r[-1] == entry[name] and r[-2] == "T" for r in rows)
        objdump = shutil.which("objdump")
        if precision == "float" and objdump and platform.machine() == "x86_64":
            # no double arithmetic left: SSE scalar double instructions end in "sd" (addsd, cvtss2sd, ...)
            asm = subprocess.run([objdump, "-d", str(obj)], capture_output=True, text=True, check=True).stdout
            double_ops = [ln for ln in asm.splitlines() if re.search(r"\s(cvtss2sd|cvtsd2ss|[a-z]+sd)\s", ln)]
            assert not double_ops, f"{name}: double-precision instructions in the float build: {double_ops[:3]}"


#: A stand-in for the Crazyflie firmware's controller.h: its types with the field names the README
#: maps (stabilizer_types.h, controller.h of bitcraze/crazyflie-firmware), nothing else.
CRAZYFLIE_STANDIN = """
#include <stdbool.h>
#include <stdint.h>
typedef struct { float x; float y; float z; } Axis3f;
typedef struct { uint32_t timestamp; float roll; float pitch; float yaw; } attitude_t;
typedef struct { uint32_t timestamp; float x; float y; float z; } point_t;
typedef point_t velocity_t;
typedef point_t acc_t;
typedef struct { uint32_t timestamp; float x; float y; float z; float w; } quaternion_t;
typedef struct { Axis3f acc; Axis3f gyro; Axis3f mag; } sensorData_t;
typedef struct { attitude_t attitude; quaternion_t attitudeQuaternion; point_t position; velocity_t velocity; acc_t acc; } state_t;
typedef enum { controlModeLegacy = 0, controlModeForceTorque = 1 } control_mode_t;
typedef struct { float thrustSi; float torqueX; float torqueY; float torqueZ; control_mode_t controlMode; } control_t;
typedef struct { attitude_t attitude; attitude_t attitudeRate; point_t position; velocity_t velocity; acc_t acceleration; } setpoint_t;
typedef uint32_t stabilizerStep_t;
#define RATE_MAIN_LOOP 1000
#define RATE_500_HZ 500
#define RATE_DO_EXECUTE(RATE_HZ, TICK) ((TICK % (RATE_MAIN_LOOP / RATE_HZ)) == 0)
void controllerOutOfTreeInit(void);
bool controllerOutOfTreeTest(void);
void controllerOutOfTree(control_t *control, const setpoint_t *setpoint, const sensorData_t *sensors,
                         const state_t *state, const stabilizerStep_t stabilizerStep);
"""


def test_readme_crazyflie_example_compiles_in_float(tmp_path):
    out = tmp_path / "fc"
    export_c(out, ["snap"])
    blocks = re.findall(r"```c\n(.*?)```", (out / "README.md").read_text(), flags=re.S)
    example = next(b for b in blocks if "controllerOutOfTree(" in b)
    (out / "controller.h").write_text(CRAZYFLIE_STANDIN)
    (out / "my_controller.c").write_text(example)
    check_compiles(out, ["my_controller.c", "flatctl_snap.c"], ("-DFLATCTL_USE_FLOAT",))


def test_export_never_touches_foreign_files(tmp_path):
    foreign = tmp_path / "mine"
    foreign.mkdir()
    (foreign / "notes.txt").write_text("keep")
    with pytest.raises(OutputError, match="holds no flatctl report"):
        export_c(foreign)
    assert sorted(p.name for p in foreign.iterdir()) == ["notes.txt"]
    # a previous export: files are replaced, a foreign file added since then survives
    out = tmp_path / "fc"
    export_c(out, ["mellinger"])
    (out / "my_controller.c").write_text("/* the user's glue */")
    (out / "flatctl_mellinger.c").write_text("stale")
    export_c(out, ["mellinger", "lee"])
    assert (out / "my_controller.c").read_text() == "/* the user's glue */"
    assert (out / "flatctl_mellinger.c").read_text() == (source_dir() / "flatctl_mellinger.c").read_text()
    assert "flatctl_lee.c" in json.loads((out / MARKER).read_text())["files"]
    # a foreign file where an export would write
    (out / "flatctl_snap.c").write_text("/* not ours */")
    with pytest.raises(OutputError, match="would overwrite flatctl_snap.c"):
        export_c(out, ["snap"])
    assert (out / "flatctl_snap.c").read_text() == "/* not ours */"
    afile = tmp_path / "file"
    afile.write_text("x")
    with pytest.raises(OutputError, match="not a folder"):
        export_c(afile)


def test_cli_export_checks_compiles_and_rejects_bad_folders(tmp_path):
    runner = CliRunner()
    out = tmp_path / "fc"
    res = runner.invoke(main, ["export", "c", "--out", str(out), "--check"])
    assert res.exit_code == 0, res.output
    assert "compiles" in res.output and "float" in res.output
    foreign = tmp_path / "mine"
    foreign.mkdir()
    (foreign / "a.txt").write_text("keep")
    res = runner.invoke(main, ["export", "c", "--out", str(foreign)])
    assert res.exit_code == 2 and "--out" in res.output and "Traceback" not in res.output
    assert (foreign / "a.txt").read_text() == "keep"
    res = runner.invoke(main, ["export", "c", "--out", str(tmp_path / "x"), "--controller", "pid"])
    assert res.exit_code == 2


# ----------------------------------------------------------------------------- C against Python


@pytest.mark.parametrize("name", sorted(CONTROLLERS))
def test_c_double_equals_python_at_1000_random_states(name, rng):
    state, ref, memory = random_inputs(rng, N)
    ctrl = CONTROLLERS[name]()
    mem = memory if isinstance(ctrl, SnapController) else None
    p, tau, status, m1 = step(ctrl, state, ref, mem)
    cp, ctau, cstatus, m2 = step(c_controller(ctrl, "double"), state, ref, mem)
    np.testing.assert_array_equal(cstatus, status)
    assert (status == 0).sum() > 0.95 * N
    np.testing.assert_allclose(cp, p, rtol=1e-12, atol=0)
    np.testing.assert_allclose(ctau, tau, rtol=1e-12, atol=1e-12 * np.abs(tau).max())
    if mem is not None:
        np.testing.assert_allclose(m2.p, m1.p, rtol=1e-12, atol=0)
        np.testing.assert_allclose(m2.p_dot, m1.p_dot, rtol=1e-12, atol=1e-12 * np.abs(m1.p_dot).max())


@pytest.mark.parametrize("name", sorted(CONTROLLERS))
def test_c_float_error_is_within_the_first_order_rounding_bound(name, rng):
    """|C float - Python double| <= u sum_k w_k |dy/de_k| (tests/float_bound.py) for every output
    at every point: the bound is float's unit roundoff times the kernel's condition, operation by
    operation (observed: at most ~0.7 of it)."""
    state, ref, memory = random_inputs(rng, N)
    ctrl = CONTROLLERS[name]()
    kind = name.split("-")[0]
    mem = memory if kind == "snap" else None
    p, tau, status, m1 = step(ctrl, state, ref, mem)
    fp, ftau, fstatus, m2 = step(c_controller(ctrl, "float"), state, ref, mem)
    np.testing.assert_array_equal(fstatus, status)
    options = {}
    outputs = ["p_cmd", "tau_x", "tau_y", "tau_z"]
    if kind == "snap":
        law = ctrl.law
        options = dict(
            snap_feedforward=law.snap_feedforward,
            yaw_feedforward=law.yaw_feedforward,
            jerk_sign_as_printed=law.jerk_sign_as_printed,
            midpoint_hold=law.midpoint_hold,
        )
        outputs += ["p_next", "p_dot_next"]
    bound = FloatBound(f"{kind}_law", law_groups(kind), options, outputs)
    worst = 0.0
    for n in np.flatnonzero(status == 0):
        y, b = bound(flat_inputs(kind, ctrl, state, ref, memory, n, P))
        want = np.r_[p[n], tau[n]] if kind != "snap" else np.r_[p[n], tau[n], m1.p[n], m1.p_dot[n]]
        got = np.r_[fp[n], ftau[n]] if kind != "snap" else np.r_[fp[n], ftau[n], m2.p[n], m2.p_dot[n]]
        np.testing.assert_allclose(y, want, rtol=1e-12, atol=1e-12)  # the traced law is the law
        err = np.abs(got - want)
        assert np.all(err <= b), (n, err / b)
        worst = max(worst, float(np.max(err / b)))
    assert worst > 1e-3  # float did round: the comparison is not vacuous


@pytest.mark.parametrize("precision", ["double", "float"])
def test_singular_inputs_give_the_same_status_in_c(precision):
    for label, kinds, st, rf, mem, code in singular_cases(P):
        for name in ("snap", "mellinger", "lee"):
            if kinds not in ("all", name) and not (kinds == "cascade" and name != "snap"):
                continue
            ctrl = CONTROLLERS[name]()
            m = mem if name == "snap" else None
            bst, brf = st.batched(), rf[None]
            _, _, py, _ = step(ctrl, bst, brf, m)
            cp, ctau, cs, _ = step(c_controller(ctrl, precision), bst, brf, m)
            assert int(py[0]) == code, (label, name, int(py[0]))
            assert int(cs[0]) == code, (label, name, precision, int(cs[0]))
            assert cp[0] == 0.0 and np.all(ctau[0] == 0.0), (label, name)


# ----------------------------------------------------------------------------- simulation


HELIX_SPECS = {
    "snap": SnapSpec(),
    "mellinger": MellingerSpec(convention=GainConvention.MONIC),
    "lee": LeeSpec(convention=GainConvention.MONIC),
}


@pytest.mark.parametrize("name", sorted(HELIX_SPECS))
@pytest.mark.parametrize("omega", [0.5, 1.3])
def test_backend_c_flies_the_paper_helix_like_python(name, omega):
    """Double C: the Python delta to 1e-9 relative; float C: within 1 micrometre (a tenth of the
    smallest delta of the paper sweep, 1e-5 m: the 10 ms zero-order-hold floor)."""
    ctrl = HELIX_SPECS[name].build(P)
    config = SimConfig(record=False)
    want = simulate(ctrl, Helix(omega), P, config=config)
    got = simulate(c_controller(ctrl, "double"), Helix(omega), P, config=config)
    flt = simulate(c_controller(ctrl, "float"), Helix(omega), P, config=config)
    assert want.reason(0) == got.reason(0) == flt.reason(0) == "ok"
    assert got.delta[0] == pytest.approx(want.delta[0], rel=1e-9)
    assert abs(flt.delta[0] - want.delta[0]) < 1e-6
    assert flt.delta[0] != want.delta[0]  # the float build did run in float


def test_cli_simulate_backend_c_and_a_clear_error_without_compiler(monkeypatch):
    runner = CliRunner()
    res = runner.invoke(main, ["simulate", "--omega", "0.5", "--duration", "2", "--backend", "c"])
    assert res.exit_code == 0, res.output
    assert "generated C, double" in res.output
    from flatctl.export import c_backend

    c_backend._library.cache_clear()  # forget the libraries loaded in this process
    monkeypatch.setenv("CC", "no-such-compiler-flatctl")
    res = runner.invoke(main, ["simulate", "--omega", "0.5", "--duration", "2", "--backend", "c-float"])
    assert res.exit_code == 2
    assert (
        "--backend c-float" in res.output and "no-such-compiler-flatctl" in res.output and "Traceback" not in res.output
    )
    monkeypatch.delenv("CC")
    monkeypatch.setenv("PATH", "/nonexistent")
    with pytest.raises(CompilerError, match="no C compiler found"):
        find_compiler()


def test_c_backend_rejects_other_controllers():
    from flatctl.controllers import Controller

    class Mine(SnapController):
        pass

    with pytest.raises(TypeError, match="SnapController, MellingerController, LeeController"):
        c_controller(Mine())
    with pytest.raises(ValueError, match="precision"):
        c_controller(SnapController(), "half")
    assert issubclass(type(c_controller(SnapController())), Controller)


def test_c_classes_built_directly_equal_c_controller_of_the_python_controller(rng):
    from flatctl.controllers import LeeController, MellingerController, SnapLaw, lee_gains, mellinger_gains
    from flatctl.export.c_backend import CLeeController, CMellingerController, CSnapController

    state, ref, memory = random_inputs(rng, 64)
    gm, gl = mellinger_gains(convention=GainConvention.MONIC), lee_gains(convention=GainConvention.PLANT)
    cases = [
        (CSnapController(law=SnapLaw.PAPER, precision="float"), SnapController(law=SnapLaw.PAPER), memory),
        (CMellingerController(gm), MellingerController(gm), None),
        (CLeeController(gl), LeeController(gl), None),
    ]
    for direct, python, mem in cases:
        precision = direct.precision
        got = step(direct, state, ref, mem)
        want = step(c_controller(python, precision), state, ref, mem)
        for a, b in zip(got[:3], want[:3], strict=True):
            np.testing.assert_array_equal(a, b)
    with pytest.raises(ValueError, match="precision"):
        CSnapController(precision="half")
