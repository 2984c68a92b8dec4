"""A normal (non-editable) install works: the package finds its templates and the generated robots."""

import os
import subprocess
import sys

from conftest import ROOT

SCRIPT = r"""
import pathlib, sys
import nhcodegen
from nhcodegen.codegen.templates import templates_dir
assert not str(templates_dir()).startswith(sys.argv[1]), templates_dir()
g = nhcodegen.load("diffdrive")
assert g.casadi("plant_rhs").size1_out(0) == 7  # the serialized CasADi functions are installed
assert g.STATE_NAMES[0] == "x" and not g.__file__.startswith(sys.argv[1]) if hasattr(g, "__file__") else True
from nhcodegen.pipeline import derive_file
res = derive_file(pathlib.Path(sys.argv[1]) / "derive" / "unicycle.py", pathlib.Path("out"))
assert (pathlib.Path("out") / "unicycle" / "unicycle.c").exists()
res = nhcodegen.simulate("fukao2000", backend="c", t_end=2.0)  # shipped scenario, C compiled from the install
assert res.states.shape[0] == 201 and nhcodegen.load("diffdrive", "c").call_interface == "extension"
print("installed ok")
"""


def test_non_editable_install(tmp_path):
    target = tmp_path / "site"
    proc = subprocess.run(
        [sys.executable, "-m", "pip", "install", "-q", "--no-deps", "--no-build-isolation", "--no-compile",
         "--target", str(target), str(ROOT)],
        capture_output=True, text=True,
    )
    assert proc.returncode == 0, proc.stderr
    assert (target / "nhcodegen" / "templates" / "python" / "module.py.j2").exists()
    assert (target / "generated" / "diffdrive" / "diffdrive.c").exists()
    for name in ("CMakeLists.txt", "diffdrive.pc.in", "diffdrive_casadi.json"):  # the CMake package, CasADi
        assert (target / "generated" / "diffdrive" / name).exists(), name
    env = {**os.environ, "PYTHONPATH": str(target), "NHCODEGEN_CACHE": str(tmp_path / "cache")}
    run = subprocess.run([sys.executable, "-c", SCRIPT, str(ROOT)], cwd=tmp_path, env=env, capture_output=True,
                         text=True)
    assert run.returncode == 0, run.stdout + run.stderr
    assert "installed ok" in run.stdout
