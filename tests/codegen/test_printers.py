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
import re
import subprocess
import types

import casadi as ca
import numpy as np
import pytest
import sympy as sp

from nhcodegen.codegen import c_printer, program, python_printer
from nhcodegen.codegen.backends.python import PythonConfig, render_python
from nhcodegen.runtime.cbuild import BuildError, compiler
from nhcodegen.runtime.simulation.expression import Vectorized
from nhcodegen.spec.module_spec import ClosedLoop, FunctionSpec, Group, ModuleSpec
from nhcodegen.spec.to_casadi import casadi_function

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
# truth values combined: the paths of the printers that only compositions reach (a negation of a truth
# value, a negation folded into a selection, a negation read twice, a truth value used as a number)
lt, ne = a < b, a != b
COMPOSITES = {
    "NOT(LT)": ca.logic_not(lt), "IF_ELSE_ZERO(NOT(LT))": ca.if_else(ca.logic_not(lt), a * b, 0),
    "IF_ELSE(LT)": ca.if_else(lt, a, b), "AND(LT, NOT(NE))": ca.logic_and(lt, ca.logic_not(ne)),
    "OR(NE, LE)": ca.logic_or(ne, a <= b), "NOT(LT) twice": ca.logic_not(lt) * 3 + ca.if_else(ca.logic_not(lt), b, 0),
    "LT as a number": (a < b) * a + (a >= b),
}
EXPRESSIONS = {**UNARY, **BINARY}
CASES = {**EXPRESSIONS, **COMPOSITES}
VALUES = np.array([0.0, -0.0, 0.5, -0.7, 1.0, -1.0, 2.5, -3.0, 40.0, 1e300, np.inf, -np.inf, np.nan])
A, B = (v.ravel() for v in np.meshgrid(VALUES, VALUES, indexing="ij"))


def function(op: str) -> ca.Function:
    return ca.Function(f"op_{c_name(op)}", [ca.vertcat(a, b)], [ca.vertcat(CASES[op], a + 1.0)])


def c_name(op: str) -> str:
    return re.sub(r"[^a-z0-9]+", "_", op.lower()).strip("_")


def casadi_values(op: str) -> np.ndarray:
    f = function(op).map(A.size)
    return np.array(f(np.vstack([A, B]))).T


# numpy's own vectorized transcendental functions may differ from libm's in the last bit
NUMPY_ULP = {"SIN", "COS", "TAN", "EXP", "LOG", "ASIN", "ACOS", "ATAN", "SINH", "COSH", "TANH", "ASINH", "ACOSH",
             "ATANH", "EXPM1", "LOG1P", "POW", "CONSTPOW", "ATAN2", "HYPOT"}


# IEEE 754 leaves the sign of fmin(-0, +0) and fmax(-0, +0) to the implementation
ZERO_SIGN_FREE = {"FMIN", "FMAX"}


def same_on_arrays(got: np.ndarray, want: np.ndarray, op: str, where: str = "") -> None:
    """Bit for bit with the sign of zero, except for numpy's transcendental functions (a relative 1e-15,
    the same NaN and inf)."""
    if op in NUMPY_ULP:
        np.testing.assert_allclose(got, want, rtol=1e-15, atol=0, err_msg=f"{op} on arrays{where}")
    else:
        same(got, want, f"{op} on arrays{where}", op)


def same(got, want, what: str, op: str = "") -> None:
    """Equal entry by entry (NaN with NaN), zeros of the same sign (where IEEE fixes it)."""
    got, want = np.asarray(got, float), np.asarray(want, float)
    np.testing.assert_array_equal(got, want, err_msg=what)
    if op in ZERO_SIGN_FREE:
        return
    zero = (want == 0) & (got == 0)
    np.testing.assert_array_equal(np.signbit(got[zero]), np.signbit(want[zero]), err_msg=f"{what}: the sign of zero")


def test_every_operation_is_covered_here_and_by_each_printer():
    assert set(EXPRESSIONS) == program.OPERATIONS
    for op in program.OPERATIONS:  # the expression is the operation itself (not rewritten by CasADi)
        assert op in {n.op for n in program.program(function(op)).nodes}, op
    folded = python_printer.body(program.program(function("IF_ELSE_ZERO(NOT(LT))")), ["v"], [["a", "b"]])
    assert folded[1] == ["where"], folded  # the negation read once is folded into the selection
    twice = python_printer.body(program.program(function("NOT(LT) twice")), ["v"], [["a", "b"]])
    assert "not" in twice[1], twice  # read twice, it is computed
    assert set(c_printer._C) == program.OPERATIONS
    python = {*python_printer._INLINE, *python_printer.KERNEL_OF, "NOT", "AND", "OR", "IF_ELSE_ZERO"}
    assert python == program.OPERATIONS


@pytest.fixture(scope="module")
def kernels() -> types.ModuleType:
    """A module the Python backend renders from templates/python/ now: its _MATH and _NUMPY tables."""
    s = sp.Symbol("s")
    f = FunctionSpec("f", (Group("v", (s,), "an input"),), sp.Matrix([s]), "the identity")
    spec = ModuleSpec("kernels", "", [f])
    text = render_python(spec, {"f": casadi_function(f, name="kernels_f")}, PythonConfig())["__init__.py"]
    module = types.ModuleType("kernels")
    exec(compile(text, "kernels/__init__.py", "exec"), module.__dict__)
    assert set(module._MATH) == set(module._NUMPY) == set(python_printer.KERNELS)
    return module


def python_function(op: str, table: dict):
    """The printed body of the operation's function, bound to ``table`` as a generated module binds it."""
    lines, used = python_printer.body(program.program(function(op)), ["v"], [["a", "b"]])
    scope = {f"_{k}": table[k] for k in used}
    source = "def statements(v):\n" + "".join(f"    {line}\n" for line in lines)
    exec(source, scope)
    return scope["statements"]


@pytest.mark.parametrize("op", sorted(CASES))
def test_python_body_on_floats_and_on_arrays(op, kernels):
    want = casadi_values(op)
    on_arrays = python_function(op, kernels._NUMPY)
    with np.errstate(all="ignore"):
        cols = on_arrays(np.vstack([A, B]))
        got = np.column_stack([np.broadcast_to(np.asarray(c, float), A.shape) for c in cols])
        same_on_arrays(got, want, op)
        for k in range(A.size):  # one point broadcast to a row, as the module reruns a single call
            row = np.broadcast_to(np.array([[A[k], B[k]]]), (1, 2))
            same_on_arrays(np.ravel(np.column_stack(on_arrays(row.T))), want[k], op, f" at {A[k]}, {B[k]}")
    on_floats = python_function(op, kernels._MATH)
    raised = 0
    for k in range(A.size):
        try:
            out = on_floats((float(A[k]), float(B[k])))
        except (ArithmeticError, ValueError):
            raised += 1  # the module reruns these on arrays
            continue
        assert all(isinstance(v, float) for v in out), (op, out)
        same(out, want[k], f"{op} on floats at {A[k]}, {B[k]}", op)
    assert raised < A.size, op


@pytest.fixture(scope="module")
def c_library(tmp_path_factory):
    """Every operation's function printed by the C printer into one library."""
    try:
        cc = compiler()
    except BuildError as exc:
        pytest.skip(str(exc))
    parts = ["#include <math.h>"]
    for op in sorted(CASES):
        lines, _ = c_printer.c_body(function(op), ["v"], [["a", "b"]], c_printer.CStyle())
        parts += [f"int op_{c_name(op)}(const double* v, double* out) {{", *lines, "  return 0;", "}"]
    d = tmp_path_factory.mktemp("ops")
    (d / "ops.c").write_text("\n".join(parts) + "\n")
    subprocess.run([cc, "-O1", "-std=c99", "-Wall", "-Wextra", "-Werror", "-ffp-contract=off", "-fPIC", "-shared",
                    "-o", str(d / "ops.so"), str(d / "ops.c"), "-lm"], check=True, capture_output=True, text=True)
    return ctypes.CDLL(str(d / "ops.so"))


@pytest.mark.parametrize("op", sorted(CASES))
def test_c_statements(op, c_library):
    fn = getattr(c_library, f"op_{c_name(op)}")
    vec = np.ctypeslib.ndpointer(np.float64, flags="C_CONTIGUOUS")
    fn.argtypes, fn.restype = [vec, vec], ctypes.c_int
    want = casadi_values(op)
    out = np.zeros(2)
    for k in range(A.size):
        fn(np.array([A[k], B[k]]), out)
        same(out, want[k], f"{op} in C at {A[k]}, {B[k]}", op)


@pytest.mark.parametrize("second", ["0.5 t", "sqrt(t - 10)"])
@pytest.mark.parametrize("op", sorted(set(CASES) - {"ASINH", "ACOSH", "ATANH", "EXPM1", "LOG1P", "ERF"}))
def test_numpy_interpreter_of_references(op, second):
    """The interpreter runs functions of one input t: the operation of t and of a second operand, 0.5 t
    or sqrt(t - 10) (NaN below 10 where t is not: C's fmin and fmax then give the other operand)."""
    t = ca.SX.sym("t")
    other = 0.5 * t if second == "0.5 t" else ca.sqrt(t - 10)
    e = ca.substitute(CASES[op], ca.vertcat(a, b), ca.vertcat(t, other))
    f = ca.Function("signals", [t], [ca.vertcat(e, t)])
    ts = np.concatenate([VALUES, [12.0, 20.0]])
    want = np.array(f.map(ts.size)(ts.reshape(1, -1))).T
    v = Vectorized(f)
    on_array = v(ts)
    same_on_arrays(on_array, want, op)
    one_by_one = np.array([v(x) for x in ts])  # one time at a time: numpy scalars, not arrays
    nan = np.isnan(on_array)
    assert np.array_equal(nan, np.isnan(one_by_one)), op
    assert np.array_equal(on_array[~nan].view(np.int64), one_by_one[~nan].view(np.int64)), op  # bit for bit, -0 too


def test_numpy_interpreter_divides_by_a_condition_at_one_time_as_on_arrays():
    """1 / (a comparison, a selection, a logical operation, sign): zero there gives inf at one time too,
    as on arrays (each operation's result at one time is a numpy scalar, never a Python float)."""
    t = ca.SX.sym("t")
    for e in [1 / (t < 5), 1 / ca.if_else(t < 5, t, 0), 1 / ca.if_else(t < 5, 0, t), 1 / ca.logic_not(t > 1),
              1 / ca.logic_and(t > 1, t < 5), 1 / ca.logic_or(t < 1, t > 5), 1 / ca.sign(t - 10), 1 / (t == 3)]:
        v = Vectorized(ca.Function("f", [t], [e]))
        ts = np.array([0.0, -0.0, 3.0, 10.0, np.nan, np.inf])
        on_array = v(ts)
        assert np.isinf(on_array).any(), e  # a zero divides somewhere: the check can fail
        assert np.array_equal(on_array, np.array([v(x) for x in ts]), equal_nan=True), e


def test_program_refuses_what_no_printer_prints():
    x = ca.SX.sym("x", 2)
    sparse = ca.Function("sparse", [x], [ca.SX(ca.Sparsity.diag(2), ca.vertcat(x[0], x[1]))])
    with pytest.raises(ValueError, match="sparse; the printers need a dense output"):
        program.program(sparse)
    two = ca.Function("two", [x], [x[0], x[1]])
    with pytest.raises(ValueError, match="only the first output"):
        program.program(two)


def test_entries_named_like_the_hoisted_part_keep_their_values():
    """A state entry called h0 in a hoisted closed loop: the parameter-only part is h0, h1, ... in the
    printed core, so the entry takes another local name (h0_) and both keep their values."""
    h0, h1, r, pa, pb = sp.symbols("h0 h1 r a b")
    state, ref, params = Group("x", (h0, h1)), Group("ref", (r,)), Group("params", (pa, pb))
    rhs = FunctionSpec("rhs", (state, ref, params), sp.Matrix([h0 + r + sp.sin(h0) / sp.sqrt(pa), h1 * pa / pb]),
                       "A closed loop whose state entries look like the hoisted values.")
    spec = ModuleSpec("hh", "", [rhs], constants={"STATE_NAMES": ("h0", "h1")},
                      closed_loop=ClosedLoop(rhs="rhs", outputs="rhs", params="params"))
    cf = casadi_function(rhs, name="hh_rhs")
    text = render_python(spec, {"rhs": cf}, PythonConfig())["__init__.py"]
    assert "def _rhs_core_statements" in text and "h0_, h1_ = x" in text
    module = types.ModuleType("hh")
    exec(compile(text, "hh/__init__.py", "exec"), module.__dict__)
    x, u, p = np.array([0.7, -1.3]), np.array([0.2]), np.array([2.0, 0.5])
    want = np.ravel(np.array(cf(x, u, p)))  # the hoisted part divides once: equal up to rounding
    np.testing.assert_allclose(module.rhs(x, u, p), want, rtol=1e-14)
    np.testing.assert_allclose(module.rhs.lists(x.tolist(), u.tolist(), p.tolist()), want, rtol=1e-14)
    np.testing.assert_allclose(module.rhs(np.array([x, x]), u, p)[1], want, rtol=1e-14)
