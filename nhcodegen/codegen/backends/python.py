"""The Python backend: a module that needs only numpy and math, rendered from templates/python/."""

from __future__ import annotations

import json
import re
from dataclasses import dataclass

import casadi as ca

from nhcodegen.codegen.hoist import hoist_targets, split
from nhcodegen.codegen.program import Program, operation_count, program
from nhcodegen.codegen.python_printer import LINE, body, local_names, wrap
from nhcodegen.codegen.templates import render
from nhcodegen.spec.module_spec import FunctionSpec, ModuleSpec


@dataclass(frozen=True)
class PythonConfig:
    """Options of the Python backend. With ``hoist_parameters`` the functions that the C loop hoists
    (see codegen/hoist.py) also compute their parameter-only part once per parameter vector in
    Python: a one-entry cache keyed by the parameters' bytes."""

    template: str = "module.py.j2"
    filename: str = "__init__.py"
    hoist_parameters: bool = True

    def __post_init__(self) -> None:
        """One-line ValueErrors: the file is a plain module name inside the robot's folder (no path), the
        template one of templates/python/ (no path: a description or --config cannot point outside)."""
        from nhcodegen.template_files import templates_dir

        if not isinstance(self.filename, str) or not re.fullmatch(r"[A-Za-z_][A-Za-z0-9_]*\.py", self.filename):
            raise ValueError(f"filename must be a plain module file name such as __init__.py (no folder), "
                             f"got {self.filename!r}")
        shipped = sorted(p.name for p in (templates_dir() / "python").glob("*.j2"))
        if self.template not in shipped:
            raise ValueError(f"template must be one of templates/python/ ({', '.join(shipped)}), got {self.template!r}")


def _returns(f: FunctionSpec) -> str:
    rows, cols = f.shape
    names = f", [{', '.join(f.output_names)}]" if f.output_names else ""
    if cols == 1:
        return f"array of shape ({rows},){names}"
    return f"array of shape ({rows}, {cols})"


def _entry_names(f: FunctionSpec) -> list[list[str]]:
    """The names of every input group's entries, group by group."""
    return [[str(s) for s in g.symbols] for g in f.inputs]


def statements(prog: Program, argnames: list[str], names: list[list[str]]) -> dict:
    """What the template needs of one body: its lines (inside ``def statements``) and the lines binding
    the kernels it calls (``_cos = _k["cos"]``, one a line), or None when it calls none."""
    lines, kernels = body(prog, argnames, names)
    return {"lines": lines, "bind": [f"_{k} = _k[{k!r}]" for k in kernels] or None}


def function_context(f: FunctionSpec, cf: ca.Function, hoist: tuple | None = None) -> dict:
    """What templates/python/module.py.j2 needs of one function; ``hoist`` is (group, pre, core,
    n_pre) of codegen/hoist.py's split, or None."""
    rows, cols = f.shape
    argnames = [g.name for g in f.inputs]
    names = local_names(argnames, _entry_names(f))
    size = rows * cols
    whole = program(cf)
    ctx = {
        "name": f.name,
        "inputs": f.inputs,
        "args": f.inputs,
        "argnames": argnames,
        "rows": rows,
        "cols": cols,
        "size": size,
        "shape": f"({rows},)" if cols == 1 else f"({rows}, {cols})",
        "equation": f.equation,
        "doc": f.doc + (f" ({f.equation})" if f.equation else ""),
        "returns": _returns(f),
        "ops": operation_count(whole),
        "reshape": "" if cols == 1 else f".reshape({rows}, {cols})",
        "rows_of": f"{argnames[0]}.shape[0]" if argnames else "1",
        "transposed": ", ".join(f"{a}.T" for a in argnames),
        "hoist": None,
    }
    dtypes = " is ".join(f"{a}.dtype" for a in argnames) + " is _F8"
    ndims = " == ".join(f"{a}.ndim" for a in argnames) + " == 1"
    check = f"if {dtypes} and {ndims}:"
    ctx["check"] = [check] if len(check) <= LINE - 8 else ["if (", f"    {dtypes}", f"    and {ndims}", "):"]
    tup = ", ".join(argnames) + ("," if len(argnames) == 1 else "")
    ctx["call"] = wrap(f'return _call("{f.name}", _{f.name}_groups, _{f.name}_scalar, _{f.name}_numpy, ({tup}), '
                       f'{ctx["shape"]})', "    ")
    unpacked = [f"_u{g.size}({g.name})" for g in f.inputs]
    if hoist is None:
        ctx["body"] = statements(whole, argnames, names)
        target = f"_{f.name}_scalar"
    else:
        group, pre, core, n_pre = hoist
        gi = argnames.index(group)
        ctx["hoist"] = {
            "group": group,
            "size": f.inputs[gi].size,
            "n_pre": n_pre,
            "pre": statements(program(pre), [group], [names[gi]]),
            "core": statements(program(core, by_arrival=True), [*argnames, "pre"], [*names, [f"h{k}" for k in range(n_pre)]]),
        }
        unpacked = [*("memo[1]" if g.name == group else u for g, u in zip(f.inputs, unpacked, strict=True)), "memo[2]"]
        target = f"_{f.name}_core"
    # the fast path of the public function: float64 vectors unpacked straight into the body on floats
    ctx["fast"] = [f"_out = _np.empty({size})",
                   *wrap(f"_pi{size}(_out, 0, *{target}({', '.join(unpacked)}))", " " * 12),
                   f"return _out{ctx['reshape']}"]
    return ctx


def literal(value) -> str:
    """A deterministic Python literal of a declaration: a string, a bool, a tuple or a dict of them."""
    if isinstance(value, bool | int | float | str):
        return json.dumps(value) if not isinstance(value, bool) else repr(value)
    if isinstance(value, dict):
        return "{" + ", ".join(f"{json.dumps(k)}: {literal(v)}" for k, v in value.items()) + "}"
    return "(" + "".join(literal(v) + ", " for v in value).rstrip() + ")"


def render_python(spec: ModuleSpec, funcs: dict[str, ca.Function], config: PythonConfig = PythonConfig()) -> dict[str, str]:
    """The Python module of ``spec`` as ``{'__init__.py': text}`` (numpy and math only at run time)."""
    targets = dict(hoist_targets(spec)) if config.hoist_parameters else {}
    ctx = []
    for f in spec.functions:
        h = None
        if f.name in targets:
            pre, core, n_pre = split(f, targets[f.name], spec.robot)
            h = (targets[f.name], pre, core, n_pre)
        ctx.append(function_context(f, funcs[f.name], h))
    names = [*spec.constants, *spec.values, "UNITS", "FUNCTIONS", "OPERATION_COUNTS", "InputError",
             *(f.name for f in spec.functions)]
    sizes = sorted({g.size for f in spec.functions for g in f.inputs} | {c["size"] for c in ctx})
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
        sizes=sizes,
    )
    return {config.filename: text}
