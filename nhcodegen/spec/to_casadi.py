"""sympy -> CasADi SX: one graph per emitted function, shared subtrees converted once, then CSE.

The converter walks the sympy tree with a memo keyed by the (hash-consed) sympy node, so a
subexpression that occurs many times (after substitutions) becomes one SX node; ``casadi.cse``
then merges what remains structurally equal.
"""

from __future__ import annotations

from typing import Any

import casadi as ca
import sympy as sp

from nhcodegen.errors import NhcodegenError
from nhcodegen.spec.module_spec import Binding, FunctionSpec, Solve, TotalDerivative

_UNARY = {
    sp.sin: ca.sin, sp.cos: ca.cos, sp.tan: ca.tan, sp.exp: ca.exp, sp.log: ca.log,
    sp.asin: ca.asin, sp.acos: ca.acos, sp.atan: ca.atan, sp.sinh: ca.sinh, sp.cosh: ca.cosh,
    sp.tanh: ca.tanh, sp.Abs: ca.fabs, sp.sign: ca.sign, sp.floor: ca.floor, sp.ceiling: ca.ceil,
    sp.erf: ca.erf,
}


def supported_functions() -> list[str]:
    """The sympy functions the converter translates (beyond +, *, powers, Piecewise and the like)."""
    return sorted({f.__name__ for f in _UNARY} | {"sinc", "Min", "Max", "atan2", "Piecewise"})


class Converter:
    def __init__(self, env: dict[sp.Symbol, ca.SX]) -> None:
        self.env = dict(env)
        self.memo: dict = {}
        self.bound: set[sp.Symbol] = set()  # the symbols of bindings (bind), not inputs

    def __call__(self, e) -> ca.SX:
        e = sp.sympify(e)
        hit = self.memo.get(e)
        if hit is not None:
            return hit
        out = self._convert(e)
        self.memo[e] = out
        return out

    def _convert(self, e: sp.Basic) -> ca.SX:
        """One sympy node to CasADi: atoms here, compound nodes through the dispatch table _BY_TYPE."""
        if e.is_Symbol:
            try:
                return self.env[e]
            except KeyError:
                raise KeyError(f"symbol '{e}' is not an input or binding of this function") from None
        if e.is_Number:
            return ca.SX(float(e))
        if e is sp.pi:
            return ca.SX(float(sp.pi))
        if e is sp.true:
            return ca.SX(1.0)
        if e is sp.false:
            return ca.SX(0.0)
        for kind, rule in _BY_TYPE:
            if isinstance(e, kind):
                return rule(self, e)
        f = _UNARY.get(e.func)
        if f is not None:
            return f(self(e.args[0]))
        if e.func is sp.sinc:  # sin(x) / x, 1 at x = 0 (no 0 / 0 in the branch not taken)
            x = self(e.args[0])
            zero = x == 0
            return ca.if_else(zero, 1.0, ca.sin(x) / ca.if_else(zero, 1.0, x))
        raise NhcodegenError(f"no CasADi translation for {e.func.__name__} in {sp.sstr(e)[:80]} (supported: "
                             f"{', '.join(supported_functions())})")

    def _add(self, e: sp.Add) -> ca.SX:
        args = [self(a) for a in e.args]
        while len(args) > 1:  # pairwise: a sum of n terms log2(n) additions deep, not n - 1
            args = [args[i] + args[i + 1] if i + 1 < len(args) else args[i] for i in range(0, len(args), 2)]
        return args[0]

    def _mul(self, e: sp.Mul) -> ca.SX:
        # a / d is computed as a * (1 / d), with 1 / d converted once per distinct d: repeated
        # divisions by the same denominator (common after differentiation) cost one division, and
        # a denominator that depends on parameters only can be hoisted out of a simulation loop
        num, den = [], []
        for a in e.args:
            if a.is_Pow and a.exp.is_Number and a.exp < 0:
                den.append(sp.Pow(a.base, -a.exp))
            elif a.is_Rational and not a.is_Integer:
                num.append(ca.SX(float(a.p)))
                den.append(sp.Integer(a.q))
            else:
                num.append(self(a))
        acc = num[0] if num else ca.SX(1.0)
        for a in num[1:]:
            acc = acc * a
        if den:
            acc = acc * self.reciprocal(sp.Mul(*den))
        return acc

    def _pow(self, e: sp.Pow) -> ca.SX:
        base, ex = e.args
        b = self(base)
        if ex == sp.S.Half:
            return ca.sqrt(b)
        if ex.is_Integer:
            k = int(ex)
            if k == 2:
                return b * b
            if k < 0:
                return self.reciprocal(sp.Pow(base, -ex))
            return ca.constpow(b, float(k))
        if ex.is_Number:
            return ca.constpow(b, float(ex))
        return ca.power(b, self(ex))

    def _piecewise(self, e: sp.Piecewise) -> ca.SX:
        # innermost default first; if_else(c, a, b) for each (a, c) from the last to the first
        pieces = list(e.args)
        expr, cond = pieces[-1]
        if cond is not sp.true:
            raise ValueError(f"Piecewise without a default branch: {e}")
        acc = self(expr)
        for expr, cond in reversed(pieces[:-1]):
            acc = ca.if_else(self(cond), self(expr), acc)
        return acc

    def _fold(self, e, op) -> ca.SX:
        acc = self(e.args[0])
        for a in e.args[1:]:
            acc = op(acc, self(a))
        return acc

    def _extremum(self, e, op, kind) -> ca.SX:
        rest = self(kind(*e.args[1:])) if len(e.args) > 2 else self(e.args[1])
        return op(self(e.args[0]), rest)

    def reciprocal(self, d: sp.Expr) -> ca.SX:
        """1 / d as one shared CasADi node (divisions by the same denominator become one reciprocal)."""
        key = ("1/", d)
        hit = self.memo.get(key)
        if hit is None:
            hit = 1 / self(d) if not d.is_Number else ca.SX(1.0 / float(d))
            self.memo[key] = hit
        return hit

    def matrix(self, m: sp.Matrix) -> ca.SX:
        """A sympy matrix as a CasADi SX matrix of the same shape, entry by entry."""
        out = ca.SX(m.rows, m.cols)
        for i in range(m.rows):
            for j in range(m.cols):
                out[i, j] = self(m[i, j])
        return out


_BY_TYPE: list[tuple[type, Any]] = [
    (sp.Add, Converter._add),
    (sp.Mul, Converter._mul),
    (sp.Pow, Converter._pow),
    (sp.Piecewise, Converter._piecewise),
    (sp.StrictGreaterThan, lambda c, e: c(e.lhs) > c(e.rhs)),
    (sp.GreaterThan, lambda c, e: c(e.lhs) >= c(e.rhs)),
    (sp.StrictLessThan, lambda c, e: c(e.lhs) < c(e.rhs)),
    (sp.LessThan, lambda c, e: c(e.lhs) <= c(e.rhs)),
    (sp.ITE, lambda c, e: ca.if_else(c(e.args[0]), c(e.args[1]), c(e.args[2]))),
    (sp.Eq, lambda c, e: c(e.lhs) == c(e.rhs)),
    (sp.Ne, lambda c, e: c(e.lhs) != c(e.rhs)),
    (sp.And, lambda c, e: c._fold(e, ca.logic_and)),
    (sp.Or, lambda c, e: c._fold(e, ca.logic_or)),
    (sp.Not, lambda c, e: ca.logic_not(c(e.args[0]))),
    (sp.atan2, lambda c, e: ca.atan2(c(e.args[0]), c(e.args[1]))),
    (sp.Max, lambda c, e: c._extremum(e, ca.fmax, sp.Max)),
    (sp.Min, lambda c, e: c._extremum(e, ca.fmin, sp.Min)),
]
"""Compound sympy nodes and their CasADi translation, tried in order (isinstance)."""


def cholesky_factor(A: ca.SX):
    """L (lower triangle, as nested lists) and 1 / diag(L) with A = L L^T, built into the graph."""
    n = A.shape[0]
    L: list[list[Any]] = [[None] * n for _ in range(n)]
    inv: list[Any] = [None] * n
    for j in range(n):
        s = A[j, j]
        for k in range(j):
            s = s - L[j][k] * L[j][k]
        L[j][j] = ca.sqrt(s)
        inv[j] = 1 / L[j][j]
        for i in range(j + 1, n):
            s = A[i, j]
            for k in range(j):
                s = s - L[i][k] * L[j][k]
            L[i][j] = s * inv[j]
    return L, inv


def cholesky_substitute(L, inv, b) -> list:
    """x with L L^T x = b by forward and back substitution (multiplying by the inverse diagonal)."""
    n = len(inv)
    y = [None] * n
    for i in range(n):
        s = b[i]
        for k in range(i):
            s = s - L[i][k] * y[k]
        y[i] = s * inv[i]
    x = [None] * n
    for i in reversed(range(n)):
        s = y[i]
        for k in range(i + 1, n):
            s = s - L[k][i] * x[k]
        x[i] = s * inv[i]
    return x


def cholesky_solve(A: ca.SX, b: ca.SX) -> ca.SX:
    """x with A x = b for symmetric positive-definite A: the factorization is part of the graph."""
    L, inv = cholesky_factor(A)
    return ca.vertcat(*cholesky_substitute(L, inv, b))


def bind(conv: Converter, binding: Binding) -> None:
    """Evaluate ``binding`` in the graph of ``conv`` (an expression, a linear solve or a total derivative)
    and make its symbols stand for the result in later conversions."""
    v = binding.value
    if isinstance(v, Solve):
        A, b = conv.matrix(v.A), conv.matrix(v.b)
        val = cholesky_solve(A, b) if v.spd else ca.solve(A, b)
    elif isinstance(v, TotalDerivative):
        # a symbol of wrt bound to an expression (an error chain's z) is a fresh SX symbol while expr is
        # differentiated (a converter of its own, so that the shared memo keeps the bound values), and
        # its value is put in afterwards: the partial derivatives at fixed z, as the chain rule wants
        env, fresh, bound = dict(conv.env), [], []
        for s in v.wrt:
            if s in conv.bound or not conv.env[s].is_symbolic():  # a binding's symbol, even one bound to an input
                env[s] = ca.SX.sym(str(s))
                fresh.append(env[s])
                bound.append(conv.env[s])
        local = Converter(env) if fresh else conv
        ex = ca.reshape(local.matrix(v.expr), -1, 1)
        arg = ca.vertcat(*(env[s] for s in v.wrt))
        val = ca.jtimes(ex, arg, ca.reshape(conv.matrix(v.rates), -1, 1))
        if fresh:
            val = ca.substitute(val, ca.vertcat(*fresh), ca.vertcat(*bound))
    else:
        val = ca.reshape(conv.matrix(sp.Matrix(v)), -1, 1)
    if val.numel() != len(binding.symbols):
        raise ValueError(f"binding of {len(binding.symbols)} symbols to {val.numel()} values")
    for k, s in enumerate(binding.symbols):
        conv.env[s] = val[k]
        conv.bound.add(s)


def casadi_function(spec: FunctionSpec, name: str | None = None) -> ca.Function:
    """The CasADi Function of a spec: one dense input per group, one dense output, row-major."""
    ins = [ca.SX.sym(g.name, g.size) for g in spec.inputs]
    env: dict[sp.Symbol, ca.SX] = {}
    for g, x in zip(spec.inputs, ins, strict=True):
        for k, s in enumerate(g.symbols):
            if s in env:
                continue
            env[s] = x[k]
    conv = Converter(env)
    for b in spec.bindings:
        bind(conv, b)
    out = conv.matrix(spec.output)
    flat = ca.reshape(out.T, -1, 1)  # row-major flattening
    flat = ca.densify(ca.cse(flat))
    return ca.Function(name or spec.name, ins, [flat], [g.name for g in spec.inputs], ["out"])
