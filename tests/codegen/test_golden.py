"""Golden files of every printer, on a small hand-made module (two functions, a parameter-only
binding, an SPD solve, a comparison): the Python bodies (instructions, scalar and numpy), the C
statements (cemit, as written and specialised on an interval), the hoisted split (hoist) and what
the backends write (Python module, C library and header, the serialized CasADi functions).

A printer change shows here as a readable diff of a few lines rather than as a changed digest in
generated/. When the change is meant, rewrite the files and review them with ``git diff``:

    NHCODEGEN_UPDATE_GOLDEN=1 .venv/bin/python -m pytest -q tests/codegen/test_golden.py
"""

from __future__ import annotations

import difflib
import json
import os
import types
from pathlib import Path

import casadi as ca
import numpy as np
import pytest
import sympy as sp

from nhcodegen.codegen import cemit, instructions
from nhcodegen.codegen.backends.c import CConfig, render_c
from nhcodegen.codegen.backends.casadi_json import serialized_files
from nhcodegen.codegen.backends.python import PythonConfig, render_python
from nhcodegen.codegen.hoist import split
from nhcodegen.spec.module_spec import Binding, ClosedLoop, FunctionSpec, Group, ModuleSpec, Solve
from nhcodegen.spec.to_casadi import casadi_function

GOLDEN = Path(__file__).resolve().parent / "golden"
UPDATE = os.environ.get("NHCODEGEN_UPDATE_GOLDEN") == "1"

x0, x1, a, b = sp.symbols("x0 x1 a b")
u0, u1 = sp.symbols("u0 u1")


def toy_module() -> ModuleSpec:
    """A module small enough to read in full: rhs(state, params) with the SPD solve
    [[a, 0], [0, a + b]] u = (sin x0, x1^2) and a parameter-only quotient, and a plain sat(state)."""
    state = Group("state", (x0, x1), "the state", ("m", "m/s"))
    params = Group("params", (a, b), "the parameters", ("kg", "kg"))
    solve = Binding((u0, u1), Solve(sp.Matrix([[a, 0], [0, a + b]]), sp.Matrix([sp.sin(x0), x1**2]), spd=True))
    rhs = FunctionSpec("rhs", (state, params), sp.Matrix([x1 + u0, u1 - x0 * a / b]), "The toy right-hand side.",
                       "eq. (1)", bindings=(solve,), output_names=("x0_dot", "x1_dot"))
    sat = FunctionSpec("sat", (state,), sp.Matrix([sp.Piecewise((x0, x0 < 1), (1, True)), sp.sqrt(x1**2 + 1)]),
                       "A saturation and a norm.", output_names=("s", "n"))
    return ModuleSpec("toy", "A hand-made module of the printers' golden files.", [rhs, sat],
                      constants={"STATE_NAMES": ("x0", "x1"), "PARAM_NAMES": ("a", "b")},
                      units={"a": "kg", "b": "kg"}, inputs_digest="0123456789abcdef",
                      closed_loop=ClosedLoop(rhs="rhs", outputs="sat", params="params"))


SPEC = toy_module()
FUNCS = {f.name: casadi_function(f, name=f"toy_cs_{f.name}") for f in SPEC.functions}


def evaluate(name: str, *args) -> np.ndarray:
    """The CasADi function ``name`` at ``args``, flat."""
    return np.ravel(np.array(FUNCS[name](*(ca.DM(list(a)) for a in args))))


def check(name: str, text: str) -> None:
    """``text`` equals golden/<name>, or the assertion shows the unified diff (golden -> now)."""
    path = GOLDEN / name
    if UPDATE:
        path.write_text(text)
    assert path.exists(), f"{path} is missing: NHCODEGEN_UPDATE_GOLDEN=1 writes it"
    want = path.read_text()
    if text != want:
        diff = difflib.unified_diff(want.splitlines(), text.splitlines(), f"golden/{name}", "printed now", lineterm="")
        lines = list(diff)
        shown = "\n".join(lines[:80]) + ("\n..." if len(lines) > 80 else "")
        pytest.fail(f"{name} differs from its golden file (NHCODEGEN_UPDATE_GOLDEN=1 rewrites it):\n{shown}",
                    pytrace=False)


@pytest.mark.parametrize("mode", ["scalar", "numpy"])
def test_instructions_python_bodies(mode):
    text = "\n".join(line for f in SPEC.functions
                     for line in [f"# {f.name}", *instructions.body(FUNCS[f.name], ["state", "params"][: len(f.inputs)],
                                                                      mode)])
    check(f"instructions_{mode}.py.txt", text + "\n")


def test_cemit_c_statements():
    def read(g: int, e: int) -> str:
        return f"arg{g}[{e}]"

    def write(j: int, v: str) -> str:
        return f"res[{j}] = {v};"

    sat = cemit.program(FUNCS["sat"])
    parts = ["/* rhs */", *cemit.emit(cemit.simplify(cemit.program(FUNCS["rhs"])), read, write),
             "/* sat */", *cemit.emit(cemit.simplify(sat), read, write),
             f"/* sat, breakpoints {cemit.comparisons_with_input(sat)}, specialised on [-1, 0.5] */",
             *cemit.emit(cemit.simplify(sat, cemit.decide_on_interval(-1.0, 0.5)), read, write, real="float")]
    check("cemit.c.txt", "\n".join(parts) + "\n")


def test_hoist_split():
    pre, core, n_pre = split(SPEC.function("rhs"), "params", "toy")
    text = [f"# n_pre = {n_pre}", "# pre(params)", *instructions.body(pre, ["params"], "scalar"),
            "# core(state, params, h)", *instructions.body(core, ["state", "params", "h"], "scalar")]
    check("hoist.py.txt", "\n".join(text) + "\n")


def test_python_backend():
    files = render_python(SPEC, FUNCS, PythonConfig())
    assert list(files) == ["__init__.py"]
    check("backend_python.py.txt", files["__init__.py"])
    module = types.ModuleType("toy")  # and the printed module computes what CasADi computes
    exec(compile(files["__init__.py"], "toy/__init__.py", "exec"), module.__dict__)
    state, params = np.array([0.3, 2.5]), np.array([2.0, 0.5])  # x0 < 1, then x0 > 1 below
    for x in (state, np.array([1.7, -0.4])):
        assert np.array_equal(np.ravel(module.rhs(x, params)), evaluate("rhs", x, params))
        assert np.array_equal(np.ravel(module.sat(x)), evaluate("sat", x))
    batch = module.rhs(np.array([state, [1.7, -0.4]]), np.array([params, params]))
    assert np.allclose(batch[1], evaluate("rhs", [1.7, -0.4], params), rtol=1e-15, atol=0)


@pytest.mark.parametrize("name", ["toy.c", "toy.h", "toy_batch.c"])
def test_c_backend(name):
    """Ours of the C files: the library (the scalar loop, the hoisted parameters), its header and the
    batch loop lane by lane (toy_casadi.inc is CasADi's own code generator, the build files templates)."""
    files = render_c(SPEC, FUNCS, CConfig())
    assert name in files, sorted(files)
    check(f"backend_c_{name}.txt", files[name])


def test_casadi_backend():
    files = serialized_files(SPEC, FUNCS)
    text = files["toy_casadi.json"]
    # the serialized graphs are CasADi's own format: golden only the frame around them
    data = json.loads(text)
    frame = {**data, "casadi": "<version>",
             "functions": {k: {**v, "serialized": "<CasADi's serialization>"} for k, v in data["functions"].items()}}
    check("backend_casadi.json.txt", json.dumps(frame, indent=1) + "\n")
    for name, entry in data["functions"].items():  # and the graphs evaluate as the originals
        f = ca.Function.deserialize(entry["serialized"])
        args = [[0.3, -0.7], [2.0, 0.5]][: len(entry["inputs"])]
        assert np.array_equal(np.ravel(np.array(f(*(ca.DM(a) for a in args)))), evaluate(name, *args))
