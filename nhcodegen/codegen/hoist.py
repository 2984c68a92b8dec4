"""Hoisting the parameter-only work of a function out of a simulation loop.

In a fixed-step run the parameters do not change, yet the closed loop recomputes everything that
depends on them alone (M_bar, r / 2b, 1 / K2, the Cholesky factor of M_bar, ...) four times per
step. ``split(spec, group)`` rewrites a FunctionSpec into

    pre(params) -> h            every maximal parameter-only subexpression (reciprocals included,
                                so that the loop multiplies instead of dividing), and the inverse of
                                any parameter-only matrix that a binding solves with (from its
                                Cholesky factor: the solve is then a product, two operations deep
                                where the substitutions were 4 n: the loop's critical path)
    core(x, ..., params, h)     the rest, which the generated simulation loop calls

with core(x, ..., params, pre(params)) equal to the original function.
"""

from __future__ import annotations

import casadi as ca
import sympy as sp

from nhcodegen.spec.module_spec import Binding, FunctionSpec, Solve, TotalDerivative
from nhcodegen.spec.to_casadi import Converter, bind, cholesky_factor, cholesky_substitute


class _Hoister:
    def __init__(self, params: set[sp.Symbol]) -> None:
        self.params = params
        self.exprs: list[sp.Expr] = []
        self.symbols: list[sp.Symbol] = []
        self.memo: dict[sp.Expr, sp.Expr] = {}
        # per subexpression (a tree shares them): whether it is parameter-only, and what it becomes;
        # sympy recomputes free_symbols over the whole subtree at every access
        self._only: dict[sp.Basic, bool] = {}
        self._done: dict[sp.Basic, sp.Basic] = {}

    def _param_only(self, e) -> bool:
        hit = self._only.get(e)
        if hit is None:
            free = e.free_symbols
            hit = self._only[e] = bool(free) and free <= self.params
        return hit

    def _new(self, e: sp.Expr) -> sp.Symbol:
        hit = self.memo.get(e)
        if hit is None:
            hit = sp.Symbol(f"_h{len(self.symbols)}")
            self.memo[e] = hit
            self.exprs.append(e)
            self.symbols.append(hit)
        return hit

    def __call__(self, e):
        e = sp.sympify(e)
        if e.is_Atom:
            return e
        hit = self._done.get(e)
        if hit is None:
            hit = self._done[e] = self._hoisted(e)
        return hit

    def _hoisted(self, e):
        if self._param_only(e) and not isinstance(e, sp.Piecewise | sp.ITE):
            return self._new(e)
        if e.is_Add or e.is_Mul:
            const = [a for a in e.args if self._param_only(a) or a.is_Number]
            rest = [self(a) for a in e.args if not (self._param_only(a) or a.is_Number)]
            if len(const) > 1 or (const and not const[0].is_Number and not const[0].is_Symbol):
                grouped = e.func(*const)
                const = [self._new(grouped)] if not grouped.is_Number else [grouped]
            return e.func(*const, *rest)
        return e.func(*[self(a) for a in e.args])


def split(spec: FunctionSpec, param_group: str, prefix: str) -> tuple[ca.Function, ca.Function, int]:
    """The pre and core CasADi functions of ``spec`` (see the module docstring)."""
    group = next(g for g in spec.inputs if g.name == param_group)
    H = _Hoister(set(group.symbols))
    new_bindings: list[Binding] = []
    factored: list[tuple[Binding, sp.Matrix]] = []
    for b in spec.bindings:
        v = b.value
        if isinstance(v, Solve):
            A = v.A
            if v.spd and A.free_symbols <= H.params:
                factored.append((b, A))
                new_bindings.append(Binding(b.symbols, Solve(A, v.b.applyfunc(H), spd=True)))
                continue
            new_bindings.append(Binding(b.symbols, Solve(v.A.applyfunc(H), v.b.applyfunc(H), v.spd)))
        elif isinstance(v, TotalDerivative):
            new_bindings.append(Binding(b.symbols, TotalDerivative(v.expr.applyfunc(H), v.wrt, v.rates.applyfunc(H))))
        else:
            new_bindings.append(Binding(b.symbols, sp.Matrix(v).applyfunc(H)))
    output = spec.output.applyfunc(H)

    # pre(params): the hoisted expressions, then the inverse (row by row) of every factored matrix,
    # column j the Cholesky solve of e_j
    p_sym = ca.SX.sym(group.name, group.size)
    conv = Converter({s: p_sym[k] for k, s in enumerate(group.symbols)})
    pre_vals = [conv(e) for e in H.exprs]
    factors = []
    for _, A in factored:
        L, inv = cholesky_factor(conv.matrix(A))
        n = A.rows
        cols = [cholesky_substitute(L, inv, [1.0 if i == j else 0.0 for i in range(n)]) for j in range(n)]
        factors.append((len(pre_vals), n))
        pre_vals += [cols[j][i] for i in range(n) for j in range(n)]
    n_pre = len(pre_vals)
    pre = ca.Function(f"{prefix}_cs_{spec.name}_pre", [p_sym], [ca.densify(ca.vertcat(*pre_vals)) if pre_vals
                                                                 else ca.SX(0, 1)], [group.name], ["pre"])

    # core(inputs..., pre)
    ins = [ca.SX.sym(g.name, g.size) for g in spec.inputs]
    h_sym = ca.SX.sym("pre", n_pre)
    env: dict = {}
    for g, x in zip(spec.inputs, ins, strict=True):
        for k, s in enumerate(g.symbols):
            env.setdefault(s, x[k])
    for k, s in enumerate(H.symbols):
        env[s] = h_sym[k]
    conv = Converter(env)
    fac_iter = iter(factors)
    for b in new_bindings:
        v = b.value
        if isinstance(v, Solve) and v.spd and v.A.free_symbols <= H.params:
            start, n = next(fac_iter)
            _solve_with_factor(conv, b, h_sym, start, n)
        else:
            bind(conv, b)
    out = ca.densify(ca.cse(ca.reshape(conv.matrix(output).T, -1, 1)))
    core = ca.Function(f"{prefix}_cs_{spec.name}_core", [*ins, h_sym], [out], [*(g.name for g in spec.inputs), "pre"],
                       ["out"])
    return pre, core, n_pre


def _solve_with_factor(conv: Converter, b: Binding, h: ca.SX, start: int, n: int) -> None:
    """x = A^-1 rhs, A^-1 read (row by row) from the precomputed vector h."""
    rhs = conv.matrix(b.value.b)  # type: ignore[union-attr]  # only Solve bindings come here
    for i, s_ in enumerate(b.symbols):
        acc = h[start + i * n] * rhs[0]
        for j in range(1, n):
            acc = acc + h[start + i * n + j] * rhs[j]
        conv.env[s_] = acc


def hoist_targets(spec) -> list[tuple[str, str]]:
    """(function, parameter group) pairs whose parameter-only part the backends hoist: the closed
    loop of a module that has one (STATE_NAMES), with its parameter group."""
    cl = spec.closed_loop
    if cl is None:
        return []
    f = spec.function(cl.rhs)
    if not any(g.name == cl.params for g in f.inputs):
        return []
    return [(cl.rhs, cl.params)]
