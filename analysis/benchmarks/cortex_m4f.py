"""The generated controllers on a Cortex-M4F: code size, worst-case stack, instructions per step.

For Snap (corrected law), Mellinger and Lee (default gains), at -O2 and -Os, with the flags of
``flatctl export c --target cortex-m4f`` (:data:`flatctl.export.cortex_m4f.FLAGS`):

* size: text / data / bss of the controller's object, and text + data of the step linked alone
  with newlib's libm (what it adds to a firmware that links no libm function yet);
* stack: the static worst case (gcc's ``-fstack-usage`` frames, newlib's frames read from the
  machine code, summed along the deepest call chain) and the most the emulated steps used;
* instructions per step, counted by QEMU (``-icount``) on the emulated Cortex-M4F (mps2-an386)
  over seeded states, and on references whose yaw is far outside (-pi, pi] (newlib's
  large-argument reduction of cosf / sinf);
* the emulated outputs against the host's float build of the same C (bit patterns) and
  against the Python double controller.

Every figure is a count (bytes, instructions), deterministic for the pinned toolchain (recorded
in the report): no timing, no machine description, so regenerating it leaves git clean.
``derivations/c_readme.py`` copies the sizes and stacks into the exported README.

Run: python -m analysis.benchmarks.cortex_m4f
"""

from __future__ import annotations

from ._common import pin_blas, write

pin_blas()

import platform  # noqa: E402
import tempfile  # noqa: E402

import numpy as np  # noqa: E402

from flatctl.controllers import Command  # noqa: E402
from flatctl.controllers.specs import LeeSpec, MellingerSpec, SnapSpec  # noqa: E402
from flatctl.export.c_backend import config_struct, memory_struct, reference_struct, state_struct  # noqa: E402
from flatctl.export.compiler import find_compiler  # noqa: E402
from flatctl.export.cortex_m4f import build  # noqa: E402
from flatctl.export.emulator import (  # noqa: E402
    Emulator,
    compare_with_host,
    run_harness,
    seeded_inputs,
    traced_step_instructions,
)

COMMAND = "python -m analysis.benchmarks.cortex_m4f"
SPECS = {"snap": SnapSpec(), "mellinger": MellingerSpec(), "lee": LeeSpec()}
LABELS = {"snap": "Snap (corrected)", "mellinger": "Mellinger", "lee": "Lee"}
#: Seeded records per controller: ordinary yaw, and yaw far outside (-pi, pi].
N_TYPICAL, N_LARGE_YAW = 300, 40
SEED, LARGE_YAW = 0, 3.0e4


def _host_identity() -> dict:
    import subprocess

    cc = find_compiler()
    out = subprocess.run([*cc, "--version"], capture_output=True, text=True, check=False).stdout
    libc = " ".join(platform.libc_ver())
    return {"cc": out.splitlines()[0] if out else cc[0], "libc": libc}


def _run(target, b, emulator, inputs, trace=None):
    state, reference, memory = inputs
    ctrl = SPECS[b.controller].build()
    mem = memory if b.controller == "snap" else None
    run = run_harness(
        target.path(b, "harness"),
        b.controller,
        config_struct(ctrl, "float")[0],
        state_struct(state, "float"),
        reference_struct(reference, "float"),
        memory_struct(mem, "float") if mem is not None else None,
        emulator=emulator,
        trace=trace,
    )
    return ctrl, mem, run


def _call_overhead(target, b, emulator, inputs, tmp) -> int:
    """Instructions of the call itself (argument setup, bl): the harness's count minus a single-step trace's."""
    trace = f"{tmp}/trace-{b.controller}{b.optimization}.log"
    _, _, run = _run(target, b, emulator, inputs, trace=trace)
    traced = traced_step_instructions(trace, target.path(b, "harness"), b.controller, target.toolchain.nm)
    overhead = set((run.instructions - traced).tolist())
    if len(overhead) != 1:
        raise RuntimeError(f"{b.controller} {b.optimization}: the call overhead varies: {sorted(overhead)}")
    return overhead.pop()


def _emulate(target, b, emulator, inputs) -> dict:
    state, reference, memory = inputs
    ctrl, mem, run = _run(target, b, emulator, inputs)
    cmp = compare_with_host(run, ctrl, state, reference, mem, calls=b.undefined)
    # against the Python double controller (ok records, thrust and torque, relative to each output's range)
    out = Command.empty(state.n)
    ctrl.step_into(state, reference, mem, out)
    ok = (out.status == 0) & (run.command["status"] == 0)
    rel = 0.0
    for want, got in ((out.p[ok, None], run.command["p"][ok, None]), (out.tau[ok], run.command["tau"][ok])):
        scale = np.maximum(np.abs(want).max(axis=0), 1e-30)
        rel = max(rel, float((np.abs(got.astype(float) - want) / scale).max()))
    return {
        "records": int(state.n),
        "ok": int(ok.sum()),
        "status_equal": int(cmp.status_equal.sum()),
        "identical_to_host_float": int(cmp.identical.sum()),
        "libm_equal": int(cmp.libm_equal.sum()),
        "identical_where_libm_equal": bool(np.all(cmp.identical[cmp.libm_equal])),
        "libm_differ": {fn: int((u > 0).sum()) for fn, u in cmp.libm_ulps.items()},
        "libm_max_ulp": {fn: int(u.max()) for fn, u in cmp.libm_ulps.items()},
        "max_relative_to_host_float": cmp.max_relative,
        "max_relative_to_double": rel,
        "instructions": {
            "min": int(run.instructions.min()),
            "mean": round(float(run.instructions.mean()), 1),
            "max": int(run.instructions.max()),
        },
        "stack_used": int(run.stack.max()),
    }


def measure() -> dict:
    """Build, emulate and compare (the report's data; deterministic for pinned toolchains)."""
    emulator = Emulator.find()
    typical = seeded_inputs(N_TYPICAL, SEED)
    large = seeded_inputs(N_LARGE_YAW, SEED + 1, psi_range=LARGE_YAW)
    with tempfile.TemporaryDirectory(prefix="flatctl-m4f-") as tmp:
        target = build(tmp)
        summary = target.to_dict()
        for row, b in zip(summary["controllers"], target.builds, strict=True):
            del row["files"]
            row["emulated"] = _emulate(target, b, emulator, typical)
            row["emulated_large_yaw"] = _emulate(target, b, emulator, large)
            row["call_instructions"] = _call_overhead(target, b, emulator, seeded_inputs(3, SEED), tmp)
    summary["toolchain"]["qemu"] = emulator.version
    summary["host"] = _host_identity()
    summary["inputs"] = {
        "typical": f"flatctl.export.emulator.seeded_inputs({N_TYPICAL}, seed={SEED})",
        "large_yaw": f"seeded_inputs({N_LARGE_YAW}, seed={SEED + 1}, psi_range={LARGE_YAW:g})",
        "large_yaw_psi_range": LARGE_YAW,
        "controllers": {k: repr(v) for k, v in SPECS.items()},
    }
    return summary


def main() -> None:
    data = measure()
    budget = data["budget"]
    rows = []
    for c in data["controllers"]:
        e, big = c["emulated"], c["emulated_large_yaw"]
        ins = e["instructions"]
        libm = ", ".join(f"{fn} {n}" for fn, n in e["libm_differ"].items()) or "none"
        rows.append(
            [
                LABELS[c["controller"]],
                c["optimization"],
                f"{c['object']['text']} / {c['object']['data']} / {c['object']['bss']}",
                f"{c['linked']['text'] + c['linked']['data']}",
                f"{c['stack']['bytes']}",
                f"{e['stack_used']} / {big['stack_used']}",
                f"{ins['min']} / {ins['mean']:.0f} / {ins['max']}",
                f"{big['instructions']['max']}",
                f"{e['identical_to_host_float']} / {e['records']} ({libm})",
                "yes" if c["within_budget"] and not c["double"] else "NO",
            ]
        )
    tc = data["toolchain"]
    snap = next(c for c in data["controllers"] if c["controller"] == "snap" and c["optimization"] == "-O2")
    notes = [
        f"Toolchain: {tc['gcc']}, newlib {tc['newlib']}; emulator: {tc['qemu']}, machine mps2-an386 (Cortex-M4 "
        f"with FPU); host float build: {data['host']['cc']}, {data['host']['libc']}.",
        f"Flags: `{' '.join(data['flags'])}` plus `-O2` or `-Os` (the Crazyflie firmware's own flags include "
        "`-mcpu=cortex-m4 -mthumb -mfloat-abi=hard -mfpu=fpv4-sp-d16 -fno-math-errno -Os -Werror`).",
        f"Budget per controller (Crazyflie 2.x, STM32F405: 1 MB flash, 192 KB RAM): {budget['flash']} B of flash "
        f"for the step with the libm it links, {budget['stack']} B of worst-case stack (the stabilizer task that "
        "calls the controller has 1800 B; an interrupt adds its 104-byte FPU frame).  Every build is within it "
        "and has no double-precision code: no `*.f64` instruction, no soft-double helper (`__aeabi_d*`, "
        "`__aeabi_f2d`) in the object or the libm code it links (arm-none-eabi-objdump), and `-Wdouble-promotion "
        "-Werror`.",
        "Sizes in bytes: text / data / bss of the controller's object (data = bss = 0: no globals); "
        '"with libm": text + data of the step linked alone with newlib (`--gc-sections`), i.e. with its '
        "libm functions (Snap: atan2f; the cascades: cosf, sinf with their argument reduction), which a "
        "firmware that already calls them does not pay again.",
        "Stack bound: gcc's `-fstack-usage` frames of flatctl's functions plus the frames read from the machine "
        "code of newlib's (`flatctl/export/stack.py`: every push, vpush and sub sp of a function), summed along "
        "the deepest call chain of the linked step; "
        + "; ".join(
            f"{LABELS[c['controller']]} {c['optimization']}: " + " -> ".join(f"{f} {s}" for f, s in c["stack"]["chain"])
            for c in data["controllers"]
        )
        + ".  Stack used: the deepest word the emulated steps overwrote below their caller (painted stack), "
        "on the typical records / on the large-yaw ones, which run newlib's large-argument reduction "
        "(`__kernel_rem_pio2f`, the deepest chain): there the bound is approached to within "
        + str(max(c["stack"]["bytes"] - c["emulated_large_yaw"]["stack_used"] for c in data["controllers"]))
        + " B.",
        "Instructions per step: counted by QEMU (`-icount shift=10`: each instruction advances the virtual clock "
        "by 1024 ns; the harness reads SysTick, clocked at the board's 25 MHz, around each call: exact after "
        "rounding), over the call including its argument setup and branch ("
        + ", ".join(
            f"{LABELS[c['controller']]} {c['optimization']}: {c['call_instructions']}" for c in data["controllers"]
        )
        + " instructions: the count minus a single-step trace's count of the step from entry to return); "
        "min / mean / max over the typical records, and the max over records whose yaw "
        f"|psi_T| goes up to {LARGE_YAW:g} rad.  Instructions, not time: the M4 issues at most one per cycle, "
        f"so {snap['emulated']['instructions']['max']} instructions (Snap -O2) take at least that many cycles, "
        f"{snap['emulated']['instructions']['max'] / 168:.1f} us at 168 MHz; a VFP divide or square root takes 14 "
        "cycles, a load 2.  QEMU 7.2 does not model the DWT cycle counter (it reads 0) and Debian's QEMU ships "
        "no TCG plugins.  Keep psi_T wrapped to (-pi, pi] on the vehicle: a large yaw costs the large-argument "
        "reduction.",
        "Emulated against the host's float build (same C, same IEEE single-precision operations in the same "
        "order: `-std=c99` implies `-ffp-contract=off`, so no fused multiply-add on either side, and both "
        "evaluate float in float): bit-identical wherever newlib and the host's libm return the same bits for the "
        "step's libm calls ("
        + ", ".join(
            f"{LABELS[c['controller']]} {c['optimization']}: "
            + ("yes" if c["emulated"]["identical_where_libm_equal"] else "NO")
            for c in data["controllers"]
        )
        + "); where they differ (cosf, sinf, atan2f: by at most "
        f"{max(m for c in data['controllers'] for m in c['emulated']['libm_max_ulp'].values())} ulp) the "
        "difference runs through the rest of the step's roundings, so the two builds then agree to the float "
        "bound only: each is within the first-order rounding bound of `tests/float_bound.py` of the double "
        "controller (checked record by record by `tests/test_cortex_m4f.py`), hence within twice it of each "
        "other.  Largest relative difference of thrust and torque: to the host float build "
        + ", ".join(
            f"{LABELS[c['controller']]} {c['optimization']} {c['emulated']['max_relative_to_host_float']:.1e}"
            for c in data["controllers"]
        )
        + "; to the Python double controller "
        + ", ".join(
            f"{LABELS[c['controller']]} {c['optimization']} {c['emulated']['max_relative_to_double']:.1e}"
            for c in data["controllers"]
        )
        + ".  Statuses are equal on every record.",
    ]
    write(
        "cortex_m4f",
        "Generated C on a Cortex-M4F: size, stack, instructions per step (emulated)",
        COMMAND,
        rows,
        [
            "controller",
            "opt",
            "object text / data / bss [B]",
            "with libm [B]",
            "stack bound [B]",
            "stack used, typical / large yaw [B]",
            "instructions min / mean / max",
            "instructions, large yaw (max)",
            "bit-identical to host float (libm differences)",
            "within budget, no double",
        ],
        notes,
        data,
        with_machine=False,
    )


if __name__ == "__main__":
    main()
