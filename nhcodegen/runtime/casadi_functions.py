"""Every generated function as a ``casadi.Function``: ``nhcodegen.load(robot).casadi(name)``.

At ``make derive`` the CasADi graph from which the C code is emitted is serialized (CasADi's own
``Function.serialize``, plain ASCII) into generated/<robot>/<robot>_casadi.json, so the runtime
gets the very graph behind the generated Python and C without sympy. Each Function has the
generated function's name and input groups (flat vectors, e.g. ``state``, ``tau``, ``physical``) and
one output ``out``: a column vector, or the matrix (rows x cols) for matrix-valued functions such as
S and M_bar.
"""

from __future__ import annotations

import json
from functools import cache
from pathlib import Path

import casadi as ca

from nhcodegen.errors import NhcodegenError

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


@cache
def _read(path: str) -> dict:
    p = Path(path)
    if not p.exists():
        raise NhcodegenError(f"{p} is missing: run `make derive` to write the CasADi functions")
    data = json.loads(p.read_text())
    if data.get("format") != FORMAT:
        raise NhcodegenError(f"{p}: format {data.get('format')}, expected {FORMAT}: run `make derive`")
    return data


@cache
def _function(path: str, name: str) -> ca.Function:
    data = _read(path)
    entry = data["functions"].get(name)
    if entry is None:
        raise NhcodegenError(f"{data['robot']}: no generated function '{name}' "
                             f"(functions: {', '.join(data['functions'])})")
    try:
        return ca.Function.deserialize(entry["serialized"])
    except RuntimeError as exc:
        first = str(exc).strip().splitlines()[0] if str(exc).strip() else type(exc).__name__
        raise NhcodegenError(f"{path}: '{name}' was serialized by CasADi {data['casadi']} and cannot be read by "
                             f"CasADi {ca.__version__} ({first}): run `make derive`") from None  # type: ignore[attr-defined]


def function(folder: Path, robot: str, name: str) -> ca.Function:
    """The ``casadi.Function`` of generated function ``name`` of ``robot`` (folder: generated/<robot>/)."""
    return _function(str(Path(folder) / file_name(robot)), name)


def names(folder: Path, robot: str) -> tuple[str, ...]:
    """The names of the functions available as CasADi Functions."""
    return tuple(_read(str(Path(folder) / file_name(robot)))["functions"])


def of_module(module, name: str) -> ca.Function:
    """The ``casadi.Function`` of ``name`` for a generated module (generated.<robot>): what
    ``CModel.casadi`` and ``PythonModel.casadi`` return."""
    return function(Path(module.__file__).parent, module.__name__.rsplit(".", 1)[-1], name)
