"""Where generated modules are found: the package ``generated`` (the project's generated/ folder,
installed with it) and the folders of one's own (``nhcodegen derive --out DIR``) that join it through
the environment variable ``NHCODEGEN_GENERATED`` (separated by the path separator) or
:func:`add_generated_path`; what is imported from them is checked before it runs (a package
nhcodegen did not write is refused, a shipped robot hidden by another folder is named once).
"""

from __future__ import annotations

import importlib
import os
import sys
from importlib import resources
from pathlib import Path
from types import ModuleType

from nhcodegen.errors import NhcodegenError
from nhcodegen.template_files import GENERATED_INIT


def _check_package_origin() -> None:
    """Before ``generated`` is first imported: where Python would import it from. The shipped package, or
    one whose __init__.py is empty or the shipped docstring (a folder ``nhcodegen derive`` wrote), with a
    one-line warning (its robots take the place of the shipped ones); any other __init__.py is code that
    nhcodegen did not write, and it is refused without being run."""
    import importlib.util
    import warnings

    if "generated" in sys.modules:
        return
    spec = importlib.util.find_spec("generated")
    if spec is None or not spec.origin:
        return
    origin = Path(spec.origin).resolve()
    shipped = (shipped_generated() / "__init__.py").resolve()
    if origin == shipped:
        return
    try:
        text = origin.read_text(errors="replace").strip()
    except OSError:
        text = None
    if text not in ("", GENERATED_INIT.strip()):
        raise NhcodegenError(f"the package 'generated' that Python finds first is {origin.parent}, whose __init__.py "
                             f"nhcodegen did not write: it is not run (a generated/ folder in the current folder "
                             "comes before the shipped robots under `python -m`; run from another folder, use the "
                             "`nhcodegen` command, or put your folders on NHCODEGEN_GENERATED)")
    warnings.warn(f"nhcodegen: the package 'generated' is imported from {origin.parent}, not the shipped "
                  f"{shipped.parent}: the shipped robots are hidden (folders of your own go on NHCODEGEN_GENERATED)",
                  stacklevel=3)


def generated_package() -> ModuleType:
    """The package ``generated``, its search path extended by the folders in NHCODEGEN_GENERATED."""
    _check_package_origin()
    pkg = importlib.import_module("generated")
    for d in os.environ.get("NHCODEGEN_GENERATED", "").split(os.pathsep):
        if not d.strip():
            continue
        folder = Path(d).expanduser().absolute()
        if not folder.is_dir():
            raise NhcodegenError(f"NHCODEGEN_GENERATED names {d!r}, which is not a folder of generated robots "
                                 "(make it with `nhcodegen derive --out FOLDER`, or unset the variable)")
        if str(folder) not in pkg.__path__:
            pkg.__path__.insert(0, str(folder))
    return pkg


def add_generated_path(folder) -> None:
    """Make the modules in ``folder`` (the output of ``nhcodegen derive --out folder``) loadable by name;
    they take precedence over the shipped ones of the same name."""
    folder = Path(folder).absolute()
    if not folder.is_dir():
        raise NhcodegenError(f"no folder {folder} of generated robots")
    pkg = generated_package()
    if str(folder) not in pkg.__path__:
        pkg.__path__.insert(0, str(folder))


def generated_module(robot: str) -> ModuleType:
    """The generated Python module ``generated.<robot>`` (the shipped folder or one of NHCODEGEN_GENERATED);
    NhcodegenError naming where it looked when there is none."""
    if not isinstance(robot, str) or not robot.isidentifier():
        raise NhcodegenError(f"robot name {robot!r} is not a Python identifier")
    if robot.startswith("_"):
        raise NhcodegenError(f"robot name {robot!r} starts with '_': no generated robot is named so")
    pkg = generated_package()
    try:
        mod = importlib.import_module(f"generated.{robot}")
    except ModuleNotFoundError as exc:
        if exc.name in (f"generated.{robot}", "generated"):
            where = ", ".join(str(p) for p in pkg.__path__)
            raise NhcodegenError(f"no generated robot '{robot}' in {where} (derive it: `nhcodegen derive --derive-dir DIR "
                                 f"--out FOLDER {robot}` from DIR/{robot}.py, or `--urdf FILE --name {robot}`, then set "
                                 "NHCODEGEN_GENERATED=FOLDER; in a clone, `make derive` derives derive/*.py)") from None
        raise
    _report_shadowing(robot, mod)
    if not isinstance(getattr(mod, "DIGEST", None), str) or not hasattr(mod, "FUNCTIONS"):
        raise NhcodegenError(f"generated.{robot} ({getattr(mod, '__file__', '?')}) is not a module that nhcodegen "
                             "derived (no DIGEST and FUNCTIONS): remove it from the generated folders")
    return mod


_REPORTED: set[str] = set()
_CHECKED: set[tuple] = set()


def shipped_generated() -> Path:
    """The folder of the shipped generated robots: the package ``generated`` installed beside nhcodegen."""
    return Path(__file__).resolve().parents[2] / "generated"


def _report_shadowing(robot: str, mod: ModuleType) -> None:
    """A one-line warning (once per robot) when ``generated.<robot>`` is not the shipped module although
    a shipped one of that name exists (a folder on NHCODEGEN_GENERATED, or a generated/ package in the
    current folder that Python found first): it is imported and run in its place."""
    import warnings

    key = (robot, getattr(mod, "__file__", None))
    if key in _CHECKED:  # once per module file: simulate() asks for its module many times
        return
    _CHECKED.add(key)
    where = Path(getattr(mod, "__file__", "") or "").resolve().parent
    shipped = shipped_generated() / robot
    if robot in _REPORTED or where == shipped.resolve() or not (shipped / "__init__.py").is_file():
        return
    _REPORTED.add(robot)
    warnings.warn(f"nhcodegen: generated.{robot} is imported from {where}, not the shipped {shipped}",
                  stacklevel=3)


def generated_dir(robot: str) -> Path:
    """The folder of the generated module ``robot`` (its C sources live there)."""
    return Path(str(resources.files(f"generated.{robot}")))
