"""Signals of time written as text in a scenario (``w_r = "0.4 * sin(2 * pi * t / 30)"``), parsed safely.

The text is parsed by Python's ``ast`` into a tree whose every node is checked against a short
whitelist (numbers, ``t``, ``pi``, ``e``, the scenario's named constants, signals defined before,
+ - * / ** %, comparisons, ``and``/``or``/``not``, ``a if c else b``, the functions of FUNCTIONS and
``piecewise(c1, v1, c2, v2, ..., default)``); nothing is ever passed to ``eval`` or ``sympify``. The
tree becomes a CasADi expression in t, so that the time derivatives are exact (CasADi's
differentiation; a piecewise signal differentiates branch by branch), and the breakpoints of the
piecewise parts (the constants c of ``t < c``) are collected for integrators that must not step over
a kink. Evaluation over an array of times runs the function's program (nhcodegen.codegen.program) as
numpy operations.
"""

from __future__ import annotations

import ast
import math
import operator
from collections.abc import Callable, Mapping, Sequence
from typing import Any, NoReturn

import casadi as ca
import numpy as np

from nhcodegen.codegen.program import program
from nhcodegen.errors import ScenarioError

MAX_LENGTH = 4000
MAX_DEPTH = 60

FUNCTIONS: dict[str, Callable[..., Any]] = {
    "sin": ca.sin, "cos": ca.cos, "tan": ca.tan, "exp": ca.exp, "log": ca.log, "sqrt": ca.sqrt,
    "abs": ca.fabs, "tanh": ca.tanh, "sinh": ca.sinh, "cosh": ca.cosh, "asin": ca.asin, "acos": ca.acos,
    "atan": ca.atan, "atan2": ca.atan2, "min": ca.fmin, "max": ca.fmax, "floor": ca.floor, "ceil": ca.ceil,
    "sign": ca.sign,
}
ARITY = {"atan2": 2, "min": 2, "max": 2}
CONSTANTS = {"pi": math.pi, "e": math.e}

_BIN = {ast.Add: lambda a, b: a + b, ast.Sub: lambda a, b: a - b, ast.Mult: lambda a, b: a * b,
        ast.Div: lambda a, b: a / b, ast.Pow: lambda a, b: a**b, ast.Mod: lambda a, b: ca.fmod(a, b)}
_CMP = {ast.Lt: lambda a, b: a < b, ast.LtE: lambda a, b: a <= b, ast.Gt: lambda a, b: a > b,
        ast.GtE: lambda a, b: a >= b, ast.Eq: lambda a, b: a == b, ast.NotEq: lambda a, b: a != b}


class _Parser:
    def __init__(self, text: str, names: Mapping[str, object], t: ca.SX, where: str, later: tuple[str, ...] = ()) -> None:
        self.text, self.names, self.t, self.where, self.later = text, names, t, where, later
        self.breakpoints: set[float] = set()

    def fail(self, node, message: str) -> NoReturn:
        """Raise a ScenarioError naming the expression, the problem and its column."""
        col = getattr(node, "col_offset", None)
        at = f" at column {col + 1}" if col is not None else ""
        raise ScenarioError(f"{self.where}: {message}{at} in {self.text!r}")

    def __call__(self, node, depth: int = 0):
        if depth > MAX_DEPTH:
            self.fail(node, f"the expression is nested deeper than {MAX_DEPTH} levels")
        rec = lambda n: self(n, depth + 1)  # noqa: E731
        if isinstance(node, ast.Expression):
            return rec(node.body)
        if isinstance(node, ast.Constant):
            if isinstance(node.value, bool) or not isinstance(node.value, int | float):
                self.fail(node, f"{node.value!r} is not a number")
            return ca.SX(float(node.value))
        if isinstance(node, ast.Name):
            if node.id == "t":
                return self.t
            if node.id in self.names:
                return self.names[node.id]
            if node.id in self.later:  # not Euler's e for a signal named e that comes later
                self.fail(node, f"'{node.id}' is a signal given after this one: a signal may use only those before it "
                                f"(reorder, or write it out)")
            if node.id in CONSTANTS:
                return ca.SX(CONSTANTS[node.id])
            known = ", ".join(["t", *CONSTANTS, *self.names])
            self.fail(node, f"unknown name '{node.id}' (known: {known})")
        if isinstance(node, ast.BinOp) and type(node.op) in _BIN:
            return _BIN[type(node.op)](rec(node.left), rec(node.right))
        if isinstance(node, ast.UnaryOp):
            if isinstance(node.op, ast.USub):
                return -rec(node.operand)
            if isinstance(node.op, ast.UAdd):
                return rec(node.operand)
            if isinstance(node.op, ast.Not):
                return ca.logic_not(rec(node.operand))
        if isinstance(node, ast.Compare):
            out = None
            left = node.left
            for op, right in zip(node.ops, node.comparators, strict=True):
                if type(op) not in _CMP:
                    self.fail(node, "only <, <=, >, >=, ==, != compare numbers")
                a, b = rec(left), rec(right)
                self._breakpoint(a, b)
                c = _CMP[type(op)](a, b)
                out = c if out is None else ca.logic_and(out, c)
                left = right
            return out
        if isinstance(node, ast.BoolOp):
            vals = [rec(v) for v in node.values]
            f = ca.logic_and if isinstance(node.op, ast.And) else ca.logic_or
            out = vals[0]
            for v in vals[1:]:
                out = f(out, v)
            return out
        if isinstance(node, ast.IfExp):
            return ca.if_else(rec(node.test), rec(node.body), rec(node.orelse))
        if isinstance(node, ast.Call):
            if not isinstance(node.func, ast.Name) or node.keywords:
                self.fail(node, "only plain calls of the known functions are allowed")
            name = node.func.id
            if name != "piecewise" and name not in FUNCTIONS:
                self.fail(node, f"unknown function '{name}' (known: {', '.join([*FUNCTIONS, 'piecewise'])})")
            args = [rec(a) for a in node.args]
            if name == "piecewise":
                if len(args) < 3 or len(args) % 2 == 0:
                    self.fail(node, "piecewise takes (condition, value, ..., default): an odd number of at least 3 arguments")
                out = args[-1]
                for k in range(len(args) - 3, -1, -2):
                    out = ca.if_else(args[k], args[k + 1], out)
                return out
            want = ARITY.get(name, 1)
            if len(args) != want:
                self.fail(node, f"{name} takes {want} argument{'s' if want > 1 else ''}, got {len(args)}")
            return FUNCTIONS[name](*args)
        self.fail(node, f"'{ast.unparse(node) if hasattr(ast, 'unparse') else type(node).__name__}' is not allowed")

    def _breakpoint(self, a, b) -> None:
        for x, y in ((a, b), (b, a)):
            if ca.is_equal(x, self.t) and not ca.depends_on(y, self.t) and y.is_constant():
                self.breakpoints.add(float(ca.evalf(y)))


def parse_signals(exprs: Mapping[str, str], where: str, constants: Mapping[str, float] | None = None):
    """CasADi expressions in t of the signals ``exprs`` (name -> text), in order: a later signal may use
    an earlier one by name. Returns (t, {name: SX}, sorted breakpoints)."""
    t = ca.SX.sym("t")
    names: dict[str, object] = {k: ca.SX(float(v)) for k, v in (constants or {}).items()}
    out: dict[str, ca.SX] = {}
    breaks: set[float] = set()
    if "t" in exprs:
        raise ScenarioError(f"{where}.t: a signal named 't' cannot be given as an expression (t is time in every "
                            "expression); rename it in the description")
    order = list(exprs)
    for i, (name, text) in enumerate(exprs.items()):
        key = f"{where}.{name}"
        if not isinstance(text, str | int | float) or isinstance(text, bool):
            raise ScenarioError(f"{key}: must be an expression of t in quotes, got {text!r}")
        text = str(text)
        if len(text) > MAX_LENGTH:
            raise ScenarioError(f"{key}: the expression is longer than {MAX_LENGTH} characters")
        try:
            tree = ast.parse(text.strip(), mode="eval")
        except SyntaxError as exc:
            raise ScenarioError(f"{key}: not a valid expression ({exc.msg}) in {text!r}") from None
        p = _Parser(text, names, t, key, tuple(order[i + 1:]))
        value = p(tree)
        out[name] = value
        names[name] = value
        breaks |= p.breakpoints
    return t, out, tuple(sorted(breaks))


def _pow(a, b):
    """C's pow: numpy takes a scalar exponent 0.5 as sqrt ((-inf) ** 0.5 would be NaN); a full exponent array
    keeps the elementwise pow."""
    return np.power(a, np.full(np.broadcast(a, b).shape, b))


# C's semantics on arrays (CasADi's C): fmin/fmax ignore a NaN operand, sign keeps -0 and NaN
_NP = {
    "NEG": np.negative, "SQ": np.square, "TWICE": lambda a: 2.0 * a, "INV": lambda a: 1.0 / a, "SIN": np.sin,
    "COS": np.cos, "TAN": np.tan, "EXP": np.exp, "LOG": np.log, "SQRT": np.sqrt, "ASIN": np.arcsin,
    "ACOS": np.arccos, "ATAN": np.arctan, "SINH": np.sinh, "COSH": np.cosh, "TANH": np.tanh, "FABS": np.abs,
    "FLOOR": np.floor, "CEIL": np.ceil, "SIGN": lambda a: np.where(a < 0, -1.0, np.where(a > 0, 1.0, a)),
    "NOT": lambda a: np.logical_not(a).astype(float),
    "ADD": np.add, "SUB": np.subtract, "MUL": np.multiply, "DIV": np.divide, "POW": _pow,
    "CONSTPOW": _pow, "ATAN2": np.arctan2, "FMIN": np.fmin, "FMAX": np.fmax, "FMOD": np.fmod,
    "LT": lambda a, b: np.less(a, b).astype(float), "LE": lambda a, b: np.less_equal(a, b).astype(float),
    "EQ": lambda a, b: np.equal(a, b).astype(float), "NE": lambda a, b: np.not_equal(a, b).astype(float),
    "AND": lambda a, b: np.logical_and(a, b).astype(float), "OR": lambda a, b: np.logical_or(a, b).astype(float),
    "IF_ELSE_ZERO": lambda c, a: np.where(c != 0, a, 0.0), "HYPOT": np.hypot, "COPYSIGN": np.copysign,
}


# the operations above that build arrays, written for one numpy scalar: IEEE arithmetic and comparisons give
# numpy's numbers (NaN compares false and counts as true in a condition, as in np.where; sign keeps -0 and
# NaN), and every result is a numpy scalar, so that what follows (1 / a zero, say) gives inf as on arrays;
# the rest of _NP (sin, divide, fmin, ...) takes a numpy scalar as it takes an array
_F = np.float64
_ONE, _MINUS_ONE, _ZERO = _F(1.0), _F(-1.0), _F(0.0)
_SCALAR = {
    "NEG": operator.neg, "SQ": lambda a: a * a, "TWICE": lambda a: 2.0 * a, "ADD": operator.add,
    "SUB": operator.sub, "MUL": operator.mul,
    "SIGN": lambda a: _MINUS_ONE if a < 0 else (_ONE if a > 0 else a),
    "NOT": lambda a: _F(not a), "LT": lambda a, b: _F(a < b), "LE": lambda a, b: _F(a <= b),
    "EQ": lambda a, b: _F(a == b), "NE": lambda a, b: _F(a != b),
    "AND": lambda a, b: _F(bool(a) and bool(b)), "OR": lambda a, b: _F(bool(a) or bool(b)),
    "IF_ELSE_ZERO": lambda c, a: a if c != 0 else _ZERO,
}


class Vectorized:
    """A CasADi function of one scalar input (t) evaluated over a numpy array of times: its program
    (nhcodegen.codegen.program, the walk every printer reads) run as numpy operations on whole arrays
    (exact, no interpolation). At one time (a 0-d t) the same operations run on numpy scalars: the
    numbers are the array evaluation's, bit for bit, in a quarter of the time."""

    def __init__(self, f: ca.Function) -> None:
        if f.n_in() != 1 or f.nnz_in(0) != 1:
            raise ValueError("Vectorized needs a function of one scalar input")
        self.f = f
        p = program(f)
        self.n_out = p.n_out
        # the work list starts with every constant in place (a numpy scalar: on an array it acts as the
        # Python float would, at one time it keeps every result a numpy scalar); the input's nodes take t,
        # and only the operations run at each call (a reference's program is mostly constants)
        self.template: list[Any] = [None] * len(p.nodes)
        self.inputs: list[int] = []
        ops: list[tuple] = []  # (node, numpy function, operands)
        scalar_ops: list[tuple] = []  # the same, with _SCALAR's form where it has one
        for k, n in enumerate(p.nodes):
            if n.op == "CONST":
                self.template[k] = _F(n.value)
            elif n.op == "INPUT":
                self.inputs.append(k)
            elif n.op in _NP:
                ops.append((k, _NP[n.op], tuple(n.args)))
                scalar_ops.append((k, _SCALAR.get(n.op, _NP[n.op]), tuple(n.args)))
            else:
                raise ValueError(f"CasADi operation {n.op} has no numpy translation")
        self.ops, self.scalar_ops = ops, scalar_ops
        self.outputs = sorted(p.outputs.items())

    def _at(self, t: float) -> np.ndarray:
        """The outputs at one time: the same operations on numpy scalars (the same numbers as the array
        evaluation's entry at t), without building an array at each of them."""
        w = self.template.copy()
        x = _F(t)
        for k in self.inputs:
            w[k] = x
        with np.errstate(all="ignore"):
            for k, fn, args in self.scalar_ops:
                w[k] = fn(*[w[a] for a in args])
        out = np.zeros(self.n_out)
        for j, k in self.outputs:
            out[j] = w[k]
        return out

    def __call__(self, t) -> np.ndarray:
        t = np.asarray(t, dtype=float)
        if t.ndim == 0:
            return self._at(float(t))
        flat = t.reshape(-1)
        out = np.zeros((flat.size, self.n_out))
        w = self.template.copy()
        for k in self.inputs:
            w[k] = flat
        with np.errstate(all="ignore"):
            for k, fn, args in self.ops:
                w[k] = fn(*[w[a] for a in args])
            for j, k in self.outputs:
                out[:, j] = w[k]
        return out.reshape((*t.shape, self.n_out))


def signal_function(names: Sequence[str], exprs: Mapping[str, ca.SX], t: ca.SX, derivatives: bool) -> ca.Function:
    """f(t) -> [signals..., their time derivatives...] (the derivatives when ``derivatives``)."""
    vals = [exprs[n] for n in names]
    outs = vals + ([ca.jacobian(v, t) for v in vals] if derivatives else [])
    # densify: a constant signal's derivative is a structural zero, which must still be an output entry
    return ca.Function("signals", [t], [ca.densify(ca.vertcat(*outs))] if outs else [ca.SX(0, 1)])
