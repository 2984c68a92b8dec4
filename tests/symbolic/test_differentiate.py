"""symbolic/differentiate.py against sympy's own diff: the same expression, term for term (``==`` is
sympy's structural equality), on the energies and mass matrices of every shipped robot and on random
expressions of every node kind (hypothesis); and each distinct subexpression differentiated once."""

from __future__ import annotations

import sympy as sp
from conftest import ROBOTS
from hypothesis import given, settings
from hypothesis import strategies as st

from nhcodegen.symbolic.differentiate import Differentiator
from nhcodegen.symbolic.dynamics import mass_matrix

x, y, z = sp.symbols("x y z")
f = sp.Function("f")


def test_every_shipped_robots_energies_and_mass_matrix_differentiate_as_sympy_does(results):
    for name in ROBOTS:
        r = results[name].derivation.robot  # the description as the run's derivation loaded it
        q, dq = list(r.q.q), list(r.q.dq)
        d = Differentiator()  # one memo for the whole robot, as the derivation shares one per matrix
        for v in dq:
            assert d(r.T, v) == sp.diff(r.T, v), (name, v)
        for v in q:
            assert d(r.U, v) == sp.diff(r.U, v), (name, v)
        M = mass_matrix(r.T, dq, q)
        # the bicycle's whole dM/dq takes sympy seconds: its first row, every coordinate
        rows = 1 if name == "bicycle" else M.rows
        for v in q:
            for i in range(rows):
                for j in range(M.cols):
                    assert d(M[i, j], v) == sp.diff(M[i, j], v), (name, i, j, v)
        assert d.matrix(M[:rows, :], q[-1]) == M[:rows, :].diff(q[-1])


def test_each_rule_and_the_fallbacks():
    cases = [
        x + y, x * y * z, 3 * x**2 * y, (x + y) ** 3, x**y, y**x, sp.sqrt(x**2 + y), 1 / (x + sp.cos(y)),
        sp.sin(x * y), sp.cos(x) ** 2, sp.tan(x), sp.exp(x * y), sp.log(x + y), sp.atan2(y, x),
        sp.Abs(x - y), sp.sign(x) * x, sp.Piecewise((x**2, y > 0), (sp.sin(x), True)), f(x) * sp.sin(f(x)),
        sp.Derivative(f(x, y), y), sp.Max(x, y**2), sp.Integer(4), sp.pi * y, x, z,
    ]
    d = Differentiator()
    for e in cases:
        for v in (x, y):
            assert d(e, v) == sp.diff(e, v), (e, v)
    # a variable that is not a Symbol goes to sympy
    t = sp.Symbol("t")
    g = sp.Function("g")(t)
    assert d(sp.sin(g) * g, g) == sp.diff(sp.sin(g) * g, g)
    # plain numbers are sympified, as diff does
    assert d(3, x) == 0


def test_matrix_and_jacobian_are_sympys():
    d = Differentiator()
    F = sp.Matrix([x * sp.sin(y), y**2 * z, sp.exp(x * z)])
    assert d.jacobian(F, (x, y, z)) == F.jacobian(sp.Matrix([x, y, z]))
    m = sp.Matrix([[x * y, sp.cos(x)], [y, x**3]])
    assert d.matrix(m, x) == m.diff(x)


def _distinct(e, seen: set) -> set:
    """The distinct subexpressions of e, walked as a graph (each once)."""
    if e not in seen:
        seen.add(e)
        for a in e.args:
            _distinct(a, seen)
    return seen


def test_each_distinct_subexpression_is_differentiated_once(monkeypatch):
    """A chain e_k+1 = sin(e_k) * e_k + e_k: a tree of some 3**k nodes, a graph of 3k. sympy's diff
    walks the tree; the memo differentiates each node of the graph once per variable."""
    e = x
    for _ in range(9):
        e = sp.sin(e) * e + e
    nodes = _distinct(e, set())
    calls = []
    real = Differentiator._rule
    monkeypatch.setattr(Differentiator, "_rule", lambda self, ex, s: calls.append(ex) or real(self, ex, s))
    Differentiator()(e, x)
    assert len(calls) == len(set(calls)) == len(nodes) < 40
    calls.clear()
    Differentiator()(e, y)  # free of y: one look at the top
    assert calls == [e]
    small = x
    for _ in range(4):
        small = sp.sin(small) * small + small
    assert Differentiator()(small, x) == sp.diff(small, x)  # the same rules where sympy can follow


_leaf = st.sampled_from([x, y, z, sp.Integer(2), sp.Integer(-3), sp.Rational(1, 2), sp.pi])
_unary = [sp.sin, sp.cos, sp.exp, sp.sqrt, sp.tan, lambda a: sp.log(a + 5), sp.Abs, lambda a: f(a)]


def _node(children):
    return st.one_of(
        st.builds(lambda a, b: a + b, children, children),
        st.builds(lambda a, b: a * b, children, children),
        st.builds(lambda a, b, c: a * b * c, children, children, children),
        st.builds(lambda a, k: a**k, children, st.sampled_from([2, -1, sp.Rational(1, 2)])),
        # a symbolic exponent (numbers to numeric powers would make sympy compute towers of integers)
        st.builds(lambda a, b: a**b, children, st.sampled_from([x, y, x * y, z - 1])),
        st.builds(lambda g, a: g(a), st.sampled_from(_unary), children),
        st.builds(lambda a, b: sp.atan2(a, b), children, children),
    )


@settings(max_examples=150, deadline=None)
@given(st.recursive(_leaf, _node, max_leaves=10))
def test_random_expressions_differentiate_as_sympy_does(e):
    d = Differentiator()
    for v in (x, y):
        assert d(e, v) == sp.diff(e, v), (e, v)
