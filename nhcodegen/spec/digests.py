"""The digests generated files carry: of a description's text and of the toolchain that derived it.

Below every pipeline stage (like module_spec): the control design and the potentials stamp their
ModuleSpec with it, the pipeline and ``derive --if-stale`` compare it.
"""

from __future__ import annotations

import functools
import hashlib

from nhcodegen.template_files import templates_dir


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
    subs = ("spec", "model", "symbolic", "control", "potentials", "codegen")
    files = [p for sub in subs for p in (pkg / sub).rglob("*.py")]
    files += [pkg / "pipeline.py", pkg / "domains.py", pkg / "version.py", pkg / "__init__.py"]
    files += [pkg / "template_files.py", *templates_dir().rglob("*.j2")]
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
