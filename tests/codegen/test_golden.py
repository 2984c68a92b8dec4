"""Golden files of every printer, on a small hand-made module (two functions, a parameter-only
binding, an SPD solve, a comparison): the program all printers read (program), the Python bodies
(python_printer), the C statements (c_printer, as written and specialised on an interval), the
hoisted split (hoist) and what the backends write (Python module, C library and header, the batch
loop's lanes, the serialized CasADi functions).

A printer change shows here as a readable diff of a few lines rather than as a changed digest in
generated/. When the change is meant, rewrite the files and review them with ``git diff``:

    NHCODEGEN_UPDATE_GOLDEN=1 .venv/bin/python -m pytest -q tests/codegen/test_golden.py
"""

from __future__ import annotations

import ctypes
import difflib
import json
import os
import subprocess
import types
from pathlib import Path

import casadi as ca
import numpy as np
import pytest
import sympy as sp

from nhcodegen.codegen import c_printer, program, python_printer
from nhcodegen.codegen.backends.c import CConfig, render_c
from nhcodegen.codegen.backends.casadi_json import serialized_files
from nhcodegen.codegen.backends.python import PythonConfig, render_python
from nhcodegen.codegen.hoist import split
from nhcodegen.runtime.cbuild import compiler
from nhcodegen.spec.module_spec import Binding, ClosedLoop, FunctionSpec, Group, ModuleSpec, Solve
from nhcodegen.spec.to_casadi import casadi_function

GOLDEN = Path(__file__).resolve().parent / "golden"
UPDATE = os.environ.get("NHCODEGEN_UPDATE_GOLDEN") == "1"

x0, x1, a, b, r = sp.symbols("x0 x1 a b r")
u0, u1 = sp.symbols("u0 u1")


def toy_module() -> ModuleSpec:
    """A module small enough to read in full, its closed loop in the contract's shape (x, ref, params):
    rhs(x, ref, params) with the SPD solve [[a, 0], [0, a + b]] u = (sin x0, x1^2), a
    parameter-only quotient and the reference r, and sat(x, ref, params), which reads the state only."""
    state = Group("x", (x0, x1), "the state", ("m", "m/s"))
    ref = Group("ref", (r,), "the reference", ("m/s",))
    params = Group("params", (a, b), "the parameters", ("kg", "kg"))
    solve = Binding((u0, u1), Solve(sp.Matrix([[a, 0], [0, a + b]]), sp.Matrix([sp.sin(x0), x1**2]), spd=True))
    rhs = FunctionSpec("rhs", (state, ref, params), sp.Matrix([x1 + u0 + r, u1 - x0 * a / b]), "The toy right-hand side.",
                       "eq. (1)", bindings=(solve,), output_names=("x0_dot", "x1_dot"))
    sat = FunctionSpec("sat", (state, ref, params), sp.Matrix([sp.Piecewise((x0, x0 < 1), (1, True)), sp.sqrt(x1**2 + 1)]),
                       "A saturation and a norm.", output_names=("s", "n"))
    return ModuleSpec("toy", "A hand-made module of the printers' golden files.", [rhs, sat],
                      constants={"STATE_NAMES": ("x0", "x1"), "REF_NAMES": ("r",), "PARAM_NAMES": ("a", "b"),
                                 "OUTPUT_NAMES": ("s", "n")},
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


def test_program_nodes():
    """The one walk of the instruction lists every printer reads: a node per line."""
    lines = []
    for f in SPEC.functions:
        p = program.program(FUNCS[f.name])
        lines.append(f"# {f.name}: inputs {p.n_in}, {p.n_out} outputs {p.outputs}, {program.operation_count(p)} operations")
        for k, n in enumerate(p.nodes):
            what = f"{n.value!r}" if n.op == "CONST" else ", ".join(map(str, n.args))
            lines.append(f"{k}: {n.op} {what}")
    check("program.txt", "\n".join(lines) + "\n")


def test_python_printer_bodies():
    text = []
    for f in SPEC.functions:
        lines, kernels = python_printer.body(program.program(FUNCS[f.name]), ["x", "ref", "params"])
        text += [f"# {f.name}, kernels {kernels}", *lines]
    check("python_printer.py.txt", "\n".join(text) + "\n")


def test_c_printer_statements():
    def read(g: int, e: int) -> str:
        return f"arg{g}[{e}]"

    def write(j: int, v: str) -> str:
        return f"res[{j}] = {v};"

    sat = program.program(FUNCS["sat"])
    parts = ["/* rhs */", *c_printer.emit(program.simplify(program.program(FUNCS["rhs"])), read, write),
             "/* sat */", *c_printer.emit(program.simplify(sat), read, write),
             f"/* sat, breakpoints {program.comparisons_with_input(sat)}, specialised on [-1, 0.5] */",
             *c_printer.emit(program.simplify(sat, program.decide_on_interval(-1.0, 0.5)), read, write,
                             c_printer.CStyle(real="float"))]
    check("c_printer.c.txt", "\n".join(parts) + "\n")


def test_hoist_split():
    pre, core, n_pre = split(SPEC.function("rhs"), "params", "toy")
    text = [f"# n_pre = {n_pre}", "# pre(params)", *python_printer.body(program.program(pre), ["params"])[0],
            "# core(x, ref, params, h)",
            *python_printer.body(program.program(core), ["x", "ref", "params", "h"])[0]]
    check("hoist.py.txt", "\n".join(text) + "\n")


def test_python_backend():
    files = render_python(SPEC, FUNCS, PythonConfig())
    assert list(files) == ["__init__.py"]
    check("backend_python.py.txt", files["__init__.py"])
    module = types.ModuleType("toy")  # and the printed module computes what CasADi computes
    exec(compile(files["__init__.py"], "toy/__init__.py", "exec"), module.__dict__)
    state, ref, params = np.array([0.3, 2.5]), np.array([0.25]), np.array([2.0, 0.5])  # x0 < 1, then x0 > 1 below
    for x in (state, np.array([1.7, -0.4])):
        assert np.array_equal(np.ravel(module.rhs(x, ref, params)), evaluate("rhs", x, ref, params))
        assert np.array_equal(np.ravel(module.sat(x, ref, params)), evaluate("sat", x, ref, params))
    batch = module.rhs(np.array([state, [1.7, -0.4]]), np.array([ref, ref]), np.array([params, params]))
    assert np.allclose(batch[1], evaluate("rhs", [1.7, -0.4], ref, params), rtol=1e-15, atol=0)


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
        args = [[0.3, -0.7], [0.25], [2.0, 0.5]]
        assert np.array_equal(np.ravel(np.array(f(*(ca.DM(a) for a in args)))), evaluate(name, *args))


def test_c_backend_compiles_and_computes_what_casadi_computes(tmp_path):
    """The printed C library and batch loop build warning-free and compute CasADi's values: the
    functions bit for bit, toy_simulate as an RK4 of CasADi's rhs, the lanes as the scalar loop (up to
    the scalar loop's cos and sin rotated between the RK4 stages: a few ulps)."""
    for name, text in render_c(SPEC, FUNCS, CConfig()).items():
        (tmp_path / name).write_text(text)
    lib = tmp_path / "libtoy_batch.so"
    build = subprocess.run([compiler(), "-O2", "-std=c99", "-Wall", "-Wextra", "-Werror", "-fPIC", "-shared",
                            "-o", str(lib), str(tmp_path / "toy_batch.c"), "-lm"], capture_output=True, text=True)
    assert build.returncode == 0, build.stderr
    c = ctypes.CDLL(str(lib))
    vec = np.ctypeslib.ndpointer(np.float64, flags="C_CONTIGUOUS")
    c.toy_simulate.restype = c.toy_simulate_lanes.restype = ctypes.c_long
    c.toy_simulate.argtypes = [vec, vec, vec, ctypes.c_double, ctypes.c_long, ctypes.c_long, ctypes.c_void_p, vec]
    c.toy_simulate_lanes.argtypes = [ctypes.c_long, vec, vec, vec, ctypes.c_double, ctypes.c_long, ctypes.c_long,
                                     ctypes.c_void_p, ctypes.c_double, vec, vec,
                                     np.ctypeslib.ndpointer(np.int64, flags="C_CONTIGUOUS")]
    ref, params = np.array([0.25]), np.array([2.0, 0.5])
    for x in (np.array([0.3, 2.5]), np.array([1.7, -0.4])):  # both sides of sat's breakpoint
        for name in ("rhs", "sat"):
            out = np.zeros(2)
            fn = getattr(c, f"toy_{name}")
            fn.argtypes = [vec, vec, vec, vec]
            assert fn(x, ref, params, out) == 0
            assert np.array_equal(out, evaluate(name, x, ref, params)), name
    dt, n_steps = 0.01, 200
    x0, refs = np.array([0.3, 0.1]), np.full(2 * n_steps + 1, 0.25)
    traj = np.zeros((n_steps + 1, 2))
    assert c.toy_simulate(x0, refs, params, dt, n_steps, 1, None, traj) == 0
    x = x0.copy()
    for _ in range(n_steps):  # classical RK4 of CasADi's rhs
        k1 = evaluate("rhs", x, ref, params)
        k2 = evaluate("rhs", x + dt / 2 * k1, ref, params)
        k3 = evaluate("rhs", x + dt / 2 * k2, ref, params)
        k4 = evaluate("rhs", x + dt * k3, ref, params)
        x = x + dt / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
    assert np.allclose(traj[-1], x, rtol=1e-12, atol=1e-12) and not np.allclose(traj[-1], x0, atol=1e-3)
    n = 3  # three robots, the first as above: a block of lanes, the rest repeating it
    x0s = np.array([x0, [1.2, -0.3], [0.0, 0.7]])
    ps = np.array([params, [1.5, 0.8], [3.0, 0.2]])
    final, metrics, status = np.zeros((n, 2)), np.zeros((n, 2, 3)), np.zeros(n, np.int64)
    assert c.toy_simulate_lanes(n, x0s, refs, ps, dt, n_steps, 10, None, 1e6, final, metrics, status) == 0
    for j in range(n):
        one = np.zeros((2, 2))
        assert c.toy_simulate(x0s[j], refs, ps[j], dt, n_steps, n_steps, None, one) == 0
        assert np.allclose(final[j], one[-1], rtol=1e-14, atol=1e-14), j


def test_render_c_refuses_a_closed_loop_of_another_shape():
    state = SPEC.function("rhs").inputs
    rhs = FunctionSpec("rhs", (state[0], state[2]), sp.Matrix([x1, -x0 * a]), "No reference input.")
    spec = ModuleSpec("toy", "", [rhs], constants={"STATE_NAMES": ("x0", "x1")},
                      closed_loop=ClosedLoop(rhs="rhs", outputs="rhs", params="params"))
    with pytest.raises(ValueError, match=r"^toy: the closed loop's rhs rhs\(x\[2\], params\[2\]\) must take "
                                         r"\(x\[2\], ref, params\)"):
        render_c(spec, {"rhs": casadi_function(rhs, name="toy_cs_rhs")}, CConfig())
