"""Control allocation under rotor bounds: torque priority and bounded least squares.

The paper maps the commanded thrust and body torque through the inverse of eq. (rotors)
and clips each squared rotor speed (:class:`~flatctl.vehicle.rotors.Clamp`).  Clipping
one rotor changes thrust *and* torques at once, in a direction nobody chose.  This
module adds the two allocations flight stacks use instead:

* :class:`TorquePriority` keeps roll and pitch torque exactly whenever any rotor set
  within the bounds can, and gives up collective thrust first, then yaw torque
  (lexicographic priorities, closed form for the "+" and "x" layouts);
* :class:`BoundedLeastSquares` ("optimal") minimizes a weighted squared error between
  the requested and realized (thrust, torque) over the rotor box, solved exactly by
  enumerating the active sets of the 4-rotor box.

Every allocator works on the signed squared speeds ``u_i = s_i |s_i|`` with bounds
``[u_min, u_max]`` from :class:`~flatctl.vehicle.params.ParamArrays` (``[0, s_max^2]``,
or ``[-s_max^2, s_max^2]`` for bidirectional rotors; ``s_max`` may be infinite), returns
exactly the request when it is feasible (the same rotor speeds as the clamp), and
reports the realized thrust and torque and, per rotor, whether it sits on a bound of an
infeasible request.

Both rotor layouts (:attr:`~flatctl.vehicle.params.QuadParams.layout`) decouple in the same
coordinates: the pair sums ``a = u_1 + u_3``, ``b = u_2 + u_4`` and the differences within the
pairs ``d_1 = u_3 - u_1``, ``d_2 = u_4 - u_2``.  On the paper's "+" layout (eq. rotors; rotor i on
arm i, arms along +-i_B, +-j_B)

    p = k_F (a + b),  tau_x = k_F L d_2,  tau_y = k_F L d_1,  tau_z = k_M (b - a);

on the "x" layout (arms at 45 degrees, drag signs +, -, +, -; ``derivations/model.py``), with
``l = L / sqrt(2)``,

    p = k_F (a + b),  tau_x = k_F l (d_2 - d_1),  tau_y = k_F l (d_1 + d_2),  tau_z = k_M (a - b).

In both, roll and pitch are set by (d_1, d_2) alone, through an invertible 2 x 2 map, and thrust
and yaw by (a, b) alone (the derivation checks this block structure symbolically for both
layouts).  :class:`TorquePriority` uses only this structure, so its closed form and its
optimality argument hold for either layout; the least squares allocator does not need it.

References
----------
.. [1] El Asslouj and Rastgoftar, eq. (rotors) and section "Stability" (the clamp).
.. [2] M. Bodson, "Evaluation of optimization methods for control allocation", JGCD
   25(4), 2002 (weighted least squares allocation).
.. [3] PX4 Autopilot, multicopter mixer "desaturation": keep roll/pitch, trade thrust
   and yaw (the priority idea; no code taken).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .. import _jit
from .rotors import AllocationKind, Allocator, Clamp, CompiledAllocation, CompiledAllocator

__all__ = ["ALLOCATORS", "BoundedLeastSquares", "Clamp", "TorquePriority"]


# --------------------------------------------------------------------------- helpers
#: Relative rounding tolerance [-] on the rotor box: a rotor this close to a bound (relative
#: to the largest finite |bound| or |u_i|) is put on it; free rotors of a least-squares
#: candidate may leave the box by this much before the candidate is discarded.
BOX_RTOL = 1e-10


@_jit.njit
def _clip(x, lo, hi):
    """min(max(x, lo), hi); returns hi when rounding made lo > hi by an ulp."""
    if x < lo:
        x = lo
    if x > hi:
        x = hi
    return x


@_jit.njit
def _exact_or_flag(n, r, lo, hi, u_req, u, sat):
    """Store the exact request; True when it lies within the bounds (then u = request)."""
    feasible = True
    finite = True
    for i in range(4):
        u_req[n, i] = r[i]
        if not math.isfinite(r[i]):
            finite = False
        if not (lo <= r[i] <= hi):
            feasible = False
    if feasible or not finite:
        # feasible: the exact inverse; non-finite command: passed through like the clamp
        # does, so that the simulator reports a non-finite state
        for i in range(4):
            u[n, i] = r[i]
            sat[n, i] = False
        return True
    return False


@_jit.njit
def _box_tol(r, lo, hi):
    """Rounding tolerance on the box [rad^2/s^2]: BOX_RTOL of the largest finite |bound| or |r_i|."""
    scale = 1.0
    for i in range(4):
        scale = max(scale, abs(r[i]))
    if math.isfinite(lo):
        scale = max(scale, abs(lo))
    if math.isfinite(hi):
        scale = max(scale, abs(hi))
    return BOX_RTOL * scale


@_jit.njit
def _finish(n, lo, hi, tol, k_F, k_M, L, layout, u, p_out, tau_out, sat):
    """Snap rounding residue onto the box, flag rotors on a bound, mix the realized wrench."""
    for i in range(4):
        v = _clip(u[n, i], lo, hi)
        if v - lo <= tol:
            v = lo
        elif hi - v <= tol:
            v = hi
        u[n, i] = v
        sat[n, i] = (v == lo) or (v == hi)
    w = _jit.mixer_of(layout, u[n, 0], u[n, 1], u[n, 2], u[n, 3], k_F, k_M, L)
    p_out[n] = w[0]
    tau_out[n, 0] = w[1]
    tau_out[n, 1] = w[2]
    tau_out[n, 2] = w[3]


# --------------------------------------------------------------------------- torque priority
@_jit.njit
def _torque_priority_kernel(p, tau, k_F, k_M, L, layout, u_min, u_max, yaw_over_thrust, u_req, u, p_out, tau_out, sat):
    for n in range(p.shape[0]):
        lo = u_min[n]
        hi = u_max[n]
        r = _jit.mixer_inverse_of(layout[n], p[n], tau[n, 0], tau[n, 1], tau[n, 2], k_F[n], k_M[n], L[n])
        if _exact_or_flag(n, r, lo, hi, u_req, u, sat):
            w = _jit.mixer_of(layout[n], u[n, 0], u[n, 1], u[n, 2], u[n, 3], k_F[n], k_M[n], L[n])
            p_out[n] = w[0]
            tau_out[n, 0] = w[1]
            tau_out[n, 1] = w[2]
            tau_out[n, 2] = w[3]
            continue
        # roll/pitch: the differences within the pairs {1, 3} and {2, 4} (module docstring)
        d1 = r[2] - r[0]
        d2 = r[3] - r[1]
        span = hi - lo
        c = 1.0
        if abs(d1) > span:
            c = span / abs(d1)
        if abs(d2) > span:
            c = min(c, span / abs(d2))
        d1 *= c  # c < 1 only if no rotor set realizes roll and pitch: keep their ratio
        d2 *= c
        # pair sums a = u1 + u3, b = u2 + u4 that keep both rotors of a pair in the box
        a_lo = 2.0 * lo + abs(d1)
        a_hi = 2.0 * hi - abs(d1)
        b_lo = 2.0 * lo + abs(d2)
        b_hi = 2.0 * hi - abs(d2)
        if a_lo > a_hi:  # |d1| = span up to rounding: the sum is pinned at lo + hi
            a_lo = a_hi = 0.5 * (a_lo + a_hi)
        if b_lo > b_hi:
            b_lo = b_hi = 0.5 * (b_lo + b_hi)
        yaw_req = (r[1] + r[3]) - (r[0] + r[2])  # b - a = tau_z / k_M ("+"), -tau_z / k_M ("x")
        sum_req = r[0] + r[1] + r[2] + r[3]  # a + b = p / k_F
        if yaw_over_thrust:
            # yaw first: closest b - a on its interval, then the closest sum on the segment
            dy = _clip(yaw_req, b_lo - a_hi, b_hi - a_lo)
            a = _clip(0.5 * (sum_req - dy), max(a_lo, b_lo - dy), min(a_hi, b_hi - dy))
            b = a + dy
        else:
            # thrust first: closest a + b, then the closest b - a on the segment
            sm = _clip(sum_req, a_lo + b_lo, a_hi + b_hi)
            dy = _clip(yaw_req, max(sm - 2.0 * a_hi, 2.0 * b_lo - sm), min(sm - 2.0 * a_lo, 2.0 * b_hi - sm))
            a = 0.5 * (sm - dy)
            b = 0.5 * (sm + dy)
        u[n, 0] = 0.5 * (a - d1)
        u[n, 2] = 0.5 * (a + d1)
        u[n, 1] = 0.5 * (b - d2)
        u[n, 3] = 0.5 * (b + d2)
        _finish(n, lo, hi, _box_tol(r, lo, hi), k_F[n], k_M[n], L[n], layout[n], u, p_out, tau_out, sat)


@dataclass(frozen=True)
class TorquePriority(CompiledAllocator):
    """Roll and pitch torque first, then yaw torque, then collective thrust.

    When the exact inverse of eq. (rotors) lies within the rotor bounds it is used
    unchanged.  Otherwise, for either layout (module docstring: roll and pitch depend only on
    the pair differences d_1, d_2, thrust and yaw only on the pair sums a, b):

    1. roll and pitch are realized exactly whenever any rotor set within the bounds
       realizes them (iff ``|u_4 - u_2|`` and ``|u_3 - u_1|`` of the request are at most
       ``u_max - u_min``: a rotor pair can hold a difference d iff |d| <= u_max - u_min);
       if not, (d_1, d_2) are scaled by one factor, which scales (tau_x, tau_y) by it (the
       map between them is linear: the torque direction is kept, as flight stacks do), to
       the largest feasible magnitude;
    2. with roll and pitch fixed, the pair sums ``a = u_1 + u_3``, ``b = u_2 + u_4``
       range over a rectangle; the yaw torque ``+-k_M (b - a)`` is made as close as
       possible to the request, and then, on the segment of rectangle points with that
       yaw, the thrust ``k_F (a + b)`` (``yaw_over_thrust=True``, the default: thrust is
       given up first, then yaw);
       with ``yaw_over_thrust=False`` thrust is matched before yaw.

    Each step is the exact minimizer of its one-dimensional error over an interval, so
    the result is the lexicographic optimum of the priorities.  Closed form, no
    iteration; deterministic.

    Attributes
    ----------
    yaw_over_thrust : bool
        True (default): priorities roll/pitch > yaw > thrust (thrust is given up
        first).  False: roll/pitch > thrust > yaw.
    """

    yaw_over_thrust: bool = True

    def __post_init__(self) -> None:
        if not isinstance(self.yaw_over_thrust, bool):
            raise TypeError(f"TorquePriority.yaw_over_thrust must be a bool, got {self.yaw_over_thrust!r}")

    @property
    def name(self) -> str:  # type: ignore[override]
        return "torque-priority" if self.yaw_over_thrust else "torque-priority-thrust"

    def allocate_into(self, p, tau, params, u_requested, u, p_out, tau_out, saturated) -> None:
        _torque_priority_kernel(
            p,
            tau,
            params.k_F,
            params.k_M,
            params.L,
            params.layout,
            params.u_min,
            params.u_max,
            self.yaw_over_thrust,
            u_requested,
            u,
            p_out,
            tau_out,
            saturated,
        )

    def compiled_allocation(self) -> CompiledAllocation | None:
        """The allocation for the compiled loop (see :meth:`CompiledAllocator.compiled_allocation`).

        Returns
        -------
        CompiledAllocation or None
            :attr:`AllocationKind.TORQUE_PRIORITY` with option ``yaw_over_thrust`` (0/1); None for
            a subclass that overrides ``allocate_into``.
        """
        if type(self).allocate_into is not TorquePriority.allocate_into:
            return None
        return CompiledAllocation(AllocationKind.TORQUE_PRIORITY, np.array([float(self.yaw_over_thrust)]))


# --------------------------------------------------------------------------- least squares
@_jit.njit
def _bls_kernel(p, tau, k_F, k_M, L, layout, m, J_x, J_y, J_z, u_min, u_max, weights, u_req, u, p_out, tau_out, sat):
    M = np.empty((4, 4))
    sc = np.empty(4)
    H = np.empty((4, 4))
    A = np.empty((4, 4))
    rhs = np.empty(4)
    cand = np.empty(4)
    best = np.empty(4)
    state = np.empty(4, dtype=np.int64)
    free = np.empty(4, dtype=np.int64)
    for n in range(p.shape[0]):
        lo = u_min[n]
        hi = u_max[n]
        r = _jit.mixer_inverse_of(layout[n], p[n], tau[n, 0], tau[n, 1], tau[n, 2], k_F[n], k_M[n], L[n])
        if _exact_or_flag(n, r, lo, hi, u_req, u, sat):
            w = _jit.mixer_of(layout[n], u[n, 0], u[n, 1], u[n, 2], u[n, 3], k_F[n], k_M[n], L[n])
            p_out[n] = w[0]
            tau_out[n, 0] = w[1]
            tau_out[n, 1] = w[2]
            tau_out[n, 2] = w[3]
            continue
        # mixer columns from the generated eq. (rotors) of the layout, errors scaled to accelerations
        for j in range(4):
            col = _jit.mixer_of(
                layout[n],
                1.0 if j == 0 else 0.0,
                1.0 if j == 1 else 0.0,
                1.0 if j == 2 else 0.0,
                1.0 if j == 3 else 0.0,
                k_F[n],
                k_M[n],
                L[n],
            )
            for i in range(4):
                M[i, j] = col[i]
        sc[0] = weights[0] / m[n]
        sc[1] = weights[1] / J_x[n]
        sc[2] = weights[2] / J_y[n]
        sc[3] = weights[3] / J_z[n]
        for i in range(4):
            for j in range(4):
                h = 0.0
                for k in range(4):
                    h += M[k, i] * sc[k] * sc[k] * M[k, j]
                H[i, j] = h
        tol = _box_tol(r, lo, hi)
        best_cost = math.inf
        for code in range(1, 81):  # code 0 (all free) is the infeasible exact inverse
            c = code
            skip = False
            nf = 0
            for i in range(4):
                s = c % 3
                c //= 3
                state[i] = s
                if s == 0:
                    free[nf] = i
                    nf += 1
                else:
                    v = lo if s == 1 else hi
                    if not math.isfinite(v):
                        skip = True
                    cand[i] = v
            if skip:
                continue
            # minimize (u - r)^T H (u - r) over the free rotors: H_FF x_F = -H_FB (u_B - r_B)
            for a in range(nf):
                ia = free[a]
                acc = 0.0
                for i in range(4):
                    if state[i] != 0:
                        acc -= H[ia, i] * (cand[i] - r[i])
                rhs[a] = acc
                for b in range(nf):
                    A[a, b] = H[ia, free[b]]
            # Cholesky of the principal submatrix H_FF (positive definite)
            ok = True
            for a in range(nf):
                for b in range(a + 1):
                    s = A[a, b]
                    for k in range(b):
                        s -= A[a, k] * A[b, k]
                    if a == b:
                        if not (s > 0.0):
                            ok = False
                            break
                        A[a, a] = math.sqrt(s)
                    else:
                        A[a, b] = s / A[b, b]
                if not ok:
                    break
            if not ok:
                continue
            for a in range(nf):  # forward: L y = rhs
                s = rhs[a]
                for k in range(a):
                    s -= A[a, k] * rhs[k]
                rhs[a] = s / A[a, a]
            for a in range(nf - 1, -1, -1):  # backward: L^T x = y
                s = rhs[a]
                for k in range(a + 1, nf):
                    s -= A[k, a] * rhs[k]
                rhs[a] = s / A[a, a]
            for a in range(nf):
                ia = free[a]
                v = r[ia] + rhs[a]
                if not (lo - tol <= v <= hi + tol):
                    skip = True
                cand[ia] = _clip(v, lo, hi)
            if skip:
                continue
            cost = 0.0
            for k in range(4):
                e = 0.0
                for i in range(4):
                    e += M[k, i] * (cand[i] - r[i])
                e *= sc[k]
                cost += e * e
            if cost < best_cost:
                best_cost = cost
                for i in range(4):
                    best[i] = cand[i]
        if best_cost == math.inf:  # cannot happen for finite commands; clamp as a guard
            for i in range(4):
                best[i] = _clip(r[i], lo, hi)
        for i in range(4):
            u[n, i] = best[i]
        _finish(n, lo, hi, tol, k_F[n], k_M[n], L[n], layout[n], u, p_out, tau_out, sat)


@dataclass(frozen=True)
class BoundedLeastSquares(CompiledAllocator):
    """The "optimal" allocation: weighted least squares on eq. (rotors) over the rotor box.

    Solves, per vehicle and control step,

        min_u  sum_k (w_k e_k / c_k)^2,  e = M u - (p, tau),  u_min <= u_i <= u_max,

    with M the mixer of eq. (rotors) and c = (m, J_x, J_y, J_z): the errors are weighed
    as the linear [m/s^2] and angular [rad/s^2] accelerations they cause.  When the
    exact inverse is feasible it is returned unchanged (zero error).

    Exact solution (active-set enumeration).  With ``r = M^-1 (p, tau)`` the cost is
    ``(u - r)^T H (u - r)``, ``H = M^T W^2 M`` positive definite (M invertible,
    w > 0), so the problem is strictly convex with a unique minimizer u*.  Give each
    rotor a state free / at u_min / at u_max (3^4 = 81 sets; a state on an infinite
    bound is skipped).  For a set, the candidate fixes the bounded rotors and minimizes
    the cost over the free ones, ``H_FF x_F = -H_FB (u_B - r_B)`` (Cholesky of the
    positive definite H_FF).  *Proof of optimality*: let B be the rotors where u* is
    on a bound.  u* minimizes the cost over the box, hence over the box's face
    {u_B fixed}; its free coordinates are strictly inside their bounds, so u* is a local,
    hence (convexity) global minimizer on the affine set {u_B fixed} and equals the
    candidate of B, which is therefore feasible.  Every feasible candidate is a point
    of the box and costs at least as much as u*.  So the cheapest feasible candidate
    is u* (unique by strict convexity).  Candidates whose free rotors leave the box by
    more than a rounding tolerance (``BOX_RTOL`` of the largest |bound| or |r_i|) are
    discarded; the others are clipped into the box before their cost is evaluated.
    Fixed order of enumeration and strict comparison make the result deterministic.

    Attributes
    ----------
    weights : tuple of 4 floats
        Weights (w_p, w_x, w_y, w_z) > 0 [-] on the thrust and body roll, pitch, yaw
        acceleration errors.  Default (1, 1, 1, 1): every acceleration error counts
        the same (1 m/s^2 of thrust acceleration as 1 rad/s^2 of angular one).
    """

    weights: tuple[float, float, float, float] = (1.0, 1.0, 1.0, 1.0)

    def __post_init__(self) -> None:
        try:
            w = tuple(float(x) for x in self.weights)
        except (TypeError, ValueError) as exc:
            raise TypeError(f"BoundedLeastSquares.weights must be 4 real numbers, got {self.weights!r}") from exc
        if len(w) != 4 or not all(math.isfinite(x) and x > 0 for x in w):
            raise ValueError(
                f"BoundedLeastSquares.weights must be 4 finite numbers > 0 (thrust, roll, pitch, yaw; "
                f"allowed range (0, inf)), got {self.weights!r}"
            )
        object.__setattr__(self, "weights", w)
        object.__setattr__(self, "_w", np.array(w, dtype=np.float64))

    @property
    def name(self) -> str:  # type: ignore[override]
        if self.weights == (1.0, 1.0, 1.0, 1.0):
            return "optimal"
        return "optimal (weights " + ", ".join(f"{x:g}" for x in self.weights) + ")"

    def allocate_into(self, p, tau, params, u_requested, u, p_out, tau_out, saturated) -> None:
        _bls_kernel(
            p,
            tau,
            params.k_F,
            params.k_M,
            params.L,
            params.layout,
            params.m,
            params.J_x,
            params.J_y,
            params.J_z,
            params.u_min,
            params.u_max,
            self._w,
            u_requested,
            u,
            p_out,
            tau_out,
            saturated,
        )

    def compiled_allocation(self) -> CompiledAllocation | None:
        """The allocation for the compiled loop (see :meth:`CompiledAllocator.compiled_allocation`).

        Returns
        -------
        CompiledAllocation or None
            :attr:`AllocationKind.LEAST_SQUARES` with the 4 weights as options; None for a
            subclass that overrides ``allocate_into``.
        """
        if type(self).allocate_into is not BoundedLeastSquares.allocate_into:
            return None
        return CompiledAllocation(AllocationKind.LEAST_SQUARES, self._w.copy())


#: The kernels of the allocators, for the simulator's compiled loop.
torque_priority_kernel = _torque_priority_kernel
bls_kernel = _bls_kernel

#: The allocation strategies with default settings, by name (for the CLI boundary).
ALLOCATORS: dict[str, Allocator] = {
    a.name: a for a in (Clamp(), TorquePriority(), TorquePriority(yaw_over_thrust=False), BoundedLeastSquares())
}
