"""C99 sources of the control laws (``flatctl/_generated/c/``), from :mod:`derivations.control_laws`.

One header and one source per controller plus a common header:

* ``flatctl_common.h``: the precision switch (``double``, or ``float`` with
  ``-DFLATCTL_USE_FLOAT``: every literal is ``FLATCTL_R(x)`` and every function a macro, so
  nothing is promoted to double), the status codes, the thresholds of the singularity tests,
  the structs shared by the controllers (vehicle model, state, flat-output reference,
  command) and three small inline helpers (angle wrap, input checks, the paper's clamp
  allocation with the generated inverse of eq. (rotors));
* ``flatctl_<law>.h`` / ``.c``: the gains (and, for Snap, law options and memory) structs,
  the law itself (a static function generated from the law's statements) and one pure step
  function: no heap, no globals, no I/O, only ``<math.h>``, no recursion, no variable-length
  arrays;
* ``flatctl_motor_aware.h`` / ``.c``: the motor-aware wrapper of any of them (the command
  through the inverse of the rotor lag, and the lag model), from the wrapper laws.

The layout of every struct is also written to ``flatctl/_generated/control_laws.py``
(``C_STRUCTS``) for the ctypes backend.
"""

from __future__ import annotations

import textwrap
from pathlib import Path

from . import model
from .codegen import REGENERATE
from .lawgen import Inline, Law, _c_lines, _dce, _lower, c_law_body, c_literal

__all__ = ["LAYOUT_CODES", "STATUS", "c_layout", "structs", "write_c_sources"]

#: Status codes (flatctl.controllers.ControllerStatus and the non-finite-input codes; a test
#: checks that they agree).
STATUS = (
    ("OK", 0, "ok"),
    ("ZERO_THRUST", 1, "Snap: stored thrust p <= 0; eq. (proj_2) divides by p"),
    ("SINGULAR_HEADING", 2, "i_B vertical: heading (eq. heading_def) and yaw undefined"),
    ("SINGULAR_YAW_MAP", 3, "(k x h) . j_B = 0: denominator of eq. (al_k)"),
    ("ZERO_FORCE", 4, "cascades: F_des = 0, k_B,des undefined"),
    ("SINGULAR_BODY_FRAME", 5, "cascades: denominator of eq. (i_b) is zero"),
    (
        "SINGULAR_REFERENCE",
        6,
        "the reference itself is singular (r''_T + g k = 0, or eq. (i_b) / (al_k) singular for R_T)",
    ),
    ("NONFINITE_STATE", 100, "a state entry is not finite"),
    ("NONFINITE_REFERENCE", 101, "a reference entry is not finite"),
    ("NONFINITE_MEMORY", 102, "Snap: the memory (p, p_dot) is not finite"),
)

_PARAMS = (
    ("m", "real", (), "mass [kg]"),
    ("g", "real", (), "gravitational acceleration [m/s^2] (gravity is -g along world z)"),
    ("J_x", "real", (), "inertia about i_B [kg m^2]"),
    ("J_y", "real", (), "inertia about j_B [kg m^2]"),
    ("J_z", "real", (), "inertia about k_B [kg m^2]"),
    ("k_F", "real", (), "rotor thrust constant: thrust k_F s^2 [N s^2/rad^2]"),
    ("k_M", "real", (), "rotor drag constant: torque k_M s^2 [N m s^2/rad^2]"),
    ("L", "real", (), "arm length, centre of mass to rotor [m]"),
    ("s_max", "real", (), "rotor speed bound [rad/s] (HUGE_VAL: unbounded)"),
    ("bidirectional", "int", (), "0 (the paper's): u_i = s_i |s_i| in [0, s_max^2]; 1: in [-s_max^2, s_max^2]"),
    (
        "layout",
        "int",
        (),
        "rotor layout of the clamp allocation: FLATCTL_LAYOUT_PLUS (0, the paper's) or FLATCTL_LAYOUT_X (1)",
    ),
)

#: Rotor layouts of the C allocation (codes of flatctl.vehicle.params.LAYOUTS; a test checks they agree).
LAYOUT_CODES = (("PLUS", 0, "+", "the paper's '+': rotor 1 on +i_B, 2 on -j_B, 3 on -i_B, 4 on +j_B"),
                ("X", 1, "x", "'x': rotor i at L (+-1, +-1, 0)/sqrt(2), 1 front left, numbered clockwise"))  # fmt: skip
_STATE = (
    ("r", "real", (3,), "position of the centre of mass, world axes (z up) [m]"),
    ("r_dot", "real", (3,), "velocity, world axes [m/s]"),
    ("R", "real", (3, 3), "attitude, rotation body -> world: R[i][j] = world component i of body axis j [-]"),
    ("omega", "real", (3,), "angular velocity, body axes (i_B, j_B, k_B) [rad/s]"),
)
_REFERENCE = (
    ("r", "real", (3,), "reference position r_T, world axes [m]"),
    ("r_dot", "real", (3,), "reference velocity, world axes [m/s]"),
    ("r_ddot", "real", (3,), "reference acceleration, world axes [m/s^2]"),
    ("r_dddot", "real", (3,), "reference jerk, world axes [m/s^3]"),
    ("r_ddddot", "real", (3,), "reference snap, world axes [m/s^4] (Snap, Lee)"),
    ("psi", "real", (), "reference yaw psi_T, heading h_T = (cos psi_T, sin psi_T, 0) [rad]"),
    ("psi_dot", "real", (), "reference yaw rate [rad/s]"),
    ("psi_ddot", "real", (), "reference yaw acceleration [rad/s^2] (Snap, Lee)"),
)
_COMMAND = (
    ("p", "real", (), "commanded collective thrust along k_B [N]"),
    ("tau", "real", (3,), "commanded torque, body axes [N m]"),
    (
        "s",
        "real",
        (4,),
        "rotor speeds after the clamp allocation [rad/s], rotor i of params.layout ('+': 1 on +i_B, 2 on -j_B, "
        "3 on -i_B, 4 on +j_B; 'x': 1 front left, 2 front right, 3 rear right, 4 rear left)",
    ),
    ("p_realized", "real", (), "thrust the clamped rotor speeds deliver [N]"),
    ("tau_realized", "real", (3,), "torque the clamped rotor speeds deliver, body axes [N m]"),
    ("status", "int", (), "FLATCTL_OK or the reason of a zero command (enum flatctl_status)"),
)
_SNAP_LAW = (
    ("snap_feedforward", "int", (), "1: add the reference's snap r''''_T (derived; the paper omits it)"),
    ("yaw_feedforward", "int", (), "1: add the reference's psi''_T (derived; the paper omits it)"),
    ("jerk_sign_as_printed", "int", (), "1: the paper's printed r''' sign (a sign error; the `paper` variant)"),
    ("midpoint_hold", "int", (), "1: hold the thrust of the middle of the step; 0 (the paper's): of its end"),
    ("dt", "real", (), "control period Delta t over which p'' is integrated [s]"),
)
_SNAP_MEMORY = (
    ("p", "real", (), "stored collective thrust [N] (hover: m g)"),
    ("p_dot", "real", (), "stored thrust rate [N/s] (hover: 0)"),
)

_LAW_NAMES = {"snap": "Snap", "mellinger": "Mellinger", "lee": "Lee et al."}

_MOTOR_CONFIG = (
    ("e_m", "real", (), "decay of the rotor lag over one control period, exp(-dt / tau_m); 0 when tau_m = 0 [-]"),
    ("lead_torque", "int", (), "1: the torque through the lag inverse too; 0: the thrust only"),
)
_MOTOR_MEMORY = (
    ("p_k", "real", (), "thrust the lag model delivers at this instant [N]"),
    ("tau_k", "real", (3,), "torque the lag model delivers at this instant, body axes [N m]"),
    ("started", "int", (), "0 before the first command (the lag model then starts at it), 1 after"),
)


def _gains(law: Law) -> tuple:
    return tuple((g.name, "real", g.shape, g.doc) for g in law.groups if g.c.startswith("cfg->gains."))


def structs(laws: tuple[Law, ...], wrappers: bool = False) -> dict[str, tuple]:
    """Every C struct: name -> ((field, type, shape, doc), ...); type is real, int or a struct
    (with ``wrappers``, those of the motor-aware wrapper too)."""
    out = {
        "flatctl_params_t": _PARAMS,
        "flatctl_state_t": _STATE,
        "flatctl_flat_ref_t": _REFERENCE,
        "flatctl_command_t": _COMMAND,
    }
    for law in laws:
        out[f"flatctl_{law.name}_gains_t"] = _gains(law)
        config = [("params", "flatctl_params_t", (), "vehicle model and rotor limits")]
        config.append(("gains", f"flatctl_{law.name}_gains_t", (), "gains (diagonal gain matrices as vectors)"))
        if law.name == "snap":
            out["flatctl_snap_law_t"] = _SNAP_LAW
            out["flatctl_snap_memory_t"] = _SNAP_MEMORY
            config.append(("law", "flatctl_snap_law_t", (), "law options and control period"))
        out[f"flatctl_{law.name}_config_t"] = tuple(config)
    if wrappers:
        out["flatctl_motor_aware_config_t"] = _MOTOR_CONFIG
        out["flatctl_motor_aware_memory_t"] = _MOTOR_MEMORY
    return out


def c_layout() -> str:
    """``C_STRUCTS`` literal for the generated Python module."""
    from .control_laws import laws

    text = "{\n"
    for name, fields in structs(laws(), wrappers=True).items():
        text += f"    {name!r}: (\n"
        for f, t, shape, _doc in fields:
            text += f"        ({f!r}, {t!r}, {shape!r}),\n"
        text += "    ),\n"
    return text + "}"


def _header(title: str) -> str:
    import sympy

    return (
        "/*\n"
        f" * {title}\n"
        " *\n"
        " * Generated by derivations/control_laws.py (Control laws) through derivations/c_code.py.\n"
        f" * Regenerate with: {REGENERATE}\n"
        f" * Made with sympy {sympy.__version__}.\n"
        " * Do not edit: tests/test_generated.py regenerates this file and diffs it.\n"
        " *\n"
        " * C99, only <math.h>; double precision by default, single precision (every literal\n"
        " * and function) with -DFLATCTL_USE_FLOAT.  No heap, no globals, no I/O.\n"
        " */\n"
    )


def _ctype(t: str) -> str:
    return {"real": "flatctl_real", "int": "int"}.get(t, t)


def _struct_text(name: str, fields: tuple, doc: str) -> str:
    lines = [f"/** {doc} */", "typedef struct {"]
    for f, t, shape, fdoc in fields:
        dims = "".join(f"[{n}]" for n in shape)
        lines.append(f"    {_ctype(t)} {f}{dims}; /**< {fdoc} */")
    lines.append(f"}} {name};")
    return "\n".join(lines)


def _allocation_body() -> list[str]:
    """The clamp allocation: the generated inverse of eq. (rotors) of the layout, clip, speeds, eq. (rotors)."""
    from .model import KERNEL_SUFFIX

    kernels = {k.name: k for k in model.kernels()}
    names = {"k_F": "prm->k_F", "k_M": "prm->k_M", "L": "prm->L"}
    tag = [0]
    inverse, forward = {}, {}
    for layout, suffix in KERNEL_SUFFIX.items():
        inv = Inline(
            kernels[f"mixer_inverse{suffix}"],
            "derivations/model.py",
            inputs={"p": "p", "tau_x": "tau_x", "tau_y": "tau_y", "tau_z": "tau_z"},
            outputs={f"u_{i}": f"u_{i}" for i in range(1, 5)},
            comment=f"inverse of eq. (rotors), '{layout}' layout: signed squared speeds u_i = s_i |s_i| of the command",
        )
        inverse[layout], _ = _dce(_lower([inv], tag), {f"u_{i}" for i in range(1, 5)})
    for layout, suffix in KERNEL_SUFFIX.items():
        mix = Inline(
            kernels[f"mixer{suffix}"],
            "derivations/model.py",
            inputs={f"u_{i}": f"v_{i}" for i in range(1, 5)},
            outputs={
                "p": "p_realized",
                "tau_x": "tau_x_realized",
                "tau_y": "tau_y_realized",
                "tau_z": "tau_z_realized",
            },
            comment=f"eq. (rotors), '{layout}' layout: what the clamped rotors deliver",
        )
        forward[layout], _ = _dce(
            _lower([mix], tag), {"p_realized", "tau_x_realized", "tau_y_realized", "tau_z_realized"}
        )
    us = {f"u_{i}" for i in range(1, 5)}
    realized = {"p_realized", "tau_x_realized", "tau_y_realized", "tau_z_realized"}
    lines = [
        "    const flatctl_real p = cmd->p;",
        "    const flatctl_real tau_x = cmd->tau[0];",
        "    const flatctl_real tau_y = cmd->tau[1];",
        "    const flatctl_real tau_z = cmd->tau[2];",
        "    const flatctl_real u_max = prm->s_max * prm->s_max;",
        "    const flatctl_real u_min = prm->bidirectional ? -u_max : FLATCTL_R(0.0);",
        "    flatctl_real u_1, u_2, u_3, u_4;",
        "    if (prm->layout == FLATCTL_LAYOUT_X) {",
        *_c_lines(inverse["x"], names, "        ", set(us)),
        "    } else {",
        *_c_lines(inverse["+"], names, "        ", set(us)),
        "    }",
        "    /* the paper's clamp: each u_i clipped to [u_min, u_max] */",
        "    const flatctl_real v_1 = flatctl_clip(u_1, u_min, u_max);",
        "    const flatctl_real v_2 = flatctl_clip(u_2, u_min, u_max);",
        "    const flatctl_real v_3 = flatctl_clip(u_3, u_min, u_max);",
        "    const flatctl_real v_4 = flatctl_clip(u_4, u_min, u_max);",
        "    cmd->s[0] = flatctl_speed(v_1);",
        "    cmd->s[1] = flatctl_speed(v_2);",
        "    cmd->s[2] = flatctl_speed(v_3);",
        "    cmd->s[3] = flatctl_speed(v_4);",
        "    flatctl_real p_realized, tau_x_realized, tau_y_realized, tau_z_realized;",
        "    if (prm->layout == FLATCTL_LAYOUT_X) {",
        *_c_lines(forward["x"], names, "        ", set(realized)),
        "    } else {",
        *_c_lines(forward["+"], names, "        ", set(realized)),
        "    }",
        "    cmd->p_realized = p_realized;",
        "    cmd->tau_realized[0] = tau_x_realized;",
        "    cmd->tau_realized[1] = tau_y_realized;",
        "    cmd->tau_realized[2] = tau_z_realized;",
    ]
    return lines


def _common_header(laws: tuple[Law, ...]) -> str:
    from .control_laws import THRESHOLDS

    st = structs(laws)
    parts = [
        _header("flatctl: definitions shared by the generated controllers"),
        "#ifndef FLATCTL_COMMON_H",
        "#define FLATCTL_COMMON_H",
        "",
        "#include <math.h>",
        "",
        "#ifdef FLATCTL_USE_FLOAT",
        "typedef float flatctl_real;",
        "#define FLATCTL_R(x) x##F",
        "#define FLATCTL_SQRT sqrtf",
        "#define FLATCTL_ATAN2 atan2f",
        "#define FLATCTL_COS cosf",
        "#define FLATCTL_SIN sinf",
        "#define FLATCTL_FABS fabsf",
        "#define FLATCTL_FLOOR floorf",
        "#define FLATCTL_EXP expf",
        "#else",
        "typedef double flatctl_real;",
        "#define FLATCTL_R(x) x",
        "#define FLATCTL_SQRT sqrt",
        "#define FLATCTL_ATAN2 atan2",
        "#define FLATCTL_COS cos",
        "#define FLATCTL_SIN sin",
        "#define FLATCTL_FABS fabs",
        "#define FLATCTL_FLOOR floor",
        "#define FLATCTL_EXP exp",
        "#endif",
        "",
        "/** pi in the build's precision. */",
        f"#define FLATCTL_PI {c_literal(3.141592653589793)}",
        "",
        "/** Outcome of a step (the values of flatctl.controllers.ControllerStatus). */",
        "enum flatctl_status {",
    ]
    parts += [f"    FLATCTL_{n} = {v}, /**< {d} */" for n, v, d in STATUS]
    parts += ["};", "", "/** Rotor layouts of flatctl_params_t.layout (flatctl.vehicle.params.LAYOUTS). */"]
    parts += [f"#define FLATCTL_LAYOUT_{n} {v} /**< {d} */" for n, v, _, d in LAYOUT_CODES]
    parts += ["", "/* Thresholds of the singularity tests. */"]
    for name, (value, doc) in THRESHOLDS.items():
        parts.append(f"#define FLATCTL_{name} {c_literal(value)} /**< {doc} */")
    parts.append("")
    docs = {
        "flatctl_params_t": "Vehicle model (paper Table I) and rotor limits.",
        "flatctl_state_t": "Measured state s = {r, r_dot, R, omega} of the paper's problem statement.",
        "flatctl_flat_ref_t": "Reference flat outputs at the current instant (position derivatives and yaw).",
        "flatctl_command_t": "What a step asks for: thrust and body torque, and the rotor speeds of the clamp allocation.",
    }
    for name in ("flatctl_params_t", "flatctl_state_t", "flatctl_flat_ref_t", "flatctl_command_t"):
        parts += [_struct_text(name, st[name], docs[name]), ""]
    parts += [
        "/** Angle wrapped to (-pi, pi] [rad]. */",
        "static inline flatctl_real flatctl_wrap(flatctl_real a)",
        "{",
        "    const flatctl_real two_pi = FLATCTL_R(2.0) * FLATCTL_PI;",
        "    flatctl_real w = a - two_pi * FLATCTL_FLOOR((a + FLATCTL_PI) / two_pi);",
        "    if (w <= -FLATCTL_PI) {",
        "        w += two_pi;",
        "    }",
        "    return w;",
        "}",
        "",
        "/** FLATCTL_OK, or the code of the first non-finite input (state before reference). */",
        "static inline int flatctl_inputs_status(const flatctl_state_t *state, const flatctl_flat_ref_t *ref)",
        "{",
        "    int i, j;",
        "    for (i = 0; i < 3; i++) {",
        "        if (!(isfinite(state->r[i]) && isfinite(state->r_dot[i]) && isfinite(state->omega[i]))) {",
        "            return FLATCTL_NONFINITE_STATE;",
        "        }",
        "        for (j = 0; j < 3; j++) {",
        "            if (!isfinite(state->R[i][j])) {",
        "                return FLATCTL_NONFINITE_STATE;",
        "            }",
        "        }",
        "    }",
        "    for (i = 0; i < 3; i++) {",
        "        if (!(isfinite(ref->r[i]) && isfinite(ref->r_dot[i]) && isfinite(ref->r_ddot[i])",
        "              && isfinite(ref->r_dddot[i]) && isfinite(ref->r_ddddot[i]))) {",
        "            return FLATCTL_NONFINITE_REFERENCE;",
        "        }",
        "    }",
        "    if (!(isfinite(ref->psi) && isfinite(ref->psi_dot) && isfinite(ref->psi_ddot))) {",
        "        return FLATCTL_NONFINITE_REFERENCE;",
        "    }",
        "    return FLATCTL_OK;",
        "}",
        "",
        "/** x clipped to [lo, hi]. */",
        "static inline flatctl_real flatctl_clip(flatctl_real x, flatctl_real lo, flatctl_real hi)",
        "{",
        "    return x < lo ? lo : (x > hi ? hi : x);",
        "}",
        "",
        "/** Rotor speed s = sign(u) sqrt(|u|) [rad/s] of a signed squared speed u [rad^2/s^2]. */",
        "static inline flatctl_real flatctl_speed(flatctl_real u)",
        "{",
        "    return u >= FLATCTL_R(0.0) ? FLATCTL_SQRT(u) : -FLATCTL_SQRT(-u);",
        "}",
        "",
        "/** The paper's allocation: solve eq. (rotors) of the vehicle's rotor layout (prm->layout) for",
        " *  the command, clip each squared rotor speed to its bounds, and report the speeds and what they",
        " *  deliver (fills s, p_realized, tau_realized of cmd from its p and tau). */",
        "static inline void flatctl_allocate_clamp(const flatctl_params_t *prm, flatctl_command_t *cmd)",
        "{",
        *_allocation_body(),
        "}",
        "",
        "#endif /* FLATCTL_COMMON_H */",
        "",
    ]
    return "\n".join(parts)


def _law_header(law: Law) -> str:
    st = structs((law,))
    guard = f"FLATCTL_{law.name.upper()}_H"
    title = _LAW_NAMES[law.name]
    parts = [
        _header(f"flatctl: the {title} controller"),
        f"#ifndef {guard}",
        f"#define {guard}",
        "",
        '#include "flatctl_common.h"',
        "",
    ]
    gains_doc = f"Gains of the {title} controller (diagonal gain matrices as vectors)."
    parts += [_struct_text(f"flatctl_{law.name}_gains_t", st[f"flatctl_{law.name}_gains_t"], gains_doc), ""]
    if law.name == "snap":
        parts += [
            _struct_text(
                "flatctl_snap_law_t",
                st["flatctl_snap_law_t"],
                "Which form of the Snap law to run (flatctl.controllers.SnapLaw) and the control period.",
            ),
            "",
        ]
        parts += [
            _struct_text(
                "flatctl_snap_memory_t",
                st["flatctl_snap_memory_t"],
                "Memory of the Snap controller: stored thrust and its rate.",
            ),
            "",
        ]
    parts += [
        _struct_text(
            f"flatctl_{law.name}_config_t",
            st[f"flatctl_{law.name}_config_t"],
            f"Everything fixed at construction of a {title} controller.",
        ),
        "",
    ]
    parts += _step_doc(law)
    if law.name == "snap":
        parts += [
            "int flatctl_snap_step(const flatctl_snap_config_t *cfg, const flatctl_state_t *state,",
            "                      const flatctl_flat_ref_t *ref, const flatctl_snap_memory_t *memory,",
            "                      flatctl_command_t *command, flatctl_snap_memory_t *memory_next);",
            "",
            "/** Hover memory: p = m g, p_dot = 0. */",
            "void flatctl_snap_initial_memory(const flatctl_snap_config_t *cfg, flatctl_snap_memory_t *memory);",
        ]
    else:
        parts += [
            f"int flatctl_{law.name}_step(const flatctl_{law.name}_config_t *cfg, const flatctl_state_t *state,",
            f"{' ' * (len(law.name) + 18)}const flatctl_flat_ref_t *ref, flatctl_command_t *command);",
        ]
    parts += ["", f"#endif /* {guard} */", ""]
    return "\n".join(parts)


def _step_doc(law: Law) -> list[str]:
    title = _LAW_NAMES[law.name]
    text = (
        f"One step of the {title} controller for one vehicle: a pure function of its arguments.  "
        "On a singular point or a non-finite input the command is zero and the status says why "
        "(the memory is kept).  The rotor speeds of the command (clamp allocation, the paper's '+' "
        "layout) are in command->s.  Returns command->status."
    )
    if law.name == "snap":
        text += "  memory_next may point to memory."
    return ["/**"] + [f" * {ln}" for ln in textwrap.wrap(text, 92)] + [" */"]


def _law_source(law: Law) -> str:
    title = _LAW_NAMES[law.name]
    out_type = f"flatctl_{law.name}_law_out_t"
    parts = [
        _header(f"flatctl: the {title} controller"),
        f'#include "flatctl_{law.name}.h"',
        "",
        _struct_text(
            out_type,
            tuple((o.name, "real", (), o.doc) for o in law.outputs),
            f"Outputs of the {title} law for one vehicle.",
        ),
        "",
        f"/* {law.title}.",
    ]
    parts += [f" * {ln}" for ln in textwrap.wrap(law.summary, 92)]
    parts += [" */"]
    if law.name == "snap":
        parts += [
            "static void flatctl_snap_law(const flatctl_snap_config_t *cfg, const flatctl_state_t *state,",
            "                             const flatctl_flat_ref_t *ref, flatctl_real p, flatctl_real p_dot,",
            f"                             {out_type} *out)",
        ]
    else:
        parts += [
            f"static void flatctl_{law.name}_law(const flatctl_{law.name}_config_t *cfg, const flatctl_state_t *state,",
            f"{' ' * (len(law.name) + 25)}const flatctl_flat_ref_t *ref, {out_type} *out)",
        ]
    parts += ["{"]
    parts += c_law_body(law)
    parts += ["}", ""]
    parts += _step_source(law, out_type)
    return "\n".join(parts) + "\n"


def _step_source(law: Law, out_type: str) -> list[str]:
    zero = [
        "    command->p = FLATCTL_R(0.0);",
        "    command->tau[0] = FLATCTL_R(0.0);",
        "    command->tau[1] = FLATCTL_R(0.0);",
        "    command->tau[2] = FLATCTL_R(0.0);",
    ]
    write = [
        "            command->p = law.p_cmd;",
        "            command->tau[0] = law.tau_x;",
        "            command->tau[1] = law.tau_y;",
        "            command->tau[2] = law.tau_z;",
    ]
    tail = [
        "    flatctl_allocate_clamp(&cfg->params, command);",
        "    command->status = status;",
        "    return status;",
        "}",
    ]
    if law.name == "snap":
        return [
            "int flatctl_snap_step(const flatctl_snap_config_t *cfg, const flatctl_state_t *state,",
            "                      const flatctl_flat_ref_t *ref, const flatctl_snap_memory_t *memory,",
            "                      flatctl_command_t *command, flatctl_snap_memory_t *memory_next)",
            "{",
            "    const flatctl_real p = memory->p;",
            "    const flatctl_real p_dot = memory->p_dot;",
            "    int status = flatctl_inputs_status(state, ref);",
            f"    {out_type} law;",
            *zero,
            "    memory_next->p = p;",
            "    memory_next->p_dot = p_dot;",
            "    if (status == FLATCTL_OK && !(isfinite(p) && isfinite(p_dot))) {",
            "        status = FLATCTL_NONFINITE_MEMORY;",
            "    }",
            "    if (status == FLATCTL_OK && !(p > FLATCTL_THRUST_EPS * cfg->params.m * cfg->params.g)) {",
            "        status = FLATCTL_ZERO_THRUST;",
            "    }",
            "    if (status == FLATCTL_OK) {",
            "        flatctl_snap_law(cfg, state, ref, p, p_dot, &law);",
            "        if (!(law.n_h > FLATCTL_HEADING_EPS)) {",
            "            status = FLATCTL_SINGULAR_HEADING;",
            "        } else if (!(FLATCTL_FABS(law.den_alpha_k) > FLATCTL_YAW_MAP_EPS)) {",
            "            status = FLATCTL_SINGULAR_YAW_MAP;",
            "        } else {",
            *write,
            "            memory_next->p = law.p_next;",
            "            memory_next->p_dot = law.p_dot_next;",
            "        }",
            "    }",
            *tail,
            "",
            "void flatctl_snap_initial_memory(const flatctl_snap_config_t *cfg, flatctl_snap_memory_t *memory)",
            "{",
            "    memory->p = cfg->params.m * cfg->params.g;",
            "    memory->p_dot = FLATCTL_R(0.0);",
            "}",
        ]
    ref_test = "law.norm_f_T > FLATCTL_FORCE_EPS && law.norm_kxk_T > FLATCTL_FRAME_EPS"
    if law.name == "lee":
        ref_test += "\n                 && FLATCTL_FABS(law.den_alpha_k_T) > FLATCTL_REF_YAW_EPS"
    return [
        f"int flatctl_{law.name}_step(const flatctl_{law.name}_config_t *cfg, const flatctl_state_t *state,",
        f"{' ' * (len(law.name) + 18)}const flatctl_flat_ref_t *ref, flatctl_command_t *command)",
        "{",
        "    int status = flatctl_inputs_status(state, ref);",
        f"    {out_type} law;",
        *zero,
        "    if (status == FLATCTL_OK) {",
        f"        flatctl_{law.name}_law(cfg, state, ref, &law);",
        "        if (!(law.norm_F_des > FLATCTL_FORCE_EPS)) {",
        "            status = FLATCTL_ZERO_FORCE;",
        "        } else if (!(law.norm_kxk_des > FLATCTL_FRAME_EPS)) {",
        "            status = FLATCTL_SINGULAR_BODY_FRAME;",
        f"        }} else if (!({ref_test})) {{",
        "            status = FLATCTL_SINGULAR_REFERENCE;",
        "        } else {",
        *write,
        "        }",
        "    }",
        *tail,
    ]


_MOTOR_USAGE = (
    "Use, each control period, after the wrapped controller's step (which fills command with its "
    "wrench w_des and status): flatctl_motor_aware_lead (command->p, command->tau become w_c), the "
    "allocation of w_c (flatctl_allocate_clamp, which fills command->p_realized and tau_realized), "
    "then flatctl_motor_aware_advance (the lag model under the allocated wrench).  The wrapped "
    "controller's own memory (Snap's p, p_dot) is unchanged: with Snap's end-of-step hold the "
    "delivered thrust then equals the stored p at every control instant."
)


def _motor_header(wrappers: tuple[Law, ...]) -> str:
    st = structs((), wrappers=True)
    lead, advance = wrappers
    parts = [
        _header("flatctl: the motor-aware wrapper (the rotor lag inverted on the commanded wrench)"),
        "#ifndef FLATCTL_MOTOR_AWARE_H",
        "#define FLATCTL_MOTOR_AWARE_H",
        "",
        '#include "flatctl_common.h"',
        "",
        "/*",
        *[f" * {ln}" for ln in textwrap.wrap(_MOTOR_USAGE, 92)],
        " */",
        "",
        _struct_text(
            "flatctl_motor_aware_config_t",
            st["flatctl_motor_aware_config_t"],
            "The lag model of the wrapper (fixed at construction; flatctl_motor_aware_configure).",
        ),
        "",
        _struct_text(
            "flatctl_motor_aware_memory_t",
            st["flatctl_motor_aware_memory_t"],
            "Memory of the wrapper: the wrench the lag model delivers.",
        ),
        "",
        "/** e_m = exp(-dt / tau_m) (0 for tau_m <= 0: the wrapper is then the identity) and the torque option. */",
        "void flatctl_motor_aware_configure(flatctl_motor_aware_config_t *cfg, flatctl_real tau_m, flatctl_real dt,",
        "                                   int lead_torque);",
        "",
        "/** Before the first command: started = 0. */",
        "void flatctl_motor_aware_initial_memory(flatctl_motor_aware_memory_t *memory);",
        "",
        "/**",
        *[
            f" * {ln}"
            for ln in textwrap.wrap(
                f"{lead.title}: under the lag model dw/dt = (w_c - w)/tau_m of the wrench w = (p, tau), replaces "
                "the wrapped controller's command->p, command->tau (w_des) by the command "
                "w_c = (w_des - w_k e_m)/(1 - e_m) that the lag carries from the delivered w_k to w_des in one period "
                "(the torque only with lead_torque).  Leaves the command unchanged on the first period "
                "(memory->started == 0: the rotors start at it) and when command->status is not FLATCTL_OK.  The "
                "rotor speeds are not reallocated.",
                92,
            )
        ],
        " */",
        "void flatctl_motor_aware_lead(const flatctl_motor_aware_config_t *cfg, const flatctl_motor_aware_memory_t *memory,",
        "                              flatctl_command_t *command);",
        "",
        "/**",
        *[
            f" * {ln}"
            for ln in textwrap.wrap(
                f"{advance.title}: advances the lag model exactly over one period under the wrench the rotors "
                "were commanded after allocation, w_a = (command->p_realized, command->tau_realized): "
                "w_k+1 = w_a + (w_k - w_a) e_m; on the first period (memory->started == 0) it starts at w_a.  "
                "memory_next may point to memory.",
                92,
            )
        ],
        " */",
        "void flatctl_motor_aware_advance(const flatctl_motor_aware_config_t *cfg,",
        "                                 const flatctl_motor_aware_memory_t *memory, const flatctl_command_t *command,",
        "                                 flatctl_motor_aware_memory_t *memory_next);",
        "",
        "#endif /* FLATCTL_MOTOR_AWARE_H */",
        "",
    ]
    return "\n".join(parts)


def _motor_source(wrappers: tuple[Law, ...]) -> str:
    lead, advance = wrappers
    parts = [_header("flatctl: the motor-aware wrapper (the rotor lag inverted on the commanded wrench)")]
    parts += ['#include "flatctl_motor_aware.h"', ""]
    for law in wrappers:
        out_type = f"flatctl_{law.name}_law_out_t"
        parts += [
            _struct_text(out_type, tuple((o.name, "real", (), o.doc) for o in law.outputs), f"Outputs of {law.title}."),
            "",
            f"/* {law.title}.",
            *[f" * {ln}" for ln in textwrap.wrap(law.summary, 92)],
            " */",
            f"static void flatctl_{law.name}_law(const flatctl_motor_aware_config_t *cfg,",
            f"{' ' * (len(law.name) + 25)}const flatctl_motor_aware_memory_t *memory, const flatctl_command_t *command,",
            f"{' ' * (len(law.name) + 25)}{out_type} *out)",
            "{",
            *c_law_body(law),
            "}",
            "",
        ]
    parts += [
        "void flatctl_motor_aware_configure(flatctl_motor_aware_config_t *cfg, flatctl_real tau_m, flatctl_real dt,",
        "                                   int lead_torque)",
        "{",
        "    cfg->e_m = tau_m > FLATCTL_R(0.0) ? FLATCTL_EXP(-dt / tau_m) : FLATCTL_R(0.0);",
        "    cfg->lead_torque = lead_torque;",
        "}",
        "",
        "void flatctl_motor_aware_initial_memory(flatctl_motor_aware_memory_t *memory)",
        "{",
        "    memory->p_k = FLATCTL_R(0.0);",
        "    memory->tau_k[0] = FLATCTL_R(0.0);",
        "    memory->tau_k[1] = FLATCTL_R(0.0);",
        "    memory->tau_k[2] = FLATCTL_R(0.0);",
        "    memory->started = 0;",
        "}",
        "",
        "void flatctl_motor_aware_lead(const flatctl_motor_aware_config_t *cfg, const flatctl_motor_aware_memory_t *memory,",
        "                              flatctl_command_t *command)",
        "{",
        "    flatctl_motor_lead_law_out_t law;",
        "    if (command->status != FLATCTL_OK || !memory->started) {",
        "        return; /* a zero command, or the first one (the rotors start at it) */",
        "    }",
        "    flatctl_motor_lead_law(cfg, memory, command, &law);",
        "    command->p = law.p_c;",
        "    command->tau[0] = law.tau_c_x;",
        "    command->tau[1] = law.tau_c_y;",
        "    command->tau[2] = law.tau_c_z;",
        "}",
        "",
        "void flatctl_motor_aware_advance(const flatctl_motor_aware_config_t *cfg,",
        "                                 const flatctl_motor_aware_memory_t *memory, const flatctl_command_t *command,",
        "                                 flatctl_motor_aware_memory_t *memory_next)",
        "{",
        "    flatctl_motor_advance_law_out_t law;",
        "    if (!memory->started) { /* the first period: the lag model is held at the allocated wrench */",
        "        memory_next->p_k = command->p_realized;",
        "        memory_next->tau_k[0] = command->tau_realized[0];",
        "        memory_next->tau_k[1] = command->tau_realized[1];",
        "        memory_next->tau_k[2] = command->tau_realized[2];",
        "        memory_next->started = 1;",
        "        return;",
        "    }",
        "    flatctl_motor_advance_law(cfg, memory, command, &law);",
        "    memory_next->p_k = law.p_k_next;",
        "    memory_next->tau_k[0] = law.tau_k_next_x;",
        "    memory_next->tau_k[1] = law.tau_k_next_y;",
        "    memory_next->tau_k[2] = law.tau_k_next_z;",
        "    memory_next->started = 1;",
        "}",
    ]
    return "\n".join(parts) + "\n"


def write_c_sources(out_dir: Path, laws: tuple[Law, ...], wrappers: tuple[Law, ...] = ()) -> list[str]:
    """Write the C files into ``out_dir``; returns their names relative to its parent."""
    from .c_readme import readme

    out_dir.mkdir(parents=True, exist_ok=True)
    files = {"flatctl_common.h": _common_header(laws)}
    for law in laws:
        files[f"flatctl_{law.name}.h"] = _law_header(law)
        files[f"flatctl_{law.name}.c"] = _law_source(law)
    if wrappers:
        files["flatctl_motor_aware.h"] = _motor_header(wrappers)
        files["flatctl_motor_aware.c"] = _motor_source(wrappers)
    files["README.md"] = readme(laws, structs(laws, wrappers=bool(wrappers)), wrappers)
    for name, text in files.items():
        (out_dir / name).write_text(text, encoding="utf-8")
    return [f"{out_dir.name}/{n}" for n in sorted(files)]
