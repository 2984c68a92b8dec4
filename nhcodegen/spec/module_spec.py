"""What the code generators consume: a list of functions to emit, as plain data.

A :class:`FunctionSpec` has named input groups (flat float64 vectors), local bindings evaluated in
order (an expression, or a linear system solved numerically at run time) and one output matrix.
"""

from __future__ import annotations

import functools
import hashlib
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


def digest(*parts: str) -> str:
    """A 16-hex-digit SHA-256 digest of the strings ``parts`` (the inputs digest of generated files)."""
    h = hashlib.sha256()
    for p in parts:
        h.update(p.encode())
        h.update(b"\0")
    return h.hexdigest()[:16]



@functools.lru_cache(maxsize=1)
def toolchain_digest() -> str:
    """A digest of everything besides a description that shapes the generated files: the symbolic and
    code-generation sources of nhcodegen, the templates, and the versions of sympy, casadi and jinja2."""
    from importlib import metadata
    from pathlib import Path

    pkg = Path(__file__).resolve().parents[1]
    from nhcodegen.codegen.templates import templates_dir

    files = [p for sub in ("model", "symbolic", "control", "codegen", "planning") for p in (pkg / sub).rglob("*.py")]
    files += [pkg / "pipeline.py", pkg / "domains.py", pkg / "__init__.py"]
    files += list(Path(templates_dir()).rglob("*.j2"))
    h = hashlib.sha256()
    for p in sorted(files, key=lambda p: (p.parent.name, p.name)):
        h.update(p.name.encode())
        h.update(p.read_bytes())
    for dist in ("sympy", "casadi", "jinja2"):
        try:
            h.update(f"{dist}={metadata.version(dist)}".encode())
        except metadata.PackageNotFoundError:
            h.update(dist.encode())
    return h.hexdigest()[:16]


def inputs_digest(source: str) -> str:
    """The digest generated files carry: their description's text and the toolchain (toolchain_digest).
    ``nhcodegen derive --if-stale`` compares it to skip robots whose files are up to date."""
    return digest(source, toolchain_digest())
