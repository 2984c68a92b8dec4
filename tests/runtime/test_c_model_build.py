"""The C backend compiles a robot's functions once: the CPython extension links <robot>.c (through
<robot>_batch.c where there is one) beside its wrappers, so its shared object is the library that
ctypes opens too (nhcodegen/runtime/c_model.py, cbuild.build_extension); without the extension the
library alone is built, and both give the same numbers."""

from __future__ import annotations

import ctypes

import numpy as np
import pytest
from conftest import ROOT

from nhcodegen.runtime import cbuild
from nhcodegen.runtime.c_model import CModel


@pytest.fixture(scope="module")
def both():
    return CModel("diffdrive"), CModel("diffdrive", extension=False)


def test_the_extension_is_the_library(both):
    ext, lib = both
    assert ext.call_interface == "extension" and lib.call_interface == "ctypes"
    assert ext.library_path.name.startswith("_diffdrive_ext") and ext.library_path.suffix == ".so"
    assert lib.library_path.name == "libdiffdrive.so"
    assert ext.library_path.parent != lib.library_path.parent
    # the same flags (the machine's build, or the portable one) for both: the cache folders name them
    tag, _flags = cbuild.scalar_flags(cbuild.compiler())
    prefix = f"{tag}-" if tag else ""
    assert ext.library_path.parent.name.startswith(f"diffdrive-ext-{prefix}")
    assert lib.library_path.parent.name.startswith(f"diffdrive-{prefix}")
    assert len(ext.library_path.parent.name) == len(f"diffdrive-ext-{prefix}") + 20  # then the 20-digit key


def test_ctypes_on_the_extension_equals_the_library_alone(both, rng):
    ext, lib = both
    for fname, (groups, _shape, _eq) in ext.FUNCTIONS.items():
        args = [rng.uniform(-1.0, 1.0, s) for _g, s in groups]
        via_ext, via_ctypes, alone = getattr(ext, fname)(*args), ext._ctypes[fname](*args), getattr(lib, fname)(*args)
        np.testing.assert_array_equal(via_ext, via_ctypes, err_msg=fname)
        np.testing.assert_array_equal(via_ctypes, alone, err_msg=fname)


def test_a_run_is_the_same_either_way(both):
    from nhcodegen.runtime.simulation.reference import half_step_samples
    from nhcodegen.runtime.simulation.scenario_schema import load_scenario

    ext, lib = both
    sc = load_scenario("fukao2000")
    n = 2000
    R = half_step_samples(sc.reference, 0.0, sc.dt, n)
    np.testing.assert_array_equal(ext.simulate(sc.x0(), R, sc.params(), sc.dt, n, 100),
                                  lib.simulate(sc.x0(), R, sc.params(), sc.dt, n, 100))


def test_the_loop_with_a_reference_callback_comes_with_the_extension(both):
    """The extension is built from <robot>_batch.c where there is one, so <robot>_simulate_ref (the loop
    a C reference drives) needs no library of its own; the library alone builds that loop apart. The
    two give the same run. The extension leaves the lane loops out (-DNHC_REF_ONLY): the lane library,
    built for this machine, has them."""
    ext, lib = both
    assert hasattr(ext._lib, "diffdrive_simulate_ref") and not hasattr(lib._lib, "diffdrive_simulate_ref")
    assert not hasattr(ext._lib, "diffdrive_simulate_lanes") and not hasattr(ext._lib, "diffdrive_batch_lanes")
    assert ctypes.cast(ext.batch_function("ref"), ctypes.c_void_p).value == \
        ctypes.cast(ext._lib.diffdrive_simulate_ref, ctypes.c_void_p).value
    from nhcodegen.runtime.simulation import c_reference
    from nhcodegen.runtime.simulation.scenario_schema import load_scenario

    sc = load_scenario("fukao2000")
    a = c_reference.simulate_c(ext, sc.reference, sc.x0(), sc.params(), 0.001, 3000, 10, None)
    b = c_reference.simulate_c(lib, sc.reference, sc.x0(), sc.params(), 0.001, 3000, 10, None)
    for x, y in zip(a, b, strict=True):
        np.testing.assert_array_equal(x, y)


def test_a_failed_build_names_its_command_and_leaves_nothing_behind(tmp_path, monkeypatch):
    """A compile error is a BuildError naming the command and quoting the compiler; the cache keeps no
    half-built file or work folder (both the one-file build and the extension's two objects and link)."""
    import shutil

    monkeypatch.setenv("NHCODEGEN_CACHE", str(tmp_path / "cache"))
    with pytest.raises(cbuild.BuildError, match=r"compiling failed:\n.*broken.*\n.*error"):
        cbuild.build_source("int broken( { return 0; }\n", "broken")
    src = tmp_path / "gen"
    shutil.copytree(ROOT / "generated" / "unicycle", src)
    (src / "unicycle.c").write_text((src / "unicycle.c").read_text() + "\nint nhc_broken( {\n")
    with pytest.raises(cbuild.BuildError, match=r"unicycle C backend: compiling failed:\n.*unicycle_batch\.c"):
        cbuild.build_extension(src, "unicycle")
    left = [p for p in (tmp_path / "cache").rglob("*") if p.is_file() and p.suffix != ".c"]
    assert left == [], left
    assert all(not any(d.iterdir()) for d in (tmp_path / "cache").iterdir() if d.is_dir() and
               not d.name.startswith("broken-"))
