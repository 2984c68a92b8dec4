"""Loading the jinja2 templates (templates/<language>/; where they are: nhcodegen.template_files)."""

from __future__ import annotations

from functools import cache

import jinja2

from nhcodegen.template_files import templates_dir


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
