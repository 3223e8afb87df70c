"""The generated C controllers inside flatctl: ctypes wrappers with the controllers' API.

:func:`c_controller` turns a :class:`~flatctl.controllers.SnapController`,
:class:`~flatctl.controllers.MellingerController` or :class:`~flatctl.controllers.LeeController`
into an instance of a subclass whose batched step runs the generated C step function
(``flatctl_<law>_step``) for every vehicle, through a small loop compiled with it.  Gains,
vehicle model, law options, memory and the anti-windup hook are the Python controller's; only
the step changes.  A :class:`~flatctl.controllers.MotorAwareController` becomes a
:class:`CMotorAwareController`: its wrapped controller's step and its own lag inverse and lag
model (``flatctl_motor_aware_lead`` / ``_advance``) run in C.  The library is compiled on first
use (:mod:`flatctl.export.compiler`).

With ``precision="float"`` the C is built with ``-DFLATCTL_USE_FLOAT``: the inputs are rounded
to float, the C computes in float, and its outputs are returned as float64.

The structs are passed as numpy structured arrays whose layout is the generated ``C_STRUCTS``
(``flatctl/_generated/control_laws.py``), checked against the compiler's ``sizeof`` when the
library loads.
"""

from __future__ import annotations

import ctypes
from collections.abc import Sequence
from functools import cache

import numpy as np

from .._generated.control_laws import C_STRUCTS, GAINS
from ..controllers import (
    Command,
    Controller,
    LeeController,
    LeeGains,
    MellingerController,
    MellingerGains,
    MotorAwareController,
    SnapAntiWindup,
    SnapController,
    SnapGains,
    SnapLaw,
    SnapMemory,
)
from ..controllers.base import check_rows
from ..vehicle.params import ParamArrays, QuadParams
from .compiler import build_shared_library
from .sources import WRAPPER_FILES, source_dir, sources_of

__all__ = [
    "PRECISIONS",
    "CController",
    "CLeeController",
    "CMellingerController",
    "CMotorAwareController",
    "CSnapController",
    "c_controller",
    "config_struct",
    "controller_kind",
    "memory_struct",
    "motor_decay",
    "motor_memory_struct",
    "reference_struct",
    "state_struct",
    "struct_dtype",
]

#: Precisions of the C build: name -> numpy type of ``flatctl_real``.
PRECISIONS = {"double": np.float64, "float": np.float32}

_KIND_OF = {SnapController: "snap", MellingerController: "mellinger", LeeController: "lee"}


def struct_dtype(name: str, precision: str) -> np.dtype:
    """numpy dtype with the layout of the C struct ``name`` (``flatctl_real`` of ``precision``).

    Parameters
    ----------
    name : str
        A struct of the generated ``C_STRUCTS`` (``flatctl/_generated/control_laws.py``), e.g.
        ``"flatctl_state_t"``.
    precision : str
        ``"double"`` or ``"float"``: the numpy type of ``flatctl_real`` (:data:`PRECISIONS`).

    Returns
    -------
    numpy.dtype
        Aligned structured dtype (``align=True``, the C compiler's padding): ``real`` fields
        of the precision's type, ``int`` fields ``int32``, nested structs as nested dtypes,
        array fields with their C shape.
    """
    real = PRECISIONS[precision]
    fields = []
    for field, typ, shape in C_STRUCTS[name]:
        if typ == "real":
            base = real
        elif typ == "int":
            base = np.int32
        else:
            base = struct_dtype(typ, precision)
        fields.append((field, base, shape) if shape else (field, base))
    return np.dtype(fields, align=True)


def controller_kind(controller: Controller) -> str:
    """``snap``, ``mellinger`` or ``lee``: which generated C step runs ``controller``.

    Parameters
    ----------
    controller : Controller
        A :class:`~flatctl.controllers.SnapController`,
        :class:`~flatctl.controllers.MellingerController` or
        :class:`~flatctl.controllers.LeeController` (exactly that class), or one of their C
        counterparts (:class:`CSnapController`, ...).

    Returns
    -------
    str
        ``"snap"``, ``"mellinger"`` or ``"lee"`` (the ``<law>`` of ``flatctl_<law>_step``).

    Raises
    ------
    TypeError
        For any other controller (including user subclasses: their step is not generated).
    """
    for cls, kind in _KIND_OF.items():
        if type(controller) is cls or type(controller) is _C_CLASS.get(kind):
            return kind
    raise TypeError(
        "the generated C exists for SnapController, MellingerController and LeeController, "
        f"got {type(controller).__name__}"
    )


def config_struct(controller: Controller, precision: str) -> np.ndarray:
    """The ``flatctl_<law>_config_t`` structs of a controller (vehicle model, gains, Snap law
    options and dt), one row per distinct gain / parameter row.

    Parameters
    ----------
    controller : Controller
        A Snap, Mellinger or Lee controller (see :func:`controller_kind`); its ``params``
        (m, g, J_x, J_y, J_z, k_F, k_M, L, s_max, layout, and ``u_min < 0`` as
        ``bidirectional``), its ``gains`` (the fields of the generated ``GAINS``) and, for
        the Snap controller, its ``law`` options and ``dt``.
    precision : str
        ``"double"`` or ``"float"`` (:data:`PRECISIONS`).

    Returns
    -------
    numpy.ndarray, shape (rows,)
        Structured array of :func:`struct_dtype` ``("flatctl_<law>_config_t", precision)``,
        ``rows`` = the larger of the controller's gain rows and parameter rows (one row is
        broadcast to all vehicles).  Fields in the units of :class:`~flatctl.QuadParams`
        and the gains (SI: [kg], [m/s^2], [kg m^2], [N s^2], [N m s^2], [m], [rad/s]; ``dt``
        [s]).
    """
    kind = controller_kind(controller)
    pa = controller.params
    rows = max(controller._G.shape[0], controller._M.shape[0])
    cfg = np.zeros(rows, dtype=struct_dtype(f"flatctl_{kind}_config_t", precision))
    prm = cfg["params"]
    for name in ("m", "g", "J_x", "J_y", "J_z", "k_F", "k_M", "L", "s_max"):
        prm[name] = np.broadcast_to(getattr(pa, name), (rows,))
    prm["bidirectional"] = np.broadcast_to(pa.u_min < 0, (rows,))
    prm["layout"] = np.broadcast_to(pa.layout, (rows,))  # codes of LAYOUTS = FLATCTL_LAYOUT_PLUS, _X
    gains = cfg["gains"]
    for name, size in GAINS[kind]:
        value = np.asarray(getattr(controller.gains, name), dtype=float).reshape(-1, size)
        gains[name] = np.broadcast_to(value, (rows, size)) if size > 1 else np.broadcast_to(value[:, 0], (rows,))
    if kind == "snap":
        law = cfg["law"]
        law["snap_feedforward"] = controller.law.snap_feedforward
        law["yaw_feedforward"] = controller.law.yaw_feedforward
        law["jerk_sign_as_printed"] = controller.law.jerk_sign_as_printed
        law["midpoint_hold"] = controller.law.midpoint_hold
        law["dt"] = controller.dt
    return cfg


def state_struct(state, precision: str) -> np.ndarray:
    """``flatctl_state_t`` of each vehicle of a batched :class:`~flatctl.VehicleState`.

    Parameters
    ----------
    state : VehicleState
        Batched state of ``n`` vehicles: ``r`` [m], ``r_dot`` [m/s], ``R`` [-] (body to
        world), ``omega`` [rad/s] (body frame).
    precision : str
        ``"double"`` or ``"float"`` (:data:`PRECISIONS`); values are rounded to it.

    Returns
    -------
    numpy.ndarray, shape (n,)
        Structured array of ``flatctl_state_t`` with fields ``r`` [m], ``r_dot`` [m/s],
        ``R`` [-] and ``omega`` [rad/s].
    """
    x = np.empty(state.n, dtype=struct_dtype("flatctl_state_t", precision))
    x["r"], x["r_dot"], x["R"], x["omega"] = state.r, state.r_dot, state.R, state.omega
    return x


def reference_struct(reference, precision: str) -> np.ndarray:
    """``flatctl_flat_ref_t`` of each row of a batched :class:`~flatctl.trajectories.FlatOutput`.

    Parameters
    ----------
    reference : FlatOutput
        Batched flat output (rows = ``len(psi)``): ``r`` [m] and its derivatives up to snap
        ``r_ddddot`` [m/s^4], yaw ``psi`` [rad], ``psi_dot`` [rad/s], ``psi_ddot`` [rad/s^2].
    precision : str
        ``"double"`` or ``"float"`` (:data:`PRECISIONS`); values are rounded to it.

    Returns
    -------
    numpy.ndarray, shape (rows,)
        Structured array of ``flatctl_flat_ref_t`` with the same fields and units ([m] ...
        [m/s^4], [rad], [rad/s], [rad/s^2]).
    """
    ref = np.empty(np.shape(reference.psi)[0], dtype=struct_dtype("flatctl_flat_ref_t", precision))
    for name in ("r", "r_dot", "r_ddot", "r_dddot", "r_ddddot", "psi", "psi_dot", "psi_ddot"):
        ref[name] = getattr(reference, name)
    return ref


def memory_struct(memory: SnapMemory, precision: str) -> np.ndarray:
    """``flatctl_snap_memory_t`` of each vehicle of a :class:`~flatctl.controllers.SnapMemory`.

    Parameters
    ----------
    memory : SnapMemory
        The Snap controller's integrated thrust ``p`` [N] and its rate ``p_dot`` [N/s], one
        per vehicle (the paper's Snap controller stores p and p' for the next control cycle
        and integrates p''_des of Eq. (proj_2) twice).
    precision : str
        ``"double"`` or ``"float"`` (:data:`PRECISIONS`); values are rounded to it.

    Returns
    -------
    numpy.ndarray, shape (n,)
        Structured array of ``flatctl_snap_memory_t`` with fields ``p`` [N] and ``p_dot``
        [N/s].
    """
    mem = np.empty(np.shape(memory.p)[0], dtype=struct_dtype("flatctl_snap_memory_t", precision))
    mem["p"], mem["p_dot"] = memory.p, memory.p_dot
    return mem


def _structs_of(kind: str) -> list[str]:
    names = ["flatctl_params_t", "flatctl_state_t", "flatctl_flat_ref_t", "flatctl_command_t"]
    names += [f"flatctl_{kind}_gains_t", f"flatctl_{kind}_config_t"]
    if kind == "snap":
        names += ["flatctl_snap_law_t", "flatctl_snap_memory_t"]
    return names


def _shim(kind: str) -> str:
    """The batch loop and the struct sizes (backend only; not part of the export)."""
    memory = kind == "snap"
    args = "const flatctl_snap_memory_t *memory, " if memory else ""
    out_mem = ", flatctl_snap_memory_t *memory_next" if memory else ""
    call = "&memory[i], &command[i], &memory_next[i]" if memory else "&command[i]"
    sizes = "\n".join(f"        case {i}: return sizeof({s});" for i, s in enumerate(_structs_of(kind)))
    return f"""/* flatctl C backend: batch loop over the generated step (written by flatctl/export/c_backend.py). */
#include "flatctl_{kind}.h"

int flatctl_{kind}_step_many(int n, const flatctl_{kind}_config_t *cfg, int n_cfg, const flatctl_state_t *state,
                        const flatctl_flat_ref_t *ref, {args}flatctl_command_t *command{out_mem})
{{
    int i;
    int worst = FLATCTL_OK;
    for (i = 0; i < n; i++) {{
        const int s = flatctl_{kind}_step(&cfg[n_cfg > 1 ? i : 0], &state[i], &ref[i], {call});
        if (s > worst) {{
            worst = s;
        }}
    }}
    return worst;
}}

long flatctl_{kind}_struct_size(int which)
{{
    switch (which) {{
{sizes}
        default: return -1;
    }}
}}
"""


def _checked_library(
    name: str, sources: Sequence[str], shim: str, precision: str, prefix: str, structs: Sequence[str]
) -> ctypes.CDLL:
    """Build (cached) and load the generated ``sources`` with the backend's ``shim`` in ``precision``,
    and check the C ``sizeof`` of each of ``structs`` (``<prefix>_struct_size(i)``) against the
    generated layout."""
    src = source_dir()
    files = {n: (src / n).read_text(encoding="utf-8") for n in sources if not n.endswith(".md")}
    files[f"{name}_backend.c"] = shim
    flags = ["-O2"] + (["-DFLATCTL_USE_FLOAT"] if precision == "float" else [])
    compiled = [n for n in files if n.endswith(".c") and n != f"{name}_backend.c"] + [f"{name}_backend.c"]
    path = build_shared_library(files, compiled, flags, f"{name}_{precision}")
    lib = ctypes.CDLL(str(path))
    size = getattr(lib, f"{prefix}_struct_size")
    size.argtypes = [ctypes.c_int]
    size.restype = ctypes.c_long
    for i, struct in enumerate(structs):
        got, want = size(i), struct_dtype(struct, precision).itemsize
        if got != want:
            raise RuntimeError(f"{struct}: sizeof {got} in C, {want} in the generated layout (regenerate the kernels)")
    return lib


@cache
def _library(kind: str, precision: str) -> ctypes.CDLL:
    sources = [n for n in sources_of((kind,)) if n not in WRAPPER_FILES]
    lib = _checked_library(f"flatctl_{kind}", sources, _shim(kind), precision, f"flatctl_{kind}", _structs_of(kind))
    step = getattr(lib, f"flatctl_{kind}_step_many")
    n_ptr = 5 if kind == "snap" else 3  # state, reference, [memory], command, [memory_next]
    step.argtypes = [ctypes.c_int, ctypes.c_void_p, ctypes.c_int] + [ctypes.c_void_p] * n_ptr
    step.restype = ctypes.c_int
    return lib


class CController:
    """Marker base of the controllers whose step runs the generated C (see :func:`c_controller`).

    Attributes
    ----------
    precision : str
        ``"double"`` or ``"float"`` (the C build's ``flatctl_real``).
    """

    precision: str
    _kind: str

    def _init_c(self, precision: str) -> None:
        if precision not in PRECISIONS:
            raise ValueError(f"precision must be one of {', '.join(PRECISIONS)}, got {precision!r}")
        self.precision = precision
        self._lib = _library(self._kind, precision)
        self._step_many = getattr(self._lib, f"flatctl_{self._kind}_step_many")
        self._config = self._pack_config()

    def _pack_config(self) -> np.ndarray:
        return config_struct(self, self.precision)

    def _run(self, state, reference, memory, out_p, out_tau, out_status):
        """Pack, call the C batch loop, unpack; returns the new memory structs (Snap) or None."""
        n = state.n
        check_rows(self._config, n, f"{type(self.gains).__name__} / params")
        x = state_struct(state, self.precision)
        ref = reference_struct(reference, self.precision)
        cmd = np.empty(n, dtype=struct_dtype("flatctl_command_t", self.precision))
        ptrs = [x.ctypes.data, ref.ctypes.data]
        mem_next = None
        if memory is not None:
            mem = memory_struct(memory, self.precision)
            mem_next = np.empty_like(mem)
            ptrs += [mem.ctypes.data, cmd.ctypes.data, mem_next.ctypes.data]
        else:
            ptrs += [cmd.ctypes.data]
        self._step_many(n, self._config.ctypes.data, self._config.shape[0], *ptrs)
        out_p[:] = cmd["p"]
        out_tau[:] = cmd["tau"]
        out_status[:] = cmd["status"]
        self.last_command = cmd  # rotor speeds of the C's clamp allocation, for inspection
        return mem_next


class CSnapController(CController, SnapController):
    """A :class:`~flatctl.controllers.SnapController` whose step runs ``flatctl_snap_step``.

    Built directly (the Python controller's arguments and ``precision``) or by
    :func:`c_controller` from an existing Python controller; either way the C library of that
    precision is compiled (cached) and loaded at construction.

    Parameters
    ----------
    gains : SnapGains, optional
        As :class:`~flatctl.controllers.SnapController` (default: the paper's poles).
    params : QuadParams or sequence of QuadParams
        Vehicle model (m [kg], g [m/s^2], J [kg m^2], k_F, k_M, L [m], s_max [rad/s]).
    law : SnapLaw
        Law options (snap and yaw feedforward, jerk sign, midpoint hold).
    dt : float
        Control period [s] over which p'' is integrated.
    anti_windup : SnapAntiWindup
        Re-synchronization of p, p' with the delivered thrust after allocation.
    precision : str, keyword-only
        ``"double"`` (default) or ``"float"``: the C build's ``flatctl_real``.

    Attributes
    ----------
    precision : str
        ``"double"`` or ``"float"`` (the C build's ``flatctl_real``).
    """

    _kind = "snap"

    def __init__(
        self,
        gains: SnapGains | None = None,
        params: QuadParams | Sequence[QuadParams] | ParamArrays = QuadParams(),
        law: SnapLaw = SnapLaw.CORRECTED,  # type: ignore[attr-defined]
        dt: float = 0.01,
        anti_windup: SnapAntiWindup = SnapAntiWindup.NONE,
        *,
        precision: str = "double",
    ) -> None:
        SnapController.__init__(self, gains, params, law, dt, anti_windup)
        self._init_c(precision)

    def __repr__(self) -> str:
        return f"CSnapController(law={self.law.label!r}, dt={self.dt}, precision={self.precision!r})"

    def step_into(self, state, reference, memory, out: Command) -> SnapMemory:
        """Batched step in C (see :meth:`flatctl.controllers.Controller.step_into`)."""
        n = state.n
        if not isinstance(memory, SnapMemory):
            raise TypeError(f"memory must be SnapMemory (from initial_memory), got {type(memory).__name__}")
        if memory.p.shape != (n,) or memory.p_dot.shape != (n,):
            raise ValueError(f"memory is for {memory.p.shape} vehicles, the state has {n}")
        nxt = self._run(state, reference, memory, out.p, out.tau, out.status)
        return SnapMemory(nxt["p"].astype(float), nxt["p_dot"].astype(float))


class CMellingerController(CController, MellingerController):
    """A :class:`~flatctl.controllers.MellingerController` whose step runs ``flatctl_mellinger_step``.

    Built directly (the Python controller's arguments and ``precision``) or by
    :func:`c_controller` from an existing Python controller; either way the C library of that
    precision is compiled (cached) and loaded at construction.

    Parameters
    ----------
    gains : MellingerGains, optional
        As :class:`~flatctl.controllers.MellingerController` (default: the paper's poles).
    params : QuadParams or sequence of QuadParams
        Vehicle model (m [kg], g [m/s^2], and the rotor model for allocation).
    dt : float
        Control period [s]; the law itself is memoryless.
    precision : str, keyword-only
        ``"double"`` (default) or ``"float"``: the C build's ``flatctl_real``.

    Attributes
    ----------
    precision : str
        ``"double"`` or ``"float"`` (the C build's ``flatctl_real``).
    """

    _kind = "mellinger"

    def __init__(
        self,
        gains: MellingerGains | None = None,
        params: QuadParams | Sequence[QuadParams] | ParamArrays = QuadParams(),
        dt: float = 0.01,
        *,
        precision: str = "double",
    ) -> None:
        MellingerController.__init__(self, gains, params, dt)
        self._init_c(precision)

    def __repr__(self) -> str:
        return f"CMellingerController(dt={self.dt}, precision={self.precision!r})"

    def step_into(self, state, reference, memory, out: Command) -> None:
        """Batched step in C (see :meth:`flatctl.controllers.Controller.step_into`)."""
        self._run(state, reference, None, out.p, out.tau, out.status)
        return None


class CLeeController(CController, LeeController):
    """A :class:`~flatctl.controllers.LeeController` whose step runs ``flatctl_lee_step``.

    Built directly (the Python controller's arguments and ``precision``) or by
    :func:`c_controller` from an existing Python controller; either way the C library of that
    precision is compiled (cached) and loaded at construction.

    Parameters
    ----------
    gains : LeeGains, optional
        As :class:`~flatctl.controllers.LeeController` (default:
        :func:`~flatctl.controllers.lee_gains` with the paper's Mellinger poles).
    params : QuadParams or sequence of QuadParams
        Vehicle model (m [kg], g [m/s^2], J [kg m^2], and k_F, k_M, L [m] for the flat-output
        map).
    dt : float
        Control period [s]; the law itself is memoryless.
    precision : str, keyword-only
        ``"double"`` (default) or ``"float"``: the C build's ``flatctl_real``.

    Attributes
    ----------
    precision : str
        ``"double"`` or ``"float"`` (the C build's ``flatctl_real``).
    """

    _kind = "lee"

    def __init__(
        self,
        gains: LeeGains | None = None,
        params: QuadParams | Sequence[QuadParams] | ParamArrays = QuadParams(),
        dt: float = 0.01,
        *,
        precision: str = "double",
    ) -> None:
        LeeController.__init__(self, gains, params, dt)
        self._init_c(precision)

    def __repr__(self) -> str:
        return f"CLeeController(dt={self.dt}, precision={self.precision!r})"

    def step_into(self, state, reference, memory, out: Command) -> None:
        """Batched step in C (see :meth:`flatctl.controllers.Controller.step_into`)."""
        self._run(state, reference, None, out.p, out.tau, out.status)
        return None


_C_CLASS = {"snap": CSnapController, "mellinger": CMellingerController, "lee": CLeeController}

#: Structs of the motor-aware wrapper, in the order of its size check.
_MOTOR_STRUCTS = ("flatctl_command_t", "flatctl_motor_aware_config_t", "flatctl_motor_aware_memory_t")

_MOTOR_SHIM = """/* flatctl C backend: batch loops over the motor-aware wrapper (written by flatctl/export/c_backend.py). */
#include "flatctl_motor_aware.h"

void flatctl_motor_aware_lead_many(int n, const flatctl_motor_aware_config_t *cfg,
                                   const flatctl_motor_aware_memory_t *memory, flatctl_command_t *command)
{
    int i;
    for (i = 0; i < n; i++) {
        flatctl_motor_aware_lead(cfg, &memory[i], &command[i]);
    }
}

void flatctl_motor_aware_advance_many(int n, const flatctl_motor_aware_config_t *cfg,
                                      const flatctl_motor_aware_memory_t *memory, const flatctl_command_t *command,
                                      flatctl_motor_aware_memory_t *memory_next)
{
    int i;
    for (i = 0; i < n; i++) {
        flatctl_motor_aware_advance(cfg, &memory[i], &command[i], &memory_next[i]);
    }
}

void flatctl_motor_aware_configure_one(flatctl_motor_aware_config_t *cfg, double tau_m, double dt, int lead_torque)
{
    flatctl_motor_aware_configure(cfg, (flatctl_real)tau_m, (flatctl_real)dt, lead_torque);
}

long flatctl_motor_aware_struct_size(int which)
{
    switch (which) {
        case 0: return sizeof(flatctl_command_t);
        case 1: return sizeof(flatctl_motor_aware_config_t);
        case 2: return sizeof(flatctl_motor_aware_memory_t);
        default: return -1;
    }
}
"""


@cache
def _motor_library(precision: str) -> ctypes.CDLL:
    sources = ("flatctl_common.h", *WRAPPER_FILES)
    prefix = "flatctl_motor_aware"
    lib = _checked_library("flatctl_motor", sources, _MOTOR_SHIM, precision, prefix, _MOTOR_STRUCTS)
    lib.flatctl_motor_aware_lead_many.argtypes = [ctypes.c_int] + [ctypes.c_void_p] * 3
    lib.flatctl_motor_aware_lead_many.restype = None
    lib.flatctl_motor_aware_advance_many.argtypes = [ctypes.c_int] + [ctypes.c_void_p] * 4
    lib.flatctl_motor_aware_advance_many.restype = None
    lib.flatctl_motor_aware_configure_one.argtypes = [ctypes.c_void_p, ctypes.c_double, ctypes.c_double, ctypes.c_int]
    lib.flatctl_motor_aware_configure_one.restype = None
    return lib


def motor_memory_struct(delivered: np.ndarray, precision: str) -> np.ndarray:
    """``flatctl_motor_aware_memory_t`` of each vehicle from a :class:`~flatctl.controllers.MotorAwareMemory`'s
    ``delivered`` wrench.

    Parameters
    ----------
    delivered : ndarray, shape (n, 4)
        The lag model's delivered thrust p [N] and torque tau [N m, body axes]; NaN (thrust) before
        the first command.
    precision : str
        ``"double"`` or ``"float"`` (:data:`PRECISIONS`); values are rounded to it.

    Returns
    -------
    numpy.ndarray, shape (n,)
        Structured array with ``p_k`` [N], ``tau_k`` [N m] and ``started`` (0 where the thrust is
        not finite, with p_k = tau_k = 0).
    """
    started = np.isfinite(delivered[:, 0])
    mem = np.zeros(delivered.shape[0], dtype=struct_dtype("flatctl_motor_aware_memory_t", precision))
    mem["p_k"] = np.where(started, delivered[:, 0], 0.0)
    mem["tau_k"] = np.where(started[:, None], delivered[:, 1:], 0.0)
    mem["started"] = started
    return mem


class CMotorAwareController(MotorAwareController):
    """A :class:`~flatctl.controllers.MotorAwareController` whose lag inverse and lag model run the
    generated C (``flatctl_motor_aware_lead`` / ``flatctl_motor_aware_advance``) and whose wrapped
    controller is its C counterpart (:func:`c_controller`).

    Parameters
    ----------
    inner : Controller
        The wrapped Snap, Mellinger or Lee controller (Python or already C).
    tau : float
        Motor time constant of the lag model [s], >= 0.
    torque : bool
        Invert the lag on the torque too (default); False: the thrust only.
    precision : str, keyword-only
        ``"double"`` (default) or ``"float"``: the C build's ``flatctl_real``.

    Attributes
    ----------
    precision : str
        ``"double"`` or ``"float"``.
    """

    def __init__(self, inner: Controller, tau: float, torque: bool = True, *, precision: str = "double") -> None:
        if precision not in PRECISIONS:
            raise ValueError(f"precision must be one of {', '.join(PRECISIONS)}, got {precision!r}")
        if not isinstance(inner, CController):
            inner = c_controller(inner, precision)
        elif inner.precision != precision:
            raise ValueError(
                f"CMotorAwareController: the wrapped C controller is built in {inner.precision}, the wrapper in "
                f"{precision}; give the Python controller (or one of the same precision)"
            )
        MotorAwareController.__init__(self, inner, tau, torque)
        self.precision = precision
        self._lib = _motor_library(precision)
        self._config = np.zeros(1, dtype=struct_dtype("flatctl_motor_aware_config_t", precision))
        # e_m as the Python wrapper computes it (math.exp), rounded to the precision; the C's own
        # flatctl_motor_aware_configure (libm exp) is checked against it in tests/test_c_export.py
        self._config["e_m"] = self._e
        self._config["lead_torque"] = self.torque

    def __repr__(self) -> str:
        return f"CMotorAwareController({self.inner!r}, tau={self.tau!r}, torque={self.torque!r}, precision={self.precision!r})"

    def _command(self, n: int, status, p, tau, realized: bool) -> np.ndarray:
        cmd = np.zeros(n, dtype=struct_dtype("flatctl_command_t", self.precision))
        if realized:
            cmd["p_realized"], cmd["tau_realized"] = p, tau
        else:
            cmd["p"], cmd["tau"], cmd["status"] = p, tau, status
        return cmd

    def _lead(self, delivered, status, p, tau, wanted) -> None:
        wanted[:, 0], wanted[:, 1:] = p, tau
        n = p.shape[0]
        mem = motor_memory_struct(delivered, self.precision)
        cmd = self._command(n, status, p, tau, realized=False)
        self._lib.flatctl_motor_aware_lead_many(n, self._config.ctypes.data, mem.ctypes.data, cmd.ctypes.data)
        p[:] = cmd["p"]
        tau[:] = cmd["tau"]

    def _advance(self, delivered, p, tau) -> np.ndarray:
        n = p.shape[0]
        mem = motor_memory_struct(delivered, self.precision)
        cmd = self._command(n, None, p, tau, realized=True)
        nxt = np.empty_like(mem)
        self._lib.flatctl_motor_aware_advance_many(
            n, self._config.ctypes.data, mem.ctypes.data, cmd.ctypes.data, nxt.ctypes.data
        )
        return np.column_stack([nxt["p_k"], nxt["tau_k"]]).astype(float)


def motor_decay(tau: float, dt: float, precision: str = "double") -> float:
    """e_m of the C's ``flatctl_motor_aware_configure(tau, dt)`` (libm ``exp``/``expf``), as float.

    Parameters
    ----------
    tau, dt : float
        Motor time constant and control period [s].
    precision : str
        ``"double"`` or ``"float"``.

    Returns
    -------
    float
        e_m = exp(-dt / tau) [-] in the build's precision (0 for tau <= 0).
    """
    cfg = np.zeros(1, dtype=struct_dtype("flatctl_motor_aware_config_t", precision))
    _motor_library(precision).flatctl_motor_aware_configure_one(cfg.ctypes.data, tau, dt, 1)
    return float(cfg["e_m"][0])


def c_controller(controller: Controller, precision: str = "double") -> CController:
    """The same controller (gains, model, law, memory, anti-windup) with its step in C.

    Parameters
    ----------
    controller : SnapController, MellingerController, LeeController or MotorAwareController
        The Python controller (exactly one of these classes; a motor-aware one wraps one of the
        other three); it is not modified.
    precision : str
        ``"double"`` (default) or ``"float"``: the C build's ``flatctl_real``.  With
        ``"float"`` the inputs are rounded to float32, the C computes in float and the outputs
        are returned as float64.

    Returns
    -------
    CController or CMotorAwareController
        A :class:`CSnapController`, :class:`CMellingerController` or :class:`CLeeController`
        with a copy of ``controller``'s attributes and the compiled library loaded; for a
        motor-aware controller, a :class:`CMotorAwareController` around the C counterpart of
        its wrapped controller.

    Raises
    ------
    CompilerError
        No C compiler, or the build failed.
    TypeError
        For any other controller (including user subclasses: their step is not generated).
    ValueError
        ``precision`` is not one of :data:`PRECISIONS`.
    """
    if type(controller) is MotorAwareController:
        return CMotorAwareController(controller.inner, controller.tau, controller.torque, precision=precision)
    kind = _KIND_OF.get(type(controller))
    if kind is None:
        raise TypeError(
            "c_controller: the C backend exists for SnapController, MellingerController, LeeController "
            "and MotorAwareController around one of them, "
            f"got {type(controller).__name__}"
        )
    if precision not in PRECISIONS:
        raise ValueError(f"precision must be one of {', '.join(PRECISIONS)}, got {precision!r}")
    cls = _C_CLASS[kind]
    new = cls.__new__(cls)
    new.__dict__.update(controller.__dict__)
    new._init_c(precision)
    return new
