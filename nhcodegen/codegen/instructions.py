"""Straight-line Python from a CasADi SX Function's instruction list (after CSE).

The same walk produces the scalar Python (``math``) and the batched numpy bodies; CasADi's own
code generator produces the C. Both perform CasADi's operations in CasADi's order, so on finite
inputs the scalar body gives the C library's results bit for bit (same libm, no contraction).

IEEE semantics: the numpy body follows IEEE arithmetic (x / 0 is inf or NaN, sqrt(-1) is NaN), as C
does. The scalar body is plain Python floats, which raise ZeroDivisionError, ValueError (math domain)
or OverflowError instead; the generated module catches those (ArithmeticError, ValueError) and
evaluates the same call through the numpy body, so no exception reaches the caller and both backends
answer NaN in -> NaN out, x / 0 -> inf or NaN.
"""

from __future__ import annotations

import keyword
import re

import casadi as ca

OP = {name[3:]: getattr(ca, name) for name in dir(ca) if name.startswith("OP_")}
_BY_ID = {v: k for k, v in OP.items()}

_BINARY = {"ADD": "{0} + {1}", "SUB": "{0} - {1}", "MUL": "{0} * {1}", "DIV": "{0} / {1}"}

# operations that produce a truth value: emitted as Python bools / numpy bool arrays and turned into
# 0.0 / 1.0 only where a number is needed (as C does: the comparison is an int promoted to double)
_LOGIC = {"LT", "LE", "EQ", "NE", "NOT", "AND", "OR"}

_SCALAR = {
    "NEG": "-{0}", "SQ": "{0} * {0}", "TWICE": "2.0 * {0}", "INV": "1.0 / {0}",
    "SIN": "_m.sin({0})", "COS": "_m.cos({0})", "TAN": "_m.tan({0})", "EXP": "_m.exp({0})",
    "LOG": "_m.log({0})", "SQRT": "_m.sqrt({0})", "ASIN": "_m.asin({0})", "ACOS": "_m.acos({0})",
    "ATAN": "_m.atan({0})", "SINH": "_m.sinh({0})", "COSH": "_m.cosh({0})", "TANH": "_m.tanh({0})",
    "FABS": "abs({0})", "FLOOR": "float(_m.floor({0}))", "CEIL": "float(_m.ceil({0}))", "ERF": "_m.erf({0})",
    "SIGN": "_sign({0})", "POW": "_m.pow({0}, {1})", "CONSTPOW": "_m.pow({0}, {1})",
    "ATAN2": "_m.atan2({0}, {1})", "FMIN": "_fmin({0}, {1})", "FMAX": "_fmax({0}, {1})",
    "HYPOT": "_m.hypot({0}, {1})", "COPYSIGN": "_m.copysign({0}, {1})",
    "LT": "{0} < {1}", "LE": "{0} <= {1}", "EQ": "{0} == {1}", "NE": "{0} != {1}",
}

_NUMPY = {
    "NEG": "-{0}", "SQ": "{0} * {0}", "TWICE": "2.0 * {0}", "INV": "1.0 / {0}",
    "SIN": "_np.sin({0})", "COS": "_np.cos({0})", "TAN": "_np.tan({0})", "EXP": "_np.exp({0})",
    "LOG": "_np.log({0})", "SQRT": "_np.sqrt({0})", "ASIN": "_np.arcsin({0})", "ACOS": "_np.arccos({0})",
    "ATAN": "_np.arctan({0})", "SINH": "_np.sinh({0})", "COSH": "_np.cosh({0})", "TANH": "_np.tanh({0})",
    "FABS": "_np.abs({0})", "FLOOR": "_np.floor({0})", "CEIL": "_np.ceil({0})", "ERF": "_erf({0})",
    "SIGN": "_np.sign({0})", "POW": "_np.power({0}, {1})", "CONSTPOW": "_np.power({0}, {1})",
    "ATAN2": "_np.arctan2({0}, {1})", "FMIN": "_np.fmin({0}, {1})", "FMAX": "_np.fmax({0}, {1})",
    "HYPOT": "_np.hypot({0}, {1})", "COPYSIGN": "_np.copysign({0}, {1})",
    "LT": "_np.less({0}, {1})", "LE": "_np.less_equal({0}, {1})", "EQ": "_np.equal({0}, {1})",
    "NE": "_np.not_equal({0}, {1})",
}

_TEMP = re.compile(r"^[vo]\d+$")
_RESERVED = {"abs", "float", "bool", "min", "max", "pre", "self"}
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


def _use_counts(f: ca.Function) -> list[int]:
    """How often the value defined by each instruction is read before its register is reused."""
    uses = [0] * f.n_instructions()
    live: dict[int, int] = {}
    for k in range(f.n_instructions()):
        op = _BY_ID[f.instruction_id(k)]
        ins = f.instruction_input(k)
        outs = f.instruction_output(k)
        if op != "INPUT":
            for slot in ins:
                if slot in live:
                    uses[live[slot]] += 1
        if op != "OUTPUT":
            live[outs[0]] = k
    return uses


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


def body(f: ca.Function, arg_names: list[str], mode: str, max_inline: int = 160,
         names: list[list[str]] | None = None, ret: str | None = None, sources: list[str] | None = None,
         indent: int = 4) -> list[str]:
    """Python statements computing the function's output, returned at the end.

    ``mode`` is "scalar" (inputs are sequences of floats, unpacked into locals at the top) or
    "numpy" (inputs are (N, n) arrays, read column by column). ``names`` gives each input entry's
    local name (default ``<argument>_<index>``). Every value gets its own name (no register reuse),
    so a value read once is folded into the expression that reads it; inputs, constants and copies
    emit no statement at all. Fewer statements and temporaries: faster Python, fewer temporary
    arrays. The scalar body returns a list (``ret="list"``), a tuple (``"tuple"``) or a new float64
    array (``"array"`` or ``"array.reshape(r, c)"``); the numpy body an (N, n_out) array (``ret="stack"``)
    or the list of its columns (``"columns"``). ``sources`` are the expressions the scalar body
    unpacks its arguments from (default: the argument names); ``indent`` is where the body starts,
    for the line wrapping.
    """
    scalar = mode == "scalar"
    ret = ret or ("list" if scalar else "stack")
    table = _SCALAR if scalar else _NUMPY
    sizes = [f.size1_in(i) * f.size2_in(i) for i in range(f.n_in())]
    if names is None:
        names = [[f"{a}_{j}" for j in range(s)] for a, s in zip(arg_names, sizes, strict=True)]
    n_out = f.size1_out(0) * f.size2_out(0)
    uses = _use_counts(f)
    lines: list[str] = []
    used: set[tuple[int, int]] = set()
    value: dict[int, str] = {}  # register -> the name or expression it holds now
    logic: dict[int, bool] = {}  # register -> holds a truth value (bool / bool array)
    outs_done: dict[int, str] = {}

    def num(reg: int) -> str:
        """The register's value as a number."""
        v = value[reg]
        if not logic.get(reg):
            return v
        return f"float({v})" if scalar else f"{v}.astype(float)"

    def truth(reg: int) -> str:
        """The register's value as a truth value (C: non-zero, NaN included)."""
        v = value[reg]
        if logic.get(reg):
            return v
        return v if scalar else f"({v} != 0)"

    for k in range(f.n_instructions()):
        op = _BY_ID[f.instruction_id(k)]
        ins = f.instruction_input(k)
        outs = f.instruction_output(k)
        if op == "INPUT":
            used.add((ins[0], ins[1]))
            value[outs[0]] = names[ins[0]][ins[1]]
            logic[outs[0]] = False
            continue
        if op == "CONST":
            v = _const(f.instruction_constant(k))
            value[outs[0]] = f"({v})" if v.startswith("-") else v
            logic[outs[0]] = False
            continue
        if op == "ASSIGN":
            value[outs[0]] = value[ins[0]]
            logic[outs[0]] = logic.get(ins[0], False)
            continue
        if op == "OUTPUT":
            src = num(ins[0])
            if src.isidentifier():
                outs_done[outs[1]] = src
            else:
                lines.append(f"o{outs[1]} = {src}")
                outs_done[outs[1]] = f"o{outs[1]}"
            continue
        is_logic = op in _LOGIC
        if op == "NOT":
            a = value[ins[0]]
            if scalar:
                expr = f"not {a}" if logic.get(ins[0]) else f"{a} == 0.0"
            else:
                expr = f"~{a}" if logic.get(ins[0]) else f"{a} == 0.0"
        elif op in ("AND", "OR"):
            a, b = truth(ins[0]), truth(ins[1])
            if scalar:
                expr = f"bool({a}) {op.lower()} bool({b})"
            else:
                expr = f"_np.logical_{op.lower()}({a}, {b})"
        elif op == "IF_ELSE_ZERO":
            c, v = truth(ins[0]), num(ins[1])
            expr = f"{v} if {c} else 0.0" if scalar else f"_np.where({c}, {v}, 0.0)"
        else:
            args = [num(i) for i in ins]
            if op == "SQ" and not args[0].isidentifier() and not _is_number(args[0]):
                lines.append(f"v{k}_ = {args[0]}")  # squared: evaluate the operand once
                args = [f"v{k}_"]
            if op in _BINARY:
                expr = _BINARY[op].format(*args)
            elif op in table:
                expr = table[op].format(*args)
            else:
                raise NotImplementedError(f"CasADi operation {op} has no Python translation")
        if uses[k] == 1 and len(expr) <= max_inline:
            value[outs[0]] = f"({expr})"
        else:
            lines.append(f"v{k} = {expr}")
            value[outs[0]] = f"v{k}"
        logic[outs[0]] = is_logic
    head: list[str] = []
    for i, name in enumerate(arg_names):
        if scalar:
            if sizes[i]:
                targets = [names[i][j] if (i, j) in used else "_" for j in range(sizes[i])]
                src = sources[i] if sources else name
                head.append(f"{targets[0]}, = {src}" if len(targets) == 1 else f"{', '.join(targets)} = {src}")
        else:
            head += [f"{names[i][j]} = {name}[:, {j}]" for j in range(sizes[i]) if (i, j) in used]
    outs_list = ", ".join(outs_done.get(j, "0.0") for j in range(n_out))
    if ret == "list":
        tail = [f"return [{outs_list}]"]
    elif ret == "tuple":
        tail = [f"return ({outs_list}{',' if n_out == 1 else ''})"]
    elif ret.startswith("array"):
        tail = [f"_out = _np.empty({n_out})", f"_pi{n_out}(_out, 0, {outs_list})", f"return _out{ret[len('array'):]}"]
    elif ret == "columns":
        tail = [f"return [{outs_list}]"]
    else:
        tail = [f"return _stack([{outs_list}], {arg_names[0]}.shape[0])"]
    return [w for line in head + lines + tail for w in wrap(line, " " * indent)]


def operation_count(f: ca.Function) -> int:
    """Arithmetic and elementary-function operations (inputs, outputs, constants and copies excluded)."""
    skip = {OP["INPUT"], OP["OUTPUT"], OP["CONST"], OP["ASSIGN"]}
    return sum(1 for k in range(f.n_instructions()) if f.instruction_id(k) not in skip)
