"""Locating and loading the jinja2 templates (templates/<language>/), installed or in a checkout."""

from __future__ import annotations

from functools import cache
from importlib import resources
from pathlib import Path

import jinja2


def templates_dir() -> Path:
    """The folder of the jinja2 templates (the installed nhcodegen.templates, else the source tree's templates/)."""
    try:
        p = Path(str(resources.files("nhcodegen.templates")))
        if (p / "python").is_dir():
            return p
    except (ModuleNotFoundError, TypeError):
        pass
    p = Path(__file__).resolve().parents[2] / "templates"
    if (p / "python").is_dir():
        return p
    raise FileNotFoundError("nhcodegen's templates/ folder was not found (broken installation?)")


@cache
def environment(language: str) -> jinja2.Environment:
    """A jinja2 environment over the templates of ``language`` ("python" or "c"), strict about undefined names."""
    return jinja2.Environment(
        loader=jinja2.FileSystemLoader(str(templates_dir() / language)),
        undefined=jinja2.StrictUndefined,
        keep_trailing_newline=True,
        trim_blocks=False,
        lstrip_blocks=False,
        autoescape=False,
    )


def render(language: str, name: str, **context) -> str:
    """Render template ``name`` of ``language`` with ``context``; returns the text."""
    return environment(language).get_template(name).render(**context)
