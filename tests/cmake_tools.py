"""Locating cmake for the tests: the one on PATH, else the ``cmake`` package from the package index
(already installed, or installed on demand into a cache folder). Never a silent skip."""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
import tempfile
from pathlib import Path


def find_cmake() -> str:
    exe = shutil.which("cmake")
    if exe:
        return exe
    try:
        import cmake  # the package index's cmake: binaries under cmake.CMAKE_BIN_DIR

        return str(Path(cmake.CMAKE_BIN_DIR) / "cmake")
    except ImportError:
        pass
    target = Path(os.environ.get("NHCODEGEN_CACHE", tempfile.gettempdir())) / "cmake-from-pip"
    found = sorted(target.glob("cmake/data/bin/cmake"))
    if not found:
        subprocess.run([sys.executable, "-m", "pip", "install", "-q", "--target", str(target), "cmake"], check=True)
        found = sorted(target.glob("cmake/data/bin/cmake"))
    if not found:
        raise RuntimeError(f"cmake is not on PATH and `pip install cmake` into {target} gave no cmake binary")
    return str(found[0])


def run(cmd: list, **kw) -> subprocess.CompletedProcess:
    """Run a build command; on failure, fail with its output (not just the exit status)."""
    proc = subprocess.run([str(c) for c in cmd], capture_output=True, text=True, **kw)
    if proc.returncode != 0:
        raise AssertionError(f"{' '.join(map(str, cmd))} failed ({proc.returncode}):\n{proc.stdout}\n{proc.stderr}")
    return proc


def build_install(cmake: str, source: Path, build: Path, prefix: Path, *options: str) -> None:
    """Configure, build (-j2) and install a CMake project."""
    run([cmake, "-S", source, "-B", build, f"-DCMAKE_INSTALL_PREFIX={prefix}", *options])
    run([cmake, "--build", build, "-j2"])
    run([cmake, "--install", build])


def build(cmake: str, source: Path, build: Path, *options: str) -> None:
    run([cmake, "-S", source, "-B", build, *options])
    run([cmake, "--build", build, "-j2"])
