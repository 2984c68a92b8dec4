"""The batch translation unit <robot>_batch.c (templates/c/batch.c.j2): the closed loop and its outputs
written lane by lane (W robots per instruction, structure of arrays), the vectorized batch loop and
the loop that takes its reference from a callback. See nhcodegen/codegen/cemit.py."""

from __future__ import annotations

import casadi as ca

from nhcodegen.codegen.cemit import emit, program, simplify
from nhcodegen.codegen.templates import render

LANES = 8  # doubles per AVX-512 register; AVX2 runs two vectors per lane block, SSE2 four


def lane_body(f: ca.Function, lane_inputs: tuple[bool, ...], names: tuple[str, ...], real: str, prefix: str,
              lanes: int = LANES) -> str:
    """The body of ``for (l = 0; l < lanes; ++l)``: input i read at name[j * lanes + l] when it is per lane,
    at name[j] when shared; output j written to out[j * lanes + l]."""
    prog = simplify(program(f))

    def read(i: int, j: int) -> str:
        return f"{names[i]}[{j} * {lanes} + l]" if lane_inputs[i] else f"{names[i]}[{j}]"

    def write(j: int, v: str) -> str:
        return f"out[{j} * {lanes} + l] = {v};"

    return "\n".join(emit(prog, read, write, real=real, indent="    ", vector_math=f"{prefix}_vm_"))


def render_batch(common: dict, rhs: ca.Function, outputs: ca.Function, n_pre: int, real: str) -> str:
    """<robot>_batch.c from the closed loop (``rhs``: the hoisted core (x, ref, params, pre) or the whole
    closed_loop_rhs (x, ref, params)) and closed_loop_outputs (x, ref, params)."""
    prefix = common["prefix"]
    n_in = rhs.n_in()
    rhs_names = ("x", "ref", "params", "pre")[:n_in]
    rhs_lanes = (True, False, True, True)[:n_in]
    return render(
        "c", "batch.c.j2", **common, lanes=LANES, P=prefix.upper(), n_pre=max(1, n_pre),
        rhs={"name": rhs.name(), "body": lane_body(rhs, rhs_lanes, rhs_names, f"{prefix}_real", prefix)},
        outputs={"body": lane_body(outputs, (True, False, True), ("x", "ref", "params"), f"{prefix}_real", prefix)},
    )
