"""The generated C controllers: time per step, code size, stack use, and single precision's cost.

* ns per C step, double and float (``-O2``): ``flatctl_<law>_step`` called for each of 1024
  vehicles by the C backend's batch loop (one ctypes call per batch, so the Python overhead is
  amortized to ~1 ns per vehicle), against the numba batch kernel the Python controller runs,
  on the same seeded states and references;
* code size (``size -A``: .text, .rodata, .data, .bss of each controller's object, ``-O2``) and
  stack use (``-fstack-usage``: each function's frame; the worst case is the sum along the call
  chain step -> law, the helpers being inlined);
* the float build's cost on the paper's helix (omega 0.5 and 1.3): delta of the Python (numba)
  controller, of the double C and of the float C.

Run: python -m analysis.benchmarks.c_export
"""

from __future__ import annotations

from ._common import best_of, pin_blas, write

pin_blas()

import shutil  # noqa: E402
import subprocess  # noqa: E402
import tempfile  # noqa: E402
from pathlib import Path  # noqa: E402

import numpy as np  # noqa: E402

from flatctl import QuadParams, VehicleState, so3  # noqa: E402
from flatctl.controllers import Command, GainConvention, SnapMemory  # noqa: E402
from flatctl.controllers.specs import LeeSpec, MellingerSpec, SnapSpec  # noqa: E402
from flatctl.export import c_controller, find_compiler, source_dir  # noqa: E402
from flatctl.export.compiler import STRICT_FLAGS  # noqa: E402
from flatctl.simulation import SimConfig, simulate  # noqa: E402
from flatctl.trajectories import Helix  # noqa: E402

N = 1024
SPECS = {
    "Snap (corrected)": ("snap", SnapSpec()),
    "Mellinger (complex, monic)": ("mellinger", MellingerSpec(convention=GainConvention.MONIC)),
    "Lee (complex, monic)": ("lee", LeeSpec(convention=GainConvention.MONIC)),
}


def _inputs(rng):
    R = so3.exp_map(0.3 * rng.standard_normal((N, 3)))
    state = VehicleState(
        rng.standard_normal((N, 3)) * 0.1 + [1, 0, 0.5],
        0.3 * rng.standard_normal((N, 3)),
        R,
        0.2 * rng.standard_normal((N, 3)),
    )
    ref = Helix(rng.uniform(0, 2, N)).flat_output(np.array([3.0]))[0]
    memory = SnapMemory(np.full(N, 0.5 * 9.81) + 0.1 * rng.standard_normal(N), 0.5 * rng.standard_normal(N))
    return state, ref, memory


def _time_numba(ctrl, state, ref, memory) -> float:
    out = Command.empty(N)
    return best_of(lambda: ctrl.step_into(state, ref, memory, out), repeat=7, number=50) / N


def _time_c(cctrl, state, ref, memory) -> float:
    """Per vehicle, the C batch loop alone (structs packed once, outside the timing)."""
    n = state.n
    cctrl.step_into(state, ref, memory, Command.empty(n))  # build, load, warm
    from flatctl.export.c_backend import struct_dtype

    x = np.empty(n, dtype=struct_dtype("flatctl_state_t", cctrl.precision))
    x["r"], x["r_dot"], x["R"], x["omega"] = state.r, state.r_dot, state.R, state.omega
    rf = np.empty(n, dtype=struct_dtype("flatctl_flat_ref_t", cctrl.precision))
    for f in ("r", "r_dot", "r_ddot", "r_dddot", "r_ddddot", "psi", "psi_dot", "psi_ddot"):
        rf[f] = getattr(ref, f)
    cmd = np.empty(n, dtype=struct_dtype("flatctl_command_t", cctrl.precision))
    ptrs = [x.ctypes.data, rf.ctypes.data]
    if memory is not None:
        mem = np.empty(n, dtype=struct_dtype("flatctl_snap_memory_t", cctrl.precision))
        mem["p"], mem["p_dot"] = memory.p, memory.p_dot
        nxt = np.empty_like(mem)
        ptrs += [mem.ctypes.data, cmd.ctypes.data, nxt.ctypes.data]
    else:
        ptrs += [cmd.ctypes.data]
    cfg = cctrl._config
    fn = cctrl._step_many
    return best_of(lambda: fn(n, cfg.ctypes.data, cfg.shape[0], *ptrs), repeat=7, number=200) / n


def _sizes_and_stack(kind: str, float_build: bool) -> dict:
    compiler = find_compiler()
    src = source_dir()
    with tempfile.TemporaryDirectory(prefix="flatctl-bench-") as tmp:
        obj = Path(tmp) / f"{kind}.o"
        defines = ["-DFLATCTL_USE_FLOAT"] if float_build else []
        cmd = [
            *compiler,
            *STRICT_FLAGS,
            "-O2",
            "-fstack-usage",
            *defines,
            "-c",
            str(src / f"flatctl_{kind}.c"),
            "-o",
            str(obj),
        ]
        subprocess.run(cmd, check=True, cwd=tmp)
        su = obj.with_suffix(".su")
        frames = {}
        for line in su.read_text().splitlines():
            where, size, qualifier = line.split("\t")
            frames[where.rsplit(":", 1)[-1]] = (int(size), qualifier)
        sections = {}
        size_tool = shutil.which("size")
        if size_tool:
            out = subprocess.run([size_tool, "-A", str(obj)], capture_output=True, text=True, check=True).stdout
            for line in out.splitlines():
                parts = line.split()
                if len(parts) >= 2 and parts[0] in (".text", ".rodata", ".data", ".bss") and parts[1].isdigit():
                    sections[parts[0]] = int(parts[1])
                elif len(parts) >= 2 and parts[0].startswith(".rodata.") and parts[1].isdigit():
                    sections[".rodata"] = sections.get(".rodata", 0) + int(parts[1])
    return {"frames": frames, "sections": sections, "stack_worst": sum(s for s, _ in frames.values())}


def _helix_deltas(params: QuadParams) -> list[dict]:
    rows = []
    config = SimConfig(record=False)
    for label, (_kind, spec) in SPECS.items():
        ctrl = spec.build(params)
        for omega in (0.5, 1.3):
            runs = [
                simulate(c, Helix(omega), params, config=config)
                for c in (ctrl, c_controller(ctrl), c_controller(ctrl, "float"))
            ]
            d = [float(r.delta[0]) for r in runs]
            rows.append(
                {
                    "controller": label,
                    "omega": omega,
                    "status": [r.reason(0) for r in runs],
                    "delta_python": d[0],
                    "delta_c_double": d[1],
                    "delta_c_float": d[2],
                    "double_rel": abs(d[1] - d[0]) / d[0],
                    "float_abs": abs(d[2] - d[0]),
                    "float_rel": abs(d[2] - d[0]) / d[0],
                }
            )
    return rows


def main() -> None:
    rng = np.random.default_rng(1)
    P = QuadParams()
    state, ref, memory = _inputs(rng)
    rows, data = [], {"controllers": {}}
    for label, (kind, spec) in SPECS.items():
        ctrl = spec.build(P)
        mem = memory if kind == "snap" else None
        t_numba = _time_numba(ctrl, state, ref, mem)
        t_double = _time_c(c_controller(ctrl, "double"), state, ref, mem)
        t_float = _time_c(c_controller(ctrl, "float"), state, ref, mem)
        sd, sf = _sizes_and_stack(kind, False), _sizes_and_stack(kind, True)
        data["controllers"][label] = {
            "ns_per_step_numba": t_numba * 1e9,
            "ns_per_step_c_double": t_double * 1e9,
            "ns_per_step_c_float": t_float * 1e9,
            "double": sd,
            "float": sf,
        }
        rows.append(
            [
                label,
                f"{t_numba * 1e9:.0f}",
                f"{t_double * 1e9:.0f}",
                f"{t_float * 1e9:.0f}",
                f"{sd['sections'].get('.text', 0)} / {sf['sections'].get('.text', 0)}",
                f"{sd['sections'].get('.rodata', 0)} / {sf['sections'].get('.rodata', 0)}",
                f"{sd['sections'].get('.data', 0) + sd['sections'].get('.bss', 0)}",
                f"{sd['stack_worst']} / {sf['stack_worst']}",
            ]
        )
    helix = _helix_deltas(P)
    data["helix"] = helix
    snap = data["controllers"]["Snap (corrected)"]
    notes = [
        f"ns per step: per vehicle in one batch of {N} (seeded states and helix references); numba: the Python "
        "controller's compiled batch kernel (`step_into`); C: `flatctl_<law>_step` through the C backend's batch "
        "loop (`flatctl/export/c_backend.py`), one ctypes call per batch, structs packed beforehand.  Both include the "
        "input checks and status tests; the C step also runs the clamp allocation (rotor speeds).",
        f"Goal of the issue: under 1 us per Snap step in double (measured {snap['ns_per_step_c_double']:.0f} ns) and "
        f"under 2 KB of stack (measured {snap['double']['stack_worst']} B in double, {snap['float']['stack_worst']} B "
        "in float).",
        "Sizes in bytes, double / float, of the object built with `-std=c99 -O2` and the strict warnings; `.data + .bss` "
        "is the writable static data (0: no globals).  Stack: `-fstack-usage` frames summed over the translation unit "
        "(the step, the law and the inlined helpers: an upper bound of the call chain; libm's own frames not included). "
        "Per function: "
        + "; ".join(
            f"{lab}: " + ", ".join(f"{fn} {s} B" for fn, (s, _q) in v["double"]["frames"].items())
            for lab, v in data["controllers"].items()
        )
        + ".",
        "Float on the paper's helix (delta = max |r - r_T| over the control instants, T = 10 s): "
        + "; ".join(
            f"{h['controller']} w = {h['omega']}: Python {h['delta_python']:.6e} m, C double {h['delta_c_double']:.6e} m "
            f"(rel. {h['double_rel']:.1e}), C float {h['delta_c_float']:.6e} m (|diff| {h['float_abs']:.1e} m, "
            f"rel. {h['float_rel']:.1e})"
            for h in helix
        )
        + ".",
    ]
    write(
        "c_export",
        "Generated C controllers: time per step, size, stack, single precision",
        "python -m analysis.benchmarks.c_export",
        rows,
        [
            "controller",
            "numba, ns / step",
            "C double, ns / step",
            "C float, ns / step",
            ".text double / float [B]",
            ".rodata [B]",
            ".data + .bss [B]",
            "stack double / float [B]",
        ],
        notes,
        data,
    )


if __name__ == "__main__":
    main()
