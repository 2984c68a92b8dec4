"""The CasADi backend: every emitted function serialized into generated/<robot>/<robot>_casadi.json.

CasADi's own ``Function.serialize`` (plain ASCII) of the very graph the C code is emitted from, under
the generated function's name and input groups, so that the runtime (nhcodegen.runtime.casadi_functions)
can give ``nhcodegen.load(robot).casadi(name)`` without sympy.
"""

from __future__ import annotations

import json

import casadi as ca

FORMAT = 1


def file_name(robot: str) -> str:
    """The file in generated/<robot>/ that holds the robot's serialized casadi.Functions."""
    return f"{robot}_casadi.json"


def _public(f, cf: ca.Function) -> ca.Function:
    """The emitted function ``cf`` (flat row-major output) under the generated function's name, with
    matrix outputs reshaped to rows x cols."""
    ins = [ca.SX.sym(g.name, g.size) for g in f.inputs]
    flat = cf(*ins)
    rows, cols = f.shape
    out = flat if cols == 1 else ca.reshape(flat, cols, rows).T
    return ca.Function(f.name, ins, [out], [g.name for g in f.inputs], ["out"])


def serialized_files(spec, funcs: dict[str, ca.Function]) -> dict[str, str]:
    """{<robot>_casadi.json: text}: every function of ``spec`` (a ModuleSpec) serialized, with its
    input groups and shape; ``funcs`` are the CasADi functions the C code is emitted from."""
    functions = {}
    for f in spec.functions:
        pub = _public(f, funcs[f.name])
        functions[f.name] = {
            "inputs": [[g.name, g.size] for g in f.inputs],
            "shape": list(f.shape),
            "serialized": pub.serialize(),
        }
    data = {"format": FORMAT, "robot": spec.robot, "digest": spec.inputs_digest, "casadi": ca.__version__,  # type: ignore[attr-defined]  # not in casadi's stubs
            "functions": functions}
    return {file_name(spec.robot): json.dumps(data, indent=1) + "\n"}
