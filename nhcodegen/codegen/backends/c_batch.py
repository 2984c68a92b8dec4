"""The batch translation unit <robot>_batch.c (templates/c/batch.c.j2): the closed loop and its outputs
written lane by lane (NHC_W robots per instruction, structure of arrays: 8 in double, 16 in float),
the vectorized batch loop and the loop that takes its reference from a callback. See
nhcodegen/codegen/c_printer.py."""

from __future__ import annotations

import casadi as ca

from nhcodegen.codegen.c_printer import CStyle, c_local_names, emit, real_constant
from nhcodegen.codegen.program import operation_count, program, simplify
from nhcodegen.codegen.templates import render

LANES = {"double": 8, "float": 16}  # one AVX-512 register of each type; AVX2 runs two vectors per block
VECTOR_MATH = ("sin", "cos", "exp", "log", "pow")  # the functions with glibc vector variants (libmvec)


def lane_style(prefix: str) -> CStyle:
    """The lane bodies: libmvec's sin/cos/exp/log/pow where the build declares them, nhc_<f> otherwise."""
    real = f"{prefix}_real"
    return CStyle(real=real, fn=lambda f: f"{prefix}_vm_{f}" if f in VECTOR_MATH else f"nhc_{f}",
                  const=real_constant("NHC_K", real))


def lane_body(f: ca.Function, lane_inputs: tuple[bool, ...], names: tuple[str, ...], entries: list[list[str]],
              prefix: str) -> tuple[str, int, list[str]]:
    """The body of ``for (l = 0; l < NHC_W; ++l)``: every input entry read once under its name where it
    is first needed (at name[j * NHC_W + l] when it is per lane, at name[j] when shared), the operations with numbered
    temporaries, output j written to out[j * NHC_W + l]. Returns (C text, operation count, the names of
    the inputs no operation reads: the template casts them to void, as c_body does)."""
    prog = simplify(program(f))
    local = c_local_names(list(names), entries)
    style = lane_style(prefix)

    def src(i: int, j: int) -> str:
        return f"{names[i]}[{j} * NHC_W + l]" if lane_inputs[i] else f"{names[i]}[{j}]"

    lines = emit(prog, src, lambda j, v: f"out[{j} * NHC_W + l] = {v};", style, indent="    ",
                 local=lambda i, j: local[i][j])
    used = {n.args[0] for n in prog.nodes if n.op == "INPUT"}
    return "\n".join(lines), operation_count(prog), [g for i, g in enumerate(names) if i not in used]


def render_batch(common: dict, rhs: ca.Function, outputs: ca.Function, n_pre: int,
                 rhs_entries: list[list[str]], out_entries: list[list[str]]) -> str:
    """<robot>_batch.c from the closed loop (``rhs``: the hoisted core (x, ref, params, pre) or the whole
    closed_loop_rhs (x, ref, params)) and closed_loop_outputs (x, ref, params); ``*_entries``: the
    names of each input's entries."""
    prefix = common["prefix"]
    n_in = rhs.n_in()
    rhs_names = ("x", "ref", "params", "pre")[:n_in]
    rhs_lanes = (True, False, True, True)[:n_in]
    rhs_body, rhs_ops, rhs_unused = lane_body(rhs, rhs_lanes, rhs_names, rhs_entries[:n_in], prefix)
    out_body, out_ops, out_unused = lane_body(outputs, (True, False, True), ("x", "ref", "params"), out_entries, prefix)
    return render(
        "c", "batch.c.j2", **common, lanes=LANES, n_pre=max(1, n_pre), vector_math=VECTOR_MATH,
        rhs={"name": rhs.name(), "body": rhs_body, "ops": rhs_ops, "unused": [g for g in rhs_unused if g != "pre"]},
        outputs={"body": out_body, "ops": out_ops, "unused": out_unused},
    )
