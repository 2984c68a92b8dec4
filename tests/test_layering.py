"""The house stands the way the README's tour draws it: model → symbolic → control → codegen → runtime,
the intermediate description (nhcodegen.spec) below every stage, the CLI on top.

Every import of every module of nhcodegen is read with ``ast`` (lazy ones inside functions too) and
must go to a layer the importing layer may use (LAYERS), and the graph of modules has no circle.
"""

from __future__ import annotations

import ast
import functools
from pathlib import Path

import pytest

PACKAGE = Path(__file__).resolve().parents[1] / "nhcodegen"

BASE = {"base"}
# layer -> the layers it may import (besides itself)
LAYERS: dict[str, set[str]] = {
    "base": set(),  # errors, domains, version, template_files
    "spec": BASE,  # what the stages hand each other: FunctionSpec, ModuleSpec, sympy -> CasADi, digests
    "model": BASE,
    "symbolic": BASE | {"spec", "model"},
    "control": BASE | {"spec", "model", "symbolic"},
    "potentials": BASE | {"spec"},
    "codegen": BASE | {"spec"},
    "pipeline": BASE | {"spec", "model", "symbolic", "control", "potentials", "codegen"},
    "runtime": BASE | {"codegen"},  # the runtime compiles references with codegen's C printer; no sympy
    "runtime.simulation": BASE | {"codegen", "runtime"},
    "runtime.planner": BASE | {"codegen", "runtime", "runtime.simulation"},
    "interop": BASE | {"runtime"},
    "commands": BASE | {"runtime", "runtime.simulation", "runtime.planner"},
    "cli": BASE | {"pipeline", "commands", "runtime.planner"},
    "facade": BASE | {"runtime", "runtime.simulation"},  # nhcodegen/__init__.py: load(), simulate()
}
BASE_MODULES = {"nhcodegen.errors", "nhcodegen.domains", "nhcodegen.version", "nhcodegen.template_files"}
# the layers that run without sympy (a user's `nhcodegen.load` / `simulate` never derives)
NO_SYMPY = {"runtime", "runtime.simulation", "runtime.planner", "interop", "commands", "facade"}
# the code generators' modules the runtime may use (the backends take a ModuleSpec, and so sympy)
SYMPY_FREE_CODEGEN = {"nhcodegen.codegen.program", "nhcodegen.codegen.c_printer", "nhcodegen.codegen.python_printer",
                      "nhcodegen.codegen.templates",
                      "nhcodegen.codegen.backends.casadi_json"}


def module_name(path: Path) -> str:
    """The dotted name of the module at ``path`` (a file under nhcodegen/)."""
    parts = path.relative_to(PACKAGE.parent).with_suffix("").parts
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


def layer(module: str) -> str:
    """The layer of a module of nhcodegen."""
    if module == "nhcodegen":
        return "facade"
    if module in BASE_MODULES:
        return "base"
    parts = module.split(".")
    if parts[1] == "runtime" and len(parts) > 3 and parts[2] in ("simulation", "planner"):
        return f"runtime.{parts[2]}"
    if parts[1] in LAYERS:
        return parts[1]
    return "?"  # test_every_module_has_a_layer names it


def imports(source: str, module: str, is_package: bool = False) -> set[str]:
    """Every module (of any package) that ``source`` imports, at the top or inside functions; for
    ``from a import b``, a.b where that is one of nhcodegen's modules, else a."""
    here = module if is_package else module.rpartition(".")[0]
    out = set()
    for node in ast.walk(ast.parse(source)):
        if isinstance(node, ast.Import):
            out |= {a.name for a in node.names}
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = here.split(".")[: len(here.split(".")) - (node.level - 1)]
                name = ".".join([*base, *([node.module] if node.module else [])])
            else:
                name = node.module or ""
            for a in node.names:
                sub = f"{name}.{a.name}"
                out.add(sub if sub in MODULES else name)
    return out


FILES = sorted(PACKAGE.rglob("*.py"))

PATHS = {module_name(p): p for p in FILES}
MODULES = set(PATHS)


@functools.cache
def imports_of(module: str) -> frozenset[str]:
    """The modules ``module`` imports, parsed from its source when a test first asks (every xdist worker
    collects this file; one runs its tests)."""
    path = PATHS[module]
    return frozenset(imports(path.read_text(), module, path.name == "__init__.py"))


def test_the_parser_sees_lazy_and_relative_imports():
    src = "import os\nfrom . import b\n\ndef f():\n    from nhcodegen.runtime.loader import load\n    return load\n"
    assert imports(src, "nhcodegen.runtime.x") == {"os", "nhcodegen.runtime", "nhcodegen.runtime.loader"}
    assert "nhcodegen.pipeline" in imports_of("nhcodegen.cli")  # imported inside cmd_derive
    assert "nhcodegen.runtime.loader" in imports_of("nhcodegen")  # inside load()


def test_every_module_has_a_layer():
    assert len(MODULES) > 50
    for m in sorted(MODULES):
        assert layer(m) != "?", f"{m}: in no layer of tests/test_layering.py's LAYERS: add it there"


@pytest.mark.parametrize("module", sorted(MODULES))
def test_imports_go_down_the_layers(module):
    mine = layer(module)
    for target in sorted(imports_of(module)):
        if target.split(".")[0] != "nhcodegen" or target == "nhcodegen.templates":
            continue
        there = layer(target) if target != "nhcodegen" else "facade"
        assert there == mine or there in LAYERS.get(mine, set()), (
            f"{module} ({mine}) imports {target} ({there}); {mine} may import only {sorted(LAYERS.get(mine, set()) | {mine})}")


@pytest.mark.parametrize("module", sorted(m for m in MODULES if layer(m) in NO_SYMPY or m in SYMPY_FREE_CODEGEN))
def test_the_runtime_side_never_imports_sympy(module):
    assert "sympy" not in {t.split(".")[0] for t in imports_of(module)}, f"{module} imports sympy"
    for target in imports_of(module):
        if target.startswith("nhcodegen.codegen"):
            assert target in SYMPY_FREE_CODEGEN, f"{module} imports {target}, which is not sympy-free"


def test_no_import_circle():
    internal = {m: {t for t in imports_of(m) if t in MODULES and t != m} for m in sorted(MODULES)}
    state: dict[str, int] = {}
    stack: list[str] = []

    def visit(m: str) -> None:
        state[m] = 1
        stack.append(m)
        for t in sorted(internal[m]):
            if state.get(t) == 1:
                raise AssertionError("import circle: " + " -> ".join([*stack[stack.index(t):], t]))
            if t not in state:
                visit(t)
        stack.pop()
        state[m] = 2

    for m in sorted(internal):
        if m not in state:
            visit(m)
