"""Generated C compiled under the strict flags the tests hold it to: through the front end only
(``mode="syntax"``: -fsyntax-only, every warning that comes from reading the text) or at an
optimization level (``mode="-O1"``, ``"-O3"``: the optimizer's data-flow warnings too)."""

from __future__ import annotations

import shutil
import subprocess
from pathlib import Path

CC = shutil.which("cc") or shutil.which("gcc")
STRICT = ["-std=c99", "-pedantic", "-Wall", "-Wextra", "-Werror"]


def compile_strict(src: Path, real: str, mode: str, tmp_path: Path, flags=()) -> None:
    """AssertionError with the compiler's message unless ``src`` compiles warning-free in ``real``."""
    assert CC is not None, "no C compiler"
    out = ["-fsyntax-only"] if mode == "syntax" else [mode, "-c", "-o", str(tmp_path / "x.o")]
    proc = subprocess.run([CC, *STRICT, f"-DNHCODEGEN_REAL={real}", *flags, *out, str(src)], capture_output=True,
                          text=True)
    assert proc.returncode == 0, proc.stderr
