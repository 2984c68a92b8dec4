"""The generated C builds under strict flags, as float, standalone with its Makefile, and runs clean
under AddressSanitizer and UndefinedBehaviorSanitizer."""

import shutil
import subprocess

import pytest
from conftest import MODULES, ROOT
from strict_c import CC, STRICT, compile_strict

pytestmark = pytest.mark.skipif(CC is None, reason="no C compiler")
MAIN = ROOT / "tests" / "c" / "closed_loop_main.c"


# the warnings that need the optimizer's data flow (-Wmaybe-uninitialized, -Warray-bounds, ...) come from
# the template's code around the bodies (the bodies are straight-line assignments printed by one
# printer): every template part at -O1 on these, every module's own text under the front end's warnings
OPTIMIZED = ["diffdrive", "carlike", "potentials"]  # controller object and closed loop; plant only; planner


@pytest.mark.parametrize("name", [*MODULES, "potentials"])
@pytest.mark.parametrize("real", ["double", "float"])
def test_strict_compile(name, real, tmp_path):
    compile_strict(ROOT / "generated" / name / f"{name}.c", real, "syntax", tmp_path)


@pytest.mark.parametrize("name", OPTIMIZED)
@pytest.mark.parametrize("real", ["double", "float"])
def test_strict_compile_with_the_optimizers_warnings(name, real, tmp_path):
    compile_strict(ROOT / "generated" / name / f"{name}.c", real, "-O1", tmp_path)


def test_the_strict_checks_can_fail(tmp_path):
    """Each mode rejects what it is there for: an unused variable (the front end) and a variable read
    before it is set on one path (the optimizer's data flow, which -fsyntax-only does not see)."""
    src = tmp_path / "bad.c"
    src.write_text("double nhc_f(int k, double a);\n"
                   "double nhc_f(int k, double a) { double x; if (k > 0) x = 2.0 * a; return x + a; }\n")
    compile_strict(src, "double", "syntax", tmp_path)
    with pytest.raises(AssertionError, match="uninitialized"):
        compile_strict(src, "double", "-O1", tmp_path)
    src.write_text("double nhc_g(double x);\ndouble nhc_g(double x) { double y = 2.0 * x; return x; }\n")
    with pytest.raises(AssertionError, match="unused"):
        compile_strict(src, "double", "syntax", tmp_path)


def _run(flags, tmp_path, real="double"):
    d = ROOT / "generated" / "diffdrive"
    exe = tmp_path / "main"
    # the test driver uses M_PI: POSIX, not C99
    proc = subprocess.run([CC, *STRICT, "-D_DEFAULT_SOURCE", f"-DNHCODEGEN_REAL={real}", *flags, f"-I{d}",
                           str(MAIN), str(d / "diffdrive.c"), "-lm", "-o", str(exe)], capture_output=True, text=True)
    assert proc.returncode == 0, proc.stderr
    run = subprocess.run([str(exe)], capture_output=True, text=True, env={"UBSAN_OPTIONS": "halt_on_error=1",
                                                                           "ASAN_OPTIONS": "detect_leaks=1"})
    assert run.returncode == 0, run.stdout + run.stderr
    assert run.stdout.startswith("ok "), run.stdout
    assert "runtime error" not in run.stderr, run.stderr
    return run.stdout


@pytest.mark.slow
def test_closed_loop_runs_under_sanitizers(tmp_path):
    out = _run(["-O0", "-g", "-fsanitize=address,undefined", "-fno-omit-frame-pointer"], tmp_path)
    plain = _run(["-O2"], tmp_path)
    assert out == plain


def test_float_build_runs(tmp_path):
    out = _run(["-O2"], tmp_path, real="float")
    assert out.startswith("ok ")


def test_standalone_makefile(tmp_path):
    if shutil.which("make") is None:
        pytest.skip("no make")
    d = tmp_path / "lib"
    shutil.copytree(ROOT / "generated" / "diffdrive", d, ignore=shutil.ignore_patterns("*.py", "__pycache__"))
    subprocess.run(["make", "-s"], cwd=d, check=True, capture_output=True)
    assert (d / "libdiffdrive.so").exists() and (d / "libdiffdrive.a").exists()


@pytest.mark.parametrize("real, lanes", [("double", 8), ("float", 16)])
def test_the_batch_library_has_16_float_lanes_and_builds_strict(real, lanes, tmp_path):
    """<robot>_batch.c in either precision under the strict flags (float: no double promotion or
    conversion), with 8 double lanes or 16 float lanes per instruction block (one AVX-512 register):
    a program built from it reports its lane count (<robot>_batch_lanes)."""
    d = ROOT / "generated" / "diffdrive"
    probe = tmp_path / "lanes.c"
    probe.write_text('#include <stdio.h>\n#include "diffdrive_batch.c"\n'
                     'int main(void) { printf("%d\\n", diffdrive_batch_lanes()); return 0; }\n')
    flags = ["-std=c99", "-D_DEFAULT_SOURCE", "-Wall", "-Wextra", "-Werror", "-Wdouble-promotion", "-Wfloat-conversion"]
    exe = tmp_path / "lanes"
    proc = subprocess.run([CC, *flags, f"-DNHCODEGEN_REAL={real}", "-DNHC_SIMD_PRAGMAS", "-fopenmp-simd", "-O1",
                           f"-I{d}", str(probe), "-lm", "-o", str(exe)], capture_output=True, text=True)
    assert proc.returncode == 0, proc.stderr
    assert subprocess.run([str(exe)], capture_output=True, text=True, check=True).stdout.strip() == str(lanes)
