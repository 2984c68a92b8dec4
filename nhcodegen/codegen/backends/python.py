"""The Python backend: a module that needs only numpy and math, rendered from templates/python/."""

from __future__ import annotations

import json
from dataclasses import dataclass

import casadi as ca

from nhcodegen.codegen.instructions import body, operation_count
from nhcodegen.codegen.spec import FunctionSpec, ModuleSpec
from nhcodegen.codegen.templates import render


@dataclass(frozen=True)
class PythonConfig:
    """Options of the Python backend."""

    template: str = "module.py.j2"
    filename: str = "__init__.py"


def _returns(f: FunctionSpec) -> str:
    rows, cols = f.shape
    names = f", [{', '.join(f.output_names)}]" if f.output_names else ""
    if cols == 1:
        return f"array of shape ({rows},){names}"
    return f"array of shape ({rows}, {cols})"


def function_context(f: FunctionSpec, cf: ca.Function) -> dict:
    """The template context of one generated Python function: its name, argument groups with sizes and
    entries, output shape, docstring, and the straight-line code of ``cf``'s instruction list."""
    rows, cols = f.shape
    argnames = [g.name for g in f.inputs]
    return {
        "name": f.name,
        "inputs": f.inputs,
        "args": f.inputs,
        "argnames": argnames,
        "rows": rows,
        "cols": cols,
        "size": rows * cols,
        "equation": f.equation,
        "doc": f.doc + (f" ({f.equation})" if f.equation else ""),
        "returns": _returns(f),
        "scalar": body(cf, argnames, "scalar"),
        "numpy": body(cf, argnames, "numpy"),
        "ops": operation_count(cf),
        "reshape": "" if cols == 1 else f".reshape({rows}, {cols})",
        "out_shape_tail": f", {rows}" if cols == 1 else f", {rows}, {cols}",
    }


def literal(value) -> str:
    """A deterministic Python literal of a declaration: a string, a bool, a tuple or a dict of them."""
    if isinstance(value, bool | int | float | str):
        return json.dumps(value) if not isinstance(value, bool) else repr(value)
    if isinstance(value, dict):
        return "{" + ", ".join(f"{json.dumps(k)}: {literal(v)}" for k, v in value.items()) + "}"
    return "(" + "".join(literal(v) + ", " for v in value).rstrip() + ")"


def render_python(spec: ModuleSpec, funcs: dict[str, ca.Function], config: PythonConfig = PythonConfig()) -> dict[str, str]:
    """The Python module of ``spec`` as ``{'__init__.py': text}`` (numpy and math only at run time)."""
    ctx = [function_context(f, funcs[f.name]) for f in spec.functions]
    names = [*spec.constants, *spec.values, "UNITS", "FUNCTIONS", "OPERATION_COUNTS", *(f.name for f in spec.functions)]
    text = render(
        "python",
        config.template,
        robot=spec.robot,
        description=spec.description,
        digest=spec.inputs_digest,
        constants=[(k, literal(v)) for k, v in spec.constants.items()],
        value_tables=[(k, [(n, repr(float(v))) for n, v in m.items()]) for k, m in spec.values.items()],
        units=sorted(spec.units.items()),
        functions=ctx,
        all_names=names,
    )
    return {config.filename: text}
