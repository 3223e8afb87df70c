"""Wind: a constant mean wind plus Dryden turbulence, in the world frame.

The wind velocity ``w(t)`` [m/s, world axes] enters the plant only through the airspeed
``v_air = r_dot - w`` of the aerodynamic model (:mod:`flatctl.vehicle.aero`), as in
RotorPy [3]_; without aerodynamics a wind has no effect and is refused.

Turbulence: the Dryden spectra of MIL-F-8785C [1]_ (also the "MIL-F-8785C" option of
MathWorks' Dryden blocks [2]_), turned from spatial into temporal frequency with Taylor's
frozen-turbulence hypothesis ``omega = Omega V`` at the mean airspeed ``V``.  One-sided power
spectral densities over ``omega >= 0`` [rad/s], each integrating to its variance:

    Phi_u(omega) = sigma_u^2 (2 L_u / (pi V)) / (1 + (L_u omega / V)^2)
    Phi_v(omega) = sigma_v^2 (L_v / (pi V)) (1 + 3 (L_v omega / V)^2) / (1 + (L_v omega / V)^2)^2
    Phi_w(omega) = as Phi_v with L_w, sigma_w

in the low-altitude axes of the specification: ``u`` along the horizontal mean wind (world x
when the mean wind has no horizontal part), ``v = k x u`` horizontal, ``w`` vertical (world z).
:meth:`Dryden.low_altitude` gives the specification's low-altitude intensities and scales
(10 ft <= h <= 1000 ft):

    L_w = h,  L_u = L_v = h / (0.177 + 0.000823 h)^1.2   [ft]
    sigma_w = 0.1 W_20,  sigma_u = sigma_v = sigma_w / (0.177 + 0.000823 h)^0.4

with ``W_20`` the mean wind speed at 20 ft (the specification's light, moderate and severe
turbulence: 15, 30 and 45 kt).  MIL-HDBK-1797 writes the v and w spectra with half length
scales (``2 L_v = L_u``, ``2 L_w = h``); give ``length`` explicitly to use that form.

Sampling (flatctl's choice): each component is the output of its shaping filter
(``G_u(s) = sigma_u sqrt(2T_u) / (1 + T_u s)`` and ``G_v(s) = sigma_v sqrt(T_v) (1 + sqrt(3) T_v s)
/ (1 + T_v s)^2``, ``T = L / V``, driven by unit white noise), discretized *exactly* at the
control period ``h`` (Van Loan's method: state transition ``exp(A h)`` and the covariance of the
noise integrated over the period) and started from the filter's stationary distribution.  The
samples at the control instants are therefore exact samples of the continuous Dryden process
(their spectrum is the Dryden PSD aliased at ``1/h``; below a tenth of the Nyquist frequency the
aliased part is under 1 % for the scales of :meth:`Dryden.low_altitude`), and the wind is held
over each control period.  RotorPy instead drives a Tustin-discretized second-order filter with
uniform noise at an assumed V = 1 m/s, which does not reproduce sigma.

References
----------
.. [1] MIL-F-8785C, "Military Specification: Flying Qualities of Piloted Airplanes", 1980,
   section 3.7 (Dryden form; low-altitude model).
.. [2] MathWorks, Aerospace Blockset, "Dryden Wind Turbulence Model (Continuous)",
   https://mathworks.com/help/aeroblks/drydenwindturbulencemodelcontinuous.html
.. [3] S. Folk et al., RotorPy, ``rotorpy/vehicles/multirotor.py`` (airspeed ``v - wind``) and
   ``rotorpy/wind/dryden_utils.py``, https://github.com/spencerfolk/rotorpy
.. [4] C. F. Van Loan, "Computing integrals involving the matrix exponential", IEEE TAC 23(3), 1978.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from . import _jit

__all__ = ["KNOT", "TURBULENCE_W20", "Dryden", "DrydenDiscrete", "Wind", "WindField"]

FT = 0.3048  # m
#: One knot [m/s].
KNOT = 1852.0 / 3600.0
#: MIL-F-8785C mean wind speed at 20 ft for light, moderate and severe turbulence [m/s].
TURBULENCE_W20 = {"light": 15 * KNOT, "moderate": 30 * KNOT, "severe": 45 * KNOT}


def _vec3(name: str, value: object) -> tuple[float, float, float]:
    arr = np.asarray(value, dtype=float)
    if arr.ndim == 0:
        arr = np.full(3, float(arr))
    if arr.shape != (3,) or not np.all(np.isfinite(arr)):
        raise ValueError(f"{name} must be 3 finite numbers (or one for all three), got {value!r}")
    return (float(arr[0]), float(arr[1]), float(arr[2]))


@dataclass(frozen=True)
class Dryden:
    """Dryden turbulence (MIL-F-8785C form) in the low-altitude wind axes (u, v, w).

    Attributes
    ----------
    sigma : (float, float, float)
        Intensities (sigma_u, sigma_v, sigma_w) [m/s], >= 0 (one number: all three).
    length : (float, float, float)
        Scale lengths (L_u, L_v, L_w) [m], > 0.
    airspeed : float or None
        Mean airspeed V [m/s] of the frozen-turbulence conversion, > 0; None: the speed of
        the mean wind the turbulence belongs to (a vehicle holding station in a steady wind).
    """

    sigma: tuple[float, float, float]
    length: tuple[float, float, float]
    airspeed: float | None = None

    def __post_init__(self) -> None:
        sigma = _vec3("Dryden.sigma [m/s]", self.sigma)
        length = _vec3("Dryden.length [m]", self.length)
        if min(sigma) < 0:
            raise ValueError(f"Dryden.sigma must be >= 0 m/s (allowed range [0, inf)), got {sigma}")
        if min(length) <= 0:
            raise ValueError(f"Dryden.length must be > 0 m (allowed range (0, inf)), got {length}")
        if self.airspeed is not None and not (math.isfinite(self.airspeed) and self.airspeed > 0):
            raise ValueError(
                f"Dryden.airspeed must be finite and > 0 m/s (allowed range (0, inf)), got {self.airspeed!r}"
            )
        object.__setattr__(self, "sigma", sigma)
        object.__setattr__(self, "length", length)

    @classmethod
    def low_altitude(cls, w20: float, altitude: float = 10 * FT, airspeed: float | None = None) -> Dryden:
        """MIL-F-8785C low-altitude turbulence for a mean wind ``w20`` [m/s] at 20 ft.

        Parameters
        ----------
        w20 : float
            Wind speed at 20 ft (6.096 m) [m/s], >= 0 (``TURBULENCE_W20`` has the
            specification's light, moderate and severe levels).
        altitude : float
            Height above ground h [m], within the model's 10-1000 ft (3.048-304.8 m);
            default its lowest, 3.048 m (a small multirotor flies lower still).
        airspeed : float or None
            See :attr:`airspeed`.
        """
        if not (math.isfinite(w20) and w20 >= 0):
            raise ValueError(f"w20 must be finite and >= 0 m/s (allowed range [0, inf)), got {w20!r}")
        if not (10 * FT * (1 - 1e-12) <= altitude <= 1000 * FT * (1 + 1e-12)):
            raise ValueError(
                f"altitude must lie in the low-altitude model's range [3.048, 304.8] m (10-1000 ft), got {altitude!r}"
            )
        h = altitude / FT
        c = 0.177 + 0.000823 * h
        L_uv = h / c**1.2 * FT
        sigma_w = 0.1 * w20
        sigma_uv = sigma_w / c**0.4
        return cls((sigma_uv, sigma_uv, sigma_w), (L_uv, L_uv, h * FT), airspeed)

    @property
    def active(self) -> bool:
        return max(self.sigma) > 0

    def psd(self, omega: np.ndarray, V: float) -> np.ndarray:
        """One-sided PSDs (Phi_u, Phi_v, Phi_w) at ``omega`` [rad/s], shape (3, ...) [(m/s)^2 s/rad]."""
        omega = np.asarray(omega, dtype=float)
        out = []
        for i, (s, L) in enumerate(zip(self.sigma, self.length, strict=True)):
            x = (L * omega / V) ** 2
            if i == 0:
                out.append(s**2 * (2 * L / (math.pi * V)) / (1 + x))
            else:
                out.append(s**2 * (L / (math.pi * V)) * (1 + 3 * x) / (1 + x) ** 2)
        return np.stack(out)

    def psd_hz(self, f: np.ndarray, V: float) -> np.ndarray:
        """One-sided PSDs over frequency ``f`` [Hz], shape (3, ...) [(m/s)^2/Hz] (what Welch estimates)."""
        return 2 * math.pi * self.psd(2 * math.pi * np.asarray(f, dtype=float), V)

    def discrete(self, V: float, h: float) -> DrydenDiscrete:
        """The exact discretization at sampling period ``h`` [s] (see the module docstring)."""
        from scipy.linalg import expm, solve_continuous_lyapunov

        if not (math.isfinite(V) and V > 0):
            raise ValueError(f"Dryden turbulence needs a mean airspeed V > 0 m/s, got {V!r}")
        A = np.zeros((5, 5))
        B = np.zeros((5, 3))
        C = np.zeros((3, 5))
        # u: first order, G_u = sigma sqrt(2T) / (1 + T s)
        s, L = self.sigma[0], self.length[0]
        T = L / V
        A[0, 0] = -1 / T
        B[0, 0] = 1.0
        C[0, 0] = s * math.sqrt(2 * T) / T
        # v, w: G = sigma sqrt(T) (1 + sqrt3 T s) / (1 + T s)^2, controllable canonical form
        for j, k in ((1, 1), (2, 3)):
            s, L = self.sigma[j], self.length[j]
            T = L / V
            A[k, k + 1] = 1.0
            A[k + 1, k] = -1 / T**2
            A[k + 1, k + 1] = -2 / T
            B[k + 1, j] = 1.0
            K = s * T**-1.5
            C[j, k] = K
            C[j, k + 1] = K * math.sqrt(3) * T
        BBt = B @ B.T
        # Van Loan: expm([[-A, B B^T], [0, A^T]] h) = [[., F12], [0, F22]]; Ad = F22^T, Qd = F22^T F12
        M = np.zeros((10, 10))
        M[:5, :5] = -A
        M[:5, 5:] = BBt
        M[5:, 5:] = A.T
        F = expm(M * h)
        Ad = F[5:, 5:].T
        Qd = Ad @ F[:5, 5:]
        P = solve_continuous_lyapunov(A, -BBt)
        return DrydenDiscrete(Ad, _sqrtm_psd(Qd), C, _sqrtm_psd(P))


def _sqrtm_psd(S: np.ndarray) -> np.ndarray:
    """A square root F of a symmetric positive semidefinite S (F F^T = S), robust to rank loss."""
    S = 0.5 * (S + S.T)
    w, V = np.linalg.eigh(S)
    return V * np.sqrt(np.clip(w, 0.0, None))


@dataclass(frozen=True, eq=False)
class DrydenDiscrete:
    """Exact discrete-time Dryden filter: ``x_{k+1} = Ad x_k + Qd^(1/2) e_k``, ``y_k = C x_k`` (wind axes).

    ``x_0 = P^(1/2) e_0`` with P the stationary covariance, e_k standard normal (5,).
    """

    Ad: np.ndarray
    Qd_sqrt: np.ndarray
    C: np.ndarray
    P_sqrt: np.ndarray


@dataclass(frozen=True)
class Wind:
    """The wind a vehicle flies in: constant mean plus optional Dryden turbulence.

    Attributes
    ----------
    mean : (float, float, float)
        Mean wind velocity, world frame [m/s] (the air's velocity, i.e. the direction it
        blows *to*).
    turbulence : Dryden or None
        Turbulence in the low-altitude axes of the mean wind (see the module docstring).
    """

    mean: tuple[float, float, float] = (0.0, 0.0, 0.0)
    turbulence: Dryden | None = None

    def __post_init__(self) -> None:
        object.__setattr__(self, "mean", _vec3("Wind.mean [m/s]", self.mean))
        if self.turbulence is not None and not isinstance(self.turbulence, Dryden):
            raise TypeError(f"Wind.turbulence must be a Dryden or None, got {self.turbulence!r}")
        if self.turbulent and not self.airspeed > 0:
            raise ValueError(
                "Wind.turbulence needs a mean airspeed V > 0 for the frozen-turbulence conversion: "
                "give a mean wind or Dryden.airspeed"
            )

    @property
    def turbulent(self) -> bool:
        return self.turbulence is not None and self.turbulence.active

    @property
    def active(self) -> bool:
        """False for a calm, turbulence-free wind (no effect)."""
        return any(c != 0.0 for c in self.mean) or self.turbulent

    @property
    def airspeed(self) -> float:
        """V [m/s] of the turbulence: Dryden.airspeed, or the mean wind speed."""
        if self.turbulence is not None and self.turbulence.airspeed is not None:
            return self.turbulence.airspeed
        return float(np.linalg.norm(self.mean))

    def axes(self) -> np.ndarray:
        """Columns e_u, e_v, e_w of the turbulence axes in the world frame, shape (3, 3)."""
        e_u = np.array([self.mean[0], self.mean[1], 0.0])
        n = np.linalg.norm(e_u)
        e_u = e_u / n if n > 0 else np.array([1.0, 0.0, 0.0])
        e_w = np.array([0.0, 0.0, 1.0])
        return np.stack([e_u, np.cross(e_w, e_u), e_w], axis=1)

    def describe(self) -> str:
        text = f"wind {self.mean[0]:g}, {self.mean[1]:g}, {self.mean[2]:g} m/s (world)"
        if self.turbulent:
            t = self.turbulence
            text += (
                f" + Dryden (MIL-F-8785C) sigma_u,v,w = {', '.join(f'{s:.3g}' for s in t.sigma)} m/s, "
                f"L_u,v,w = {', '.join(f'{v:.3g}' for v in t.length)} m, V = {self.airspeed:.3g} m/s"
            )
        return text


class WindField:
    """The wind of N vehicles during one simulation, sampled at the control instants.

    Parameters
    ----------
    winds : sequence of N (Wind or None)
    seeds : sequence of N int
        The vehicles' seeds (turbulence stream :data:`flatctl.noise.STREAM_WIND`).
    h : float
        Control period [s]: the sampling period of the turbulence, held over each period.
    """

    def __init__(self, winds, seeds, h: float) -> None:
        from .noise import STREAM_WIND, NoiseStream

        n = len(winds)
        self.mean = np.array([w.mean if w is not None else (0.0, 0.0, 0.0) for w in winds], dtype=float).reshape(n, 3)
        turbulent = np.array([w is not None and w.turbulent for w in winds], dtype=bool)
        self._idx = np.flatnonzero(turbulent)
        self._noise = NoiseStream(np.asarray(seeds), STREAM_WIND, 5, turbulent) if self._idx.size else None
        self._x = None
        if self._idx.size:
            cache: dict = {}
            Ad, Qs, Cw, Ps = [], [], [], []
            for i in self._idx:
                w = winds[i]
                key = (w.turbulence, w.airspeed, w.axes().tobytes())
                if key not in cache:
                    d = w.turbulence.discrete(w.airspeed, h)
                    cache[key] = (d.Ad, d.Qd_sqrt, w.axes() @ d.C, d.P_sqrt)
                a, q, c, p = cache[key]
                Ad.append(a)
                Qs.append(q)
                Cw.append(c)
                Ps.append(p)
            self._Ad, self._Qs, self._Cw, self._Ps = (np.stack(v) for v in (Ad, Qs, Cw, Ps))

    def next(self) -> np.ndarray:
        """The wind [m/s, world] of every vehicle for the next control period, shape (N, 3)."""
        if self._noise is None:
            return self.mean
        i = self._idx
        e = np.ascontiguousarray(self._noise.next()[i])
        if self._x is None:  # stationary start
            self._x = np.zeros((i.size, 5))
            self._y = np.zeros((i.size, 3))
            _filter_start(self._Ps, e, self._x)
        else:
            _filter_step(self._Ad, self._Qs, e, self._x)
        _filter_output(self._Cw, self._x, self._y)
        out = self.mean.copy()
        out[i] += self._y
        return out


@_jit.njit
def _filter_start(Ps, e, x):
    for n in range(x.shape[0]):
        for a in range(5):
            acc = 0.0
            for b in range(5):
                acc += Ps[n, a, b] * e[n, b]
            x[n, a] = acc


@_jit.njit
def _filter_step(Ad, Qs, e, x):
    """x <- Ad x + Qs e per vehicle (fixed summation order: a batch equals separate runs)."""
    t = np.empty(5)
    for n in range(x.shape[0]):
        for a in range(5):
            acc = 0.0
            for b in range(5):
                acc += Ad[n, a, b] * x[n, b]
            for b in range(5):
                acc += Qs[n, a, b] * e[n, b]
            t[a] = acc
        for a in range(5):
            x[n, a] = t[a]


@_jit.njit
def _filter_output(Cw, x, y):
    for n in range(x.shape[0]):
        for a in range(3):
            acc = 0.0
            for b in range(5):
                acc += Cw[n, a, b] * x[n, b]
            y[n, a] = acc
