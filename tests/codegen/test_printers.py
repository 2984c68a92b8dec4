"""Every operation a program may hold, through every printer, against CasADi's own evaluation.

One CasADi function per operation of nhcodegen.codegen.program.OPERATIONS, evaluated at values that
include 0, negatives, large numbers, inf and NaN:

- the Python printer's one body, run on floats (the module's _MATH kernels) and on the columns of a
  batch (_NUMPY), bound exactly as a generated module binds them;
- the C printer's statements, compiled and called through ctypes;
- the numpy interpreter of expression references (the operations the expressions can produce).

On floats, a math domain error or a division by zero raises; the generated module then reruns the
call on arrays, so those points are compared through the numpy body only.
"""

from __future__ import annotations

import ctypes
import importlib.util
import subprocess
import types

import casadi as ca
import numpy as np
import pytest
from conftest import ROOT

from nhcodegen.codegen import c_printer, program, python_printer
from nhcodegen.runtime.cbuild import BuildError, compiler
from nhcodegen.runtime.simulation.expression import Vectorized

a, b = ca.SX.sym("a"), ca.SX.sym("b")
UNARY = {
    "NEG": -a, "SQ": a * a, "TWICE": 2 * a, "INV": 1 / a, "SIGN": ca.sign(a), "NOT": ca.logic_not(a),
    "SIN": ca.sin(a), "COS": ca.cos(a), "TAN": ca.tan(a), "EXP": ca.exp(a), "LOG": ca.log(a), "SQRT": ca.sqrt(a),
    "ASIN": ca.asin(a), "ACOS": ca.acos(a), "ATAN": ca.atan(a), "SINH": ca.sinh(a), "COSH": ca.cosh(a),
    "TANH": ca.tanh(a), "ASINH": ca.asinh(a), "ACOSH": ca.acosh(a), "ATANH": ca.atanh(a), "EXPM1": ca.expm1(a),
    "LOG1P": ca.log1p(a), "FABS": ca.fabs(a), "FLOOR": ca.floor(a), "CEIL": ca.ceil(a), "ERF": ca.erf(a),
}
BINARY = {
    "ADD": a + b, "SUB": a - b, "MUL": a * b, "DIV": a / b, "LT": a < b, "LE": a <= b, "EQ": a == b, "NE": a != b,
    "AND": ca.logic_and(a, b), "OR": ca.logic_or(a, b), "IF_ELSE_ZERO": ca.if_else(a, b, 0), "POW": a**b,
    "CONSTPOW": a**3.5, "ATAN2": ca.atan2(a, b), "FMIN": ca.fmin(a, b), "FMAX": ca.fmax(a, b), "FMOD": ca.fmod(a, b),
    "HYPOT": ca.hypot(a, b), "COPYSIGN": ca.copysign(a, b),
}
EXPRESSIONS = {**UNARY, **BINARY}
VALUES = np.array([0.0, -0.0, 0.5, -0.7, 1.0, -1.0, 2.5, -3.0, 40.0, 1e300, np.inf, -np.inf, np.nan])
A, B = (v.ravel() for v in np.meshgrid(VALUES, VALUES, indexing="ij"))


def function(op: str) -> ca.Function:
    return ca.Function(f"op_{op.lower()}", [ca.vertcat(a, b)], [ca.vertcat(EXPRESSIONS[op], a + 1.0)])


def casadi_values(op: str) -> np.ndarray:
    f = function(op).map(A.size)
    return np.array(f(np.vstack([A, B]))).T


# numpy's own vectorized transcendental functions may differ from libm's in the last bit
NUMPY_ULP = {"SIN", "COS", "TAN", "EXP", "LOG", "ASIN", "ACOS", "ATAN", "SINH", "COSH", "TANH", "ASINH", "ACOSH",
             "ATANH", "EXPM1", "LOG1P", "POW", "CONSTPOW", "ATAN2", "HYPOT"}


def same_on_arrays(got: np.ndarray, want: np.ndarray, op: str) -> None:
    """Bit for bit, except for numpy's transcendental functions (a relative 1e-15, the same NaN and inf)."""
    if op in NUMPY_ULP:
        np.testing.assert_allclose(got, want, rtol=1e-15, atol=0, err_msg=f"{op} on arrays")
    else:
        np.testing.assert_array_equal(got, want, err_msg=f"{op} on arrays")


def test_every_operation_is_covered_here_and_by_each_printer():
    assert set(EXPRESSIONS) == program.OPERATIONS
    for op in program.OPERATIONS:  # the expression is the operation itself (not rewritten by CasADi)
        assert op in {n.op for n in program.program(function(op)).nodes}, op
    assert set(c_printer._C) == program.OPERATIONS
    python = {*python_printer._INLINE, *python_printer.KERNEL_OF, "NOT", "AND", "OR", "IF_ELSE_ZERO"}
    assert python == program.OPERATIONS


@pytest.fixture(scope="module")
def kernels() -> types.ModuleType:
    """The shipped diffdrive module, as the Python backend rendered it: its _MATH and _NUMPY tables."""
    spec = importlib.util.spec_from_file_location("diffdrive_kernels", ROOT / "generated" / "diffdrive" / "__init__.py")
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    assert set(module._MATH) == set(module._NUMPY) == set(python_printer.KERNELS)
    return module


def python_function(op: str, table: dict):
    """The printed body of the operation's function, bound to ``table`` as a generated module binds it."""
    lines, used = python_printer.body(program.program(function(op)), ["v"], [["a", "b"]])
    scope = {f"_{k}": table[k] for k in used}
    source = "def statements(v):\n" + "".join(f"    {line}\n" for line in lines)
    exec(source, scope)
    return scope["statements"]


@pytest.mark.parametrize("op", sorted(program.OPERATIONS))
def test_python_body_on_floats_and_on_arrays(op, kernels):
    want = casadi_values(op)
    on_arrays = python_function(op, kernels._NUMPY)
    with np.errstate(all="ignore"):
        cols = on_arrays(np.vstack([A, B]))
    got = np.column_stack([np.broadcast_to(np.asarray(c, float), A.shape) for c in cols])
    same_on_arrays(got, want, op)
    on_floats = python_function(op, kernels._MATH)
    raised = 0
    for k in range(A.size):
        try:
            out = on_floats((float(A[k]), float(B[k])))
        except (ArithmeticError, ValueError):
            raised += 1  # the module reruns these on arrays
            continue
        assert all(isinstance(v, float) for v in out), (op, out)
        np.testing.assert_array_equal(out, want[k], err_msg=f"{op} on floats at {A[k]}, {B[k]}")
    assert raised < A.size, op


@pytest.fixture(scope="module")
def c_library(tmp_path_factory):
    """Every operation's function printed by the C printer into one library."""
    try:
        cc = compiler()
    except BuildError as exc:
        pytest.skip(str(exc))
    parts = ["#include <math.h>"]
    for op in sorted(program.OPERATIONS):
        lines, _ = c_printer.c_body(function(op), ["v"], [["a", "b"]], c_printer.CStyle())
        parts += [f"int op_{op.lower()}(const double* v, double* out) {{", *lines, "  return 0;", "}"]
    d = tmp_path_factory.mktemp("ops")
    (d / "ops.c").write_text("\n".join(parts) + "\n")
    subprocess.run([cc, "-O1", "-std=c99", "-Wall", "-Wextra", "-Werror", "-ffp-contract=off", "-fPIC", "-shared",
                    "-o", str(d / "ops.so"), str(d / "ops.c"), "-lm"], check=True, capture_output=True, text=True)
    return ctypes.CDLL(str(d / "ops.so"))


@pytest.mark.parametrize("op", sorted(program.OPERATIONS))
def test_c_statements(op, c_library):
    fn = getattr(c_library, f"op_{op.lower()}")
    vec = np.ctypeslib.ndpointer(np.float64, flags="C_CONTIGUOUS")
    fn.argtypes, fn.restype = [vec, vec], ctypes.c_int
    want = casadi_values(op)
    out = np.zeros(2)
    for k in range(A.size):
        fn(np.array([A[k], B[k]]), out)
        np.testing.assert_array_equal(out, want[k], err_msg=f"{op} in C at {A[k]}, {B[k]}")


@pytest.mark.parametrize("op", sorted(set(EXPRESSIONS) - {"ASINH", "ACOSH", "ATANH", "EXPM1", "LOG1P", "ERF"}))
def test_numpy_interpreter_of_references(op):
    """The interpreter runs functions of one input t: the operation of t and of 0.5 * t."""
    t = ca.SX.sym("t")
    e = ca.substitute(EXPRESSIONS[op], ca.vertcat(a, b), ca.vertcat(t, 0.5 * t))
    f = ca.Function("signals", [t], [ca.vertcat(e, t)])
    ts = VALUES
    want = np.array(f.map(ts.size)(ts.reshape(1, -1))).T
    same_on_arrays(Vectorized(f)(ts), want, op)


def test_program_refuses_what_no_printer_prints():
    x = ca.SX.sym("x", 2)
    sparse = ca.Function("sparse", [x], [ca.SX(ca.Sparsity.diag(2), ca.vertcat(x[0], x[1]))])
    with pytest.raises(ValueError, match="sparse; the printers need a dense output"):
        program.program(sparse)
    two = ca.Function("two", [x], [x[0], x[1]])
    with pytest.raises(ValueError, match="only the first output"):
        program.program(two)
