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
import re
from collections.abc import Callable
from dataclasses import dataclass

import casadi as ca

_OP = {getattr(ca, n): n[3:] for n in dir(ca) if n.startswith("OP_")}

# Each operation as CasADi's C code generator writes it, except that truth values are tested with an
# explicit != 0 (CasADi writes !x, x?a:0, x&&y: the same values, NaN included, but an implicit
# float-to-bool conversion that clang's -Wfloat-conversion rejects); {fn} is the libm function (printed by the
# target: ``sin`` / ``sinf`` / a vector variant), {one} and {two} the constants 1 and 2 in the target's type.
_C = {
    "ADD": "({0}+{1})", "SUB": "({0}-{1})", "MUL": "({0}*{1})", "DIV": "({0}/{1})", "NEG": "(-{0})",
    "SQ": "({0}*{0})", "TWICE": "({two}*{0})", "INV": "({one}/{0})",
    "SIGN": "({0}<0?-{one}:({0}>0?{one}:{0}))", "NOT": "({0}==0)", "LT": "({0}<{1})", "LE": "({0}<={1})",
    "EQ": "({0}=={1})", "NE": "({0}!={1})", "AND": "({0}!=0&&{1}!=0)",
    "OR": "({0}!=0||{1}!=0)", "IF_ELSE_ZERO": "({0}!=0?{1}:0)",
}
# operations that are one libm call: the operation -> the double function's name
LIBM = {
    "SIN": "sin", "COS": "cos", "TAN": "tan", "EXP": "exp", "LOG": "log", "SQRT": "sqrt", "ASIN": "asin",
    "ACOS": "acos", "ATAN": "atan", "SINH": "sinh", "COSH": "cosh", "TANH": "tanh", "ASINH": "asinh",
    "ACOSH": "acosh", "ATANH": "atanh", "EXPM1": "expm1", "LOG1P": "log1p", "FABS": "fabs", "FLOOR": "floor",
    "CEIL": "ceil", "ERF": "erf", "POW": "pow", "CONSTPOW": "pow", "ATAN2": "atan2", "FMIN": "fmin",
    "FMAX": "fmax", "FMOD": "fmod", "HYPOT": "hypot", "COPYSIGN": "copysign",
}
for _op, _fn in LIBM.items():
    _C[_op] = "{fn}({0},{1})" if _fn in ("pow", "atan2", "fmin", "fmax", "fmod", "hypot", "copysign") else "{fn}({0})"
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
    """A double constant as C reads it back exactly (the shortest repr, always with a '.' or an exponent)."""
    if math.isnan(v):
        return "NAN"
    if math.isinf(v):
        return "INFINITY" if v > 0 else "(-INFINITY)"
    r = repr(float(v))
    if "e" not in r and "." not in r and "n" not in r:
        r += "."
    return f"({r})" if r.startswith("-") else r


@dataclass(frozen=True)
class CStyle:
    """How one C target prints what the walk produces: the type of the temporaries, the name of each
    libm function (``fn("sin")``: ``sin``, a macro that is ``sinf`` in float, a vector variant) and
    each constant (``const(0.5)``: ``0.5``, or a macro that adds the f suffix in float)."""

    real: str = "double"
    fn: Callable[[str], str] = str
    const: Callable[[float], str] = c_constant


def real_constant(macro: str, real: str) -> Callable[[float], str]:
    """Constants written through ``macro`` (``NHC_K(0.5)``: 0.5 in double, 0.5f in float); NaN and
    infinities are C99's float macros cast to ``real``."""

    def const(v: float) -> str:
        if math.isnan(v) or math.isinf(v):
            return f"(({real}){c_constant(v)})"
        r = c_constant(abs(v))
        return f"(-{macro}({r}))" if math.copysign(1.0, v) < 0 else f"{macro}({r})"

    return const


def operation_count(p: Program) -> int:
    """The arithmetic and libm operations of a program (inputs and constants excluded)."""
    return sum(1 for n in p.nodes if n.op not in ("INPUT", "CONST"))


def emit(p: Program, read: Callable[[int, int], str], write: Callable[[int, str], str],
         style: CStyle = CStyle(), indent: str = "  ", temp: str = "t",
         local: Callable[[int, int], str] | None = None) -> list[str]:
    """C statements computing the program: ``read(group, element)`` is the C expression of an input,
    ``write(element, value)`` the statement storing an output (elements no node writes get 0).
    Temporaries are ``const <real> t0, t1, ...`` numbered in the order they are computed. With
    ``local(group, element)`` (a C name) every input is read once into that local, right before the
    first operation that needs it: short live ranges, as CasADi's own code reads its inputs (reading
    them all at the top was measured 10-15 % slower in the simulation loop at -O3 -march=native)."""
    lines: list[str] = []
    name: dict[int, str] = {}
    pending: dict[str, str] = {}  # the locals of inputs not read yet -> their declaration
    declared: set[str] = set()
    one, two = style.const(1.0), style.const(2.0)
    stores: dict[int, list[int]] = {}  # node -> the output elements it is
    for j, k in sorted(p.outputs.items()):
        stores.setdefault(k, []).append(j)
    n_temp = 0
    for k, n in enumerate(p.nodes):
        if n.op == "INPUT":
            if local is None:
                name[k] = read(*n.args)
            else:
                name[k] = local(*n.args)
                if name[k] not in declared:
                    declared.add(name[k])
                    pending[name[k]] = f"{indent}const {style.real} {name[k]} = {read(*n.args)};"
            continue
        if n.op == "CONST":
            name[k] = style.const(n.value)
            continue
        lines += [pending.pop(name[a]) for a in dict.fromkeys(n.args) if name[a] in pending]
        expr = _C[n.op].format(*(name[a] for a in n.args), fn=style.fn(LIBM.get(n.op, "")), one=one, two=two)
        t = f"{temp}{n_temp}"
        n_temp += 1
        lines.append(f"{indent}const {style.real} {t} = {expr};")
        name[k] = t
        # an output is stored as soon as it is computed (as CasADi does): shorter live ranges
        lines += [indent + write(j, t) for j in stores.pop(k, [])]
    done = {j for js in stores.values() for j in js}
    for j in range(p.n_out):  # the outputs that are inputs, constants or never written
        if j in done or j not in p.outputs:
            node = p.outputs.get(j)
            if node is not None and name[node] in pending:
                lines.append(pending.pop(name[node]))
            lines.append(indent + write(j, name[node] if node is not None else "0"))
    return lines


_C_RESERVED = {
    "auto", "break", "case", "char", "const", "continue", "default", "do", "double", "else", "enum", "extern",
    "float", "for", "goto", "if", "inline", "int", "long", "register", "restrict", "return", "short", "signed",
    "sizeof", "static", "struct", "switch", "typedef", "union", "unsigned", "void", "volatile", "while", "out",
    "l", "i", "k", "n", "NAN", "INFINITY", "I", *LIBM.values(),
}


def c_local_names(group_names: list[str], entry_names: list[list[str]]) -> list[list[str]]:
    """C identifiers for every input entry: its own name where that is an ASCII identifier no argument,
    keyword, libm function or temporary (``t12``) already uses; else with trailing underscores, or
    ``<group>_<index>`` when the name is not an identifier."""
    taken = set(group_names) | _C_RESERVED
    out = []
    for g, names in zip(group_names, entry_names, strict=True):
        row = []
        for j, n in enumerate(names):
            n = n if n.isascii() and n.isidentifier() and not n.startswith("_") else f"{g}_{j}"
            while n in taken or re.fullmatch(r"t\d+", n):
                n += "_"
            taken.add(n)
            row.append(n)
        out.append(row)
    return out


def _dense(f: ca.Function) -> None:
    for i in range(f.n_in()):
        if f.nnz_in(i) != f.numel_in(i):
            raise ValueError(f"cemit: input {i} of {f.name()} is sparse; the printers need dense inputs")
    if f.nnz_out(0) != f.numel_out(0):
        raise ValueError(f"cemit: the output of {f.name()} is sparse; the printers need a dense output")


def c_body(f: ca.Function, groups: list[str], entries: list[list[str]], style: CStyle,
           indent: str = "  ") -> tuple[list[str], int]:
    """The statements of a scalar C function over ``groups`` (its pointer arguments, in order) writing
    ``out``: CasADi's operations in CasADi's order with numbered temporaries, each input entry read once
    into a local under its name (``entries``, made C identifiers by c_local_names) where it is first
    needed, each output stored as soon as it is computed. Returns (lines, operation count). Arguments
    no operation reads are cast to void."""
    _dense(f)
    prog = program(f)
    names = c_local_names(groups, entries)
    used = sorted({n.args for n in prog.nodes if n.op == "INPUT"})
    lines: list[str] = [f"{indent}(void){g};" for i, g in enumerate(groups) if not any(u[0] == i for u in used)]
    if prog.n_out == 0:
        lines.append(f"{indent}(void)out;")
    lines += emit(prog, lambda i, j: f"{groups[i]}[{j}]", lambda j, v: f"out[{j}] = {v};", style, indent,
                  local=lambda i, j: names[i][j])
    return lines, operation_count(prog)
