"""derivation.json and derivation.md print every expression as sympy's str (terms in lex order) does:
expr_string memoizes subexpressions (symbolic/derivation.py, _LexPrinter), and must give sympy's text."""

from __future__ import annotations

from concurrent.futures import ThreadPoolExecutor

import sympy as sp

from nhcodegen.symbolic.derivation import expr_string


def _expressions() -> list:
    x, y, phi, m = sp.symbols("x y phi m")
    shared = sp.sin(phi) * m / 2 + sp.Rational(3, 7) * y
    return [
        shared, shared ** 2 - x * shared, sp.cos(phi) * shared + sp.Float(0.25) * x,  # a subexpression repeated
        sp.Float(1.5) * y, sp.Float(1.5), sp.Float("0.1000", 30) + y,  # a Float below the top, then at it
        -x - y, sp.Matrix([[x, -shared], [shared, 1]]), (x + y) / (1 - sp.sqrt(x ** 2 + 1)),
        sp.Piecewise((x, x > 0), (-shared, True)), sp.Derivative(sp.Function("f")(x), x), sp.I * x + sp.pi,
    ]


def test_expr_string_is_sympys_str_in_lex_order():
    for e in _expressions() * 2:  # the second round reads the memo
        assert expr_string(e) == sp.sstr(e, order="lex"), e


def test_values_that_compare_equal_print_as_each_is():
    """True == 1 == Integer(1) and 1/3 == Float(1/3) as dictionary keys; each prints as sympy prints it."""
    x = sp.Symbol("x")
    for first, then in [(("flag", True), x + 1), (("c", 1 / 3), x + sp.Float(1 / 3)), ((1, 1.0), (1, 1)),
                        (True, 1), (sp.Float(0.5, 30) + x, sp.Float(0.5) + x)]:
        for e in (first, then):
            assert expr_string(e) == sp.sstr(e, order="lex"), e


def test_expr_string_from_several_threads():
    exprs = [e + k for k in range(40) for e in _expressions()[:3]]
    want = [sp.sstr(e, order="lex") for e in exprs]
    with ThreadPoolExecutor(4) as pool:
        assert list(pool.map(expr_string, exprs)) == want
