"""The generated CPython extension (templates/c/pymodule.c.j2) compiles without a warning, in C99 as
nhcodegen.runtime.cbuild builds it (with the library's flags: the extension is the library too)."""

import shutil
import subprocess
import sysconfig

import numpy
import pytest
from conftest import ROOT

CC = shutil.which("cc") or shutil.which("gcc")


@pytest.mark.skipif(CC is None, reason="no C compiler")
@pytest.mark.parametrize("robot", ["diffdrive", "potentials"])
def test_extension_compiles_without_warnings(robot, tmp_path):
    d = ROOT / "generated" / robot
    inc = sysconfig.get_paths()["include"]
    proc = subprocess.run([CC, "-O1", "-std=c99", "-Wall", "-Wextra", "-Werror", "-fPIC", f"-I{inc}", f"-I{numpy.get_include()}",
                           f"-I{d}", "-c", str(d / f"{robot}_pymodule.c"), "-o", str(tmp_path / "ext.o")],
                          capture_output=True, text=True)
    assert proc.returncode == 0, proc.stderr
