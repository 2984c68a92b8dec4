"""Straight-line code from a CasADi SX Function's instruction list (after CSE).

The same walk produces the scalar Python (``math``) and the batched numpy bodies; CasADi's own
code generator produces the C. Work slots are CasADi's register allocation, so the emitted code
has as few temporaries as CasADi's C.
"""

from __future__ import annotations

import casadi as ca

OP = {name[3:]: getattr(ca, name) for name in dir(ca) if name.startswith("OP_")}
_BY_ID = {v: k for k, v in OP.items()}

_BINARY = {"ADD": "{0} + {1}", "SUB": "{0} - {1}", "MUL": "{0} * {1}", "DIV": "{0} / {1}"}

_SCALAR = {
    "NEG": "-{0}", "SQ": "{0} * {0}", "TWICE": "2.0 * {0}", "INV": "1.0 / {0}",
    "SIN": "_m.sin({0})", "COS": "_m.cos({0})", "TAN": "_m.tan({0})", "EXP": "_m.exp({0})",
    "LOG": "_m.log({0})", "SQRT": "_m.sqrt({0})", "ASIN": "_m.asin({0})", "ACOS": "_m.acos({0})",
    "ATAN": "_m.atan({0})", "SINH": "_m.sinh({0})", "COSH": "_m.cosh({0})", "TANH": "_m.tanh({0})",
    "FABS": "abs({0})", "FLOOR": "float(_m.floor({0}))", "CEIL": "float(_m.ceil({0}))", "ERF": "_m.erf({0})",
    "SIGN": "(({0} > 0) - ({0} < 0))", "NOT": "float(not {0})",
    "POW": "_pow({0}, {1})", "CONSTPOW": "_pow({0}, {1})", "ATAN2": "_m.atan2({0}, {1})",
    "LT": "float({0} < {1})", "LE": "float({0} <= {1})", "EQ": "float({0} == {1})", "NE": "float({0} != {1})",
    "AND": "float(bool({0}) and bool({1}))", "OR": "float(bool({0}) or bool({1}))",
    "FMIN": "min({0}, {1})", "FMAX": "max({0}, {1})", "IF_ELSE_ZERO": "({1} if {0} else 0.0)",
    "HYPOT": "_m.hypot({0}, {1})", "COPYSIGN": "_m.copysign({0}, {1})",
}

_NUMPY = {
    "NEG": "-{0}", "SQ": "{0} * {0}", "TWICE": "2.0 * {0}", "INV": "1.0 / {0}",
    "SIN": "_np.sin({0})", "COS": "_np.cos({0})", "TAN": "_np.tan({0})", "EXP": "_np.exp({0})",
    "LOG": "_np.log({0})", "SQRT": "_np.sqrt({0})", "ASIN": "_np.arcsin({0})", "ACOS": "_np.arccos({0})",
    "ATAN": "_np.arctan({0})", "SINH": "_np.sinh({0})", "COSH": "_np.cosh({0})", "TANH": "_np.tanh({0})",
    "FABS": "_np.abs({0})", "FLOOR": "_np.floor({0})", "CEIL": "_np.ceil({0})", "ERF": "_erf({0})",
    "SIGN": "_np.sign({0})", "NOT": "_np.logical_not({0}).astype(float)",
    "POW": "_np.power({0}, {1})", "CONSTPOW": "_np.power({0}, {1})", "ATAN2": "_np.arctan2({0}, {1})",
    "LT": "_np.less({0}, {1}).astype(float)", "LE": "_np.less_equal({0}, {1}).astype(float)",
    "EQ": "_np.equal({0}, {1}).astype(float)", "NE": "_np.not_equal({0}, {1}).astype(float)",
    "AND": "_np.logical_and({0}, {1}).astype(float)", "OR": "_np.logical_or({0}, {1}).astype(float)",
    "FMIN": "_np.minimum({0}, {1})", "FMAX": "_np.maximum({0}, {1})",
    "IF_ELSE_ZERO": "_np.where({0} != 0, {1}, 0.0)",
    "HYPOT": "_np.hypot({0}, {1})", "COPYSIGN": "_np.copysign({0}, {1})",
}


def _const(v: float) -> str:
    r = repr(float(v))
    if r in ("inf", "-inf", "nan"):
        return f"float('{r}')"
    return r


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


def body(f: ca.Function, arg_names: list[str], mode: str, max_inline: int = 160) -> list[str]:
    """Python statements computing the function's output, returned at the end.

    ``mode`` is "scalar" (inputs are lists of floats, unpacked into locals at the top) or "numpy"
    (inputs are (N, n) arrays, read column by column). Every value gets its own name (no register
    reuse), so a value read once is folded into the expression that reads it; inputs, constants
    and copies emit no statement at all. Fewer statements and temporaries: faster Python, fewer
    temporary arrays.
    """
    table = _SCALAR if mode == "scalar" else _NUMPY
    sizes = [f.size1_in(i) * f.size2_in(i) for i in range(f.n_in())]
    n_out = f.size1_out(0) * f.size2_out(0)
    uses = _use_counts(f)
    lines: list[str] = []
    used: set[tuple[int, int]] = set()
    value: dict[int, str] = {}  # register -> the name or expression it holds now
    outs_done: dict[int, str] = {}

    for k in range(f.n_instructions()):
        op = _BY_ID[f.instruction_id(k)]
        ins = f.instruction_input(k)
        outs = f.instruction_output(k)
        if op == "INPUT":
            used.add((ins[0], ins[1]))
            value[outs[0]] = f"{arg_names[ins[0]]}_{ins[1]}"
            continue
        if op == "CONST":
            v = _const(f.instruction_constant(k))
            value[outs[0]] = f"({v})" if v.startswith("-") else v
            continue
        if op == "ASSIGN":
            value[outs[0]] = value[ins[0]]
            continue
        if op == "OUTPUT":
            src = value[ins[0]]
            if src.isidentifier():
                outs_done[outs[1]] = src
            else:
                lines.append(f"o{outs[1]} = {src}")
                outs_done[outs[1]] = f"o{outs[1]}"
            continue
        args = [value[i] for i in ins]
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
    head: list[str] = []
    for i, name in enumerate(arg_names):
        if mode == "scalar":
            if sizes[i]:
                names = [f"{name}_{j}" if (i, j) in used else "_" for j in range(sizes[i])]
                head.append(f"{', '.join(names)}, = {name}" if len(names) == 1 else f"{', '.join(names)} = {name}")
        else:
            head += [f"{name}_{j} = {name}[:, {j}]" for j in range(sizes[i]) if (i, j) in used]
    outs_list = [outs_done.get(j, "0.0") for j in range(n_out)]
    if mode == "scalar":
        tail = [f"return [{', '.join(outs_list)}]"]
    else:
        tail = ["return _stack([" + ", ".join(outs_list) + f"], {arg_names[0]}.shape[0])"]
    return head + lines + tail


def operation_count(f: ca.Function) -> int:
    """Arithmetic and elementary-function operations (inputs, outputs, constants and copies excluded)."""
    skip = {OP["INPUT"], OP["OUTPUT"], OP["CONST"], OP["ASSIGN"]}
    return sum(1 for k in range(f.n_instructions()) if f.instruction_id(k) not in skip)
