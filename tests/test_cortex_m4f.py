"""The generated C on a Cortex-M4F: cross-compiled at -O2 and -Os within the Crazyflie budget and
free of double-precision code, the worst-case stack bounded from gcc's frames and newlib's machine
code, and the steps run under QEMU (mps2-an386): bit-identical to the host's float build wherever
newlib and the host's libm agree, within the first-order float bound (tests/float_bound.py) of the
double controllers on every record, the same statuses on singular inputs, instruction counts equal
to a single-step trace's, the stack used within the static bound.

Needs the Debian packages gcc-arm-none-eabi, libnewlib-arm-none-eabi and qemu-system-arm (CI
installs them); without them the module is skipped with one line naming the package.
"""

from __future__ import annotations

import json
import shutil
import subprocess
from pathlib import Path

import numpy as np
import pytest
from click.testing import CliRunner

from flatctl import QuadParams, VehicleState
from flatctl.cli import main
from flatctl.controllers import SnapController, SnapMemory
from flatctl.export import MARKER, CompilerError, find_compiler
from flatctl.export.c_backend import config_struct, memory_struct, reference_struct, state_struct
from flatctl.export.cortex_m4f import (
    BUDGET,
    CPU_FLAGS,
    FLAGS,
    OPTIMIZATIONS,
    Toolchain,
    ToolchainError,
    build,
    double_precision_code,
)
from flatctl.export.emulator import (
    Emulator,
    compare_with_host,
    run_harness,
    seeded_inputs,
    traced_step_instructions,
)
from flatctl.export.stack import StackError, parse_objdump, worst_stack
from flatctl.trajectories import FlatOutput
from tests.c_cases import CONTROLLERS, applies, flat_inputs, law_groups, singular_cases, step
from tests.float_bound import FloatBound

try:
    TOOLCHAIN = Toolchain.find()
    EMULATOR = Emulator.find()
except ToolchainError as exc:  # pragma: no cover - CI installs the packages
    pytest.skip(
        f"Cortex-M4F tests need the Debian package {exc.package} (apt-get install {exc.package})",
        allow_module_level=True,
    )
try:
    find_compiler()
except CompilerError as exc:  # pragma: no cover - CI has gcc
    pytest.skip(f"no host C compiler for the float build to compare with: {exc}", allow_module_level=True)

ROOT = Path(__file__).resolve().parents[1]
P = QuadParams()
N = 300
LIBM = {"sqrtf", "atan2f", "cosf", "sinf", "floorf", "fabsf", "sincosf"}


#: The C builds of this module go to a private cache (tests/conftest.py).
pytestmark = pytest.mark.usefixtures("private_c_cache")


@pytest.fixture(scope="module")
def target(tmp_path_factory):
    return build(tmp_path_factory.mktemp("m4f"), toolchain=TOOLCHAIN)


def _objdump(path: Path) -> str:
    return subprocess.run(
        [TOOLCHAIN.objdump, "-d", "--no-show-raw-insn", str(path)], capture_output=True, text=True, check=True
    ).stdout


# ----------------------------------------------------------------------------- build


def test_every_controller_builds_within_the_budget_without_double_code(target):
    assert target.flags == FLAGS and {"-mfloat-abi=hard", "-mfpu=fpv4-sp-d16", "-Werror"} <= set(FLAGS)
    assert sorted((b.controller, b.optimization) for b in target.builds) == sorted(
        (c, o) for c in ("snap", "mellinger", "lee") for o in OPTIMIZATIONS
    )
    for b in target.builds:
        label = f"{b.controller} {b.optimization}"
        assert b.double == (), (label, b.double)
        assert b.object.data == 0 and b.object.bss == 0, label  # no globals
        assert 0 < b.object.text < b.linked.text, label  # the linked step adds its libm functions
        assert set(b.undefined) <= LIBM, (label, b.undefined)
        assert b.linked.flash <= BUDGET.flash and b.stack.bytes <= BUDGET.stack, label
        assert b.within(BUDGET)
        for product in ("object", "su", "ci", "linked", "harness"):
            assert target.path(b, product).is_file(), (label, product)


def test_stack_bound_sums_gcc_frames_and_newlib_frames_along_the_deepest_chain(target):
    for b in target.builds:
        step_fn = f"flatctl_{b.controller}_step"
        own = parse_objdump(_objdump(target.path(b, "object")))
        # the disassembly reading agrees with gcc's -fstack-usage on flatctl's own functions
        for fn, frame in b.frames.items():
            assert own[fn].frame == frame, (b.controller, b.optimization, fn, own[fn].frame, frame)
        # the call graph of -fcallgraph-info is the (relocated) disassembly's
        linked = parse_objdump(_objdump(target.path(b, "linked")))
        for caller in b.frames:
            if caller in linked:
                assert {c for a, c in b.calls if a == caller} == set(linked[caller].calls), caller
        assert b.stack.chain[0] == (step_fn, b.frames[step_fn])
        assert b.stack.bytes == sum(f for _, f in b.stack.chain)
        for (caller, _), (callee, frame) in zip(b.stack.chain, b.stack.chain[1:], strict=False):
            assert callee in linked[caller].calls and linked[callee].frame == frame
        # no chain is deeper: every callee's own bound plus the step's frame stays within it
        for callee in linked[step_fn].calls:
            assert b.frames[step_fn] + worst_stack(linked, callee).bytes <= b.stack.bytes


def test_stack_analysis_reads_frames_calls_and_refuses_unbounded_code():
    text = """
00000010 <leaf>:
  10:	push	{r4, r5, lr}
  12:	vpush	{d8-d9}
  16:	sub	sp, #24
  18:	pop	{r4, r5, pc}

00000020 <middle>:
  20:	stmdb	sp!, {r4, r5, r6, r7, r8, lr}
  24:	sub.w	sp, sp, #400
  28:	bl	10 <leaf>
  2c:	b.w	40 <tail>

00000040 <tail>:
  40:	str.w	lr, [sp, #-4]!
  44:	bx	lr

00000050 <root>:
  50:	push	{r3, lr}
  52:	bl	20 <middle>
  56:	bne.w	10 <leaf>
  5a:	pop	{r3, pc}

00000060 <vla>:
  60:	push	{r7, lr}
  62:	sub	sp, sp, r3

00000070 <indirect>:
  70:	push	{r4, lr}
  72:	blx	r3

00000080 <ping>:
  80:	push	{lr}
  82:	bl	90 <pong>

00000090 <pong>:
  90:	push	{lr}
  92:	bl	80 <ping>
"""
    f = parse_objdump(text)
    assert f["leaf"].frame == 12 + 16 + 24 and f["leaf"].calls == ()
    assert f["middle"].frame == 24 + 400 and f["middle"].calls == ("leaf", "tail")
    assert f["tail"].frame == 4
    assert f["root"].calls == ("middle", "leaf")
    bound = worst_stack(f, "root")
    assert bound.bytes == 8 + 424 + 52 and [c for c, _ in bound.chain] == ["root", "middle", "leaf"]
    assert worst_stack(f, "root", frames={"leaf": 100}).bytes == 8 + 424 + 100
    with pytest.raises(StackError, match="not statically bounded"):
        worst_stack(f, "vla")
    with pytest.raises(StackError, match="not statically bounded"):
        worst_stack(f, "indirect")
    with pytest.raises(StackError, match="recursion"):
        worst_stack(f, "ping")


def test_double_precision_code_is_found_and_refused(tmp_path):
    """The check can fail: single-precision code promoted to double is refused at compile time by
    the flags, and, compiled without them, found in the object (soft-double helper calls)."""
    src = tmp_path / "promoted.c"
    src.write_text("float half_turn(float x) { return x * 3.14159265358979; }\n")
    res = subprocess.run(
        [TOOLCHAIN.gcc, *FLAGS, "-O2", "-c", str(src), "-o", str(tmp_path / "a.o")], capture_output=True
    )
    assert res.returncode != 0 and b"double-promotion" in res.stderr
    obj = tmp_path / "b.o"
    subprocess.run([TOOLCHAIN.gcc, *CPU_FLAGS, "-O2", "-c", str(src), "-o", str(obj)], check=True)
    nm = subprocess.run([TOOLCHAIN.nm, str(obj)], capture_output=True, text=True, check=True).stdout
    found = double_precision_code(_objdump(obj), nm)
    assert any("__aeabi_f2d" in f for f in found) and any("__aeabi_dmul" in f for f in found)
    assert double_precision_code("   10:\tvadd.f64\td0, d1, d2\n", "") == ["instruction vadd.f64"]
    assert double_precision_code("   10:\tvadd.f32\ts0, s1, s2\n   14:\tvpush\t{d8}\n", "") == []


# ----------------------------------------------------------------------------- emulated


def _cat(parts):
    """Concatenate batched states, references and memories."""
    states, refs, mems = zip(*parts, strict=True)
    st = VehicleState(*(np.concatenate([getattr(s, f) for s in states]) for f in ("r", "r_dot", "R", "omega")))
    fields = ("r", "r_dot", "r_ddot", "r_dddot", "r_ddddot", "psi", "psi_dot", "psi_ddot")
    rf = FlatOutput(*(np.concatenate([np.atleast_1d(getattr(r, f)) for r in refs]) for f in fields))
    mem = SnapMemory(np.concatenate([m.p for m in mems]), np.concatenate([m.p_dot for m in mems]))
    return st, rf, mem


def _records(name: str):
    """N seeded records, then every singular case of the controller (with its expected status)."""
    base = seeded_inputs(N, seed=7)
    cases = [(st.batched(), rf[None], m) for _, kinds, st, rf, m, _ in singular_cases(P) if applies(kinds, name)]
    codes = [code for _, kinds, *_, code in singular_cases(P) if applies(kinds, name)]
    return _cat([base, *cases]), np.array(codes)


def _run(target, b, ctrl, state, ref, memory, **kw):
    mem = memory if b.controller == "snap" else None
    return run_harness(
        target.path(b, "harness"),
        b.controller,
        config_struct(ctrl, "float")[0],
        state_struct(state, "float"),
        reference_struct(ref, "float"),
        memory_struct(mem, "float") if mem is not None else None,
        emulator=EMULATOR,
        **kw,
    )


def _law_options(ctrl):
    if not isinstance(ctrl, SnapController):
        return {}
    law = ctrl.law
    return dict(
        snap_feedforward=law.snap_feedforward,
        yaw_feedforward=law.yaw_feedforward,
        jerk_sign_as_printed=law.jerk_sign_as_printed,
        midpoint_hold=law.midpoint_hold,
    )


@pytest.mark.parametrize("opt", OPTIMIZATIONS)
@pytest.mark.parametrize("name", sorted(CONTROLLERS))
def test_emulated_step_equals_the_host_float_build_and_the_double_within_the_float_bound(target, name, opt):
    kind = name.split("-")[0]
    b = target.get(kind, opt)
    ctrl = CONTROLLERS[name]()
    (state, ref, memory), codes = _records(name)
    mem = memory if kind == "snap" else None
    run = _run(target, b, ctrl, state, ref, memory)
    n = state.n
    # statuses: the Python double controller's, on the seeded records and on every singular case
    p, tau, status, m1 = step(ctrl, state, ref, mem)
    np.testing.assert_array_equal(run.command["status"], status)
    np.testing.assert_array_equal(status[N:], codes)
    singular = run.command[N:]
    assert np.all(singular["p"] == 0) and np.all(singular["tau"] == 0)
    assert (status[:N] == 0).sum() > 0.95 * N
    # against the host's float build: the same bits wherever both C libraries give the same bits
    cmp = compare_with_host(run, ctrl, state, ref, mem, calls=b.undefined)
    assert cmp.status_equal.all()
    assert cmp.identical[cmp.libm_equal].all(), np.flatnonzero(cmp.libm_equal & ~cmp.identical)
    assert cmp.identical.sum() > 0.5 * n
    assert set(cmp.libm_ulps) == {fn for fn in ("atan2f", "cosf", "sinf") if fn in b.undefined}
    for fn, ulps in cmp.libm_ulps.items():
        assert ulps.max() <= 1, (fn, ulps.max())  # newlib and glibc differ by at most the last bit
    # against the double controller: within the first-order float bound, record by record
    outputs = ["p_cmd", "tau_x", "tau_y", "tau_z"] + (["p_next", "p_dot_next"] if kind == "snap" else [])
    bound = FloatBound(f"{kind}_law", law_groups(kind), _law_options(ctrl), outputs)
    worst = 0.0
    for i in np.flatnonzero(status == 0):
        y, B = bound(flat_inputs(kind, ctrl, state, ref, memory, i, P))
        want = np.r_[p[i], tau[i]] if kind != "snap" else np.r_[p[i], tau[i], m1.p[i], m1.p_dot[i]]
        got = np.r_[run.command["p"][i], run.command["tau"][i]].astype(float)
        if kind == "snap":
            got = np.r_[got, run.memory["p"][i], run.memory["p_dot"][i]]
        err = np.abs(got - want)
        assert np.all(err <= B), (i, err / B)
        worst = max(worst, float(np.max(err / B)))
    assert worst > 1e-3  # the emulated step did round in float
    # the stack each step used is within the static bound; instructions were counted
    assert 0 < run.stack.max() <= b.stack.bytes
    assert np.all(run.instructions[:N] > 100)


def test_large_yaw_runs_the_deepest_stack_chain_within_its_bound(target):
    """|psi_T| >> pi sends cosf / sinf to newlib's large-argument reduction (__kernel_rem_pio2f), the
    deepest chain of the static bound: the emulated stack reaches close to the bound, never past it."""
    state, ref, memory = seeded_inputs(20, seed=3, psi_range=3e4)
    for name in ("mellinger", "lee"):
        ctrl = CONTROLLERS[name]()
        for opt in OPTIMIZATIONS:
            b = target.get(name, opt)
            assert "__kernel_rem_pio2f" in [f for f, _ in b.stack.chain]
            run = _run(target, b, ctrl, state, ref, memory)
            assert run.stack.max() <= b.stack.bytes
            assert run.stack.max() >= 0.9 * b.stack.bytes, (name, opt, run.stack.max(), b.stack.bytes)
            cmp = compare_with_host(run, ctrl, state, ref, None, calls=b.undefined)
            assert cmp.status_equal.all() and cmp.identical[cmp.libm_equal].all()


def test_instruction_count_is_a_single_step_trace_plus_the_call(target, tmp_path):
    """QEMU -icount with SysTick gives exact instruction counts: each is the number of instructions a
    one-instruction-per-block trace logs from the step's entry to its return, plus the same few
    instructions of argument setup and branch for every record."""
    state, ref, memory = seeded_inputs(4, seed=5)
    for name in ("snap", "lee"):
        b = target.get(name, "-O2")
        trace = tmp_path / f"{name}.log"
        run = _run(target, b, CONTROLLERS[name](), state, ref, memory, trace=trace)
        traced = traced_step_instructions(trace, target.path(b, "harness"), name, TOOLCHAIN.nm)
        assert traced.shape == (4,) and np.all(traced > 100)
        overhead = run.instructions - traced
        assert np.all(overhead == overhead[0]) and 0 <= overhead[0] <= 12, overhead
        again = _run(target, b, CONTROLLERS[name](), state, ref, memory)
        np.testing.assert_array_equal(again.instructions, run.instructions)  # deterministic


# ----------------------------------------------------------------------------- command, report


def test_cli_export_target_cortex_m4f_writes_the_build_and_refuses_bad_combinations(tmp_path, monkeypatch):
    runner = CliRunner()
    out = tmp_path / "fc"
    args = ["export", "c", "--target", "cortex-m4f", "--out", str(out), "--controller", "snap", "--emulate"]
    res = runner.invoke(main, args)
    assert res.exit_code == 0, res.output
    assert "within budget" in res.output and "no double" in res.output and "OVER" not in res.output
    assert res.output.count("statuses equal 300/300") == 2 and "instructions per step" in res.output
    marker = json.loads((out / MARKER).read_text())
    for f in ("flatctl_snap.c", "cortex-m4f/Makefile", "cortex-m4f/flatctl_harness.c", "cortex-m4f/mps2_an386.ld"):
        assert f in marker["files"], f
    for opt in ("O2", "Os"):
        for f in ("flatctl_snap.o", "flatctl_snap.su", "flatctl_snap.ci", "harness_snap.elf"):
            assert f"cortex-m4f/{opt}/{f}" in marker["files"] and (out / "cortex-m4f" / opt / f).is_file()
    summary = json.loads((out / "cortex-m4f" / "build.json").read_text())
    assert [c["controller"] for c in summary["controllers"]] == ["snap", "snap"]
    assert summary["toolchain"]["gcc"] == TOOLCHAIN.version and summary["flags"] == list(FLAGS)
    # the same folder again: replaced in place; a foreign file survives
    (out / "notes.txt").write_text("mine")
    res = runner.invoke(main, ["export", "c", "--target", "cortex-m4f", "--out", str(out), "--controller", "lee"])
    assert res.exit_code == 0, res.output
    assert (out / "notes.txt").read_text() == "mine" and not (out / "cortex-m4f" / "O2" / "flatctl_snap.o").exists()
    # options that do not apply: one line, exit 2, nothing written
    bad = tmp_path / "bad"
    for args in (["--target", "cortex-m4f", "--check"], ["--emulate"]):
        res = runner.invoke(main, ["export", "c", "--out", str(bad), *args])
        assert res.exit_code == 2 and "Traceback" not in res.output and not bad.exists(), (args, res.output)
    # no cross compiler: one line naming the Debian package, exit 1, nothing written
    monkeypatch.setenv("PATH", "/nonexistent")
    res = runner.invoke(main, ["export", "c", "--target", "cortex-m4f", "--out", str(bad)])
    assert res.exit_code == 1 and "gcc-arm-none-eabi" in res.output and len(res.output.strip().splitlines()) == 1
    assert not bad.exists()


@pytest.mark.skipif(shutil.which("make") is None, reason="make is not installed")
def test_exported_makefile_rebuilds_the_same_objects(tmp_path):
    from flatctl.export.cortex_m4f import export_cortex_m4f

    _, first = export_cortex_m4f(tmp_path / "fc", ("snap", "lee"), toolchain=TOOLCHAIN)
    folder = tmp_path / "fc" / "cortex-m4f"
    subprocess.run(["make", "-B", "-s", "-C", str(folder)], check=True, capture_output=True)
    for b in first.builds:
        out = subprocess.run(
            [TOOLCHAIN.size, "-B", str(first.path(b, "object"))], capture_output=True, text=True, check=True
        ).stdout.splitlines()[1]
        assert [int(x) for x in out.split()[:3]] == [b.object.text, b.object.data, b.object.bss]
        su = first.path(b, "su").read_text()
        assert f"flatctl_{b.controller}_step\t{b.frames[f'flatctl_{b.controller}_step']}\t" in su


def test_committed_report_matches_this_build(target):
    """reports/benchmarks/cortex_m4f.json (and the exported README made from it) is current: its sizes,
    stack bounds and instruction counts are those of the generated C built and emulated now."""
    from analysis.benchmarks import cortex_m4f as bench

    report = json.loads((ROOT / "reports" / "benchmarks" / "cortex_m4f.json").read_text())
    if report["toolchain"]["gcc"] != TOOLCHAIN.version or report["toolchain"]["qemu"] != EMULATOR.version:
        pytest.skip(f"the report was made with {report['toolchain']['gcc']} and {report['toolchain']['qemu']}")
    stale = (
        "reports/benchmarks/cortex_m4f.json is stale: run `python -m analysis.benchmarks.cortex_m4f` "
        "then `python -m derivations`"
    )
    fresh = target.to_dict()
    assert report["flags"] == fresh["flags"] and report["budget"] == fresh["budget"], stale
    for old, new in zip(report["controllers"], fresh["controllers"], strict=True):
        for key in ("controller", "optimization", "object", "linked", "libm", "frames", "stack", "double"):
            assert old[key] == new[key], f"{stale} ({new['controller']} {new['optimization']}: {key})"
    typical = seeded_inputs(bench.N_TYPICAL, bench.SEED)
    for old, b in zip(report["controllers"], target.builds, strict=True):
        run = _run(target, b, bench.SPECS[b.controller].build(), *typical)
        ins = old["emulated"]["instructions"]
        assert [ins["min"], ins["max"]] == [int(run.instructions.min()), int(run.instructions.max())], stale
        assert old["emulated"]["stack_used"] == int(run.stack.max()), stale
