"""Every build of generated C keeps a * b + c unfused (-ffp-contract=off), so the library (which is the
extension too: build_extension takes the library's flags), the batch loops and a compiled reference
compute the numbers of the Python backend on any compiler: checked with clang (zig cc), which fuses by
default wherever the machine has FMA."""

from __future__ import annotations

import ctypes
import importlib.util
import subprocess
import sys

import pytest
from conftest import ROOT

from nhcodegen.runtime import cbuild

_spec = importlib.util.spec_from_file_location("_bench_embedded_flags", ROOT / "benchmarks" / "embedded.py")
embedded = importlib.util.module_from_spec(_spec)
sys.modules[_spec.name] = embedded  # its dataclass looks its module up
_spec.loader.exec_module(embedded)
WHY = embedded.zig_runs()

PROBE = "double nhc_fma_probe(double a, double b, double c) { return a * b + c; }\n"
A, B, C = 1 + 2.0**-30, 1 - 2.0**-30, -1.0  # a * b = 1 - 2^-60 rounds to 1: unfused 0, fused -2^-60


def _probe(tmp_path, flags, name):
    """The probe compiled by clang (zig cc) with ``flags`` and linked by the system's compiler: zig's own
    first link of a shared library builds its runtime libraries for this machine (5 s with an empty
    cache), and the fusing is the compiler's, not the linker's."""
    src = tmp_path / "probe.c"
    src.write_text(PROBE)
    obj, lib = tmp_path / f"{name}.o", tmp_path / f"{name}.so"
    compile_flags = [f for f in flags if f != "-shared"]
    subprocess.run([*embedded.zig_cc(), *compile_flags, "-c", "-o", str(obj), str(src)], check=True, capture_output=True)
    subprocess.run([cbuild.compiler(), "-shared", "-o", str(lib), str(obj)], check=True, capture_output=True)
    f = ctypes.CDLL(str(lib)).nhc_fma_probe
    f.restype, f.argtypes = ctypes.c_double, [ctypes.c_double] * 3
    return f(A, B, C)


@pytest.mark.skipif(WHY is not None, reason=WHY or "")
def test_no_build_fuses_a_multiply_and_an_add(tmp_path):
    native = _probe(tmp_path, ("-O3", "-std=c99", "-fPIC", "-shared", "-march=native"), "fused")
    if native == 0.0:
        pytest.skip("this machine has no fused multiply-add for clang to use")
    assert native == -(2.0**-60)  # clang fuses under -std=c99 -march=native: the check below can fail
    flag_sets = {"portable": cbuild.DEFAULT_FLAGS, "native": cbuild.SCALAR_NATIVE_FLAGS,
                 "batch": (*cbuild.BATCH_FLAGS, *cbuild.NATIVE_FLAGS)}
    for name, flags in flag_sets.items():  # -march=native on every one: an FMA target, as on ARM
        kept = tuple(f for f in flags if f != "-mprefer-vector-width=512")
        assert _probe(tmp_path, (*kept, "-march=native"), name) == 0.0, name
        without = tuple(f for f in kept if f != "-ffp-contract=off")
        assert _probe(tmp_path, (*without, "-march=native"), f"{name}_fused") != 0.0, name  # the flag is what does it


def test_the_native_library_computes_the_portable_ones_numbers(tmp_path):
    """The scalar library at its native flags (-march=native, an FMA target) and at the portable ones:
    rk4_step, whose rotation of cos and sin GCC 12's straight-line vectorizer fused into a vfmaddsub
    despite -ffp-contract=off (GCC_SCALAR_FLAGS turns it off), gives the same bits at random points."""
    import numpy as np

    cc = cbuild.compiler()
    tag, native = cbuild.scalar_flags(cc)
    if not tag:
        pytest.skip("the compiler has no -march=native: the scalar library is the portable one")
    d = ROOT / "generated" / "diffdrive"
    P = ctypes.POINTER(ctypes.c_double)
    libs = []
    for name, flags in (("native", native), ("portable", cbuild.DEFAULT_FLAGS)):
        lib = tmp_path / f"lib{name}.so"
        subprocess.run([cc, *flags, f"-I{d}", "-o", str(lib), str(d / "diffdrive.c"), "-lm"], check=True,
                       capture_output=True)
        libs.append(ctypes.CDLL(str(lib)).diffdrive_rk4_step)
    rng = np.random.default_rng(0)
    params = np.concatenate([[0.15, 0.05, 0.05, 10.0, 1.0, 0.5, 0.01, 0.005], rng.uniform(1.0, 5.0, 9)])
    params[16] = 0.5
    for _ in range(300):
        x = rng.uniform(-2, 2, 19)
        refs = [rng.uniform(-1, 1, 4) for _ in range(3)]
        outs = []
        for f in libs:
            xn = np.empty(19)
            f(x.ctypes.data_as(P), *(r.ctypes.data_as(P) for r in refs), params.ctypes.data_as(P), ctypes.c_double(1e-3),
              None, xn.ctypes.data_as(P))
            outs.append(xn)
        np.testing.assert_array_equal(outs[0], outs[1])


def test_two_processes_wanting_one_library_compile_it_once(tmp_path):
    """Two processes that want the same library at the same moment: one compiles it (the other waits on
    the lock beside it, then finds it built), and both load it. The compiler is a wrapper that logs each
    call and takes a second, so that the two overlap."""
    import os
    import shutil

    real = shutil.which("cc") or shutil.which("gcc")
    if real is None:
        pytest.skip("no C compiler")
    log = tmp_path / "calls.log"
    cc = tmp_path / "slowcc"
    cc.write_text(f'#!/bin/sh\necho "$@" >> {log}\nsleep 1\nexec {real} "$@"\n')
    cc.chmod(0o755)
    code = ("import ctypes, sys; from nhcodegen.runtime import cbuild; "
            "p = cbuild.build_source('int nhc_seven(void) { return 7; }\\n', 'nhc_lock_probe'); "
            "print(ctypes.CDLL(str(p)).nhc_seven())")
    env = {**os.environ, "CC": str(cc), "NHCODEGEN_CACHE": str(tmp_path / "cache")}
    procs = [subprocess.Popen([sys.executable, "-c", code], env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                              text=True) for _ in range(2)]
    outs = [p.communicate(timeout=120) for p in procs]
    assert all(p.returncode == 0 for p in procs), outs
    assert [o.strip() for o, _ in outs] == ["7", "7"]
    assert len(log.read_text().splitlines()) == 1  # compiled once


def test_gccs_scheduling_flags_go_to_gcc_alone(tmp_path):
    """The lane library's -fschedule-insns -fsched-pressure (cbuild.GCC_BATCH_FLAGS) are given to GCC
    only: zig's clang refuses them (checked here), clang warns."""
    import shutil

    gcc = shutil.which("gcc")
    if gcc is not None:
        assert cbuild.is_gcc(gcc) and cbuild.batch_flags(gcc)[-2:] == cbuild.GCC_BATCH_FLAGS
    if WHY is not None:
        pytest.skip(WHY)
    zcc = tmp_path / "zigcc"
    zcc.write_text(f'#!/bin/sh\nexec {" ".join(embedded.zig_cc())} "$@"\n')
    zcc.chmod(0o755)
    assert not cbuild.is_gcc(str(zcc)) and cbuild.batch_flags(str(zcc)) == cbuild.BATCH_FLAGS
    src = tmp_path / "t.c"
    src.write_text("int nhc_probe(void) { return 0; }\n")
    refused = subprocess.run([str(zcc), *cbuild.GCC_BATCH_FLAGS, "-c", "-o", str(tmp_path / "t.o"), str(src)],
                             capture_output=True, text=True)
    assert refused.returncode != 0  # why they are not given to every compiler
