"""Every generated library cross-compiled for a Cortex-M4F (thumb, hard float, cortex_m4+vfp4d16sp)
by zig cc with -std=c99 -Wall -Wextra -Werror -Wdouble-promotion -Wfloat-conversion, in both
precisions: in float the object references no double libm function and no double helper; neither
references malloc, printf or file I/O (see benchmarks/embedded.py). Skips only where zig cannot run."""

from __future__ import annotations

import importlib.util
import sys

import pytest
from conftest import ROOT

_spec = importlib.util.spec_from_file_location("_bench_embedded", ROOT / "benchmarks" / "embedded.py")
embedded = importlib.util.module_from_spec(_spec)
sys.modules[_spec.name] = embedded  # its dataclass looks its module up
_spec.loader.exec_module(embedded)

WHY = embedded.zig_runs()
pytestmark = pytest.mark.skipif(WHY is not None, reason=WHY or "")
ROBOTS = embedded.robots()


def test_every_library_is_found():
    assert {"diffdrive", "potentials", "tractor_trailer"} <= set(ROBOTS)


@pytest.mark.parametrize("robot", ROBOTS)
def test_cortex_m4f_float_and_double(robot, tmp_path):
    for real in ("float", "double"):
        # double on this core is soft double, a helper call per operation, which clang takes 25 s
        # to optimize for the bicycle at -Os; what is checked of it does not need the optimizer (clang's
        # warnings are the front end's; an unoptimized object keeps every call the source makes) and
        # the table's sizes are measured at -Os by `make bench`. Float stays at -Os: unoptimized, the musl
        # math.h lent to this target compiles isfinite's dead double branch (sizeof(x) == sizeof(double)
        # ? ...) into a float-to-double helper call that no source line makes
        obj = embedded.cross_compile(robot, real, tmp_path, optimize="-Os" if real == "float" else "-O0")
        assert obj.sizes and all(n > 0 for n in obj.sizes.values()), robot
        assert f"{robot}_real_is_{real}" not in obj.undefined
        bad = [s for s in obj.undefined if embedded.FORBIDDEN.match(s)]
        assert not bad, f"{robot} ({real}) calls {bad}"
        if real == "float":
            double = [s for s in obj.undefined if s in embedded.LIBM or embedded.DOUBLE_HELPER.match(s)]
            assert not double, f"{robot} in float calls double functions {double}"
            assert all(s.endswith("f") or s.startswith(("mem", "__aeabi_mem")) for s in obj.undefined), obj.undefined
        else:  # the checks see a double build's double calls (they could not fail otherwise)
            assert any(s in embedded.LIBM or embedded.DOUBLE_HELPER.match(s) for s in obj.undefined) or \
                robot == "potentials", obj.undefined
        # in float the library's symbols carry _float (the header maps the names), in double none does
        suffix = "_float" if real == "float" else ""
        # every function the library exports (static helpers are local) has the suffix in float, none in double
        renamed = {n.endswith("_float") for n in obj.exported}
        assert renamed == {real == "float"}, sorted(obj.exported)
        if "controller_step" in " ".join(obj.sizes):
            assert obj.stack.get(f"{robot}_controller_step{suffix}", 0) > 0


def test_elf_reader_reads_what_it_compiled(tmp_path):
    """The symbol reader against a known object: one exported function beside a static one, one undefined
    double call."""
    src = tmp_path / "k.c"
    src.write_text("#include <math.h>\nstatic float nhc_h(float x) { return (float)sin((double)x); }\n"
                   "float nhc_k(float x) { return nhc_h(x) + 1.0f; }\n"
                   "float nhc_k2(float x) { return nhc_h(2.0f * x); }\n")
    import subprocess

    obj = tmp_path / "k.o"
    subprocess.run([*embedded.zig_cc(), *embedded.TARGET, "-O0", "-c", str(src), "-o", str(obj)], check=True)
    undefined, funcs, exported = embedded.elf_symbols(obj)
    assert "sin" in undefined and "nhc_k" in funcs and funcs["nhc_k"] > 0
    assert exported == {"nhc_k", "nhc_k2"} and "nhc_h" in funcs  # -O0 keeps the static one, local
