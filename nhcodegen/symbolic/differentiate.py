"""d/ds of sympy expressions with each distinct subexpression differentiated once, by sympy's own rules.

sympy's ``diff`` walks an expression as a tree: a subexpression that occurs k times is differentiated k
times, and every level recomputes the free symbols of its subtree and searches its result for
Derivatives to make canonical. The expressions of a derivation are graphs with much sharing: the
entries of a mass matrix repeat the same products of sines and cosines, the entries of one column of V
in eq. (1) differentiate the same entries of M. ``Differentiator`` memoizes on (expression, symbol) and
applies the rules sympy applies, built the way sympy builds them:

- ``Add``: the sum of the derivatives of the terms (``Add._eval_derivative``);
- ``Mul``: the general Leibniz rule in sympy's term order (``Mul._eval_derivative_n_times``, n = 1);
- ``Pow``: d(b**e) = b**e (e' log b + b' e / b) (``Pow._eval_derivative``);
- a function whose derivative is sympy's chain rule (sin, cos, sqrt's Pow aside, atan2, ...): the sum of
  ``fdiff(i) * d(arg_i)`` over the arguments whose derivative is not zero (``Function._eval_derivative``);
- a subexpression free of s: 0; s itself: 1.

Every other node (an undefined function, Abs, Piecewise, a Derivative, a variable that is not a
Symbol) goes to sympy's ``diff``. The results are sympy's, term for term
(tests/symbolic/test_differentiate.py compares them on every shipped robot and on expressions of each
kind), so a derivation through it gives the same generated files.
"""

from __future__ import annotations

import sympy as sp
from sympy.core.basic import Basic
from sympy.core.function import AppliedUndef, ArgumentIndexError, Function
from sympy.ntheory.multinomial import multinomial_coefficients_iterator

_BASIC_FREE = Basic.free_symbols
_DEFAULT_N_TIMES = Basic._eval_derivative_n_times
_CHAIN_RULE = Function._eval_derivative


class Differentiator:
    """Memoized d/ds for many expressions that share subexpressions: call it as ``d(expr, s)``.

    One instance per task (a matrix, a derivation step): its memo holds every subexpression it has
    seen with its free symbols and derivatives, and is dropped with it."""

    def __init__(self) -> None:
        self._free: dict[sp.Basic, frozenset] = {}
        self._derivative: dict[tuple[sp.Basic, sp.Basic], sp.Expr] = {}
        self._fdiff: dict[tuple[sp.Basic, int], sp.Expr] = {}
        self._log: dict[sp.Basic, sp.Expr] = {}

    def free_symbols(self, e: sp.Basic) -> frozenset:
        """``e.free_symbols``, each distinct subexpression's computed once."""
        found = self._free.get(e)
        if found is not None:
            return found
        if e.args and type(e).free_symbols is _BASIC_FREE:  # the union of the arguments' (Basic's rule)
            out = frozenset().union(*[self.free_symbols(a) for a in e.args])
        else:  # a symbol, a number, or a node with bound variables of its own
            out = frozenset(e.free_symbols)
        self._free[e] = out
        return out

    def __call__(self, e, s: sp.Basic) -> sp.Expr:
        e = sp.sympify(e)
        if not isinstance(s, sp.Symbol):
            return e.diff(s)
        key = (e, s)
        found = self._derivative.get(key)
        if found is not None:
            return found
        out = self._rule(e, s)
        self._derivative[key] = out
        return out

    def matrix(self, m: sp.MatrixBase, s: sp.Basic) -> sp.Matrix:
        """d(m)/ds entry by entry (``m.diff(s)``)."""
        return sp.Matrix(m.rows, m.cols, [self(e, s) for e in m])

    def jacobian(self, f: sp.MatrixBase, wrt) -> sp.Matrix:
        """d f_i / d wrt_j of a column ``f`` (``f.jacobian(wrt)``)."""
        wrt = list(wrt)
        return sp.Matrix(len(f), len(wrt), [self(e, s) for e in f for s in wrt])

    def _rule(self, e: sp.Basic, s: sp.Symbol) -> sp.Expr:
        if s not in self.free_symbols(e):
            return sp.S.Zero
        if e == s:
            return sp.S.One
        kind = type(e)
        if kind is sp.Add:
            return sp.Add(*[self(a, s) for a in e.args])
        if kind is sp.Mul:
            args = e.args
            terms = []
            for orders, c in multinomial_coefficients_iterator(len(args), 1):
                p = sp.Mul(*[self(a, s) if k else a for k, a in zip(orders, args, strict=True)])
                terms.append(c * p)
            return sp.Add(*terms)
        if kind is sp.Pow:
            base, exp = e.args
            return e * (self(exp, s) * self._log_of(base) + self(base, s) * exp / base)
        if (isinstance(e, Function) and not isinstance(e, AppliedUndef) and kind._eval_derivative is _CHAIN_RULE
                and kind._eval_derivative_n_times is _DEFAULT_N_TIMES):
            terms = []
            for i, a in enumerate(e.args, 1):
                da = self(a, s)
                if da.is_zero:
                    continue
                terms.append(self._fdiff_of(e, i) * da)
            return sp.Add(*terms)
        return e.diff(s)

    def _log_of(self, base: sp.Basic) -> sp.Expr:
        found = self._log.get(base)
        if found is None:
            found = self._log[base] = sp.log(base)
        return found

    def _fdiff_of(self, e: Function, i: int) -> sp.Expr:
        key = (e, i)
        found = self._fdiff.get(key)
        if found is None:
            try:
                found = e.fdiff(i)
            except ArgumentIndexError:
                found = Function.fdiff(e, i)
            self._fdiff[key] = found
        return found
