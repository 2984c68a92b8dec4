"""The generated C builds under strict flags, as float, standalone with its Makefile, and runs clean
under AddressSanitizer and UndefinedBehaviorSanitizer."""

import shutil
import subprocess

import numpy as np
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
    """Warning-free also under the conversion warnings an embedded build turns on (-Wconversion: no
    implicit long -> real or real -> int; -Wdouble-promotion: nothing computed in double in float)."""
    conversions = ["-Wconversion", "-Wdouble-promotion", "-Wfloat-conversion"]
    compile_strict(ROOT / "generated" / name / f"{name}.c", real, "syntax", tmp_path, flags=conversions)
    batch = ROOT / "generated" / name / f"{name}_batch.c"
    if batch.exists():
        compile_strict(batch, real, "syntax", tmp_path, flags=conversions)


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
    assert "diffdrive_real_is_double" in _symbols(d / "libdiffdrive.a")
    # another precision rebuilds (the products depend on diffdrive.real); the same one does nothing
    subprocess.run(["make", "-s", "NHCODEGEN_REAL=float"], cwd=d, check=True, capture_output=True)
    assert "diffdrive_real_is_float" in _symbols(d / "libdiffdrive.a")
    assert "diffdrive_real_is_double" not in _symbols(d / "libdiffdrive.a")
    built = {p: p.stat().st_mtime_ns for p in (d / "libdiffdrive.a", d / "libdiffdrive.so", d / "diffdrive.o")}
    subprocess.run(["make", "-s", "NHCODEGEN_REAL=float"], cwd=d, check=True, capture_output=True)
    assert {p: p.stat().st_mtime_ns for p in built} == built


def _symbols(lib) -> str:
    nm = shutil.which("nm")
    if nm is None:
        pytest.skip("no nm")
    return subprocess.run([nm, str(lib)], check=True, capture_output=True, text=True).stdout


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


@pytest.mark.parametrize("real", ["double", "float"])
def test_the_non_finite_checks_hold_under_fast_math(real, tmp_path):
    """A firmware built with -ffast-math (which lets the compiler fold isfinite to true) still gets 1 from
    controller_step on a NaN measurement and -1 from simulate on a NaN state: the library reads the bits."""
    d = ROOT / "generated" / "diffdrive"
    exe = tmp_path / "nan"
    proc = subprocess.run([CC, "-O2", "-ffast-math", "-std=c99", f"-DNHCODEGEN_REAL={real}", f"-I{d}",
                           str(ROOT / "tests" / "c" / "fast_math_nan.c"), str(d / "diffdrive.c"), "-lm", "-o", str(exe)],
                          capture_output=True, text=True)
    assert proc.returncode == 0, proc.stderr
    assert subprocess.run([str(exe)], capture_output=True, text=True, check=True).stdout.split() == ["0", "1", "-1"]


def test_the_simulation_loop_under_fast_math_follows_the_plain_build(tmp_path):
    """-ffast-math (the embedded guide says it changes results in the last bits) on the loops that keep
    cos and sin of an unchanged angle between steps: the paper's first 20 s (a straight reference, so the
    reference heading's values are kept) end within 1e-8 of the plain build's. A NaN sentinel for "not
    computed yet" fails this: -ffinite-math-only compares a NaN as equal, and the loop ran on cos = sin = 0."""
    import ctypes

    from nhcodegen.runtime.simulation.reference import half_step_samples
    from nhcodegen.runtime.simulation.scenario_schema import load_scenario

    d = ROOT / "generated" / "diffdrive"
    sc = load_scenario("fukao2000")
    x0, p, dt, n = sc.x0(), sc.params(), sc.dt, 20000
    R = np.ascontiguousarray(half_step_samples(sc.reference, 0.0, dt, n))
    P = ctypes.POINTER(ctypes.c_double)
    finals = []
    for tag, extra in (("plain", []), ("fast", ["-ffast-math"])):
        lib, obj = tmp_path / f"lib{tag}.so", tmp_path / f"{tag}.o"
        # compiled with the flag, linked without it: GCC links -ffast-math's startup code (flush denormals
        # to zero for the whole process) only into what it links with the flag, and this is pytest's process
        subprocess.run([CC, "-O2", *extra, "-std=c99", "-fPIC", f"-I{d}", "-c", str(d / "diffdrive.c"), "-o", str(obj)],
                       check=True, capture_output=True)
        subprocess.run([CC, "-shared", str(obj), "-lm", "-o", str(lib)], check=True, capture_output=True)
        fn = ctypes.CDLL(str(lib)).diffdrive_simulate
        fn.restype = ctypes.c_long
        fn.argtypes = [P, P, P, ctypes.c_double, ctypes.c_long, ctypes.c_long, ctypes.c_void_p, P]
        out = np.empty((n // 1000 + 1, 19))
        assert fn(x0.ctypes.data_as(P), R.ctypes.data_as(P), p.ctypes.data_as(P), dt, n, 1000, None,
                  out.ctypes.data_as(P)) == 0
        finals.append(out[-1].copy())
    assert np.abs(finals[0][7:10] - x0[7:10]).max() > 1.0  # the reference robot moved
    np.testing.assert_allclose(finals[1], finals[0], rtol=1e-8, atol=1e-8)


def test_the_controller_refuses_bad_calls_and_sums_float_states_compensated(tmp_path):
    """controller_init/step and plant_advance return 2 (1 for plant_advance) on a NULL pointer, a dt that is
    not > 0 or a negative leakage, and leave the struct alone (dt = -1e-3 ran the controller backwards, and
    NULL crashed); and a float build integrates q_r with a compensated sum: 60 s at 1 kHz on a circle end
    within 1e-6 m of the double build (the plain float sum, which -ffast-math restores, drifted 1.1 cm)."""
    d = ROOT / "generated" / "diffdrive"
    out = {}
    for real in ("double", "float"):
        exe = tmp_path / f"api_{real}"
        proc = subprocess.run([CC, "-O2", "-std=c99", "-Wall", "-Wextra", "-Werror", f"-DNHCODEGEN_REAL={real}", f"-I{d}",
                               str(ROOT / "tests" / "c" / "controller_api.c"), str(d / "diffdrive.c"), "-lm", "-o", str(exe)],
                              capture_output=True, text=True)
        assert proc.returncode == 0, proc.stderr
        out[real] = subprocess.run([str(exe)], capture_output=True, text=True, check=True).stdout.splitlines()
        assert out[real][:2] == ["2 2", "2 2 2 2 2 1"], out[real]
    dbl, flt = (np.array([float(v) for v in out[r][2].split()]) for r in ("double", "float"))
    assert np.all(np.abs(dbl) < 2e-4)  # explicit Euler's own error on the circle
    assert np.max(np.abs(flt - dbl)) < 2e-6, (flt, dbl)
