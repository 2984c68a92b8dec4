"""C statements from a program (nhcodegen.codegen.program), with CasADi's own C semantics.

Three C targets print the same program differently, each through ``emit`` with its own style and
its own way of reading inputs and writing outputs:

- the scalar library (``c_body``): one function over its pointer arguments;
- the batch loop (backends/c_batch.py, templates/c/batch.c.j2): W robots per instruction, every value
  a local of a loop over lanes that GCC and Clang vectorize (inputs read at ``a[j * W + l]``);
- a known reference u_r(t) (runtime/simulation/c_reference.py): C specialised on each interval
  between its breakpoints (``program.simplify`` with ``decide_on_interval``), so a piecewise signal
  computes only the branch that is active.

Each operation is printed exactly as CasADi prints it (``x*x`` for SQ, ``(c?a:0)`` for IF_ELSE_ZERO,
...), so under the same flags the results equal CasADi's C bit for bit (the one exception: the
vectorized sin/cos/exp/log of libmvec, at most a few ulps from libm's). Imports casadi only.
"""

from __future__ import annotations

import math
import re
from collections.abc import Callable
from dataclasses import dataclass

import casadi as ca

from nhcodegen.codegen.program import LIBM, Program, operation_count, program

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
for _op, _fn in LIBM.items():
    _C[_op] = "{fn}({0},{1})" if _fn in ("pow", "atan2", "fmin", "fmax", "fmod", "hypot", "copysign") else "{fn}({0})"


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
    """How one C target prints a program: the type of the temporaries, the name of each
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


def emit(p: Program, read: Callable[[int, int], str], write: Callable[[int, str], str],
         style: CStyle = CStyle(), indent: str = "  ", temp: str = "t",
         local: Callable[[int, int], str] | None = None, temp_name: Callable[[int, int], str] | None = None,
         zero_unwritten: bool = True) -> list[str]:
    """C statements computing the program: ``read(group, element)`` is the C expression of an input,
    ``write(element, value)`` the statement storing an output (elements no node writes get 0, unless
    ``zero_unwritten`` is false: a part of a program writes only its own). Temporaries are
    ``const <real> t0, t1, ...`` numbered in the order they are computed (``temp_name(node, n)``, when
    given, names the n-th temporary, node k of the program: a part keeps the whole's numbers). With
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
        t = temp_name(k, n_temp) if temp_name is not None else f"{temp}{n_temp}"
        n_temp += 1
        lines.append(f"{indent}const {style.real} {t} = {expr};")
        name[k] = t
        # an output is stored as soon as it is computed (as CasADi does): shorter live ranges
        lines += [indent + write(j, t) for j in stores.pop(k, [])]
    unstored = {j for js in stores.values() for j in js}
    for j in range(p.n_out):  # the outputs that are inputs or constants, and those no node writes
        if j in unstored or (j not in p.outputs and zero_unwritten):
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
    keyword, libm function or temporary (``t12``, ``lane_t12``) already uses; else with trailing underscores, or
    ``<group>_<index>`` when the name is not an identifier."""
    taken = set(group_names) | _C_RESERVED
    out = []
    for g, names in zip(group_names, entry_names, strict=True):
        row = []
        for j, n in enumerate(names):
            n = n if n.isascii() and n.isidentifier() and not n.startswith("_") else f"{g}_{j}"
            while n in taken or re.fullmatch(r"(lane_)?t\d+", n):
                n += "_"
            taken.add(n)
            row.append(n)
        out.append(row)
    return out


def c_body(f: ca.Function, groups: list[str], entries: list[list[str]], style: CStyle,
           indent: str = "  ") -> tuple[list[str], int]:
    """The statements of a scalar C function over ``groups`` (its pointer arguments, in order) writing
    ``out``: CasADi's operations in CasADi's order with numbered temporaries, each input entry read once
    into a local under its name (``entries``, made C identifiers by c_local_names) where it is first
    needed, each output stored as soon as it is computed. Returns (lines, operation count). Arguments
    no operation reads are cast to void."""
    return c_program_body(program(f), groups, entries, style, indent)


def c_program_body(prog: Program, groups: list[str], entries: list[list[str]], style: CStyle,
                   indent: str = "  ") -> tuple[list[str], int]:
    """c_body of a program (one rewritten from a function's, e.g. by ``program.trig_as_inputs``)."""
    names = c_local_names(groups, entries)
    used = sorted({n.args for n in prog.nodes if n.op == "INPUT"})
    lines: list[str] = [f"{indent}(void){g};" for i, g in enumerate(groups) if not any(u[0] == i for u in used)]
    if prog.n_out == 0:
        lines.append(f"{indent}(void)out;")
    lines += emit(prog, lambda i, j: f"{groups[i]}[{j}]", lambda j, v: f"out[{j}] = {v};", style, indent,
                  local=lambda i, j: names[i][j])
    return lines, operation_count(prog)
