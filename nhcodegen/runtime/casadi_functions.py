"""Every generated function as a ``casadi.Function``: ``nhcodegen.load(robot).casadi(name)``.

At ``make derive`` the CasADi graph from which the C code is emitted is serialized (CasADi's own
``Function.serialize``, plain ASCII; nhcodegen.codegen.backends.casadi_json) into
generated/<robot>/<robot>_casadi.json, and read back here, so the runtime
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

from nhcodegen.codegen.backends.casadi_json import FORMAT, file_name
from nhcodegen.errors import NhcodegenError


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
