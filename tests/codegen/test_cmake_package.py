"""The generated C library as a CMake package: built, installed into a temporary prefix, and found
by a consumer project with find_package (static double, shared float), with pkg-config, and as an
add_subdirectory; every robot's CMakeLists.txt builds; the consumers' results equal the Python
backend's."""

from __future__ import annotations

import re
import shutil
import subprocess
from pathlib import Path

import numpy as np
import pytest
from cmake_tools import build, build_install, find_cmake, run
from conftest import ROOT

import nhcodegen

CC = shutil.which("cc") or shutil.which("gcc")
pytestmark = pytest.mark.skipif(CC is None, reason="no C compiler")
SRC = ROOT / "generated" / "diffdrive"

# reads x[19], ref[4], params[17] from stdin; prints closed_loop_rhs, then plant_rhs(x[:7], ref[:2], params[:8])
CONSUMER_C = r"""
#include <stdio.h>
#include "diffdrive.h"
int main(void) {
  diffdrive_real x[DIFFDRIVE_N_STATE], ref[DIFFDRIVE_N_REF], params[DIFFDRIVE_N_PARAM];
  diffdrive_real out[DIFFDRIVE_N_STATE];
  double v;
  int i;
  for (i = 0; i < DIFFDRIVE_N_STATE + DIFFDRIVE_N_REF + DIFFDRIVE_N_PARAM; ++i) {
    if (scanf("%lf", &v) != 1) return 3;
    if (i < DIFFDRIVE_N_STATE) x[i] = v;
    else if (i < DIFFDRIVE_N_STATE + DIFFDRIVE_N_REF) ref[i - DIFFDRIVE_N_STATE] = v;
    else params[i - DIFFDRIVE_N_STATE - DIFFDRIVE_N_REF] = v;
  }
  printf("real %d\n", (int)sizeof(diffdrive_real));
  diffdrive_closed_loop_rhs(x, ref, params, out);
  for (i = 0; i < DIFFDRIVE_N_STATE; ++i) printf("%.17g\n", (double)out[i]);
  diffdrive_plant_rhs(x, ref, params, out);
  for (i = 0; i < DIFFDRIVE_N_Q + DIFFDRIVE_N_NU; ++i) printf("%.17g\n", (double)out[i]);
  return 0;
}
"""

CONSUMER_CMAKE = """
cmake_minimum_required(VERSION 3.13)
project(consumer LANGUAGES C)
find_package(diffdrive CONFIG REQUIRED)
message(STATUS "diffdrive digest ${diffdrive_DIGEST} real ${diffdrive_REAL} version ${diffdrive_VERSION}")
add_executable(app main.c)
target_link_libraries(app PRIVATE diffdrive::diffdrive)
"""


@pytest.fixture(scope="module")
def cmake():
    return find_cmake()


def _install(cmake, tmp, *options):
    prefix = tmp / "prefix"
    build_install(cmake, SRC, tmp / "build", prefix, *options)
    return prefix


# the flags a careful user configures with: the build, the library's probe of libm included, must still
# give a library and a .pc that link (a -Werror once failed that probe, and libm was dropped silently)
STRICT = "-DCMAKE_C_FLAGS=-Wall -Wextra -Werror"


@pytest.fixture(scope="module")
def installed(cmake, tmp_path_factory):
    """libdiffdrive with the defaults (static, double) installed into a temporary prefix."""
    return _install(cmake, tmp_path_factory.mktemp("static"), STRICT)


@pytest.fixture(scope="module")
def installed_shared_float(cmake, tmp_path_factory):
    return _install(cmake, tmp_path_factory.mktemp("shared_float"), "-DBUILD_SHARED_LIBS=ON", "-DNHCODEGEN_REAL=float",
                    STRICT)


@pytest.fixture(scope="module")
def point():
    rng = np.random.default_rng(7)
    m = nhcodegen.load("diffdrive")
    x = np.array([0.3, -0.2, 0.4, 1.0, -1.0, 0.5, 0.7, 0.1, 0.2, 0.3, 3.0, 2.0, 0.1, 0.2, 0.1, 0.2, 0.05, -0.05, 0.3])
    x = x + 0.1 * rng.standard_normal(x.size)
    ref = np.array([0.4, 0.1, 0.05, -0.02])
    params = np.array([*m.PHYSICAL_DEFAULTS.values(), *m.DESIGN_DEFAULTS.values()])
    expected = np.concatenate([m.closed_loop_rhs(x, ref, params), m.plant_rhs(x[:7], ref[:2], params[:8])])
    return " ".join(f"{v:.17g}" for v in [*x, *ref, *params]) + "\n", expected


def _consumer(cmake, tmp, prefix):
    src = tmp / "consumer"
    src.mkdir()
    (src / "main.c").write_text(CONSUMER_C)
    (src / "CMakeLists.txt").write_text(CONSUMER_CMAKE)
    proc = run([cmake, "-S", src, "-B", tmp / "cbuild", f"-DCMAKE_PREFIX_PATH={prefix}"])
    run([cmake, "--build", tmp / "cbuild", "-j2"])
    return tmp / "cbuild" / "app", proc.stdout


def _results(exe, point, env=None):
    out = run([exe], input=point[0], env=env).stdout.split("\n")
    assert out[0].startswith("real ")
    return int(out[0].split()[1]), np.array([float(v) for v in out[1:] if v])


def test_installed_layout(installed):
    assert (installed / "include" / "diffdrive.h").exists()
    libdirs = [d for d in ("lib", "lib64") if (installed / d / "libdiffdrive.a").exists()]
    assert libdirs, sorted(str(p.relative_to(installed)) for p in installed.rglob("*"))
    lib = installed / libdirs[0]
    assert not list(lib.glob("libdiffdrive.so*"))  # static by default
    for name in ("diffdriveConfig.cmake", "diffdriveConfigVersion.cmake", "diffdriveTargets.cmake"):
        assert (lib / "cmake" / "diffdrive" / name).exists(), name
    pc = (lib / "pkgconfig" / "diffdrive.pc").read_text()
    assert "@" not in pc and "prefix=${pcfiledir}/../.." in pc and "-DNHCODEGEN_REAL=double" in pc
    assert "-ldiffdrive -lm" in pc  # a static library: its consumers link libm (found despite -Werror)


def test_find_package_consumer_equals_python(cmake, installed, point, tmp_path):
    exe, log = _consumer(cmake, tmp_path, installed)
    digest = (SRC / "diffdrive.h").read_text().split("Model inputs digest: ")[1].split()[0]
    assert f"diffdrive digest {digest} real double version {nhcodegen.__version__}" in log
    size, got = _results(exe, point)
    assert size == 8
    np.testing.assert_allclose(got, point[1], rtol=1e-12, atol=1e-12)


def _pc_flags(prefix):
    """cflags and libs of the installed diffdrive.pc: from pkg-config where it exists, else read directly."""
    pcdir = next(prefix.glob("lib*/pkgconfig"))
    values = {"pcfiledir": str(pcdir)}
    if shutil.which("pkg-config"):
        env = {"PKG_CONFIG_PATH": str(pcdir), "PATH": "/usr/bin:/bin"}
        flags = run(["pkg-config", "--cflags", "--libs", "diffdrive"], env=env).stdout.split()
        return flags
    flags = []
    for line in (pcdir / "diffdrive.pc").read_text().splitlines():
        if "=" in line and ":" not in line.split("=")[0]:
            k, v = line.split("=", 1)
            for name, val in values.items():
                v = v.replace("${" + name + "}", val)
            values[k.strip()] = v.strip()
        elif line.startswith(("Cflags:", "Libs:")):
            v = line.split(":", 1)[1]
            for name, val in values.items():
                v = v.replace("${" + name + "}", val)
            flags += v.split()
    return flags


def test_pkg_config_consumer(installed, point, tmp_path):
    (tmp_path / "main.c").write_text(CONSUMER_C)
    flags = _pc_flags(installed)
    assert "-ldiffdrive" in flags and "-lm" in flags  # static: the consumer links libm as well
    run([CC, "-std=c99", str(tmp_path / "main.c"), *flags, "-o", str(tmp_path / "app")])
    _, got = _results(tmp_path / "app", point)
    np.testing.assert_allclose(got, point[1], rtol=1e-12, atol=1e-12)


def test_pkg_config_after_install_with_prefix(cmake, point, tmp_path):
    """Configured without CMAKE_INSTALL_PREFIX, installed with --prefix P, then the tree moved: the .pc
    finds P from its own place (${pcfiledir}) and a program built from it finds the header and library."""
    run([cmake, "-S", SRC, "-B", tmp_path / "build"])
    run([cmake, "--build", tmp_path / "build", "-j2"])
    run([cmake, "--install", tmp_path / "build", "--prefix", tmp_path / "P"])
    shutil.move(tmp_path / "P", tmp_path / "moved")
    (tmp_path / "main.c").write_text(CONSUMER_C)
    flags = _pc_flags(tmp_path / "moved")
    assert any(f.startswith("-I") and Path(f[2:]).resolve() == (tmp_path / "moved" / "include") for f in flags), flags
    run([CC, "-std=c99", str(tmp_path / "main.c"), *flags, "-o", str(tmp_path / "app")])
    _, got = _results(tmp_path / "app", point)
    np.testing.assert_allclose(got, point[1], rtol=1e-12, atol=1e-12)


GC = ("-ffunction-sections", "-fdata-sections", "-Wl,--gc-sections")  # a firmware's usual link


@pytest.mark.parametrize("library", ["static double", "shared float"])
@pytest.mark.parametrize("link", [(), GC], ids=["plain", "gc-sections"])
def test_program_of_the_other_precision_does_not_link(installed, installed_shared_float, library, link, tmp_path):
    """The header refuses a library of the other precision: a program built in the other precision fails
    to link, naming what it lacks: the precision's symbol, or (where the linker drops the sections nothing
    uses) the functions it calls, which in float carry _float."""
    prefix, want, other = (installed, "float", "double") if library == "static double" else \
        (installed_shared_float, "double", "float")
    (tmp_path / "main.c").write_text(CONSUMER_C)
    flags = [f.replace(f"-DNHCODEGEN_REAL={other}", f"-DNHCODEGEN_REAL={want}") for f in _pc_flags(prefix)]
    assert f"-DNHCODEGEN_REAL={want}" in flags
    proc = subprocess.run([CC, "-std=c99", *link, str(tmp_path / "main.c"), *flags, "-o", str(tmp_path / "app")],
                          capture_output=True, text=True)
    assert proc.returncode != 0, proc.stderr
    # the symbol the program calls, whole (GNU ld quotes it, lld does not): \b ends it before any _float
    called = re.compile(r"\bdiffdrive_closed_loop_rhs_float\b" if want == "float" else r"\bdiffdrive_closed_loop_rhs\b")
    assert f"diffdrive_real_is_{want}" in proc.stderr or called.search(proc.stderr), proc.stderr
    if link:
        assert called.search(proc.stderr), proc.stderr


def test_shared_float_consumer(cmake, installed_shared_float, point, tmp_path):
    prefix = installed_shared_float
    libs = list(prefix.glob("lib*/libdiffdrive.so*"))
    assert libs and not list(prefix.glob("lib*/libdiffdrive.a"))
    exe, log = _consumer(cmake, tmp_path, prefix)
    assert "real float" in log
    size, got = _results(exe, point)
    assert size == 4  # the consumer sees the library's type through the exported compile definition
    np.testing.assert_allclose(got, point[1], rtol=2e-3, atol=2e-4)
    assert not np.array_equal(got, point[1])  # really computed in float


def test_bad_options_fail_with_one_line(cmake, tmp_path):
    proc = subprocess.run([cmake, "-S", str(SRC), "-B", str(tmp_path / "b"), "-DNHCODEGEN_REAL=long double"],
                          capture_output=True, text=True)
    assert proc.returncode != 0 and "NHCODEGEN_REAL is 'long double', expected double or float" in proc.stderr
    copy = tmp_path / "src"
    shutil.copytree(SRC, copy, ignore=shutil.ignore_patterns("*.py", "__pycache__"))
    proc = subprocess.run([cmake, "-S", str(copy), "-B", str(copy)], capture_output=True, text=True)
    assert proc.returncode != 0 and "build out of source" in proc.stderr
    assert (copy / "Makefile").read_text() == (SRC / "Makefile").read_text()  # the Makefile is kept


def test_every_robot_builds_as_subdirectory(cmake, tmp_path):
    """One superproject add_subdirectory()s every generated folder and calls one function of each
    library (the largest output) at fixed inputs; the results equal the Python backend's."""
    names = sorted(p.parent.name for p in (ROOT / "generated").glob("*/CMakeLists.txt"))
    assert set(names) >= {"diffdrive", "potentials"} and len(names) == len(list((ROOT / "generated").glob("*/*.h")))
    lines, calls, expected = [], [], []
    rng = np.random.default_rng(3)
    for name in names:
        m = nhcodegen.load(name)
        fname, (groups, shape, _eq) = max(m.FUNCTIONS.items(), key=lambda kv: np.prod(kv[1][1]))
        args = [rng.uniform(0.2, 1.2, size) for _, size in groups]
        expected.append(np.ravel(getattr(m, fname)(*args)))
        lines.append(f'#include "{name}.h"')
        decl = [f"static const {name}_real {name}_{g}[{size}] = {{{', '.join(f'{v:.17g}' for v in a)}}};"
                for (g, size), a in zip(groups, args, strict=True)]
        n = int(np.prod(shape))
        call = ", ".join(f"{name}_{g}" for g, _ in groups)
        calls.append("  {\n    " + "\n    ".join(decl) + f"\n    {name}_real out[{n}];\n"
                     f"    {name}_{fname}({call}, out);\n"
                     f'    for (i = 0; i < {n}; ++i) printf("%.17g\\n", (double)out[i]);\n  }}')
    main = "#include <stdio.h>\n" + "\n".join(lines) + "\nint main(void) {\n  int i;\n" + "\n".join(calls) + "\n  return 0;\n}\n"
    top = tmp_path / "super"
    top.mkdir()
    (top / "main.c").write_text(main)
    (top / "CMakeLists.txt").write_text(
        "cmake_minimum_required(VERSION 3.13)\nproject(super LANGUAGES C)\n"
        + "".join(f'add_subdirectory("{ROOT / "generated" / n}" {n})\n' for n in names)
        + "add_executable(app main.c)\n"
        + f"target_link_libraries(app PRIVATE {' '.join(f'{n}::{n}' for n in names)})\n")
    build(cmake, top, tmp_path / "b")
    got = np.array([float(v) for v in run([tmp_path / "b" / "app"]).stdout.split()])
    np.testing.assert_allclose(got, np.concatenate(expected), rtol=1e-12, atol=1e-12)


def test_c_control_loop_example(cmake, installed, tmp_path):
    """examples/c_control_loop: the controller at 100 Hz from measured q, q_dot on the simulated robot.
    The tracking error shrinks from 0.5 m to below 1 cm, and follows the toolchain's own closed-loop
    simulation of the same scenario (continuous controller) within 1 cm all along."""
    build(cmake, ROOT / "examples" / "c_control_loop", tmp_path / "b", f"-DCMAKE_PREFIX_PATH={installed}")
    out = run([tmp_path / "b" / "control_loop", "60"]).stdout
    rows = np.array([[float(v) for v in line.split()] for line in out.splitlines() if not line.startswith("#")])
    t, e, norm = rows[:, 0], rows[:, 1:4], rows[:, 4]
    assert t[0] == 0 and t[-1] == 60 and norm[0] == pytest.approx(0.5)
    assert norm[-1] < 0.01 and np.all(norm[t >= 50] < 0.01)
    ref = nhcodegen.simulate("fukao2000", backend="python", t_end=60.0, dt=0.002)
    k = np.searchsorted(ref.t, t - 1e-9)
    assert np.allclose(ref.t[k], t)
    assert np.max(np.abs(ref.e[k] - e)) < 0.01
