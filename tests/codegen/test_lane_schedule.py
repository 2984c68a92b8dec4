"""The cutting of a lane loop (nhcodegen/codegen/lane_schedule.py): the reference states found in the
closed loop's own dependencies, the calls in loops by depth, the arithmetic after them, and the parts,
run one after another, computing exactly what the whole program computes."""

from __future__ import annotations

import math

import casadi as ca
import pytest

from nhcodegen.codegen.lane_schedule import CALLS, reference_states, schedule
from nhcodegen.codegen.program import Program, program, simplify

_RUN = {
    "ADD": lambda a, b: a + b, "SUB": lambda a, b: a - b, "MUL": lambda a, b: a * b, "DIV": lambda a, b: a / b,
    "NEG": lambda a: -a, "SQ": lambda a: a * a, "TWICE": lambda a: 2.0 * a, "INV": lambda a: 1.0 / a,
    "SIN": math.sin, "COS": math.cos, "ATAN": math.atan, "EXP": math.exp, "SQRT": math.sqrt,
}


def run(p: Program, inputs: list[list[float]]) -> dict[int, float]:
    """p's outputs (element -> value), computed in float arithmetic node by node."""
    v: list[float] = []
    for n in p.nodes:
        if n.op == "INPUT":
            v.append(inputs[n.args[0]][n.args[1]])
        elif n.op == "CONST":
            v.append(n.value)
        else:
            v.append(_RUN[n.op](*(v[a] for a in n.args)))
    return {j: v[k] for j, k in p.outputs.items()}


def closed_loop(coupled: bool = False) -> Program:
    """A closed loop of the shape the toolchain makes: x = (X, phi, x_r, phi_r), ref = (v_r, w_r), p = (k,):
    the reference pose advances on u_r alone (unless ``coupled``: then phi_r's rate reads X)."""
    x, ref, p = ca.SX.sym("x", 4), ca.SX.sym("ref", 2), ca.SX.sym("p", 1)
    e = ca.cos(x[1]) * (x[2] - x[0]) + ca.sin(x[1]) * ca.sin(x[3])
    u = ref[0] * ca.cos(x[3]) + p[0] * ca.atan(e)  # a call whose argument needs two calls: depth 2
    rate = ref[1] + (x[0] if coupled else 0)
    dx = ca.vertcat(u * ca.cos(x[1]), u * ca.sin(ca.exp(e)), ref[0] * ca.cos(x[3]), rate)
    return simplify(program(ca.Function("f", [x, ref, p], [dx])))


def test_reference_states_are_those_closed_under_the_reference():
    assert reference_states(closed_loop()) == (2, 3)
    assert reference_states(closed_loop(coupled=True)) == ()  # phi_r reads X, and x_r reads phi_r
    x, ref = ca.SX.sym("x", 2), ca.SX.sym("ref", 1)
    not_a_rate = ca.Function("g", [x, ref], [ca.vertcat(ref[0], x[0], x[1])])  # 3 outputs, 2 states
    assert reference_states(simplify(program(not_a_rate))) == ()


@pytest.mark.parametrize("shared", [False, True])
def test_the_parts_compute_the_whole(shared):
    p = closed_loop()
    inputs = [[0.3, -0.4, 1.2, 0.7], [0.5, -0.2], [1.5]]
    shared_inputs = frozenset({(1, 0), (1, 1), (0, 2), (0, 3)}) if shared else frozenset()
    plan = schedule(p, shared_inputs)
    assert (plan.shared is not None) == shared
    parts = ([plan.shared] if plan.shared else []) + list(plan.loops)
    stored = [0.0] * len(plan.stored)
    got: dict[int, float] = {}
    for part in parts:
        out = run(part.program, [*inputs, stored])
        for j, v in out.items():
            if j < p.n_out:
                assert j not in got, f"output {j} written twice"
                got[j] = v
            else:
                stored[j - p.n_out] = v
    assert got == run(p, inputs)  # bit for bit: the same operations in the same order
    # every call in the loop of its depth, the last loop without calls, nothing computed twice
    depths = [sum(1 for n in q.program.nodes if n.op in CALLS) for q in plan.loops]
    assert depths[-1] == 0 and all(d > 0 for d in depths[:-1]) and len(plan.loops) == 4  # cos/sin, atan, exp
    computed = [q.whole[k] for q in parts for k, n in enumerate(q.program.nodes) if n.op not in ("INPUT", "CONST")]
    assert sorted(computed) == sorted(set(computed)) == sorted(plan.number)
    if shared:  # the shared part reads the shared inputs alone; no loop needs phi_r any more
        assert plan.shared is not None
        reads = {tuple(n.args) for n in plan.shared.program.nodes if n.op == "INPUT"}
        assert reads <= shared_inputs and (0, 3) in reads
        assert 2 in plan.shared.program.outputs  # x_r's rate is the shared part's output
        assert not any(n.op == "INPUT" and tuple(n.args) == (0, 3) for q in plan.loops for n in q.program.nodes)
