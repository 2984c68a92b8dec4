"""One Python body per generated function, printed from its program (nhcodegen.codegen.program).

The same statements run on one point and on a batch: the generated module wraps each body in a
factory that binds the kernels it calls (``_sin``, ``_where``, ...) either to math on floats, with C's
semantics (``_MATH``), or to numpy on the columns of an (N, n) batch (``_NUMPY``); the body unpacks
its arguments (``x, y, phi = q``: a vector's entries, or the rows of a batch's transpose) and returns
the list of its outputs. Arithmetic is written with operators, which floats and arrays share.

The body performs CasADi's operations in CasADi's order, as the C library does, so on finite inputs
the body on floats gives the C library's results bit for bit (same libm, no contraction).

IEEE semantics: on arrays numpy follows IEEE arithmetic (x / 0 is inf or NaN, sqrt(-1) is NaN), as C
does. Plain Python floats raise ZeroDivisionError, ValueError (math domain) or OverflowError instead;
the generated module catches those (ArithmeticError, ValueError) and evaluates the same call on
arrays, so no exception reaches the caller and both backends answer NaN in -> NaN out, x / 0 -> inf
or NaN.
"""

from __future__ import annotations

import keyword
import re

from nhcodegen.codegen.program import LIBM, TRUTH_VALUED, Program, use_counts

_INLINE = {
    "ADD": "{0} + {1}", "SUB": "{0} - {1}", "MUL": "{0} * {1}", "DIV": "{0} / {1}", "NEG": "-{0}",
    "SQ": "{0} * {0}", "TWICE": "2.0 * {0}", "INV": "1.0 / {0}", "FABS": "abs({0})",
    "LT": "{0} < {1}", "LE": "{0} <= {1}", "EQ": "{0} == {1}", "NE": "{0} != {1}",
}
# the operations that call a kernel of the module's _MATH / _NUMPY tables: the operation -> the kernel,
# named as the libm function (fabs is Python's abs, which floats and arrays share; sign is C's sign)
KERNEL_OF = {**{op: fn for op, fn in LIBM.items() if op != "FABS"}, "SIGN": "sign"}
# the kernels of truth values: not, and, or, C's c ? a : 0 and a truth value as the number 0 or 1
LOGIC_KERNELS = ("not", "and", "or", "where", "num")
KERNELS = tuple(sorted({*KERNEL_OF.values(), *LOGIC_KERNELS}))

_TEMP = re.compile(r"^[voh]\d+$")  # temporaries, outputs and the hoisted part (h0 = pre[0])
_RESERVED = {"abs", "float", "bool", "min", "max", "pre", "self", "statements"}
LINE = 100  # wrap generated lines longer than this


def _const(v: float) -> str:
    r = repr(float(v))
    if r in ("inf", "-inf", "nan"):
        return f"float('{r}')"
    return r


def _is_number(s: str) -> bool:
    try:
        float(s.strip("()"))
    except ValueError:
        return False
    return True


def local_names(arg_names: list[str], entry_names: list[list[str]]) -> list[list[str]]:
    """Python identifiers for every input entry: its own name (``phi``, ``delta``) where that is a
    valid, unused identifier; otherwise with a trailing underscore (``x_`` when the argument is
    itself called ``x``, ``lambda_``), or ``<argument>_<index>`` when the name is not an identifier."""
    taken = set(arg_names) | _RESERVED
    out = []
    for g, names in zip(arg_names, entry_names, strict=True):
        row = []
        for j, n in enumerate(names):
            n = n if n.isidentifier() and not n.startswith("_") else f"{g}_{j}"
            while n in taken or keyword.iskeyword(n) or _TEMP.match(n):
                n += "_"
            taken.add(n)
            row.append(n)
        out.append(row)
    return out


def wrap(line: str, indent: str = "", width: int = LINE) -> list[str]:
    """``line`` (a statement ``name = expr``, ``return expr`` or ``a, b = x``) broken at spaces
    between tokens so that no line is longer than ``width`` (after ``indent``); the right-hand
    side is put in parentheses, inside which Python allows a line break between any two tokens."""
    if len(indent) + len(line) <= width:
        return [line]
    if line.startswith("return "):
        head, rhs = "return ", line[len("return "):]
    elif " = " not in line.split("(", 1)[0]:  # a call statement f(a, b, ...)
        name, args = line.split("(", 1)
        return _fill(name + "(", args[:-1], ")", indent, width)
    else:
        lhs, rhs = line.split(" = ", 1)
        if "," in lhs:  # an unpacking: wrap the targets instead
            head, rhs, tail = "(", lhs, f") = {rhs}"
            return _fill(head, rhs, tail, indent, width)
        head = f"{lhs} = "
    if not (rhs.startswith(("(", "[")) and _closes_at_end(rhs)):
        return _fill(head + "(", rhs, ")", indent, width)
    return _fill(head + rhs[0], rhs[1:-1], rhs[-1], indent, width)


def _closes_at_end(s: str) -> bool:
    depth = 0
    for k, ch in enumerate(s):
        depth += ch in "([{"
        depth -= ch in ")]}"
        if depth == 0 and k < len(s) - 1:
            return False
    return True


def _fill(head: str, body: str, tail: str, indent: str, width: int) -> list[str]:
    cont = " " * 4
    words = body.split(" ")
    lines, cur = [head], ""
    for w in words:
        if cur and len(indent) + len(cont) + len(cur) + 1 + len(w) > width:
            lines.append(cont + cur)
            cur = w
        else:
            cur = f"{cur} {w}" if cur else w
    lines.append(cont + cur)
    lines.append(tail)
    return lines


def body(p: Program, arg_names: list[str], names: list[list[str]] | None = None, max_inline: int = 160,
         indent: int = 8) -> tuple[list[str], list[str]]:
    """The statements of one function: unpack the arguments, compute, ``return [outputs...]``.

    ``names`` gives each input entry's local name (default ``<argument>_<index>``). Every value gets its
    own name (no register reuse), so a value read once is folded into the expression that reads it;
    inputs, constants and copies emit no statement at all. Temporaries are v0, v1, ... in the order
    they are computed, outputs that are not a name already o<j>. An argument whose entries are all
    unread is not unpacked. ``indent`` is where the body starts, for the line wrapping.
    Returns (lines, the kernels the lines call, sorted)."""
    if names is None:
        names = [[f"{a}_{j}" for j in range(s)] for a, s in zip(arg_names, p.n_in, strict=True)]
    uses = use_counts(p)
    nodes = p.nodes
    lines: list[str] = []
    kernels: set[str] = set()
    value: dict[int, str] = {}  # node -> the name or expression of its value
    used: set[tuple[int, ...]] = set()
    n_temp = 0
    # (not c) ? x : 0 is printed c ? 0 : x (one kernel call) where the negation of the truth value c is
    # read by that selection only: such negations are not printed at all
    folded = {n.args[0] for n in nodes if n.op == "IF_ELSE_ZERO" and nodes[n.args[0]].op == "NOT"
              and uses[n.args[0]] == 1 and nodes[nodes[n.args[0]].args[0]].op in TRUTH_VALUED}

    def logic(k: int) -> bool:
        """Whether the node is a truth value (a bool / bool array in the printed code)."""
        return nodes[k].op in TRUTH_VALUED

    def temp() -> str:
        nonlocal n_temp
        n_temp += 1
        return f"v{n_temp - 1}"

    def call(kernel: str, *args: str) -> str:
        kernels.add(kernel)
        return f"_{kernel}({', '.join(args)})"

    def num(k: int) -> str:
        """The node's value as a number."""
        return call("num", value[k]) if logic(k) else value[k]

    def truth(k: int) -> str:
        """The node's value as a truth value (C: non-zero, NaN included)."""
        return value[k] if logic(k) else f"({value[k]} != 0)"

    for k, n in enumerate(nodes):
        if k in folded:
            continue
        if n.op == "INPUT":
            used.add(n.args)
            value[k] = names[n.args[0]][n.args[1]]
            continue
        if n.op == "CONST":
            v = _const(n.value)
            value[k] = f"({v})" if v.startswith("-") else v
            continue
        if n.op == "NOT":
            a = n.args[0]
            expr = call("not", value[a]) if logic(a) else f"{value[a]} == 0.0"
        elif n.op in ("AND", "OR"):
            expr = call(n.op.lower(), truth(n.args[0]), truth(n.args[1]))
        elif n.op == "IF_ELSE_ZERO":
            c = n.args[0]
            if c in folded:
                expr = call("where", value[nodes[c].args[0]], "0.0", num(n.args[1]))
            else:
                expr = call("where", truth(c), num(n.args[1]), "0.0")
        else:
            args = [num(a) for a in n.args]
            if n.op == "SQ" and not args[0].isidentifier() and not _is_number(args[0]):
                t = temp()  # squared: evaluate the operand once
                lines.append(f"{t} = {args[0]}")
                args = [t]
            if n.op in _INLINE:
                expr = _INLINE[n.op].format(*args)
            elif n.op in KERNEL_OF:
                expr = call(KERNEL_OF[n.op], *args)
            else:
                raise NotImplementedError(f"CasADi operation {n.op} has no Python translation")
        if uses[k] == 1 and len(expr) <= max_inline:
            value[k] = f"({expr})"
        else:
            t = temp()
            lines.append(f"{t} = {expr}")
            value[k] = t
    outs: list[str] = []
    for j in range(p.n_out):
        if j not in p.outputs:
            outs.append("0.0")
            continue
        src = num(p.outputs[j])
        if not (src.isidentifier() or _is_number(src)):
            lines.append(f"o{j} = {src}")
            src = f"o{j}"
        outs.append(src)
    head: list[str] = []
    for i, name in enumerate(arg_names):
        if any((i, j) in used for j in range(p.n_in[i])):
            targets = [names[i][j] if (i, j) in used else "_" for j in range(p.n_in[i])]
            head.append(f"{targets[0]}, = {name}" if len(targets) == 1 else f"{', '.join(targets)} = {name}")
    tail = [f"return [{', '.join(outs)}]"]
    return [w for line in head + lines + tail for w in wrap(line, " " * indent)], sorted(kernels)

