"""C statements from a CasADi SX Function's instruction list, with CasADi's own C semantics.

CasADi's code generator writes each function as scalar C over its work registers. Two users here
need the same arithmetic written differently:

- the batch loop (templates/c/batch.c.j2) runs W robots per instruction: every value becomes a
  local of a loop over lanes that GCC and Clang vectorize (inputs read at ``a[j * W + l]``);
- a known reference u_r(t) (runtime/simulation/cref.py) becomes C specialised on each interval
  between its breakpoints: comparisons of t with a constant are decided per interval, so a
  piecewise signal computes only the branch that is active.

``program(f)`` turns the instruction list into single-assignment nodes, ``simplify`` folds what is
known (decided comparisons, selections, additions of zero) and drops dead nodes, and ``emit``
prints C. Each operation is printed exactly as CasADi prints it (``x*x`` for SQ, ``(c?a:0)`` for
IF_ELSE_ZERO, ...), so under the same flags the results equal CasADi's C bit for bit (the one
exception: the vectorized sin/cos/exp/log of libmvec, at most a few ulps from libm's).
Imports casadi only (the runtime uses it without sympy).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

import casadi as ca

_OP = {getattr(ca, n): n[3:] for n in dir(ca) if n.startswith("OP_")}

_C = {
    "ADD": "({0}+{1})", "SUB": "({0}-{1})", "MUL": "({0}*{1})", "DIV": "({0}/{1})", "NEG": "(-{0})",
    "SQ": "({0}*{0})", "TWICE": "(2.*{0})", "INV": "(1./{0})", "SIN": "{S}sin({0})", "COS": "{S}cos({0})",
    "TAN": "tan({0})", "EXP": "{S}exp({0})", "LOG": "{S}log({0})", "SQRT": "sqrt({0})", "ASIN": "asin({0})",
    "ACOS": "acos({0})", "ATAN": "atan({0})", "SINH": "sinh({0})", "COSH": "cosh({0})", "TANH": "tanh({0})",
    "ASINH": "asinh({0})", "ACOSH": "acosh({0})", "ATANH": "atanh({0})", "EXPM1": "expm1({0})",
    "LOG1P": "log1p({0})", "FABS": "fabs({0})", "FLOOR": "floor({0})", "CEIL": "ceil({0})", "ERF": "erf({0})",
    "SIGN": "({0}<0?-1.:({0}>0?1.:{0}))", "NOT": "(!{0})", "POW": "{S}pow({0},{1})", "CONSTPOW": "{S}pow({0},{1})",
    "ATAN2": "atan2({0},{1})", "LT": "({0}<{1})", "LE": "({0}<={1})", "EQ": "({0}=={1})", "NE": "({0}!={1})",
    "AND": "({0}&&{1})", "OR": "({0}||{1})", "FMIN": "fmin({0},{1})", "FMAX": "fmax({0},{1})",
    "IF_ELSE_ZERO": "({0}?{1}:0)", "FMOD": "fmod({0},{1})", "HYPOT": "hypot({0},{1})",
    "COPYSIGN": "copysign({0},{1})",
}
_PY: dict[str, Callable[..., float]] = {  # folding constants: the same IEEE operations as the C
    "ADD": lambda a, b: a + b, "SUB": lambda a, b: a - b, "MUL": lambda a, b: a * b, "NEG": lambda a: -a,
    "SQ": lambda a: a * a, "TWICE": lambda a: 2.0 * a, "LT": lambda a, b: float(a < b),
    "LE": lambda a, b: float(a <= b), "EQ": lambda a, b: float(a == b), "NE": lambda a, b: float(a != b),
    "NOT": lambda a: float(not a), "AND": lambda a, b: float(bool(a) and bool(b)),
    "OR": lambda a, b: float(bool(a) or bool(b)), "IF_ELSE_ZERO": lambda c, a: a if c else 0.0,
}
_CMP = {"LT", "LE", "EQ", "NE"}


@dataclass(frozen=True)
class Node:
    op: str  # an operation of _C, or "INPUT" (args = (group, element)), "CONST" (value)
    args: tuple[int, ...] = ()
    value: float = 0.0


@dataclass
class Program:
    nodes: list[Node]
    outputs: dict[int, int]  # output element -> node
    n_out: int


def program(f: ca.Function) -> Program:
    """The single-assignment form of an SX function with one output (CasADi's registers renamed)."""
    nodes: list[Node] = []
    reg: dict[int, int] = {}
    outputs: dict[int, int] = {}
    for k in range(f.n_instructions()):
        op = _OP[f.instruction_id(k)]
        ins, outs = list(f.instruction_input(k)), list(f.instruction_output(k))
        if op == "INPUT":
            nodes.append(Node("INPUT", (ins[0], ins[1])))
        elif op == "CONST":
            nodes.append(Node("CONST", (), float(f.instruction_constant(k))))
        elif op == "ASSIGN":
            reg[outs[0]] = reg[ins[0]]
            continue
        elif op == "OUTPUT":
            if outs[0] != 0:
                raise ValueError("cemit: only the first output of a function is emitted")
            outputs[outs[1]] = reg[ins[0]]
            continue
        elif op in _C:
            nodes.append(Node(op, tuple(reg[i] for i in ins)))
        else:
            raise ValueError(f"cemit: CasADi operation {op} has no C translation here")
        reg[outs[0]] = len(nodes) - 1
    return Program(nodes, outputs, f.nnz_out(0))


def comparisons_with_input(p: Program, group: int = 0, element: int = 0) -> list[float]:
    """The constants c of every comparison of the input (group, element) with a constant (t < c, ...)."""
    out = set()
    for n in p.nodes:
        if n.op in _CMP:
            a, b = (p.nodes[i] for i in n.args)
            for x, y in ((a, b), (b, a)):
                if x.op == "INPUT" and x.args == (group, element) and y.op == "CONST":
                    out.add(y.value)
    return sorted(out)


def decide_on_interval(lo: float, hi: float, group: int = 0, element: int = 0) -> Callable:
    """A rule for ``simplify``: comparisons of the input with a constant, decided for every input value
    strictly between lo and hi (None where the comparison is not decided there)."""

    def rule(node: Node, args: list[Node]):
        if node.op not in _CMP:
            return None
        a, b = args
        if a.op == "INPUT" and a.args == (group, element) and b.op == "CONST":
            c, flip = b.value, False
        elif b.op == "INPUT" and b.args == (group, element) and a.op == "CONST":
            c, flip = a.value, True
        else:
            return None
        below, above = hi <= c, lo >= c  # the whole open interval lies below / above c
        if node.op in ("EQ", "NE"):
            if not (c <= lo or c >= hi):
                return None
            return 0.0 if node.op == "EQ" else 1.0
        if not (below or above):
            return None
        # x OP c for x in (lo, hi): LT/LE true below c; with flip (c OP x) true above c
        if not flip:
            return 1.0 if below else 0.0
        return 1.0 if above else 0.0

    return rule


def simplify(p: Program, rule: Callable | None = None) -> Program:
    """Fold constants and decided comparisons (``rule``), select the known branch of IF_ELSE_ZERO,
    drop additions of zero, and remove the nodes no output reads."""
    nodes: list[Node] = []
    index: dict[int, int] = {}

    def const(v: float) -> int:
        nodes.append(Node("CONST", (), v))
        return len(nodes) - 1

    for k, n in enumerate(p.nodes):
        if n.op in ("INPUT", "CONST"):
            nodes.append(n)
            index[k] = len(nodes) - 1
            continue
        args = [index[i] for i in n.args]
        an = [nodes[i] for i in args]
        decided = rule(n, an) if rule is not None else None
        if decided is not None:
            index[k] = const(decided)
            continue
        known = [a.value if a.op == "CONST" else None for a in an]
        if n.op in _PY and all(v is not None for v in known):
            index[k] = const(_PY[n.op](*known))
            continue
        if n.op == "IF_ELSE_ZERO" and known[0] is not None:
            index[k] = args[1] if known[0] else const(0.0)
            continue
        if n.op == "ADD" and known[1] == 0.0:
            index[k] = args[0]
            continue
        if n.op == "ADD" and known[0] == 0.0:
            index[k] = args[1]
            continue
        if n.op == "SUB" and known[1] == 0.0:
            index[k] = args[0]
            continue
        nodes.append(Node(n.op, tuple(args), n.value))
        index[k] = len(nodes) - 1
    outputs = {j: index[i] for j, i in p.outputs.items()}
    # dead-code elimination, renumbering in order
    live = set(outputs.values())
    for k in range(len(nodes) - 1, -1, -1):
        if k in live:
            live.update(nodes[k].args if nodes[k].op not in ("INPUT", "CONST") else ())
    keep = sorted(live)
    new = {k: i for i, k in enumerate(keep)}
    out_nodes = [Node(nodes[k].op, tuple(new[a] for a in nodes[k].args) if nodes[k].op != "INPUT" else nodes[k].args,
                      nodes[k].value) for k in keep]
    return Program(out_nodes, {j: new[i] for j, i in outputs.items()}, p.n_out)


def c_constant(v: float) -> str:
    if math.isnan(v):
        return "NAN"
    if math.isinf(v):
        return "INFINITY" if v > 0 else "(-INFINITY)"
    r = repr(float(v))
    if "e" not in r and "." not in r and "n" not in r:
        r += "."
    return f"({r})" if r.startswith("-") else r


def emit(p: Program, read: Callable[[int, int], str], write: Callable[[int, str], str], real: str = "double",
         indent: str = "  ", vector_math: str = "") -> list[str]:
    """C statements computing the program: ``read(group, element)`` is the C expression of an input,
    ``write(element, value)`` the statement storing an output (elements no node writes get 0).
    ``vector_math`` prefixes sin/cos/exp/log/pow (the names declared with vector variants)."""
    lines: list[str] = []
    name: dict[int, str] = {}
    for k, n in enumerate(p.nodes):
        if n.op == "INPUT":
            name[k] = read(*n.args)
            continue
        if n.op == "CONST":
            name[k] = c_constant(n.value)
            continue
        expr = _C[n.op].format(*(name[a] for a in n.args), S=vector_math)
        lines.append(f"{indent}const {real} v{k} = {expr};")
        name[k] = f"v{k}"
    for j in range(p.n_out):
        lines.append(indent + write(j, name[p.outputs[j]] if j in p.outputs else "0."))
    return lines
