"""The one walk of a CasADi SX Function's instruction list: a single-assignment program every printer reads.

CasADi's SX functions (after CSE) are a list of instructions over reused work registers. ``program(f)``
walks that list once and renames the registers away: every operation becomes a ``Node`` whose
arguments are the indices of earlier nodes, inputs and constants are nodes too, copies (ASSIGN)
disappear and outputs point at the node they take. Every target prints or runs this program:

- ``codegen/python_printer.py``: one Python body per function, run on floats (math) or on the
  columns of a batch (numpy);
- ``codegen/c_printer.py``: C statements for the scalar library, the batch loop lane by lane and the
  references compiled to C;
- ``runtime/simulation/expression.py``: the numpy interpreter of expression references.

``simplify`` folds what is known (decided comparisons, selections, additions of zero) and drops dead
nodes. The operations keep CasADi's order and meaning, so every printer performs CasADi's arithmetic.
Imports casadi only (the runtime uses it without sympy).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import casadi as ca

_OP = {getattr(ca, n): n[3:] for n in dir(ca) if n.startswith("OP_")}

ARITHMETIC = ("ADD", "SUB", "MUL", "DIV", "NEG", "SQ", "TWICE", "INV", "SIGN")
LOGIC = ("NOT", "LT", "LE", "EQ", "NE", "AND", "OR", "IF_ELSE_ZERO")
# the operations that are one libm call, with the double function's name
LIBM = {
    "SIN": "sin", "COS": "cos", "TAN": "tan", "EXP": "exp", "LOG": "log", "SQRT": "sqrt", "ASIN": "asin",
    "ACOS": "acos", "ATAN": "atan", "SINH": "sinh", "COSH": "cosh", "TANH": "tanh", "ASINH": "asinh",
    "ACOSH": "acosh", "ATANH": "atanh", "EXPM1": "expm1", "LOG1P": "log1p", "FABS": "fabs", "FLOOR": "floor",
    "CEIL": "ceil", "ERF": "erf", "POW": "pow", "CONSTPOW": "pow", "ATAN2": "atan2", "FMIN": "fmin",
    "FMAX": "fmax", "FMOD": "fmod", "HYPOT": "hypot", "COPYSIGN": "copysign",
}
OPERATIONS = frozenset((*ARITHMETIC, *LOGIC, *LIBM))  # every operation a program may hold
COMPARISONS = frozenset(("LT", "LE", "EQ", "NE"))
TRUTH_VALUED = frozenset(LOGIC) - {"IF_ELSE_ZERO"}  # results that are 0 or 1
COMMUTATIVE = frozenset(("ADD", "MUL", "EQ", "NE", "AND", "OR"))

_FOLD: dict[str, Callable[..., float]] = {  # folding constants: the same IEEE operations as the C
    "ADD": lambda a, b: a + b, "SUB": lambda a, b: a - b, "MUL": lambda a, b: a * b, "NEG": lambda a: -a,
    "SQ": lambda a: a * a, "TWICE": lambda a: 2.0 * a, "LT": lambda a, b: float(a < b),
    "LE": lambda a, b: float(a <= b), "EQ": lambda a, b: float(a == b), "NE": lambda a, b: float(a != b),
    "NOT": lambda a: float(not a), "AND": lambda a, b: float(bool(a) and bool(b)),
    "OR": lambda a, b: float(bool(a) or bool(b)), "IF_ELSE_ZERO": lambda c, a: a if c else 0.0,
}


@dataclass(frozen=True)
class Node:
    op: str  # an operation of OPERATIONS, or "INPUT" (args = (group, element)), "CONST" (value)
    args: tuple[int, ...] = ()
    value: float = 0.0


@dataclass
class Program:
    nodes: list[Node]
    outputs: dict[int, int]  # output element -> node
    n_out: int
    n_in: tuple[int, ...] = ()  # the number of entries of every input group

    def operands(self, k: int) -> tuple[int, ...]:
        """The nodes node k reads (none for inputs and constants)."""
        n = self.nodes[k]
        return () if n.op in ("INPUT", "CONST") else n.args


def _dense(f: ca.Function) -> None:
    for i in range(f.n_in()):
        if f.nnz_in(i) != f.numel_in(i):
            raise ValueError(f"program: input {i} of {f.name()} is sparse; the printers need dense inputs")
    if f.n_out() and f.nnz_out(0) != f.numel_out(0):
        raise ValueError(f"program: the output of {f.name()} is sparse; the printers need a dense output")


def operation_key(op: str, args) -> tuple[str, tuple[int, ...]]:
    """What identifies an operation's value: the operation and its operands, those of a commutative
    operation in ascending order (the node keeps the order of its first occurrence)."""
    return op, tuple(sorted(args)) if op in COMMUTATIVE else tuple(args)


def program(f: ca.Function, by_arrival: bool = False) -> Program:
    """The single-assignment form of an SX function with one dense output (CasADi's registers renamed),
    each operation on the same operands once (a * b and b * a: IEEE addition and multiplication commute
    exactly, so nothing a printer computes changes); ``by_arrival``: its sums reordered by
    sums_by_arrival (the hoisted closed loop of the simulation loops: there the order is speed, and
    elsewhere each function computes CasADi's own order, so that CasADi's evaluation of it agrees to the
    last bits even where a model's sums cancel, as the bicycle's do)."""
    _dense(f)
    nodes: list[Node] = []
    reg: dict[int, int] = {}
    computed: dict[tuple, int] = {}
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
                raise ValueError(f"program: only the first output of a function is printed ({f.name()})")
            outputs[outs[1]] = reg[ins[0]]
            continue
        elif op in OPERATIONS:
            key = operation_key(op, [reg[i] for i in ins])
            if key in computed:  # CasADi's CSE keeps a * b and b * a apart: one node for both
                reg[outs[0]] = computed[key]
                continue
            nodes.append(Node(op, tuple(reg[i] for i in ins)))
            computed[key] = len(nodes) - 1
        else:
            raise ValueError(f"program: CasADi operation {op} of {f.name()} has no printer here")
        reg[outs[0]] = len(nodes) - 1
    p = Program(nodes, outputs, f.nnz_out(0) if f.n_out() else 0, tuple(f.nnz_in(i) for i in range(f.n_in())))
    return sums_by_arrival(p) if by_arrival else p


# latencies (in additions) for ordering a sum's terms: what a loop that runs one program after another
# waits for is the longest chain of dependent operations, not their number
_LATENCY = {"DIV": 3.5, "SQRT": 4.5, "INV": 3.5, **{op: 10.0 for op in LIBM if op not in ("FABS", "SQRT")}}


def sums_by_arrival(p: Program) -> Program:
    """``p`` with every sum of three or more terms (a tree of additions whose inner results nothing else
    reads) added in the order its terms become available: the two earliest first, then each next one
    (a Huffman merge on the depth of the longest dependency chain), so that a term computed late waits
    for one addition instead of a chain of them. The same number of operations; the terms are added in
    another order, so the result differs from left to right by rounding (every printer reads this
    program, so all backends still compute the same numbers). Subtractions are left where they are:
    merging them too (a - b kept a - b) found the same depth and ran 2 % slower on fukao2000's loop."""
    uses = use_counts(p)
    absorbed = {a for n in p.nodes if n.op == "ADD" for a in n.args if p.nodes[a].op == "ADD" and uses[a] == 1}
    if not absorbed:
        return p

    def terms(k: int) -> list[int]:  # the summands of the sum rooted at k
        out, stack = [], [k]
        while stack:
            j = stack.pop()
            if j == k or j in absorbed:
                stack += reversed(p.nodes[j].args)
            else:
                out.append(j)
        return out

    nodes: list[Node] = []
    index: dict[int, int] = {}
    depth: list[float] = []
    for k, n in enumerate(p.nodes):
        if k in absorbed:
            continue
        if n.op == "ADD" and any(a in absorbed for a in n.args):
            heap = sorted((depth[index[t]], index[t]) for t in terms(k))  # (depth, node): the earliest first
            while len(heap) > 1:
                (da, a), (db, b) = heap[0], heap[1]
                nodes.append(Node("ADD", (a, b)))
                depth.append(max(da, db) + 1.0)
                heap = sorted([*heap[2:], (depth[-1], len(nodes) - 1)])
            index[k] = heap[0][1]
            continue
        args = tuple(index[a] for a in n.args) if n.op not in ("INPUT", "CONST") else n.args
        nodes.append(Node(n.op, args, n.value))
        depth.append(0.0 if n.op in ("INPUT", "CONST") else
                     max((depth[a] for a in args), default=0.0) + _LATENCY.get(n.op, 1.0))
        index[k] = len(nodes) - 1
    return Program(nodes, {j: index[i] for j, i in p.outputs.items()}, p.n_out, p.n_in)


def operation_count(p: Program) -> int:
    """The arithmetic and libm operations of a program (inputs and constants excluded)."""
    return sum(1 for n in p.nodes if n.op not in ("INPUT", "CONST"))


def use_counts(p: Program) -> list[int]:
    """How many times each node is read: as an operand (twice for x * x written MUL(x, x)) or as an output."""
    uses = [0] * len(p.nodes)
    for k in range(len(p.nodes)):
        for a in p.operands(k):
            uses[a] += 1
    for k in p.outputs.values():
        uses[k] += 1
    return uses


def angle_inputs(p: Program, group: int = 0) -> tuple[int, ...]:
    """The entries e of input ``group`` whose cosine or sine the program takes (COS or SIN of the input
    itself, not of an expression of it), sorted."""
    found = set()
    for n in p.nodes:
        if n.op in ("COS", "SIN"):
            a = p.nodes[n.args[0]]
            if a.op == "INPUT" and a.args[0] == group:
                found.add(a.args[1])
    return tuple(sorted(found))


def trig_as_inputs(p: Program, angles: tuple[int, ...], group: int = 0) -> Program:
    """``p`` with cos and sin of the entries ``angles`` of input ``group`` read from a new last input group
    instead of computed: cos of angles[j] is its element 2 j, sin element 2 j + 1. Every other node keeps
    its place and operation, so the program computes what p computes from those values (the simulation
    loops pass them rotated between RK4 stages, templates/c/library.c.j2)."""
    new = len(p.n_in)
    slot = {a: j for j, a in enumerate(angles)}
    nodes = []
    for n in p.nodes:
        a = p.nodes[n.args[0]] if n.op in ("COS", "SIN") else None
        if a is not None and a.op == "INPUT" and a.args[0] == group and a.args[1] in slot:
            nodes.append(Node("INPUT", (new, 2 * slot[a.args[1]] + (n.op == "SIN"))))
        else:
            nodes.append(n)
    return Program(nodes, dict(p.outputs), p.n_out, (*p.n_in, 2 * len(angles)))


def comparisons_with_input(p: Program, group: int = 0, element: int = 0) -> list[float]:
    """The constants c of every comparison of the input (group, element) with a constant (t < c, ...)."""
    out = set()
    for n in p.nodes:
        if n.op in COMPARISONS:
            a, b = (p.nodes[i] for i in n.args)
            for x, y in ((a, b), (b, a)):
                if x.op == "INPUT" and x.args == (group, element) and y.op == "CONST":
                    out.add(y.value)
    return sorted(out)


def decide_on_interval(lo: float, hi: float, group: int = 0, element: int = 0) -> Callable:
    """A rule for ``simplify``: comparisons of the input with a constant, decided for every input value
    strictly between lo and hi (None where the comparison is not decided there)."""

    def rule(node: Node, args: list[Node]):
        if node.op not in COMPARISONS:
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
    drop additions of zero, compute an operation once where CasADi's CSE left it twice (a * b and
    b * a: IEEE addition and multiplication commute exactly), and remove the nodes no output reads."""
    nodes: list[Node] = []
    index: dict[int, int] = {}
    computed: dict[tuple, int] = {}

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
        if n.op in _FOLD and all(v is not None for v in known):
            index[k] = const(_FOLD[n.op](*known))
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
        key = operation_key(n.op, args)
        seen = computed.get(key)
        if seen is not None:  # the same operation on the same values (in either order): computed once
            index[k] = seen
            continue
        nodes.append(Node(n.op, tuple(args), n.value))
        index[k] = computed[key] = len(nodes) - 1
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
    return Program(out_nodes, {j: new[i] for j, i in outputs.items()}, p.n_out, p.n_in)
