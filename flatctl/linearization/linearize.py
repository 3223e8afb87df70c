"""Linearized closed loops as python-control ``StateSpace`` objects, and their loop margins.

:func:`linearize` linearizes plant + controller (rotor limits inactive) about an
:class:`OperatingPoint` (hover, or one instant of a trajectory such as the helix) by
automatic differentiation of the CasADi closed loop of :mod:`flatctl.linearization.closed_loop`
(numerically exact: no finite differences).  Two loops come out:

* **continuous** — the controller evaluated continuously (the Snap controller's memory p,
  p' becomes two states with p'' = p''_des);
* **sampled** — the paper's implementation: the controller runs every Delta t (10 ms) and its
  command is held (zero-order hold).  The plant linearization is discretized exactly by
  python-control (``sample_system(..., method="zoh")``) and closed with the sampled law
  (the Snap controller's p <- p + p' Delta t + p'' Delta t^2 / 2, ...).

Both are ``control.StateSpace`` objects whose inputs are additive injections at every
loop-breaking point (:class:`~flatctl.linearization.closed_loop.BreakPoint`) and whose outputs are the
error states followed by the signals computed at the breaking points.  Loop margins
(gain, phase, delay) are computed by ``control.stability_margins`` on the loop transfer
function with the loop broken at one channel and every other loop closed.

On a trajectory the linearization is the frozen-time Jacobian of the error dynamics at that
instant; ``ClosedLoop.forcing`` is the error derivative at zero error (zero when the law
realizes the reference exactly; the printed Mellinger law lacks the reference torque, so its
forcing is ``-J^-1 tau_T``-like on the helix).
"""

from __future__ import annotations

import math
import warnings
from collections.abc import Sequence
from dataclasses import dataclass, field

import control
import numpy as np
from scipy.optimize import brentq

from ..controllers.specs import LeeSpec, MellingerSpec, SnapSpec
from ..trajectories.flat_output import FlatOutput, Trajectory
from ..vehicle.params import QuadParams
from .closed_loop import BreakPoint, ClosedLoopModel, closed_loop_model, gain_vector, reference_vector

__all__ = [
    "ClosedLoop",
    "LoopMargins",
    "OperatingPoint",
    "TimeScales",
    "linearize",
    "minimal_realization",
    "time_scales",
]


@dataclass(frozen=True, eq=False)
class OperatingPoint:
    """A reference instant to linearize about.

    Attributes
    ----------
    reference : FlatOutput
        Flat outputs at one instant (shape ()).
    label : str
        For reports (e.g. ``"hover"``, ``"helix w=1, t=5 s"``).
    """

    reference: FlatOutput
    label: str = "operating point"

    def __post_init__(self) -> None:
        if not isinstance(self.reference, FlatOutput) or self.reference.shape != ():
            raise ValueError("OperatingPoint.reference must be a FlatOutput of one instant (shape ())")
        self.reference.check_finite("OperatingPoint.reference")

    @classmethod
    def hover(cls, position=(0.0, 0.0, 0.0), psi: float = 0.0) -> OperatingPoint:
        """Hover at ``position`` [m] with yaw ``psi`` [rad] (an equilibrium)."""
        return cls(FlatOutput.hover(np.asarray(position, dtype=float), psi), "hover")

    @classmethod
    def on(cls, trajectory: Trajectory, t: float, label: str | None = None) -> OperatingPoint:
        """The instant ``t`` [s] of a single (unbatched) trajectory."""
        if trajectory.batch_shape != ():
            raise ValueError("OperatingPoint.on: need a single trajectory (batch_shape ())")
        if not math.isfinite(t):
            raise ValueError(f"OperatingPoint.on: t must be finite [s], got {t!r}")
        fo = trajectory.flat_output(np.array([float(t)]))[0]
        return cls(fo, label or f"{type(trajectory).__name__} at t = {t:g} s")


@dataclass(frozen=True)
class LoopMargins:
    """Classical margins of one loop broken at one channel (all other loops closed).

    Attributes
    ----------
    channel : str
        Where the loop is broken (e.g. ``"torque_x"``: body-x torque; ``"force_x"``: world-x
        desired force).
    sampled : bool
        True: the sampled (10 ms zero-order hold) loop; False: the continuous one.
    gain_margin_up : float
        Factor by which the loop gain may grow before instability [-] (inf: no limit).
    gain_margin_down : float
        Factor down to which the loop gain may shrink (< 1; 0: no limit) [-].  Cascades with
        integrators are conditionally stable and have both.
    phase_margin : float
        Smallest phase margin over the gain crossovers [deg].
    gain_crossover : float
        Gain-crossover frequency of that phase margin [rad/s].
    delay_margin : float
        Smallest extra loop delay that destabilizes, min over crossovers of PM_i / w_i [s].
    closed_loop_stable : bool
        The loop closed at this channel (the nominal closed loop) is stable.
    """

    channel: str
    sampled: bool
    gain_margin_up: float
    gain_margin_down: float
    phase_margin: float
    gain_crossover: float
    delay_margin: float
    closed_loop_stable: bool

    @property
    def gain_margin_up_db(self) -> float:
        return 20 * math.log10(self.gain_margin_up) if self.gain_margin_up > 0 else -math.inf

    @property
    def gain_margin_down_db(self) -> float:
        return 20 * math.log10(self.gain_margin_down) if self.gain_margin_down > 0 else -math.inf


def minimal_realization(sys: control.StateSpace, tol: float = 1e-10) -> control.StateSpace:
    """Controllable and observable part of a SISO/MIMO ``StateSpace`` (same transfer function).

    Orthogonal Krylov bases of the controllable subspace of (A, B), then of the observable
    subspace of the result (python-control's ``minreal`` needs slycot, which flatctl does not
    require).

    Parameters
    ----------
    sys : control.StateSpace
        A continuous or sampled model.
    tol : float
        Relative rank tolerance [-].

    Returns
    -------
    control.StateSpace
        The minimal realization, with the same time base.
    """
    A, B, C, D = (np.asarray(M, dtype=float) for M in (sys.A, sys.B, sys.C, sys.D))

    def krylov(A, B):
        n = A.shape[0]
        scale = max(1.0, np.linalg.norm(A, 2))
        V = np.zeros((n, 0))
        block = B
        for _ in range(n):
            M = np.hstack([V, block])
            if M.shape[1] == 0:
                break
            U, s, _ = np.linalg.svd(M, full_matrices=False)
            rank = int(np.sum(s > tol * max(1.0, s[0] if s.size else 1.0)))
            if rank <= V.shape[1]:
                break
            V = U[:, :rank]
            block = A @ V / scale
        return V

    V = krylov(A, B)
    A1, B1, C1 = V.T @ A @ V, V.T @ B, C @ V
    U = krylov(A1.T, C1.T)
    A2, B2, C2 = U.T @ A1 @ U, U.T @ B1, C1 @ U
    return control.ss(A2, B2, C2, D, sys.dt)


@dataclass(frozen=True)
class TimeScales:
    """Time-scale separation of a cascade's design loops (from the placed gains).

    Attributes
    ----------
    attitude_rate : float
        Slowest decay rate of the attitude design loop, min |Re lambda| [1/s].
    position_rate : float
        Fastest decay rate of the position design loop, max |Re lambda| [1/s].
    separation : float
        attitude_rate / position_rate [-]: > 1 when every attitude mode is faster than every
        position mode (the premise of designing the two loops separately).
    """

    attitude_rate: float
    position_rate: float
    separation: float


def time_scales(spec, params: QuadParams = QuadParams()) -> TimeScales:
    """Time-scale separation of a Mellinger or Lee spec's realized design loops.

    Parameters
    ----------
    spec : MellingerSpec or LeeSpec
        A cascaded controller.
    params : QuadParams
        The vehicle the gains are placed for.

    Returns
    -------
    TimeScales
        The slowest attitude rate [1/s], the fastest position rate [1/s] and their ratio [-].

    Raises
    ------
    TypeError
        For a controller that is not a cascade.
    """
    if not isinstance(spec, (MellingerSpec, LeeSpec)):
        raise TypeError(f"time_scales: only cascaded controllers (MellingerSpec, LeeSpec), got {type(spec).__name__}")
    designs = spec.gains(params).designs
    pos = np.array(designs[0].realized)
    att = np.concatenate([np.array(d.realized) for d in designs[1:]])
    a = float(np.min(np.abs(att.real)))
    p = float(np.max(np.abs(pos.real)))
    return TimeScales(a, p, a / p)


@dataclass(frozen=True, eq=False)
class ClosedLoop:
    """The linearized closed loop of one controller configuration at one operating point.

    Attributes
    ----------
    spec : MellingerSpec, LeeSpec or SnapSpec
    params : QuadParams
    at : OperatingPoint
    dt : float
        Control period of the sampled loop [s].
    state_names : tuple of str
        Error states (see :mod:`flatctl.linearization.closed_loop`).
    channel_names : tuple of str
        Injection inputs / computed-signal outputs at the loop-breaking points.
    continuous : control.StateSpace
        Continuous closed loop: inputs = injections, outputs = states then signals.
    sampled : control.StateSpace
        The sampled (zero-order hold, ``dt``) closed loop, same inputs and outputs.
    forcing : ndarray, shape (n_states,)
        Continuous error derivative at zero error [unit of each error state per second]
        (nonzero where the law does not realize the reference exactly).
    open_loops : tuple of BreakPoint
        Loops held open at their operating value (empty: the closed loop).
    """

    spec: object
    params: QuadParams
    at: OperatingPoint
    dt: float
    state_names: tuple[str, ...]
    channel_names: tuple[str, ...]
    continuous: control.StateSpace
    sampled: control.StateSpace
    forcing: np.ndarray
    open_loops: tuple[BreakPoint, ...] = ()
    _model: ClosedLoopModel = field(default=None, repr=False)
    _ref: np.ndarray = field(default=None, repr=False)
    _K: np.ndarray = field(default=None, repr=False)

    @property
    def eigenvalues(self) -> np.ndarray:
        """Eigenvalues of the continuous closed loop [1/s], sorted by real part."""
        return _sorted(np.linalg.eigvals(self.continuous.A))

    @property
    def sampled_eigenvalues(self) -> np.ndarray:
        """Eigenvalues z of the sampled closed loop [-] (stable: |z| < 1)."""
        z = np.linalg.eigvals(self.sampled.A)
        return z[np.lexsort((z.imag, -np.abs(z)))]

    @property
    def sampled_eigenvalues_s(self) -> np.ndarray:
        """Sampled eigenvalues mapped to s = log(z) / dt [1/s] (z = 0 maps to -inf)."""
        z = self.sampled_eigenvalues
        with np.errstate(divide="ignore"):
            return _sorted(np.log(z.astype(complex)) / self.dt)

    @property
    def max_real(self) -> float:
        """Largest real part of the continuous eigenvalues [1/s] (stable: < 0)."""
        return float(np.max(self.eigenvalues.real))

    @property
    def spectral_radius(self) -> float:
        """Largest |z| of the sampled eigenvalues [-] (stable: < 1)."""
        return float(np.max(np.abs(self.sampled_eigenvalues)))

    def delayed(self, steps: int) -> np.ndarray:
        """State matrix of the sampled closed loop when the controller reads the state ``steps``
        control periods late (a measurement delay, :class:`~flatctl.vehicle.sensing.Sensing`).

        With the zero-order-hold plant ``x_k+1 = Phi x_k + Gam u_k`` and the sampled law
        ``u_k = K_x x_k-d + K_m m_k``, ``m_k+1 = M_x x_k-d + M_m m_k`` (m: the Snap memory), the
        state ``(x_k, x_k-1, ..., x_k-d, m_k)`` evolves linearly; ``steps = 0`` is :attr:`sampled`'s
        ``A``.  The reference's own shift over the delay is a forcing, not part of the loop.

        Parameters
        ----------
        steps : int
            Delay d >= 0 [control periods].

        Returns
        -------
        ndarray, shape (n_x (d + 1) + n_m, n_x (d + 1) + n_m)
            The delayed loop's state matrix [-] (stable iff every |eigenvalue| < 1).
        """
        if isinstance(steps, bool) or not isinstance(steps, (int, np.integer)) or steps < 0:
            raise ValueError(f"ClosedLoop.delayed: steps must be an integer >= 0 control periods, got {steps!r}")
        d = int(steps)
        m = self._model
        j = m.jacobians(self._ref, self._K, _cut_vector(m, self.open_loops), True)
        nx, nm = m.n_x, m.n_m
        plant = control.ss(j["A_p"], j["B_p"], np.eye(nx), np.zeros((nx, 4)))
        disc = control.sample_system(plant, self.dt, method="zoh")
        Phi, Gam = np.asarray(disc.A), np.asarray(disc.B)
        n, late = nx * (d + 1) + nm, slice(nx * d, nx * (d + 1))
        A = np.zeros((n, n))
        A[:nx, :nx] = Phi
        A[:nx, late] += Gam @ j["K_x"]
        A[:nx, nx * (d + 1) :] = Gam @ j["K_m"]
        for i in range(d):
            A[nx * (i + 1) : nx * (i + 2), nx * i : nx * (i + 1)] = np.eye(nx)
        A[nx * (d + 1) :, late] = j["M_x"]
        A[nx * (d + 1) :, nx * (d + 1) :] = j["M_m"]
        return A

    def delayed_spectral_radius(self, steps: int) -> float:
        """Largest |z| of :meth:`delayed` [-] (the sampled loop with a ``steps``-period measurement
        delay is stable iff < 1; ``steps = 0``: :attr:`spectral_radius`)."""
        return float(np.max(np.abs(np.linalg.eigvals(self.delayed(steps)))))

    def static_compliance(self, axis: int = 0) -> float:
        """Steady position error per unit constant unmodelled acceleration along world ``axis``
        [m / (m/s^2) = s^2] of the continuous loop (every loop closed).

        A constant acceleration a_d the controller does not model (drag, a wrong mass, a force)
        adds ``a_d`` to the velocity-error derivative; the steady state of ``x' = A x + e_v a_d``
        is ``x = -A^-1 e_v a_d``, whose position-error entry is returned.  Neither law has integral
        action, so it is finite: Snap, whose acceleration and jerk feedback are its memory's (the
        model's), not the vehicle's, k_2 / k_0; a cascade 1 / k_p (plant gains) or m / k_p (monic).
        """
        A = np.asarray(self.continuous.A)
        b = np.zeros(A.shape[0])
        b[self.state_names.index(f"dv_{'xyz'[axis]}")] = 1.0
        return float(-np.linalg.solve(A, b)[self.state_names.index(f"dr_{'xyz'[axis]}")])

    def _channel_index(self, break_point: BreakPoint, channel: int) -> int:
        if not isinstance(break_point, BreakPoint):
            raise TypeError(f"break_point must be a BreakPoint, got {break_point!r}")
        if break_point not in self._model.breaks:
            allowed = ", ".join(b.name for b in self._model.breaks)
            raise ValueError(f"{self._model.kind} has no break point {break_point.name}; allowed: {allowed}")
        if not (0 <= channel < break_point.size):
            raise ValueError(f"channel must be in [0, {break_point.size - 1}] for {break_point.name}, got {channel}")
        return self._model.channels.index((break_point, channel))

    def loop(
        self, break_point: BreakPoint, channel: int = 0, sampled: bool = False, minimal: bool = True
    ) -> control.StateSpace:
        """Loop transfer function L at one channel (negative-feedback convention, 1 + L = 0).

        The loop is cut at the channel: the injection ``d`` replaces the signal, every other
        loop stays closed, and ``L = -(computed signal / d)``.
        """
        k = self._channel_index(break_point, channel)
        cut = _cut_vector(self._model, self.open_loops)
        cut[k] = 1.0
        ss = _assemble(self._model, self._ref, self._K, cut, sampled, self.dt)
        nz = len(self.state_names)
        L = control.ss(ss.A, ss.B[:, [k]], -ss.C[[nz + k], :], -ss.D[[nz + k]][:, [k]], ss.dt)
        return minimal_realization(L) if minimal else L

    def margins(
        self, break_point: BreakPoint, channel: int = 0, sampled: bool = False, n_frequencies: int = 1500
    ) -> LoopMargins:
        """Gain, phase and delay margins of the loop broken at one channel.

        ``control.stability_margins`` runs on the loop's exact frequency response (a python-control
        ``FRD`` sampled at ``n_frequencies`` log-spaced points from 1e-3 rad/s to 1e4 rad/s, or to
        the Nyquist frequency pi / dt for the sampled loop); each crossover it finds is then refined
        to machine precision on the state-space response.  (Its polynomial method, which converts
        the loop to a transfer function, loses accuracy on the 12-14-state loops of a trajectory
        instant.)  Phase crossings with |L| beyond 1e6 or below 1e-6 — the rounding of the loop's
        integrators at s = 0 (z = 1) and of its roll-off — are ignored.
        """
        L = self.loop(break_point, channel, sampled)
        name = break_point.channel_names[channel]
        stable = (self.spectral_radius < 1.0) if sampled else (self.max_real < 0.0)
        if L.nstates == 0:
            return LoopMargins(name, sampled, math.inf, 0.0, math.inf, math.nan, math.inf, stable)
        w_hi = 0.9999 * math.pi / self.dt if sampled else 1e4
        w = np.geomspace(1e-3, w_hi, int(n_frequencies))
        with warnings.catch_warnings():  # python-control's notes on FRD interpolation
            warnings.simplefilter("ignore")
            _gm, _pm, _sm, wpc, wgc, _wms = control.stability_margins(control.frd(L, w), returnall=True)

        def resp(x: float) -> complex:
            return complex(np.asarray(L(np.exp(1j * x * self.dt) if sampled else 1j * x)).ravel()[0])

        def refine(f, x0: float) -> float:
            lo, hi = x0 / 1.02, min(x0 * 1.02, w_hi)
            try:
                return float(brentq(f, lo, hi, xtol=1e-14 * x0, rtol=4 * np.finfo(float).eps, maxiter=200))
            except ValueError:  # no sign change in the bracket: keep the interpolated crossover
                return float(x0)

        gms, pms, wcs = [], [], []
        for x in np.atleast_1d(np.asarray(wpc, dtype=float)):
            if np.isfinite(x) and x > 0:
                x = refine(lambda v: resp(v).imag, x)
                h = resp(x)
                if h.real < 0:
                    gms.append(1.0 / abs(h))
        for x in np.atleast_1d(np.asarray(wgc, dtype=float)):
            if np.isfinite(x) and x > 0:
                x = refine(lambda v: abs(resp(v)) - 1.0, x)
                ph = math.degrees(np.angle(resp(x)))  # in (-180, 180]
                pms.append(ph + 180.0 if ph <= 0 else ph - 180.0)
                wcs.append(x)
        gm = np.array([g for g in gms if GM_FLOOR < g < 1.0 / GM_FLOOR])
        up = float(gm[gm > 1].min()) if np.any(gm > 1) else math.inf
        down = float(gm[gm < 1].max()) if np.any(gm < 1) else 0.0
        if not pms:
            return LoopMargins(name, sampled, up, down, math.inf, math.nan, math.inf, stable)
        pm, wc = np.array(pms), np.array(wcs)
        i = int(np.argmin(pm))
        delays = np.where(pm > 0, np.radians(pm) / wc, 0.0)
        return LoopMargins(name, sampled, up, down, float(pm[i]), float(wc[i]), float(delays.min()), stable)

    def position_tracking(self, axis: int = 0) -> control.StateSpace:
        """Continuous closed-loop transfer T(s) from a step of the reference position (world
        ``axis``) to the position, every loop closed, the step not fed forward.

        Shifting r_T by a is shifting r by -a (every law reads r - r_T; the Snap memory does not
        depend on position), so with e = r - r_T the position is y = a + e, e(0) = -a, and
        ``T(s) = 1 + s C (sI - A)^-1 (-e_x) = -C A (sI - A)^-1 e_x`` with e_x the unit initial
        error of ``dr_<axis>`` and C its output row: the state-space (A, e_x, -C A, 0), T(0) = 1
        for a stable loop.
        """
        name = f"dr_{'xyz'[axis]}"
        A = np.asarray(self.continuous.A)
        i = self.state_names.index(name)
        e = np.zeros((A.shape[0], 1))
        e[i, 0] = 1.0
        C = np.zeros((1, A.shape[0]))
        C[0, i] = 1.0
        return control.ss(A, e, -C @ A, np.zeros((1, 1)))

    def position_bandwidth(self, axis: int = 0) -> float:
        """Closed-loop position bandwidth [rad/s]: the smallest w where |T(j w)| of
        :meth:`position_tracking` falls to 1/sqrt(2) of T(0) = 1 (-3 dB); nan for an unstable loop.

        Found on a log grid (1e-3 ... 1e4 rad/s, 4000 points) and refined to machine precision
        (Brent) on the state-space response (``control.bandwidth`` stops at a coarse tolerance).
        """
        if not self.max_real < 0:
            return math.nan
        T = self.position_tracking(axis)
        A, B, C = np.asarray(T.A), np.asarray(T.B), np.asarray(T.C)
        eye = np.eye(A.shape[0])

        def gain(w: float) -> float:
            return float(abs((C @ np.linalg.solve(1j * w * eye - A, B))[0, 0]))

        level = gain(0.0) / math.sqrt(2.0)
        w = np.geomspace(1e-3, 1e4, 4000)
        below = np.flatnonzero([gain(x) < level for x in w])
        if below.size == 0:
            return math.inf
        k = int(below[0])
        if k == 0:
            return float(w[0])
        return float(brentq(lambda x: gain(x) - level, w[k - 1], w[k], xtol=1e-14 * w[k], rtol=4 * np.finfo(float).eps))

    def initial_response(
        self, initial_error: dict[str, float], duration: float, sampled: bool = False, n: int = 1001
    ) -> control.TimeResponseData:
        """Free response of the linear loop from an initial error (e.g. ``{"dr_x": 0.1}``).

        With a memoryless law, the response from ``dr_x = -a`` is the response to a step of
        ``a`` in the reference position (``r - r_T`` starts at ``-a``), so this also gives step
        responses.
        """
        x0 = np.zeros(len(self.state_names))
        for name, value in initial_error.items():
            if name not in self.state_names:
                raise ValueError(f"unknown state {name!r}; states: {', '.join(self.state_names)}")
            x0[self.state_names.index(name)] = float(value)
        if not (math.isfinite(duration) and duration > 0):
            raise ValueError(f"duration must be finite and > 0 s, got {duration!r}")
        sys = self.sampled if sampled else self.continuous
        if sampled:
            T = np.arange(int(round(duration / self.dt)) + 1) * self.dt
        else:
            T = np.linspace(0.0, duration, n)
        return control.initial_response(sys, T, x0)


#: Gain margins outside (GM_FLOOR, 1 / GM_FLOOR) are numerical artifacts (see ClosedLoop.margins).
GM_FLOOR = 1e-6


def _cut_vector(model: ClosedLoopModel, open_loops: Sequence[BreakPoint]) -> np.ndarray:
    cut = np.zeros(model.n_d)
    for bp in open_loops:
        if not isinstance(bp, BreakPoint):
            raise TypeError(f"open_loops must hold BreakPoint members, got {bp!r}")
        if bp not in model.breaks:
            allowed = ", ".join(b.name for b in model.breaks)
            raise ValueError(f"{model.kind} has no break point {bp.name}; allowed: {allowed}")
        k = model.channels.index((bp, 0))
        cut[k : k + bp.size] = 1.0
    return cut


def _sorted(ev: np.ndarray) -> np.ndarray:
    return ev[np.lexsort((ev.imag, ev.real))]


def _assemble(
    model: ClosedLoopModel, ref: np.ndarray, K: np.ndarray, cut: np.ndarray, sampled: bool, dt: float
) -> control.StateSpace:
    j = model.jacobians(ref, K, cut, sampled)
    nx, nm, nd = model.n_x, model.n_m, model.n_d
    nz = nx + nm
    if sampled:
        plant = control.ss(j["A_p"], j["B_p"], np.eye(nx), np.zeros((nx, 4)))
        disc = control.sample_system(plant, dt, method="zoh")
        Phi, Gam = np.asarray(disc.A), np.asarray(disc.B)
    else:
        Phi, Gam = j["A_p"], j["B_p"]
    A = np.zeros((nz, nz))
    A[:nx, :nx] = Phi + Gam @ j["K_x"]
    A[:nx, nx:] = Gam @ j["K_m"]
    A[nx:, :nx] = j["M_x"]
    A[nx:, nx:] = j["M_m"]
    B = np.vstack([Gam @ j["K_d"], j["M_d"]])
    C = np.vstack([np.eye(nz), np.hstack([j["S_x"], j["S_m"]])])
    D = np.vstack([np.zeros((nz, nd)), j["S_d"]])
    return control.ss(A, B, C, D, dt if sampled else 0)


def linearize(
    spec,
    params: QuadParams = QuadParams(),
    at: OperatingPoint | None = None,
    dt: float = 0.01,
    gains=None,
    open_loops: Sequence[BreakPoint] = (),
) -> ClosedLoop:
    """Linearize plant + controller about an operating point (continuous and sampled loops).

    Parameters
    ----------
    spec : MellingerSpec, LeeSpec or SnapSpec
        Controller configuration (poles, gain convention, law).
    params : QuadParams
        Vehicle model (plant and controller).
    at : OperatingPoint, optional
        Default: hover at the origin with yaw 0.
    dt : float
        Control period of the sampled loop [s] (the paper's 10 ms).
    gains : optional
        Gains to use instead of ``spec.gains(params)`` (same type).
    open_loops : sequence of BreakPoint
        Loops kept open (every channel of each break point cut, its injection the only input):
        e.g. ``(BreakPoint.FORCE,)`` leaves a cascade's attitude loop alone, with the desired
        force held at its operating value.

    Returns
    -------
    ClosedLoop

    Examples
    --------
    >>> from flatctl.controllers.specs import MellingerSpec
    >>> loop = linearize(MellingerSpec(attitude_poles=(-20, -20)))
    >>> bool(loop.max_real < 0)
    True
    """
    if not isinstance(spec, (MellingerSpec, LeeSpec, SnapSpec)):
        raise TypeError(f"linearize: spec must be a MellingerSpec, LeeSpec or SnapSpec, got {type(spec).__name__}")
    at = OperatingPoint.hover() if at is None else at
    if not isinstance(at, OperatingPoint):
        raise TypeError(f"linearize: at must be an OperatingPoint, got {type(at).__name__}")
    model = closed_loop_model(spec, params, dt)
    ref = reference_vector(at.reference)
    K = gain_vector(spec.gains(params) if gains is None else gains)
    cut = _cut_vector(model, tuple(open_loops))
    cont = _assemble(model, ref, K, cut, False, dt)
    samp = _assemble(model, ref, K, cut, True, dt)
    names = dict(
        states=list(model.state_names),
        inputs=[f"d_{c}" for c in model.channel_names],
        outputs=list(model.state_names) + list(model.channel_names),
    )
    cont = control.ss(cont.A, cont.B, cont.C, cont.D, **names)
    samp = control.ss(samp.A, samp.B, samp.C, samp.D, dt, **names)
    j = model.jacobians(ref, K, cut, False)
    forcing = np.concatenate([j["f0"], j["m0"]])
    return ClosedLoop(
        spec,
        params,
        at,
        float(dt),
        model.state_names,
        model.channel_names,
        cont,
        samp,
        forcing,
        tuple(open_loops),
        model,
        ref,
        K,
    )
