"""What the code generators consume: a list of functions to emit, as plain data.

A :class:`FunctionSpec` has named input groups (flat float64 vectors), local bindings evaluated in
order (an expression, or a linear system solved numerically at run time) and one output matrix.
"""

from __future__ import annotations

import keyword
from dataclasses import dataclass, field
from typing import Any

import sympy as sp


def public_name(sym: sp.Symbol) -> str:
    """The user-facing name of a symbol: ``lambda_`` (a Python keyword otherwise) becomes ``lambda``."""
    return str(sym).rstrip("_")


@dataclass(frozen=True)
class Group:
    """One flat input vector: its name, its symbols in order, and their units where known."""

    name: str
    symbols: tuple[sp.Symbol, ...]
    doc: str = ""
    units: tuple[str, ...] = ()

    @property
    def names(self) -> tuple[str, ...]:
        """The entries' public names (trailing underscores dropped, see public_name)."""
        return tuple(public_name(s) for s in self.symbols)

    @property
    def size(self) -> int:
        """The number of entries of the flat vector."""
        return len(self.symbols)


@dataclass(frozen=True)
class Solve:
    """x with A x = b, solved at run time (Cholesky when ``spd``), never by a symbolic inverse."""

    A: sp.Matrix
    b: sp.Matrix
    spd: bool = False


@dataclass(frozen=True)
class TotalDerivative:
    """d/dt of ``expr`` = (d expr / d wrt) rates, evaluated by forward-mode AD in the generated graph
    (the chain rule through the expression, as one would write it by hand), not by expanding the
    symbolic Jacobian; exact, never a finite difference."""

    expr: sp.Matrix
    wrt: tuple[sp.Symbol, ...]
    rates: sp.Matrix


@dataclass(frozen=True)
class Binding:
    """Local values ``symbols`` := ``value`` (an expression matrix, a Solve or a TotalDerivative)."""

    symbols: tuple[sp.Symbol, ...]
    value: sp.Matrix | Solve | TotalDerivative


@dataclass(frozen=True)
class FunctionSpec:
    name: str
    inputs: tuple[Group, ...]
    output: sp.Matrix
    doc: str
    equation: str = ""
    bindings: tuple[Binding, ...] = ()
    output_names: tuple[str, ...] = ()

    @property
    def shape(self) -> tuple[int, int]:
        """(rows, cols) of the output matrix."""
        return self.output.shape


# Names every generated module defines besides its functions, and the names the backends derive from a
# function's name (Python: _<f>_pre, _<f>_core_columns, ...; C: <prefix>_<f>_batch, _sum, and in float
# each of them with _float appended); a function
# whose name is taken here or is another function's name plus one of SUFFIXES would overwrite them.
MODULE_NAMES = frozenset({"ROBOT", "DIGEST", "FILES", "CONTENTS", "UNITS", "FUNCTIONS", "OPERATION_COUNTS",
                          "InputError"})
# the header's functions of the library beside the generated ones; in float each is also <name>_float
C_API = ("controller_init", "controller_step", "plant_advance", "rk4_step", "simulate", "simulate_many")
C_NAMES = frozenset({"batch", "batch_lanes", "closed_loop_core", "closed_loop_pre", "controller", "lanes_outputs",
                     "lanes_rhs", "real", "ref_fn", "reference_states", "simulate_lanes", "simulate_ref", "trig_exact",
                     "trig_rotated", "trig_step", *C_API,
                     *(f"{n}_float" for n in C_API)})
C_PREFIXES = ("cs_", "vm_", "real_")
SUFFIXES = ("pre", "core", "batch", "sum", "float", "batch_float", "sum_float")


def function_name_clash(name: str, others: list[str], module_names: set[str]) -> str | None:
    """Why a function may not be called ``name`` in a module with the functions ``others`` and the
    module-level names ``module_names`` (its constants and value tables), or None when it may."""
    if not (name.isascii() and name.isidentifier()) or name.startswith("_") or keyword.iskeyword(name):
        return "is not a plain identifier (ASCII letters, digits and _, not starting with _, not a keyword)"
    if name in others:
        return "is the name of another generated function"
    if name in MODULE_NAMES or name in module_names:
        return "is a name the generated module defines"
    if name in C_NAMES or name.startswith(C_PREFIXES):
        return "is a name the C library defines"
    for f in others:
        for s in SUFFIXES:
            if name == f"{f}_{s}" and s.endswith("float"):
                return f"is the C symbol of function '{f}' in a float build (<prefix>_{f}_{s})"
            if name == f"{f}_{s}":
                return f"would overwrite the '{s}' helper of function '{f}'"
    return None


@dataclass(frozen=True)
class ClosedLoop:
    """Which functions of a module form its closed loop (for the backends' fixed-step loops): the
    right-hand side, the signals along it, and the name of its parameter input group."""

    rhs: str
    outputs: str
    params: str


@dataclass
class ModuleSpec:
    """Everything one robot's generated module holds (``closed_loop``: None for a plant or a plain module)."""

    robot: str
    description: str
    functions: list[FunctionSpec]
    constants: dict[str, Any] = field(default_factory=dict)
    values: dict[str, dict[str, float]] = field(default_factory=dict)
    units: dict[str, str] = field(default_factory=dict)
    inputs_digest: str = ""
    closed_loop: ClosedLoop | None = None

    def function(self, name: str) -> FunctionSpec:
        """The FunctionSpec called ``name``; KeyError if the module has none."""
        for f in self.functions:
            if f.name == name:
                return f
        raise KeyError(name)
