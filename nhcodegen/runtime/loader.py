"""``nhcodegen.load(robot, backend)``: the generated functions of a robot from Python or from C.

Generated modules are found as generated_modules.py says (the package ``generated``, and folders of
one's own through ``NHCODEGEN_GENERATED`` or :func:`add_generated_path`, re-exported here).

Both backends expose the same names: the contract's constants (STATE_NAMES, REF_NAMES, PARAM_NAMES,
...), FUNCTIONS, and one callable per generated function with the same arguments and results. The C
backend (c_model.CModel) compiles generated/<robot>/<robot>.c on first use (cached, see cbuild) and
adds ``simulate``, the generated fixed-step RK4 loop.
"""

from __future__ import annotations

from nhcodegen.errors import NhcodegenError
from nhcodegen.runtime.c_model import CModel
from nhcodegen.runtime.generated_modules import add_generated_path, generated_dir, generated_module

__all__ = ["BACKENDS", "CModel", "PythonModel", "add_generated_path", "generated_dir", "generated_module", "load"]

BACKENDS = ("python", "c")
_CACHE: dict[tuple, object] = {}


class PythonModel:
    """The Python backend of one robot: the generated module itself, with ``backend``."""

    backend = "python"

    def __init__(self, robot: str) -> None:
        self._module = generated_module(robot)

    def __getattr__(self, name: str):
        return getattr(self._module, name)

    def casadi(self, name: str):
        """Generated function ``name`` as a ``casadi.Function``: the graph its code was emitted from,
        with the same input groups (see nhcodegen.runtime.casadi_functions)."""
        from nhcodegen.runtime.casadi_functions import of_module

        return of_module(self._module, name)


def load(robot: str, backend: str = "python"):
    """The generated functions of ``robot`` for ``backend`` ("python" or "c")."""
    if not isinstance(robot, str):
        raise NhcodegenError(f"load: the robot must be a name (a string), got {type(robot).__name__} {robot!r}")
    if not isinstance(backend, str) or backend not in BACKENDS:
        raise NhcodegenError(f"unknown backend '{backend}', expected one of {', '.join(BACKENDS)}")
    key = (robot, backend)
    if key not in _CACHE:
        _CACHE[key] = PythonModel(robot) if backend == "python" else CModel(robot)
    return _CACHE[key]
