"""Code generation for the control laws: one symbolic law, three backends.

A control law (:class:`Law`) is a sequence of statements on named scalar variables:

* :class:`Inline` evaluates one generated building block (a :class:`~derivations.codegen.Kernel`
  of a topic: the snap map, the heading kinematics, the flat-output map, ...) with its
  canonical common-subexpression elimination, i.e. exactly the statements of that kernel's
  own generated function;
* :class:`Let` assigns one *ordered* expression (:func:`add`, :func:`sub`, :func:`mul`,
  :func:`neg`): the expression tree fixes the order of the floating-point operations, so
  every backend evaluates the law the same way (and the compiled controllers reproduce the
  numbers of the hand-written kernels they replace, bit for bit);
* :class:`Choose` selects between two statement lists on a boolean law option (the Snap
  law's feedforward terms, printed jerk sign and thrust hold).

Statements are grouped in :class:`Section` s, the paper's sub-controllers (e.g. the
Mellinger position loop and attitude loop); a linearization breaks the loop between them.

From one :class:`Law` this module writes

* a Python function on grouped inputs (vectors ``r[0]``, matrices ``R[0, 0]``) returning a
  named tuple, array-namespace generic (``build(xp)``): numba compiles it for the batched
  controllers, CasADi evaluates it on symbols;
* one Python function per section on scalar inputs (the CasADi closed loop calls them with
  its loop-breaking points in between);
* a C99 function on the C structs (:func:`c_law_function`), obtained from the *same*
  Python statements through their syntax tree, so that C evaluates the same operations in
  the same order (integer powers are written as the products numba evaluates).

The mathematical content of a law (:func:`compose`) is the composition of its statements
as ordinary sympy expressions; the derivation checks and the generated-law tests use it.
"""

from __future__ import annotations

import ast
import keyword
import textwrap
from collections.abc import Iterable, Sequence
from dataclasses import dataclass, field

import sympy as sp

from .codegen import Kernel, kernel_statements

__all__ = [
    "Choose",
    "Group",
    "Inline",
    "Law",
    "Let",
    "Option",
    "Section",
    "Var",
    "add",
    "c_expression",
    "compose",
    "div",
    "mul",
    "neg",
    "sub",
    "wrap",
]


# --------------------------------------------------------------------------- ordered expressions


def add(*terms: sp.Expr) -> sp.Expr:
    """``t0 + t1 + ...`` evaluated left to right (an unevaluated sympy ``Add``)."""
    return sp.Add(*terms, evaluate=False)


def neg(a: sp.Expr) -> sp.Expr:
    """``-a`` (an unevaluated ``Mul(-1, a)``)."""
    return sp.Mul(sp.S.NegativeOne, a, evaluate=False)


def sub(a: sp.Expr, b: sp.Expr) -> sp.Expr:
    """``a - b``."""
    return add(a, neg(b))


def mul(*factors: sp.Expr) -> sp.Expr:
    """``f0 * f1 * ...`` evaluated left to right (an unevaluated sympy ``Mul``)."""
    return sp.Mul(*factors, evaluate=False)


def div(a: sp.Expr, b: sp.Expr) -> sp.Expr:
    """``a / b`` (one division, not ``a * (1/b)``: an unevaluated ``Mul(a, Pow(b, -1))``)."""
    return sp.Mul(a, sp.Pow(b, -1, evaluate=False), evaluate=False)


def _is_reciprocal(e: sp.Expr) -> bool:
    return isinstance(e, sp.Pow) and e.exp == -1


class wrap(sp.Function):  # noqa: N801 - a sympy function, named as printed
    """Angle wrapped to (-pi, pi] [rad]: ``wrap(a) = a - 2 pi k`` with k an integer.

    Piecewise constant offset, so ``d wrap(a) / da = 1`` (the linearization's reading).
    """

    nargs = 1

    @classmethod
    def eval(cls, a):
        if a.is_Number:
            w = a - 2 * sp.pi * sp.floor((a + sp.pi) / (2 * sp.pi))
            return w + 2 * sp.pi if bool(w <= -sp.pi) else w
        return None

    def _eval_evalf(self, prec):
        a = self.args[0].evalf(prec)
        return self.func(a).evalf(prec) if a.is_Number else None

    def fdiff(self, argindex: int = 1) -> sp.Expr:
        return sp.S.One


def evaluated(expr: sp.Expr) -> sp.Expr:
    """The mathematical expression of an ordered one (every node re-evaluated)."""
    if not expr.args:
        return expr
    return expr.func(*(evaluated(a) for a in expr.args))


# --------------------------------------------------------------------------- law description


@dataclass(frozen=True)
class Var:
    """A named scalar of a law (input, intermediate or output), with its unit and frame."""

    name: str
    doc: str

    @property
    def symbol(self) -> sp.Symbol:
        return sp.Symbol(self.name, real=True)


@dataclass(frozen=True)
class Group:
    """Inputs passed together: a scalar, a 3-vector or a 3x3 matrix.

    ``c`` is the C expression of the group (e.g. ``state->r``), ``scalars`` the names of its
    components (row-major for a matrix).
    """

    name: str
    doc: str
    shape: tuple[int, ...]
    scalars: tuple[str, ...]
    c: str

    def components(self) -> list[tuple[str, str, str]]:
        """``(scalar name, Python access, C access)`` of every component."""
        if self.shape == ():
            return [(self.scalars[0], self.name, self.c)]
        if len(self.shape) == 1:
            return [(s, f"{self.name}[{i}]", f"{self.c}[{i}]") for i, s in enumerate(self.scalars)]
        rows, cols = self.shape
        return [
            (self.scalars[i * cols + j], f"{self.name}[{i}, {j}]", f"{self.c}[{i}][{j}]")
            for i in range(rows)
            for j in range(cols)
        ]


def vector(name: str, doc: str, c: str, axes: str = "xyz", scalar: str | None = None) -> Group:
    """A 3-vector group whose components are ``{scalar}_{x,y,z}``."""
    base = scalar or name
    return Group(name, doc, (3,), tuple(f"{base}_{a}" for a in axes), c)


def matrix(name: str, doc: str, c: str) -> Group:
    return Group(name, doc, (3, 3), tuple(f"{name}_{i}{j}" for i in range(3) for j in range(3)), c)


def scalar(name: str, doc: str, c: str) -> Group:
    return Group(name, doc, (), (name,), c)


@dataclass(frozen=True)
class Option:
    """A boolean choice of the law (a runtime argument in Python and C)."""

    name: str
    doc: str
    c: str


@dataclass(frozen=True)
class Inline:
    """Evaluate a generated kernel; ``inputs``/``outputs`` map its names to the law's."""

    kernel: Kernel
    source: str
    inputs: dict[str, str] = field(default_factory=dict)
    outputs: dict[str, str] = field(default_factory=dict)
    comment: str = ""

    def input_name(self, name: str) -> str:
        return self.inputs.get(name, name)

    def output_name(self, name: str) -> str | None:
        """The law's name of a kernel output (None: not used by the law)."""
        return self.outputs.get(name)


@dataclass(frozen=True)
class Let:
    """``name = expr`` with an ordered expression (see :func:`add`)."""

    name: str
    expr: sp.Expr
    comment: str = ""


@dataclass(frozen=True)
class Choose:
    """``if option: if_true else: if_false`` (both branches assign the same names)."""

    option: str
    if_true: tuple
    if_false: tuple
    comment: str = ""


@dataclass(frozen=True)
class Section:
    """One sub-controller of a law (a generated function of its own)."""

    name: str
    title: str
    statements: tuple


@dataclass(frozen=True)
class Law:
    """A control law: grouped inputs, options, sections and named outputs."""

    name: str
    title: str
    summary: str
    groups: tuple[Group, ...]
    options: tuple[Option, ...]
    sections: tuple[Section, ...]
    outputs: tuple[Var, ...]
    variables: dict[str, str] = field(default_factory=dict)  # name -> doc of the intermediates
    c_function: str = ""  # the C function that runs it (default: flatctl_<name>_step)

    @property
    def function(self) -> str:
        return f"{self.name}_law"

    @property
    def c_step(self) -> str:
        return self.c_function or f"flatctl_{self.name}_step"

    @property
    def result_type(self) -> str:
        return "".join(p.capitalize() for p in self.name.split("_")) + "LawResult"

    def input_scalars(self) -> list[str]:
        return [s for g in self.groups for s in g.scalars]


# --------------------------------------------------------------------------- lowering


@dataclass
class _Assign:
    target: str
    py: str
    expr: sp.Expr
    comment: str = ""


@dataclass
class _If:
    option: str
    then: list
    other: list
    comment: str = ""


@dataclass
class _Comment:
    text: str


_FUNCTIONS = {"sqrt", "atan2", "cos", "sin", "wrap"}


def _uses(py: str) -> set[str]:
    tree = ast.parse(py, mode="eval")
    return {n.id for n in ast.walk(tree) if isinstance(n, ast.Name)} - _FUNCTIONS


_PREC = {"add": 1, "mul": 2, "unary": 3, "atom": 4}


def _is_negation(e: sp.Expr) -> bool:
    return isinstance(e, sp.Mul) and len(e.args) >= 2 and e.args[0] == sp.S.NegativeOne


def _strip_negation(e: sp.Expr) -> sp.Expr:
    rest = e.args[1:]
    return rest[0] if len(rest) == 1 else sp.Mul(*rest, evaluate=False)


def ordered_python(expr: sp.Expr, names: dict[str, str] | None = None) -> str:
    """Python source of an ordered expression, operations in the tree's order."""
    names = names or {}

    def go(e) -> tuple[str, int]:
        if isinstance(e, sp.Symbol):
            return names.get(e.name, e.name), _PREC["atom"]
        if isinstance(e, sp.Integer):
            v = int(e)
            return (str(v), _PREC["atom"]) if v >= 0 else (f"-{-v}", _PREC["unary"])
        if isinstance(e, sp.Float):
            v = float(e)
            return (repr(v), _PREC["atom"]) if v >= 0 else (f"-{-v!r}", _PREC["unary"])
        if isinstance(e, sp.Rational):
            raise ValueError(f"ordered expressions use Floats, not Rationals: {e}")
        if isinstance(e, sp.Add):
            text, _ = go(e.args[0])
            for t in e.args[1:]:
                op = "+"
                if _is_negation(t):
                    op, t = "-", _strip_negation(t)
                s, p = go(t)
                if p <= _PREC["add"]:
                    s = f"({s})"
                text += f" {op} {s}"
            return text, _PREC["add"]
        if isinstance(e, sp.Mul):
            if _is_negation(e):
                s, p = go(_strip_negation(e))
                if p <= _PREC["add"]:
                    s = f"({s})"
                return f"-{s}", _PREC["unary"]
            s0, p0 = go(e.args[0])
            text = f"({s0})" if p0 < _PREC["mul"] else s0
            for f in e.args[1:]:
                op = "*"
                if _is_reciprocal(f):  # a division (div)
                    op, f = "/", f.base
                s, p = go(f)
                if p <= _PREC["mul"] or p == _PREC["unary"]:
                    s = f"({s})"
                text += f"{op}{s}"
            return text, _PREC["mul"]
        if isinstance(e, sp.Pow) and e.exp.is_Integer and int(e.exp) > 0:
            s, p = go(e.base)
            return (f"({s})" if p < _PREC["atom"] else s) + f"**{int(e.exp)}", _PREC["atom"]
        if isinstance(e, sp.Function):
            name = type(e).__name__
            if name not in _FUNCTIONS:
                raise ValueError(f"function {name} is not available to the generated laws")
            return f"{name}({', '.join(go(a)[0] for a in e.args)})", _PREC["atom"]
        raise ValueError(f"cannot print {e!r} ({type(e).__name__}) as an ordered expression")

    return go(expr)[0]


def _lower(statements: Iterable, tag: list[int]) -> list:
    """Statements -> assignment nodes (Python source per line)."""
    nodes: list = []
    for st in statements:
        if isinstance(st, Inline):
            tag[0] += 1
            prefix = f"_k{tag[0]}_"
            k = st.kernel
            rename = {a.name: st.input_name(a.name) for a in k.inputs}
            outputs = {o.name for o in k.outputs}
            for target, _, _ in kernel_statements(k):
                if target in outputs:
                    rename[target] = st.output_name(target) or f"{prefix}{target}"
                else:
                    rename[target] = prefix + target.removeprefix("_x")
            nodes.append(
                _Comment(
                    f"{st.comment}  [kernel {k.name}, {st.source}]" if st.comment else f"[kernel {k.name}, {st.source}]"
                )
            )
            for target, py, expr in kernel_statements(k, rename):
                nodes.append(_Assign(target, py, expr))
        elif isinstance(st, Let):
            if st.comment:
                nodes.append(_Comment(st.comment))
            nodes.append(_Assign(st.name, ordered_python(st.expr), st.expr))
        elif isinstance(st, Choose):
            then = _lower(st.if_true, tag)
            other = _lower(st.if_false, tag)
            if _public(_targets(then)) != _public(_targets(other)):
                raise ValueError(f"option {st.option}: both branches must assign the same names")
            nodes.append(_If(st.option, then, other, st.comment))
        else:
            raise TypeError(f"unknown statement {st!r}")
    return nodes


def _public(names: set[str]) -> set[str]:
    """Names a branch defines for the code after it (not an inlined kernel's temporaries)."""
    return {n for n in names if not n.startswith("_k")}


def _targets(nodes: list) -> set[str]:
    out = set()
    for n in nodes:
        if isinstance(n, _Assign):
            out.add(n.target)
        elif isinstance(n, _If):
            out |= _targets(n.then) | _targets(n.other)
    return out


def _dce(nodes: list, live: set[str]) -> tuple[list, set[str]]:
    """Drop assignments nobody reads; returns (kept nodes, names read before them)."""
    kept: list = []
    live = set(live)
    for n in reversed(nodes):
        if isinstance(n, _Assign):
            if n.target in live:
                live.discard(n.target)
                live |= _uses(n.py)
                kept.append(n)
        elif isinstance(n, _If):
            if _targets(n.then) & live:
                then, live_t = _dce(n.then, live)
                other, live_o = _dce(n.other, live)
                live = live_t | live_o | {n.option}
                kept.append(_If(n.option, then, other, n.comment))
        else:
            kept.append(n)
    kept.reverse()
    # drop comments that head nothing
    out = []
    for i, n in enumerate(kept):
        if isinstance(n, _Comment) and (i + 1 == len(kept) or isinstance(kept[i + 1], _Comment)):
            continue
        out.append(n)
    return out, live


def _py_lines(nodes: list, indent: str) -> list[str]:
    lines = []
    for n in nodes:
        if isinstance(n, _Comment):
            lines.append(f"{indent}# {n.text}")
        elif isinstance(n, _Assign):
            lines.append(f"{indent}{n.target} = {n.py}")
        else:
            if n.comment:
                lines.append(f"{indent}# {n.comment}")
            lines.append(f"{indent}if {n.option}:")
            lines += _py_lines(n.then, indent + "    ")
            lines.append(f"{indent}else:")
            lines += _py_lines(n.other, indent + "    ")
    return lines


def _wrap_signature(name: str, args: Sequence[str], indent: str) -> list[str]:
    sig = f"{indent}def {name}({', '.join(args)}):"
    if len(sig) <= 88:
        return [sig]
    wrapped = textwrap.wrap(", ".join(args) + ",", width=80, break_on_hyphens=False)
    return [f"{indent}def {name}("] + [f"{indent}    {w}" for w in wrapped] + [f"{indent}):"]


def _section_outputs(law: Law) -> list[list[str]]:
    """Outputs of each section: the law's outputs it defines and every name later sections read."""
    tag = [0]
    lowered = [_lower(s.statements, tag) for s in law.sections]
    final = [o.name for o in law.outputs]
    outs = []
    for k, nodes in enumerate(lowered):
        later = set(final)
        for after in lowered[k + 1 :]:
            _, reads = _dce(after, _targets(after))
            later |= reads
        defined = _targets(nodes)
        order = []
        for n in _flatten(nodes):
            if n.target in defined and n.target in later and n.target not in order:
                order.append(n.target)
        outs.append(order)
    return outs


def _flatten(nodes: list):
    for n in nodes:
        if isinstance(n, _Assign):
            yield n
        elif isinstance(n, _If):
            yield from _flatten(n.then)
            yield from _flatten(n.other)


def _result_fields(law: Law) -> list[str]:
    return [o.name for o in law.outputs]


def python_law(law: Law, indent: str = "    ") -> tuple[list[str], list[tuple[str, list[str], list[str]]]]:
    """Source lines of the composed law and of its sections (inside ``build(xp)``).

    Returns (lines, [(section function, its inputs, its outputs)]).
    """
    tag = [0]
    sections = [(s, _lower(s.statements, tag)) for s in law.sections]
    unpack = []
    for g in law.groups:
        for name, access, _ in g.components():
            if access != name:
                unpack.append(_Assign(name, access, sp.Symbol(name)))
    final = set(_result_fields(law))
    kept, reads = _dce(unpack + [_Comment("")] + _with_headers(sections), final)
    opts = [o.name for o in law.options]
    args = [g.name for g in law.groups] + opts
    lines = _wrap_signature(law.function, args, indent)
    doc = _law_doc(law)
    lines.append(textwrap.indent(f'"""{doc}"""', indent + "    "))
    lines += [
        ln for ln in _py_lines([n for n in kept if not (isinstance(n, _Comment) and not n.text)], indent + "    ")
    ]
    fields = ", ".join(f"{f}={f}" for f in _result_fields(law))
    lines.append(f"{indent}    return {law.result_type}({fields})")

    # sections on scalars
    outs = _section_outputs(law)
    infos = []
    scalars = law.input_scalars()
    known: list[str] = []
    for (sec, nodes), sec_outs in zip(sections, outs, strict=True):
        kept_s, reads_s = _dce(nodes, set(sec_outs))
        inputs = [s for s in scalars + known if s in reads_s and s not in opts]
        inputs += [o for o in opts if o in reads_s]
        lines.append("")
        lines += _wrap_signature(sec.name, inputs, indent)
        lines.append(
            textwrap.indent(
                f'"""{sec.title} (a section of ``{law.function}``, on scalars).\n\nReturns ``{_camel(sec.name)}Result``: '
                + ", ".join(sec_outs)
                + '."""',
                indent + "    ",
            )
        )
        lines += _py_lines(kept_s, indent + "    ")
        lines.append(f"{indent}    return {_camel(sec.name)}Result({', '.join(f'{o}={o}' for o in sec_outs)})")
        infos.append((sec.name, inputs, sec_outs))
        known += sec_outs
    return lines, infos


def _camel(name: str) -> str:
    return "".join(p.capitalize() for p in name.split("_"))


def _with_headers(sections) -> list:
    out = []
    for sec, nodes in sections:
        out.append(_Comment(f"--- {sec.title}"))
        out += nodes
    return out


def _law_doc(law: Law) -> str:
    text = f"{law.title}.\n\n" + textwrap.fill(law.summary, 84) + "\n\nParameters\n----------\n"
    for g in law.groups:
        shape = "" if g.shape == () else f", shape {g.shape}"
        text += f"{g.name}{shape} : {g.doc}\n"
    for o in law.options:
        text += f"{o.name} : bool, {o.doc}\n"
    text += f"\nReturns\n-------\n{law.result_type}\n"
    for o in law.outputs:
        text += f"    {o.name} : {o.doc}\n"
    return text


# --------------------------------------------------------------------------- composition (math)


def compose(law: Law, options: dict[str, bool]) -> dict[str, sp.Expr]:
    """The law's outputs as sympy expressions of its input scalars, for the given options."""
    env: dict[sp.Symbol, sp.Expr] = {}

    def value(name: str) -> sp.Expr:
        s = sp.Symbol(name, real=True)
        return env.get(s, s)

    def run(statements) -> None:
        for st in statements:
            if isinstance(st, Inline):
                k = st.kernel
                subs = {a.symbol: value(st.input_name(a.name)) for a in k.inputs}
                for o in k.outputs:
                    target = st.output_name(o.name)
                    if target is not None:
                        env[sp.Symbol(target, real=True)] = sp.sympify(o.expr).xreplace(subs)
            elif isinstance(st, Let):
                e = evaluated(st.expr)
                env[sp.Symbol(st.name, real=True)] = e.xreplace(
                    {s: value(s.name) for s in e.free_symbols if isinstance(s, sp.Symbol)}
                )
            elif isinstance(st, Choose):
                run(st.if_true if options[st.option] else st.if_false)

    for sec in law.sections:
        run(sec.statements)
    return {o.name: value(o.name) for o in law.outputs}


def operation_count(law: Law, options: dict[str, bool]) -> dict[str, int]:
    """sympy ``count_ops`` of the statements the law executes for ``options`` (after CSE and
    dead-code removal), by kind: ``total``, ``div``, ``pow`` (integer powers and square roots),
    ``func`` (cos, sin, atan2, wrap), ``other`` (additions, subtractions, multiplications,
    negations)."""
    tag = [0]
    nodes = [n for s in law.sections for n in _lower(s.statements, tag)]
    kept, _ = _dce(nodes, set(_result_fields(law)))
    counts = {"total": 0, "div": 0, "pow": 0, "func": 0}

    def walk(ns):
        for n in ns:
            if isinstance(n, _Assign):
                expr = evaluated(n.expr)
                counts["total"] += int(sp.count_ops(expr))
                visual = sp.expand(sp.count_ops(expr, visual=True))
                for sym, key in (
                    ("DIV", "div"),
                    ("POW", "pow"),
                    ("COS", "func"),
                    ("SIN", "func"),
                    ("ATAN2", "func"),
                    ("WRAP", "func"),
                ):
                    counts[key] += int(visual.coeff(sp.Symbol(sym))) if visual != 0 else 0
            elif isinstance(n, _If):
                walk(n.then if options[n.option] else n.other)

    walk(kept)
    counts["other"] = counts["total"] - counts["div"] - counts["pow"] - counts["func"]
    return counts


# --------------------------------------------------------------------------- C


_C_FUNCS = {
    "sqrt": "FLATCTL_SQRT",
    "atan2": "FLATCTL_ATAN2",
    "cos": "FLATCTL_COS",
    "sin": "FLATCTL_SIN",
    "wrap": "flatctl_wrap",
}
_C_PREC = {ast.Add: 1, ast.Sub: 1, ast.Mult: 2, ast.Div: 2}


def c_literal(value: float) -> str:
    """A real literal in the build's precision (``FLATCTL_R(0.5)`` is ``0.5`` or ``0.5F``)."""
    text = repr(float(value))
    if "e" not in text and "." not in text and "inf" not in text:
        text += ".0"
    return f"FLATCTL_R({text})"


def _power(base: str, n: int) -> str:
    """``base**n`` as numba evaluates it: binary exponentiation, ``1/x^|n|`` for n < 0."""
    res = None
    val = base
    k = abs(n)
    while k:
        if k & 1:
            res = val if res is None else f"({res}*{val})"
        k >>= 1
        if k:
            val = f"({val}*{val})"
    return f"({c_literal(1.0)}/{res})" if n < 0 else res


def c_expression(py: str, names: dict[str, str] | None = None) -> str:
    """C99 source of a generated Python expression, with the same operations in the same order."""
    names = names or {}

    def go(node) -> tuple[str, int]:
        if isinstance(node, ast.Expression):
            return go(node.body)
        if isinstance(node, ast.Name):
            return names.get(node.id, node.id), 4
        if isinstance(node, ast.Constant):
            if isinstance(node.value, bool) or not isinstance(node.value, (int, float)):
                raise ValueError(f"unsupported constant {node.value!r}")
            return c_literal(node.value), 4
        if isinstance(node, ast.UnaryOp) and isinstance(node.op, ast.USub):
            s, p = go(node.operand)
            return (f"-({s})" if p < 3 else f"-{s}"), 3
        if isinstance(node, ast.BinOp) and isinstance(node.op, ast.Pow):
            exp = node.right
            if isinstance(exp, ast.UnaryOp) and isinstance(exp.op, ast.USub) and isinstance(exp.operand, ast.Constant):
                n = -int(exp.operand.value)
            elif isinstance(exp, ast.Constant) and isinstance(exp.value, int):
                n = int(exp.value)
            else:
                raise ValueError(f"only integer powers are supported: {ast.unparse(node)}")
            s, p = go(node.left)
            if p < 4:
                s = f"({s})"
            return _power(s, n), 4
        if isinstance(node, ast.BinOp) and type(node.op) in _C_PREC:
            prec = _C_PREC[type(node.op)]
            ls, lp = go(node.left)
            rs, rp = go(node.right)
            if lp < prec:
                ls = f"({ls})"
            if rp <= prec:
                rs = f"({rs})"
            op = {ast.Add: "+", ast.Sub: "-", ast.Mult: "*", ast.Div: "/"}[type(node.op)]
            return f"{ls} {op} {rs}" if prec == 1 else f"{ls}{op}{rs}", prec
        if isinstance(node, ast.Call) and isinstance(node.func, ast.Name) and node.func.id in _C_FUNCS:
            return f"{_C_FUNCS[node.func.id]}({', '.join(go(a)[0] for a in node.args)})", 4
        raise ValueError(f"cannot write {ast.unparse(node)!r} in C")

    return go(ast.parse(py, mode="eval"))[0]


def _c_name(name: str) -> str:
    if keyword.iskeyword(name) or name in {"int", "float", "double", "const", "static", "return", "if", "else"}:
        raise ValueError(f"variable name {name!r} is reserved")
    return name


def _c_lines(nodes: list, names: dict[str, str], indent: str, declared: set[str]) -> list[str]:
    lines = []
    for n in nodes:
        if isinstance(n, _Comment):
            if n.text:
                lines.append(f"{indent}/* {n.text} */")
        elif isinstance(n, _Assign):
            expr = c_expression(n.py, names)
            target = _c_name(n.target)
            if target in declared:
                lines.append(f"{indent}{target} = {expr};")
            else:
                lines.append(f"{indent}const flatctl_real {target} = {expr};")
                declared.add(target)
        else:
            targets = sorted(_public(_targets(n.then) | _targets(n.other)))
            new = [t for t in targets if t not in declared]
            if n.comment:
                lines.append(f"{indent}/* {n.comment} */")
            if new:
                lines.append(f"{indent}flatctl_real {', '.join(new)};")
                declared |= set(new)
            lines.append(f"{indent}if ({names.get(n.option, n.option)}) {{")
            lines += _c_lines(n.then, names, indent + "    ", set(declared))
            lines.append(f"{indent}}} else {{")
            lines += _c_lines(n.other, names, indent + "    ", set(declared))
            lines.append(f"{indent}}}")
    return lines


def c_law_body(law: Law, extra_names: dict[str, str] | None = None, indent: str = "    ") -> list[str]:
    """C statements of the composed law, reading the groups' C expressions and options,
    ending with ``out-><name> = <name>;`` for every output."""
    tag = [0]
    sections = [(s, _lower(s.statements, tag)) for s in law.sections]
    unpack = []
    for g in law.groups:
        for name, _, c in g.components():
            if c != name:
                unpack.append(_Assign(name, f"__in_{name}", sp.Symbol(name)))
    names = {f"__in_{name}": c for g in law.groups for name, _, c in g.components()}
    names |= {o.name: o.c for o in law.options}
    names |= extra_names or {}
    kept, _ = _dce(unpack + _with_headers(sections), set(_result_fields(law)))
    lines = _c_lines(kept, names, indent, set())
    for o in law.outputs:
        lines.append(f"{indent}out->{o.name} = {o.name};")
    return lines
