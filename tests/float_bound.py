"""A first-order bound on the error of a generated law evaluated in single precision.

Model (standard forward error analysis): every input is rounded to float, ``x_j (1 + e_j)``,
and every floating-point operation of the generated code rounds its result, ``v_k (1 + e_k)``,
with ``|e| <= u = 2^-24`` (float's unit roundoff; libm's cosf, sinf, atan2f, sqrtf: ``|e| <= 2u``).
Then, to first order,

    |y_float - y_exact| <= u * sum_k w_k |d y / d e_k|        (w_k = 1, or 2 for a libm function)

where ``d y / d e_k = v_k d y / d v_k`` is the sensitivity of the output to a relative error of
the k-th intermediate: the kernel's condition, operation by operation.  The sensitivities are
computed exactly by automatic differentiation (CasADi) of the generated law evaluated on
*tracer* numbers that carry one symbolic ``e_k`` per operation.  The double result's own error
(the same sum times 2^-53) is negligible next to it.
"""

from __future__ import annotations

import math

import numpy as np

from flatctl._backends import ArrayNamespace

U_FLOAT = 2.0**-24


class Tracer:
    """A CasADi SX value whose arithmetic rounds like float (one new e_k per operation)."""

    __slots__ = ("x", "ctx")
    __array_priority__ = 1000

    def __init__(self, x, ctx):
        self.x = x
        self.ctx = ctx

    def _lift(self, other):
        if isinstance(other, Tracer):
            return other.x
        c = float(other)
        if float(np.float32(c)) != c:  # a literal float cannot hold exactly: rounded too
            return c * (1 + self.ctx.eps())
        return c

    def _round(self, value, weight: float = 1.0):
        return Tracer(value * (1 + self.ctx.eps(weight)), self.ctx)

    def __add__(self, o):
        return self._round(self.x + self._lift(o))

    def __radd__(self, o):
        return self._round(self._lift(o) + self.x)

    def __sub__(self, o):
        return self._round(self.x - self._lift(o))

    def __rsub__(self, o):
        return self._round(self._lift(o) - self.x)

    def __mul__(self, o):
        return self._round(self.x * self._lift(o))

    def __rmul__(self, o):
        return self._round(self._lift(o) * self.x)

    def __truediv__(self, o):
        return self._round(self.x / self._lift(o))

    def __rtruediv__(self, o):
        return self._round(self._lift(o) / self.x)

    def __neg__(self):
        return Tracer(-self.x, self.ctx)

    def __pow__(self, n):
        if not isinstance(n, int):
            raise TypeError("only integer powers")
        res, val, k = None, self, abs(n)
        while k:  # binary exponentiation, as numba and the generated C evaluate x**n
            if k & 1:
                res = val if res is None else res * val
            k >>= 1
            if k:
                val = val * val
        return 1.0 / res if n < 0 else res


class _Context:
    def __init__(self, ca):
        self.ca = ca
        self.symbols = []
        self.weights = []

    def eps(self, weight: float = 1.0):
        s = self.ca.SX.sym(f"e{len(self.symbols)}")
        self.symbols.append(s)
        self.weights.append(weight)
        return s


def tracer_namespace(ctx) -> ArrayNamespace:
    ca = ctx.ca
    two_pi = 2.0 * math.pi

    def fn(f):
        return lambda *a: Tracer(f(*(t.x for t in a)) * (1 + ctx.eps(2.0)), ctx)

    def wrap(a):
        # the C flatctl_wrap: w = a - 2 pi floor((a + pi) / (2 pi)); floor is exact (derivative 0)
        k = Tracer(ca.floor(((a + math.pi) / two_pi).x), ctx)
        return a - k * two_pi

    return ArrayNamespace("tracer", fn(ca.sqrt), fn(ca.atan2), fn(ca.cos), fn(ca.sin), wrap)


class FloatBound:
    """``bound(inputs) -> (outputs, first-order bounds)`` for one generated law.

    ``law`` is the name of a generated law (``snap_law``, ...), ``groups`` its grouped inputs in
    order: a list of (name, shape) and ``options`` the Python bools of its options.
    """

    def __init__(self, law: str, groups: list[tuple[str, tuple]], options: dict, outputs: list[str]):
        import casadi as ca

        from flatctl._generated import control_laws

        ctx = _Context(ca)
        xp = tracer_namespace(ctx)
        fn = control_laws.build(xp)[law]
        sizes = [int(np.prod(s)) if s else 1 for _, s in groups]
        x = ca.SX.sym("x", sum(sizes))
        args, k = [], 0
        for (_name, shape), n in zip(groups, sizes, strict=True):
            vals = [Tracer(x[k + i] * (1 + ctx.eps()), ctx) for i in range(n)]
            k += n
            if not shape:
                args.append(vals[0])
            else:
                arr = np.empty(n, dtype=object)
                arr[:] = vals
                args.append(arr.reshape(shape))
        result = fn(*args, *options.values())
        y = ca.vertcat(*[getattr(result, o).x for o in outputs])
        e = ca.vertcat(*ctx.symbols)
        jac = ca.jacobian(y, e)
        self._f = ca.Function("f", [x, e], [y, jac])
        self._weights = np.array(ctx.weights)
        self._n_e = len(ctx.symbols)
        self.n_operations = self._n_e

    def __call__(self, flat_inputs: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        y, jac = self._f(flat_inputs, np.zeros(self._n_e))
        y = np.asarray(y).ravel()
        jac = np.abs(np.asarray(jac))
        return y, U_FLOAT * (jac @ self._weights)
