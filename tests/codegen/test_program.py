"""The program every printer reads (nhcodegen/codegen/program.py): an operation on the same operands is
one node whatever their order, and a sum of several terms adds the late ones last.

Each against an interpreter of the program (numpy, written here) and against CasADi's own evaluation
of the same function; the orders and counts checked are properties a wrong rewrite breaks.
"""

from __future__ import annotations

import math

import casadi as ca
import numpy as np

from nhcodegen.codegen.program import Program, operation_count, program

_RUN = {"ADD": lambda a, b: a + b, "SUB": lambda a, b: a - b, "MUL": lambda a, b: a * b, "DIV": lambda a, b: a / b,
        "NEG": lambda a: -a, "SIN": math.sin, "COS": math.cos, "SQ": lambda a: a * a, "TWICE": lambda a: 2 * a}


def _evaluate(p: Program, *inputs) -> list[float]:
    vals: list[float] = []
    for n in p.nodes:
        if n.op == "INPUT":
            vals.append(float(inputs[n.args[0]][n.args[1]]))
        elif n.op == "CONST":
            vals.append(n.value)
        else:
            vals.append(_RUN[n.op](*(vals[a] for a in n.args)))
    return [vals[p.outputs[j]] for j in range(p.n_out)]


def _depth(p: Program) -> list[int]:
    d: list[int] = []
    for n in p.nodes:
        d.append(0 if n.op in ("INPUT", "CONST") else 1 + max(d[a] for a in n.args))
    return d


def test_a_product_in_either_order_is_one_node():
    x = ca.SX.sym("x", 2)
    f = ca.Function("f", [x], [ca.vertcat(x[0] * x[1] + 1, x[1] * x[0] - 1)])  # CasADi keeps both products
    p = program(f)
    assert sum(1 for n in p.nodes if n.op == "MUL") == 1
    np.testing.assert_array_equal(_evaluate(p, [1.5, -2.25]), np.array(f([1.5, -2.25])).ravel())


def test_a_sum_adds_the_term_computed_last_at_the_end():
    x = ca.SX.sym("x", 5)
    late = ca.sin(ca.cos(x[4] * x[3]) * x[2])  # several operations deep
    f = ca.Function("f", [x], [late + x[0] + x[1] + x[2] + x[3]])  # left to right: late waits for 4 additions
    p = program(f, by_arrival=True)
    d = _depth(p)
    assert _depth(program(f))[program(f).outputs[0]] > d[p.outputs[0]]  # CasADi's order otherwise
    out = p.outputs[0]
    late_node = next(k for k, n in enumerate(p.nodes) if n.op == "SIN")
    assert late_node in p.nodes[out].args  # added last
    assert d[out] == d[late_node] + 1
    assert operation_count(p) == 4 + 4  # the four additions and the four operations of the late term
    rng = np.random.default_rng(1)
    for _ in range(20):
        v = rng.uniform(-2, 2, 5)
        np.testing.assert_allclose(_evaluate(p, v), np.array(f(v)).ravel(), rtol=1e-14, atol=1e-14)


def test_a_partial_sum_read_twice_is_kept():
    x = ca.SX.sym("x", 3)
    s = x[0] + x[1]
    f = ca.Function("f", [x], [ca.vertcat(s + x[2], s * x[2])])
    p = program(f, by_arrival=True)
    assert operation_count(p) == 3
    np.testing.assert_allclose(_evaluate(p, [1.0, 2.0, 3.0]), [6.0, 9.0])
