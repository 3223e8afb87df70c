"""README of the generated C controllers (copied by ``flatctl export c`` into the folder it writes).

Its Cortex-M4F section renders the measurements of ``reports/benchmarks/cortex_m4f.json``
(``python -m analysis.benchmarks.cortex_m4f``: flags, code size, worst-case stack, instructions
per step, all deterministic for the toolchain the report records); regenerate the report first,
then this README with ``python -m derivations``.
"""

from __future__ import annotations

import json
from pathlib import Path

import sympy

from .codegen import REGENERATE
from .lawgen import Law

__all__ = ["readme"]


def _fields(structs: dict, name: str) -> list[str]:
    rows = [f"`{name}`", "", "| field | type | meaning |", "|---|---|---|"]
    for f, t, shape, doc in structs[name]:
        dims = "".join(f"[{n}]" for n in shape)
        ctype = {"real": "flatctl_real", "int": "int"}.get(t, t)
        rows.append(f"| `{f}{dims}` | `{ctype}` | {doc.replace('|', '/')} |")
    return rows + [""]


def _paper_gains() -> tuple[list[int], list[int], str]:
    """Snap gains of the paper's poles: coefficients of (s + 10)^4 and (s + 10)^2."""
    s = sympy.Symbol("s")
    position = [int(c) for c in sympy.Poly((s + 10) ** 4, s).all_coeffs()[1:]]
    yaw = [int(c) for c in sympy.Poly((s + 10) ** 2, s).all_coeffs()[1:]]
    text = f"(s + 10)^4 = s^4 + {position[0]} s^3 + {position[1]} s^2 + {position[2]} s + {position[3]}"
    return position, yaw, text


#: The Cortex-M4F report the README's section renders.
CORTEX_M4F_REPORT = Path(__file__).resolve().parents[1] / "reports" / "benchmarks" / "cortex_m4f.json"


def _cortex_m4f() -> list[str]:
    lines = [
        "## On a Cortex-M4F (the Crazyflie 2.x's STM32F405)",
        "",
        "`flatctl export c --target cortex-m4f --out DIR` also cross-compiles the controllers for the "
        "Cortex-M4F (thumbv7em, FPv4-SP single-precision FPU, hard-float ABI) at `-O2` and `-Os` into "
        "`DIR/cortex-m4f/` (objects, `-fstack-usage` files, call graphs, and a bare-metal harness that runs "
        "under `qemu-system-arm -M mps2-an386`); `make -C DIR/cortex-m4f` rebuilds them.  It needs Debian's "
        "`gcc-arm-none-eabi` and `libnewlib-arm-none-eabi` (and `qemu-system-arm` for `--emulate`).",
        "",
    ]
    if not CORTEX_M4F_REPORT.is_file():
        return lines + ["(No measurements yet: run `python -m analysis.benchmarks.cortex_m4f`.)", ""]
    data = json.loads(CORTEX_M4F_REPORT.read_text(encoding="utf-8"))
    tc, budget = data["toolchain"], data["budget"]
    lines += [
        "```sh",
        f"arm-none-eabi-gcc {' '.join(data['flags'])} -O2 -c flatctl_snap.c",
        "```",
        "",
        "`-fno-math-errno` is the Crazyflie firmware's own flag (sqrtf becomes the FPU's `vsqrt.f32`); "
        "`-DFLATCTL_USE_FLOAT` leaves no double-precision code: no `.f64` instruction and no soft-double "
        "helper (`__aeabi_d*`) in the objects or in the libm code they link.",
        "",
        f"Measured with {tc['gcc']}, newlib {tc['newlib']}, {tc['qemu']} (flatctl's "
        "`reports/benchmarks/cortex_m4f.md`, `python -m analysis.benchmarks.cortex_m4f`), against a budget of "
        f"{budget['flash']} B of flash and {budget['stack']} B of stack per controller:",
        "",
        "| controller | opt | object text [B] | with libm [B] | stack, worst case [B] | instructions per step, mean / max |",
        "|---|---|---|---|---|---|",
    ]
    for c in data["controllers"]:
        ins = c["emulated"]["instructions"]
        lines.append(
            f"| {c['controller']} | `{c['optimization']}` | {c['object']['text']} | "
            f"{c['linked']['text'] + c['linked']['data']} | {c['stack']['bytes']} | {ins['mean']:.0f} / {ins['max']} |"
        )
    frames = {f: b for c in data["controllers"] for f, b in c["stack"]["chain"]}
    deepest = max(frames, key=lambda f: frames[f] if not f.startswith("flatctl_") else -1)
    typical = max(c["emulated"]["instructions"]["max"] for c in data["controllers"])
    large = max(c["emulated_large_yaw"]["instructions"]["max"] for c in data["controllers"])
    rel = max(c["emulated"]["max_relative_to_host_float"] for c in data["controllers"])
    lines += [
        "",
        'The objects have no data and no bss.  "With libm": the step linked alone with newlib, i.e. with the '
        "libm functions it calls (Snap: `atan2f`; Mellinger and Lee: `cosf`, `sinf`), which a firmware that "
        "already links them does not pay again.  The worst-case stack adds gcc's frames and newlib's (read from "
        "the machine code) along the deepest call chain; the deepest libm frame is newlib's large-argument "
        f"reduction of `cosf`/`sinf` (`{deepest}`, {frames[deepest]} B), run only when |psi_T| is large: keep "
        "`ref.psi` wrapped to (-pi, pi], which also keeps the step short (with |psi_T| up to "
        f"{data['inputs']['large_yaw_psi_range']:g} rad a step took up to {large} instructions).  Add 104 B "
        "for the exception frame an interrupt pushes with the FPU context.  Instructions are counted by the "
        "emulator; the M4 issues at most one per cycle, so they are a lower bound of the cycles (the largest "
        f"count above, {typical}, takes at least {typical / 168:.1f} us at 168 MHz, of the 2 ms of a 500 Hz "
        "control period).",
        "",
        "Under emulation the steps give the same statuses as the host's float build and the same bits wherever "
        "newlib and the host's libm agree; where `cosf`/`sinf`/`atan2f` differ in their last bit, thrust and "
        f"torque agree to single-precision rounding (largest relative difference {rel:.1e}).",
        "",
    ]
    return lines


def _motor_use(wrappers: tuple[Law, ...]) -> list[str]:
    lead, advance = wrappers
    return [
        "With rotors that lag their command (first order, time constant tau_m), the motor-aware wrapper "
        "makes them deliver the wrench the controller asks for: `flatctl_motor_aware_lead` replaces the "
        f"command by {lead.summary.split(': ')[1].split('.  ')[0]}, and `flatctl_motor_aware_advance` "
        "advances the lag model with the allocated wrench.  It wraps any of the steps above "
        "(`derivations/control_laws.py`, `motor_lead_law` and `motor_advance_law`):",
        "",
        "```c",
        '#include "flatctl_motor_aware.h"',
        "",
        "flatctl_motor_aware_config_t lag;",
        "flatctl_motor_aware_memory_t delivered;",
        "flatctl_motor_aware_configure(&lag, tau_m, dt, 1);     /* 1: thrust and torque, 0: thrust only */",
        "flatctl_motor_aware_initial_memory(&delivered);",
        "/* every control period dt, after the controller's step filled command: */",
        "flatctl_motor_aware_lead(&lag, &delivered, &command);         /* command.p, command.tau: w_c */",
        "flatctl_allocate_clamp(&cfg.params, &command);                 /* command.s of w_c */",
        "flatctl_motor_aware_advance(&lag, &delivered, &command, &delivered);",
        "```",
        "",
    ]


def readme(laws: tuple[Law, ...], structs: dict, wrappers: tuple[Law, ...] = ()) -> str:
    position, yaw, position_text = _paper_gains()

    from .codegen import generated_header

    names = [law.name for law in laws]
    header = generated_header("derivations/control_laws.py", "Control laws, C99 README").replace("# ", "  ")
    lines = [
        "<!--",
        header.rstrip("\n"),
        "-->",
        "",
        "# flatctl controllers in C99: Snap, Mellinger, Lee et al.",
        "",
        "Generated by `derivations/control_laws.py` (through `derivations/c_code.py`) with sympy "
        f"{sympy.__version__}; regenerate with `{REGENERATE}`, copy with `flatctl export c --out DIR`.",
        "Each control law is defined once, symbolically, in `derivations/`; the same definition generates "
        "the numba kernels flatctl's simulator runs, the CasADi functions its linearization uses, and "
        "these files, which evaluate the same operations in the same order (the double build reproduces "
        "flatctl's Python controllers to the last bit on ordinary inputs; see flatctl's "
        "`tests/test_c_export.py`).",
        "",
        "## Files",
        "",
        "| file | what |",
        "|---|---|",
        "| `flatctl_common.h` | precision switch, status codes, thresholds, the shared structs (vehicle model, "
        "state, reference, command), the angle wrap, the input checks and the paper's clamp allocation |",
    ]
    for n in names:
        lines.append(f"| `flatctl_{n}.h`, `flatctl_{n}.c` | the {n} controller: its structs and one step function |")
    if wrappers:
        lines.append(
            "| `flatctl_motor_aware.h`, `flatctl_motor_aware.c` | the motor-aware wrapper of any controller: the "
            "command through the inverse of the rotor lag, and the lag model (`flatctl.controllers.MotorAwareController`) |"
        )
    lines += [
        "",
        "A controller needs `flatctl_common.h` and its own `.h`/`.c`; nothing else but `<math.h>` "
        "(link with `-lm` where the C library asks for it).  The step functions are pure: no heap, no "
        "globals, no I/O, no recursion, no variable-length arrays; every input and output is an "
        "argument (stack use and speed: flatctl's `analysis/benchmarks/c_export.py`, report in "
        "`reports/benchmarks/c_export.md`).",
        "",
        "## Build",
        "",
        "```sh",
        "cc -std=c99 -O2 -Wall -Wextra -Werror -pedantic -Wdouble-promotion -c flatctl_snap.c           # double",
        "cc -std=c99 -O2 -Wall -Wextra -Werror -pedantic -Wdouble-promotion -DFLATCTL_USE_FLOAT -c flatctl_snap.c",
        "```",
        "",
        "With `-DFLATCTL_USE_FLOAT` every variable is `float`, every literal `FLATCTL_R(x)` expands to "
        "`xF` and every function is the `f` one (`sqrtf`, `atan2f`, `cosf`, `sinf`, `fabsf`, "
        "`floorf`): no double arithmetic is left (`-Wdouble-promotion` stays quiet), as a single-precision "
        "FPU (Cortex-M4F) needs.",
        "",
        "## Use",
        "",
        "```c",
        '#include "flatctl_snap.h"',
        "",
        "flatctl_snap_config_t cfg;      /* params, gains, law options and dt: see below */",
        "flatctl_snap_memory_t memory;   /* the Snap controller's memory (p, p_dot) */",
        "flatctl_snap_initial_memory(&cfg, &memory);            /* hover: p = m g */",
        "/* every control period dt: */",
        "flatctl_command_t command;",
        "int status = flatctl_snap_step(&cfg, &state, &ref, &memory, &command, &memory);",
        "/* status == FLATCTL_OK: fly command.p [N], command.tau [N m, body axes] (or command.s) */",
        "```",
        "",
        "`flatctl_mellinger_step(&cfg, &state, &ref, &command)` and `flatctl_lee_step(...)` have no memory.",
        "Gains come from pole placement in flatctl (e.g. `flatctl.controllers.snap_gains()`, "
        "`mellinger_gains(...)`, `lee_gains(...)`); copy the numbers into the gains struct.  The Snap "
        "options reproduce `flatctl.controllers.SnapLaw`: corrected (default) is "
        "`{1, 1, 0, 0, dt}`, the paper's law as printed `{0, 0, 1, 0, dt}`, printed with the sign fixed "
        "`{0, 0, 0, 0, dt}`; `midpoint_hold = 1` holds the mid-step thrust.",
        "",
        *(_motor_use(wrappers) if wrappers else []),
        "On a status other than `FLATCTL_OK` the command is zero (and the Snap memory unchanged): on a "
        "vehicle, fall back to another controller rather than fly a zero thrust.",
        "",
        "| status | value | meaning |",
        "|---|---|---|",
    ]
    from .c_code import STATUS

    lines += [f"| `FLATCTL_{n}` | {v} | {d} |" for n, v, d in STATUS]
    lines += [
        "",
        "## Structs",
        "",
        "Frames: world axes with z up (gravity -g along z); body axes i_B (forward), "
        "j_B, k_B (thrust axis); R maps body to world components.",
        "",
    ]
    for name in structs:
        lines += _fields(structs, name)
    lines += _cortex_m4f()
    lines += [
        "## In a Crazyflie (out-of-tree controller)",
        "",
        "The Crazyflie firmware (bitcraze/crazyflie-firmware) calls an out-of-tree controller through "
        "`controllerOutOfTreeInit()`, `controllerOutOfTreeTest()` and `controllerOutOfTree(control_t "
        "*control, const setpoint_t *setpoint, const sensorData_t *sensors, const state_t *state, "
        "const stabilizerStep_t stabilizerStep)` (older firmware: `const uint32_t tick`).  Build it as "
        "an app:",
        "",
        "1. Make an app folder (e.g. a copy of `examples/app_out_of_tree_controller`), copy "
        "`flatctl_common.h` and the controller's `.h`/`.c` into its `src/`, and list them in `src/Kbuild`: "
        "`obj-y += my_controller.o flatctl_snap.o`.",
        "2. In `app-config`: `CONFIG_APP_ENABLE=y` and `CONFIG_CONTROLLER_OOT=y`; the firmware is single "
        "precision and built with `-Wdouble-promotion -Werror`, so add `EXTRA_CFLAGS += -DFLATCTL_USE_FLOAT` "
        "to the app's `Makefile` (which sets `CRAZYFLIE_BASE`, `OOT_CONFIG := $(PWD)/app-config` and "
        "includes `$(CRAZYFLIE_BASE)/tools/make/oot.mk`).",
        "3. Select the controller at run time with the parameter `stabilizer.controller` (OutOfTree).",
        "",
        "Field mapping (Crazyflie -> flatctl), with the conversions:",
        "",
        "| flatctl | Crazyflie | conversion |",
        "|---|---|---|",
        "| `state.r[0..2]` | `state->position.{x,y,z}` | m, world frame with z up: as is |",
        "| `state.r_dot[0..2]` | `state->velocity.{x,y,z}` | m/s, world frame: as is |",
        "| `state.R[i][j]` | `state->attitudeQuaternion` `{x, y, z, w}` | rotation matrix of the body->world quaternion (below); do not use `state->attitude` (Euler angles in degrees, legacy pitch sign) |",
        "| `state.omega[0..2]` | `sensors->gyro.{x,y,z}` | deg/s -> rad/s (times pi/180); body axes x forward, y left, z up, as flatctl's i_B, j_B, k_B |",
        "| `ref.r`, `ref.r_dot` | `setpoint->position`, `setpoint->velocity` | m, m/s, world frame (check `setpoint->mode.x/y/z == modeAbs`) |",
        "| `ref.r_ddot` | `setpoint->acceleration` | m/s^2 |",
        "| `ref.r_dddot` | `setpoint->jerk` where the firmware has it, else 0 | m/s^3 |",
        "| `ref.r_ddddot`, `ref.psi_ddot` | not in `setpoint_t` | 0, or from the app's own trajectory (polynomial segments give them exactly) |",
        "| `ref.psi`, `ref.psi_dot` | `setpoint->attitude.yaw`, `setpoint->attitudeRate.yaw` | deg -> rad, deg/s -> rad/s |",
        "| `cfg.law.dt` (Snap) | the rate the app runs the step at | e.g. `RATE_DO_EXECUTE(RATE_500_HZ, stabilizerStep)` and dt = 1/500 s |",
        "| `command.p` | `control->thrustSi` | N |",
        "| `command.tau[0..2]` | `control->torqueX/Y/Z` (`control->torque[3]`) | N m, body axes; set `control->controlMode = controlModeForceTorque` |",
        "",
        "The Crazyflie is an X quadcopter: `command.s` is the clamp allocation of `cfg.params.layout` "
        "(`FLATCTL_LAYOUT_PLUS`, the paper's, is 0 and the default of a zeroed struct; `FLATCTL_LAYOUT_X` is "
        "flatctl's 'x', rotor 1 front left, numbered clockwise, RotorPy's numbering, which need not be the "
        "firmware's motor numbering): leave the mixing to the firmware's force-torque power distribution.  "
        "Set `cfg.params` to the Crazyflie's own mass and inertia (Table I is the paper's 0.5 kg vehicle); "
        "`s_max` and `layout` only matter for `command.s`.",
        "",
        "```c",
        '#include "controller.h"',
        '#include "flatctl_snap.h"',
        "",
        "static flatctl_snap_config_t cfg;      /* the app's state: set once in controllerOutOfTreeInit */",
        "static flatctl_snap_memory_t memory;",
        "",
        "void controllerOutOfTreeInit(void)",
        "{",
        "    /* Table I (the paper's 0.5 kg vehicle): replace with the Crazyflie's mass and inertia */",
        "    cfg.params.m = 0.5f; cfg.params.g = 9.81f;",
        "    cfg.params.J_x = 0.0196f; cfg.params.J_y = 0.0196f; cfg.params.J_z = 0.0264f;",
        "    cfg.params.k_F = 3e-5f; cfg.params.k_M = 1.1e-6f; cfg.params.L = 0.25f;",
        "    cfg.params.s_max = 300.0f; cfg.params.bidirectional = 0;",
        f"    /* the paper's poles: -10 x4 (position), -10 x2 (yaw): {position_text} */",
        *[
            f"    cfg.gains.K_{k}[0] = cfg.gains.K_{k}[1] = cfg.gains.K_{k}[2] = {c}.0f;"
            for k, c in zip((1, 2, 3, 4), position, strict=True)
        ],
        f"    cfg.gains.K_5 = {yaw[0]}.0f; cfg.gains.K_6 = {yaw[1]}.0f;",
        "    cfg.law.snap_feedforward = 1; cfg.law.yaw_feedforward = 1;          /* the corrected law */",
        "    cfg.law.jerk_sign_as_printed = 0; cfg.law.midpoint_hold = 0;",
        "    cfg.law.dt = 1.0f / 500.0f;                                          /* RATE_500_HZ below */",
        "    flatctl_snap_initial_memory(&cfg, &memory);",
        "}",
        "",
        "bool controllerOutOfTreeTest(void)",
        "{",
        "    return true;",
        "}",
        "",
        "static void rotation_from_quaternion(const quaternion_t *q, flatctl_real R[3][3])",
        "{",
        "    const float x = q->x, y = q->y, z = q->z, w = q->w;",
        "    R[0][0] = 1.0f - 2.0f * (y * y + z * z); R[0][1] = 2.0f * (x * y - w * z); R[0][2] = 2.0f * (x * z + w * y);",
        "    R[1][0] = 2.0f * (x * y + w * z); R[1][1] = 1.0f - 2.0f * (x * x + z * z); R[1][2] = 2.0f * (y * z - w * x);",
        "    R[2][0] = 2.0f * (x * z - w * y); R[2][1] = 2.0f * (y * z + w * x); R[2][2] = 1.0f - 2.0f * (x * x + y * y);",
        "}",
        "",
        "void controllerOutOfTree(control_t *control, const setpoint_t *setpoint, const sensorData_t *sensors,",
        "                         const state_t *state, const stabilizerStep_t stabilizerStep)",
        "{",
        "    static flatctl_command_t command;                    /* held between the 500 Hz steps */",
        "    if (RATE_DO_EXECUTE(RATE_500_HZ, stabilizerStep)) {",
        "        const float deg = 0.017453292f;                   /* pi / 180 */",
        "        flatctl_state_t x;",
        "        flatctl_flat_ref_t ref;",
        "        int i;",
        "        x.r[0] = state->position.x; x.r[1] = state->position.y; x.r[2] = state->position.z;",
        "        x.r_dot[0] = state->velocity.x; x.r_dot[1] = state->velocity.y; x.r_dot[2] = state->velocity.z;",
        "        rotation_from_quaternion(&state->attitudeQuaternion, x.R);",
        "        x.omega[0] = deg * sensors->gyro.x; x.omega[1] = deg * sensors->gyro.y; x.omega[2] = deg * sensors->gyro.z;",
        "        ref.r[0] = setpoint->position.x; ref.r[1] = setpoint->position.y; ref.r[2] = setpoint->position.z;",
        "        ref.r_dot[0] = setpoint->velocity.x; ref.r_dot[1] = setpoint->velocity.y; ref.r_dot[2] = setpoint->velocity.z;",
        "        ref.r_ddot[0] = setpoint->acceleration.x; ref.r_ddot[1] = setpoint->acceleration.y;",
        "        ref.r_ddot[2] = setpoint->acceleration.z;",
        "        for (i = 0; i < 3; i++) {",
        "            ref.r_dddot[i] = 0.0f;                       /* setpoint->jerk where the firmware has it */",
        "            ref.r_ddddot[i] = 0.0f;",
        "        }",
        "        ref.psi = deg * setpoint->attitude.yaw;",
        "        ref.psi_dot = deg * setpoint->attitudeRate.yaw;",
        "        ref.psi_ddot = 0.0f;",
        "        flatctl_snap_step(&cfg, &x, &ref, &memory, &command, &memory);",
        "    }",
        "    control->controlMode = controlModeForceTorque;",
        "    control->thrustSi = command.p;",
        "    control->torqueX = command.tau[0];",
        "    control->torqueY = command.tau[1];",
        "    control->torqueZ = command.tau[2];",
        "}",
        "```",
        "",
        "(flatctl's `tests/test_c_export.py` compiles this example, with `-DFLATCTL_USE_FLOAT` and the strict "
        "warnings, against a stand-in `controller.h` declaring the firmware's types with the field names above.)",
        "",
        "Reset the Snap memory (`flatctl_snap_initial_memory`) whenever the controller is (re)engaged, "
        "e.g. at take-off: p and p_dot are integrated open loop from p''_des, and a stale memory is a "
        "wrong acceleration estimate.  The Mellinger and Lee steps are memoryless and take the same "
        "`state` and `ref`.",
        "",
    ]
    return "\n".join(lines)
