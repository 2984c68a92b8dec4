"""Where the jinja2 templates are (templates/<language>/), installed or in a checkout: read by the code
generators (nhcodegen.codegen.templates) and hashed into the toolchain digest (nhcodegen.spec.digests);
and the one file derive writes outside a robot's folder, the package's __init__.py (GENERATED_INIT), which
the loader recognises."""

from __future__ import annotations

from importlib import resources
from pathlib import Path

GENERATED_INIT = '"""Generated robots (make derive). Do not edit."""\n'


def templates_dir() -> Path:
    """The folder of the jinja2 templates (the installed nhcodegen.templates, else the source tree's templates/)."""
    try:
        p = Path(str(resources.files("nhcodegen.templates")))
        if (p / "python").is_dir():
            return p
    except (ModuleNotFoundError, TypeError):
        pass
    p = Path(__file__).resolve().parents[1] / "templates"
    if (p / "python").is_dir():
        return p
    raise FileNotFoundError("nhcodegen's templates/ folder was not found (broken installation?)")
