"""Inputs and controllers shared by the tests of the generated C (host build and Cortex-M4F)."""

from __future__ import annotations

import numpy as np

from flatctl import QuadParams, VehicleState, so3
from flatctl.controllers import (
    Command,
    GainConvention,
    LeeController,
    MellingerController,
    SnapController,
    SnapLaw,
    SnapMemory,
    lee_gains,
    mellinger_gains,
)
from flatctl.trajectories import FlatOutput

#: The controllers the generated C is checked on (factories, by name).
CONTROLLERS = {
    "snap": lambda: SnapController(),
    "snap-paper": lambda: SnapController(law=SnapLaw.PAPER),
    "snap-midpoint": lambda: SnapController(law=SnapLaw(midpoint_hold=True)),
    "mellinger": lambda: MellingerController(mellinger_gains(convention=GainConvention.MONIC)),
    "lee": lambda: LeeController(lee_gains(convention=GainConvention.PLANT)),
}


def random_inputs(rng, n):
    """Seeded random states and references (orientations spread over the ball of tilt ~70 deg)."""
    R = so3.exp_map(rng.uniform(-1, 1, (n, 3)) * np.array([[1.2, 1.2, 3.0]]))
    state = VehicleState(rng.uniform(-1, 1, (n, 3)), rng.uniform(-1, 1, (n, 3)), R, rng.uniform(-2, 2, (n, 3)))

    def v(scale):
        return scale * rng.uniform(-1, 1, (n, 3))

    ref = FlatOutput(v(1), v(1), v(3), v(5), v(10), rng.uniform(-3, 3, n), rng.uniform(-1, 1, n), rng.uniform(-1, 1, n))
    memory = SnapMemory(rng.uniform(2, 8, n), rng.uniform(-5, 5, n))
    return state, ref, memory


def step(ctrl, state, ref, memory):
    """The batched step with its raw statuses (codes >= 100 included, no exception)."""
    out = Command.empty(state.n)
    mem = ctrl.step_into(state, ref, memory, out)
    return out.p, out.tau, out.status, mem


def law_groups(kind: str):
    """The grouped inputs of the generated law ``<kind>_law``, in order: (name, shape)."""
    S3, S33, S = (3,), (3, 3), ()
    base = [("r", S3), ("r_dot", S3), ("R", S33), ("omega", S3), ("r_T", S3), ("r_dot_T", S3), ("r_ddot_T", S3)]
    base.append(("r_dddot_T", S3))
    if kind == "mellinger":
        gains = [("K_p", S3), ("K_v", S3), ("K_R", S3), ("K_omega", S3)]
        return base + [("psi_T", S), ("psi_dot_T", S)] + gains + [("m", S), ("g", S)]
    ref = base + [("r_ddddot_T", S3), ("psi_T", S), ("psi_dot_T", S), ("psi_ddot_T", S)]
    model = [("m", S), ("g", S), ("J_x", S), ("J_y", S), ("J_z", S)]
    if kind == "lee":
        return ref + [("k_x", S3), ("k_v", S3), ("k_R", S3), ("k_Omega", S3)] + model
    gains = [("K_1", S3), ("K_2", S3), ("K_3", S3), ("K_4", S3), ("K_5", S), ("K_6", S)]
    return ref + [("p", S), ("p_dot", S)] + gains + model + [("dt", S)]


def flat_inputs(kind, ctrl, state, ref, memory, n, P: QuadParams):
    """The law's inputs at record ``n``, flattened in the order of :func:`law_groups`."""
    parts = [state.r[n], state.r_dot[n], state.R[n].ravel(), state.omega[n]]
    parts += [ref.r[n], ref.r_dot[n], ref.r_ddot[n], ref.r_dddot[n]]
    if kind != "mellinger":
        parts.append(ref.r_ddddot[n])
    parts += [[ref.psi[n]], [ref.psi_dot[n]]] + ([[ref.psi_ddot[n]]] if kind != "mellinger" else [])
    g = ctrl.gains
    if kind == "snap":
        parts += [[memory.p[n]], [memory.p_dot[n]], g.K_1, g.K_2, g.K_3, g.K_4, [float(g.K_5)], [float(g.K_6)]]
        parts.append([P.m, P.g, P.J_x, P.J_y, P.J_z, ctrl.dt])
    elif kind == "mellinger":
        parts += [g.K_p, g.K_v, g.K_R, g.K_omega, [P.m, P.g]]
    else:
        parts += [g.k_x, g.k_v, g.k_R, g.k_Omega, [P.m, P.g, P.J_x, P.J_y, P.J_z]]
    return np.concatenate([np.atleast_1d(np.asarray(x, dtype=float)) for x in parts])


def singular_cases(P: QuadParams):
    """(label, controller kinds, state, reference, memory, expected status) of each singular point."""
    hover_R = np.eye(3)
    zero3 = np.zeros(3)
    g = np.array([0.0, 0.0, -9.81])

    def ref(a=zero3, psi=0.0):
        return FlatOutput(zero3, zero3, np.asarray(a, float), zero3, zero3, psi, 0.0, 0.0)

    def state(R=hover_R, r=zero3, w=zero3):
        return VehicleState(np.asarray(r, float), zero3, np.asarray(R, float), np.asarray(w, float))

    roll = so3.exp_map(np.array([-np.pi / 2, 0.0, 0.0]))  # j_B vertical, i_B horizontal: (k x h) . j_B = 0
    pitch = so3.exp_map(np.array([0.0, -np.pi / 2, 0.0]))  # i_B vertical: heading undefined
    mem = SnapMemory(np.array([P.m * P.g]), np.zeros(1))
    nan3 = np.array([np.nan, 0.0, 0.0])
    return [
        ("non-finite state", "all", state(r=nan3), ref(), mem, 100),
        ("non-finite reference", "all", state(), FlatOutput(nan3, zero3, zero3, zero3, zero3, 0.0, 0.0, 0.0), mem, 101),
        ("non-finite memory", "snap", state(), ref(), SnapMemory(np.array([np.inf]), np.zeros(1)), 102),
        ("zero thrust", "snap", state(), ref(), SnapMemory(np.zeros(1), np.zeros(1)), 1),
        ("i_B vertical", "snap", state(R=pitch), ref(), mem, 2),
        ("eq. (al_k) denominator", "snap", state(R=roll), ref(), mem, 3),
        ("F_des = 0", "cascade", state(), ref(a=g), mem, 4),
        ("eq. (i_b) singular", "cascade", state(), ref(a=[0.0, 1.0, -9.81]), mem, 5),
        ("reference singular", "cascade", state(r=[0.0, 0.0, -1.0]), ref(a=g), mem, 6),
    ]


def applies(kinds: str, name: str) -> bool:
    """Whether a singular case of ``kinds`` ("all", "snap", "cascade") applies to controller ``name``."""
    kind = name.split("-")[0]
    return kinds == "all" or kinds == kind or (kinds == "cascade" and kind != "snap")
