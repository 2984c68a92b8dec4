"""The batch translation unit <robot>_batch.c (templates/c/batch.c.j2): the closed loop and its outputs
written lane by lane (NHC_W robots per instruction, structure of arrays: 8 in double, 16 in float),
the vectorized batch loop and the loop that takes its reference from a callback. See
nhcodegen/codegen/c_printer.py."""

from __future__ import annotations

import casadi as ca

from nhcodegen.codegen.c_printer import CStyle, c_local_names, emit, real_constant
from nhcodegen.codegen.lane_schedule import reference_states, schedule
from nhcodegen.codegen.program import Program, operation_count, program, simplify
from nhcodegen.codegen.templates import render

LANES = {"double": 8, "float": 16}  # one AVX-512 register of each type; AVX2 runs two vectors per block
VECTOR_MATH = ("sin", "cos", "exp", "log", "pow")  # the functions with glibc vector variants (libmvec)


def lane_style(prefix: str) -> CStyle:
    """The lane bodies: libmvec's sin/cos/exp/log/pow where the build declares them, nhc_<f> otherwise."""
    real = f"{prefix}_real"
    return CStyle(real=real, fn=lambda f: f"{prefix}_vm_{f}" if f in VECTOR_MATH else f"nhc_{f}",
                  const=real_constant("NHC_K", real))


def lane_body(prog: Program, lane_inputs: tuple[bool, ...], names: tuple[str, ...], entries: list[list[str]],
              prefix: str, shared_states: tuple[int, ...] = (), record: bool = False) -> dict:
    """The body of a lane function (``prog``: its simplified program), ``for (l = 0; l < NHC_W; ++l)``
    loops cut as codegen/lane_schedule.py says: every input entry read under its name where a loop first
    needs it (at name[j * NHC_W + l] when it is per lane, at name[j] when shared), the operations with
    numbered temporaries, output j written to out[j * NHC_W + l], a value a later loop reads stored in
    lane_t<n>[l]. With
    ``shared_states`` (entries of input 0, the reference states) the part that depends on them and on
    input 1 alone is printed twice: once in scalar code over lane 0 (``shared``, the results copied to
    every lane), once as a loop (``uniform``); with ``record`` the scalar code also writes the values it
    hands on (``exports``: its outputs, then what later loops read) to row[e] when ``row`` is not NULL,
    and ``replay`` reads them back from row instead of computing them. Returns the C text of each
    piece, the declarations of the arrays, the operation count (all and shared) and the names of the
    inputs no operation reads (the template casts them to void, as c_body does); ``record``: the function
    has the arguments ``row`` and ``replay``."""
    local = c_local_names(list(names), entries)
    shared = frozenset({(1, j) for j in range(prog.n_in[1])} | {(0, i) for i in shared_states}) if shared_states else frozenset()
    plan = schedule(prog, shared)
    style = lane_style(prefix)
    real = style.real
    stored = [f"lane_t{plan.number[k]}" for k in plan.stored]
    group = len(names)
    exports: dict[int, int] = {}  # output of the shared part -> its value's entry in row (one a value)
    first: set[int] = set()  # the outputs that record their value
    entry: dict[int, int] = {}
    shared_outputs = plan.shared.program.outputs if plan.shared else {}
    for j in sorted(shared_outputs):
        node = shared_outputs[j]
        if node not in entry:
            entry[node] = len(entry)
            first.add(j)
        exports[j] = entry[node]
    scalar = CStyle(real=real, fn=lambda name: f"nhc_{name}", const=style.const)

    def text(part, lane: bool, indent: str) -> str:
        def read(i: int, j: int) -> str:
            if i == group:
                return f"{stored[j]}[l]"
            return f"{names[i]}[{j} * NHC_W{' + l' if lane else ''}]" if lane_inputs[i] else f"{names[i]}[{j}]"

        def write(j: int, v: str) -> str:
            if lane:
                return f"{target(j)} = {v};"
            keep = f"\n{indent}if (row) row[{exports[j]}] = {v};" if record and j in first else ""
            return f"for (l = 0; l < NHC_W; ++l) {target(j)} = {v};{keep}"

        return "\n".join(emit(part.program, read, write, style if lane else scalar, indent=indent,
                              local=lambda i, j: f"t{plan.number[plan.stored[j]]}" if i == group else local[i][j],
                              temp_name=lambda k, n: f"t{plan.number[part.whole[k]]}", zero_unwritten=False))

    def target(j: int) -> str:
        return f"out[{j} * NHC_W + l]" if j < prog.n_out else f"{stored[j - prog.n_out]}[l]"

    def replay(part, indent: str) -> str:
        lines, named = [], set()
        for j, e in exports.items():
            t = f"t{plan.number[part.whole[part.program.outputs[j]]]}"
            if t not in named:
                named.add(t)
                lines.append(f"{indent}const {real} {t} = row[{e}];")
            lines.append(f"{indent}for (l = 0; l < NHC_W; ++l) {target(j)} = {t};")
        return "\n".join(lines)

    used = {n.args[0] for n in prog.nodes if n.op == "INPUT"}
    arrays = [f"  {real} " + ", ".join(f"{a}[NHC_W]" for a in stored[i:i + 6]) + ";" for i in range(0, len(stored), 6)]
    return {
        "arrays": "\n".join(arrays),
        "shared": text(plan.shared, False, "    ") if plan.shared else "",
        "replay": replay(plan.shared, "    ") if plan.shared and record else "",
        "exports": len(entry),
        "record": record,
        "uniform": text(plan.shared, True, "      ") if plan.shared else "",
        "shared_ops": operation_count(plan.shared.program) if plan.shared else 0,
        "loops": [text(q, True, "    ") for q in plan.loops],
        "ops": operation_count(prog),
        "unused": [g for i, g in enumerate(names) if i not in used],
    }


def render_batch(common: dict, rhs: ca.Function, outputs: ca.Function, n_pre: int,
                 rhs_entries: list[list[str]], out_entries: list[list[str]]) -> str:
    """<robot>_batch.c from the closed loop (``rhs``: the hoisted core (x, ref, params, pre) or the whole
    closed_loop_rhs (x, ref, params)) and closed_loop_outputs (x, ref, params); ``*_entries``: the
    names of each input's entries."""
    prefix = common["prefix"]
    n_in = rhs.n_in()
    rhs_names = ("x", "ref", "params", "pre")[:n_in]
    rhs_lanes = (True, False, True, True)[:n_in]
    rhs_prog = simplify(program(rhs, by_arrival=n_in == 4))  # the hoisted core: sums by arrival, as <robot>.c's
    states = reference_states(rhs_prog)
    state_names = [rhs_entries[0][i] for i in states]
    rhs_fn = lane_body(rhs_prog, rhs_lanes, rhs_names, rhs_entries[:n_in], prefix, states, record=True)
    out_fn = lane_body(simplify(program(outputs)), (True, False, True), ("x", "ref", "params"), out_entries, prefix,
                       states)
    if "pre" not in rhs_names:  # the unhoisted closed loop: the argument is there, unread
        rhs_fn["unused"].append("pre")
    return render(
        "c", "batch.c.j2", **common, lanes=LANES, n_pre=max(1, n_pre), vector_math=VECTOR_MATH,
        rhs={"name": rhs.name(), **rhs_fn}, outputs=out_fn, reference_states=states, reference_state_names=state_names,
    )
