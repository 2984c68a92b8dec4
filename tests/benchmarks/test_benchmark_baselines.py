"""The benchmarks' hand-written baselines compute the same closed loop as the generated code, so that
their timings compare like with like."""

import ctypes
import shutil
import subprocess

import numpy as np
import pytest
from conftest import ROOT

import nhcodegen
from nhcodegen.runtime.simulation.reference import half_step_samples
from nhcodegen.runtime.simulation.scenario_schema import load_scenario


def _baseline(name: str):
    """A benchmark's baseline module, loaded by path (the benchmarks are checked here, not imported as oracles)."""
    import importlib.util

    spec = importlib.util.spec_from_file_location(f"_bench_{name}", ROOT / "benchmarks" / f"{name}.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


handwritten = _baseline("handwritten")


def test_handwritten_python_and_numpy_match_generated():
    g = nhcodegen.load("diffdrive")
    sc = load_scenario("fukao2000")
    rng = np.random.default_rng(9)
    for _ in range(50):
        x = sc.x0() + rng.normal(scale=0.3, size=19)
        x[11] = rng.uniform(0.1, 3.0)  # both sides of delta
        ref = rng.normal(size=4)
        p = sc.params()
        want = g.closed_loop_rhs(x, ref, p)
        np.testing.assert_allclose(handwritten.closed_loop_rhs(x.tolist(), ref.tolist(), p.tolist()), want,
                                   rtol=1e-10, atol=1e-10)
        np.testing.assert_allclose(handwritten.closed_loop_rhs_numpy(x, ref, p), want, rtol=1e-10, atol=1e-10)


@pytest.mark.skipif(shutil.which("cc") is None, reason="no C compiler")
def test_handwritten_c_loop_matches_generated_loop(tmp_path):
    lib = tmp_path / "hw.so"
    subprocess.run(["cc", "-O2", "-std=c99", "-fPIC", "-shared", "-o", str(lib), str(ROOT / "benchmarks" / "handwritten_loop.c"),
                    "-lm"], check=True)
    hw = ctypes.CDLL(str(lib))
    P = ctypes.POINTER(ctypes.c_double)
    hw.handwritten_simulate.argtypes = [P, P, P, ctypes.c_double, ctypes.c_long, ctypes.c_long, P]
    sc = load_scenario("fukao2000")
    n = 10000
    R = half_step_samples(load_scenario("fukao2000").reference, 0.0, 1e-3, n)
    x0, p = sc.x0(), sc.params()
    out = np.empty((n // 10 + 1, 19))
    hw.handwritten_simulate(x0.ctypes.data_as(P), R.ctypes.data_as(P), p.ctypes.data_as(P), 1e-3, n, 10, out.ctypes.data_as(P))
    gen = nhcodegen.load("diffdrive", "c").simulate(x0, R, p, 1e-3, n, 10)
    np.testing.assert_allclose(out, gen, atol=1e-10)


@pytest.mark.skipif(shutil.which("cc") is None, reason="no C compiler")
def test_the_restructured_c_loop_matches_the_generated_loop(tmp_path):
    """handwritten_expert.c, the stronger baseline, computes the same closed loop by other means (sum and
    difference coordinates, sin and cos rotated between the RK4 stages): the paper's run and two robots
    of a sweep agree with the generated loop at every stored sample (its rotations round differently)."""
    from nhcodegen.runtime.simulation.sweep import draw_parameters

    lib = tmp_path / "expert.so"
    subprocess.run(["cc", "-O2", "-march=native", "-fPIC", "-shared", "-o", str(lib),
                    str(ROOT / "benchmarks" / "handwritten_expert.c"), "-lm"], check=True)
    fn = ctypes.CDLL(str(lib)).expert_simulate
    P = ctypes.POINTER(ctypes.c_double)
    fn.restype, fn.argtypes = ctypes.c_long, [P, P, P, ctypes.c_double, ctypes.c_long, ctypes.c_long, P]
    sc = load_scenario("fukao2000")
    n = 30000  # 30 s: the straight, the S-bend and the projection's activity (a2_hat near delta)
    R = half_step_samples(sc.reference, 0.0, 1e-3, n)
    x0 = sc.x0()
    c = nhcodegen.load("diffdrive", "c")
    for p in (sc.params(), *draw_parameters(sc, 2, seed=4)):
        p = np.ascontiguousarray(p)
        out = np.empty((n // 10 + 1, 19))
        assert fn(x0.ctypes.data_as(P), R.ctypes.data_as(P), p.ctypes.data_as(P), 1e-3, n, 10, out.ctypes.data_as(P)) == 0
        gen = c.simulate(x0, R, p, 1e-3, n, 10)
        np.testing.assert_allclose(out, gen, rtol=0, atol=1e-9 * np.abs(gen).max())
        assert np.abs(out - gen).max() > 0  # computed otherwise, not copied


@pytest.mark.parametrize("script", sorted(p.name for p in (ROOT / "benchmarks").glob("*.py")))
def test_every_name_a_benchmark_imports_from_nhcodegen_exists(script):
    """`make bench` is not run by the tests (it takes many minutes); its imports of nhcodegen, lazy ones
    included, are: a name moved or renamed by a refactoring fails here instead of in `make bench`
    (section 3 imported a simulate helper whose signature had changed)."""
    import ast
    import importlib
    import inspect

    tree = ast.parse((ROOT / "benchmarks" / script).read_text())
    for node in ast.walk(tree):
        if isinstance(node, ast.ImportFrom) and node.module and node.module.startswith("nhcodegen"):
            mod = importlib.import_module(node.module)
            for alias in node.names:
                assert hasattr(mod, alias.name), f"{script}: {node.module} has no {alias.name}"
    # the private simulate helpers it calls directly take the arguments it passes
    if script == "run.py":
        from nhcodegen.runtime.simulation import simulate

        assert list(inspect.signature(simulate._rk4).parameters)[:9] == [
            "rhs", "x0", "signal_half", "dt", "n_steps", "stride", "names", "progress", "budget"]


@pytest.mark.skipif(shutil.which("cc") is None, reason="no C compiler")
def test_both_hand_written_experiments_report_the_generated_runs_metrics(tmp_path):
    """The end-to-end baselines of `make bench` (section 3b): handwritten_run (reference, loop and metrics in
    one pass) and handwritten_run_with(expert_simulate) (the reference sampled, the restructured loop, then
    the metrics) give the segment RMS and max |e| of nhcodegen.simulate's fukao2000 run, and V2 at both ends."""
    lib = tmp_path / "both.so"
    subprocess.run(["cc", "-O2", "-fPIC", "-shared", "-o", str(lib), str(ROOT / "benchmarks" / "handwritten_loop.c"),
                    str(ROOT / "benchmarks" / "handwritten_expert.c"), "-lm"], check=True)
    hw = ctypes.CDLL(str(lib))
    P = ctypes.POINTER(ctypes.c_double)
    hw.handwritten_run.restype = hw.handwritten_run_with.restype = ctypes.c_long
    hw.handwritten_run.argtypes = [P, P, ctypes.c_double, ctypes.c_long, ctypes.c_long, P, P]
    hw.handwritten_run_with.argtypes = [ctypes.c_void_p, P, P, ctypes.c_double, ctypes.c_long, ctypes.c_long, P, P, P]
    sc = load_scenario("fukao2000")
    x0, p, dt = sc.x0(), sc.params(), sc.dt
    n = round(sc.t_end / dt)
    res = nhcodegen.simulate("fukao2000", backend="c")
    seg = res.metrics["segments"]
    mine = np.array([seg[k][w][e] for w in ("rms", "max_abs") for k in seg for e in res.error_names])
    out, m = np.empty((n // 10 + 1, 19)), np.zeros(24)
    assert hw.handwritten_run(x0.ctypes.data_as(P), p.ctypes.data_as(P), dt, n, 10, out.ctypes.data_as(P),
                              m.ctypes.data_as(P)) == n // 10 + 1
    ref, out2, m2 = np.empty((2 * n + 1, 4)), np.empty((n // 10 + 1, 19)), np.zeros(24)
    expert = ctypes.cast(hw.expert_simulate, ctypes.c_void_p).value
    assert hw.handwritten_run_with(expert, x0.ctypes.data_as(P), p.ctypes.data_as(P), dt, n, 10, ref.ctypes.data_as(P),
                                   out2.ctypes.data_as(P), m2.ctypes.data_as(P)) == n // 10 + 1
    np.testing.assert_allclose(ref, half_step_samples(sc.reference, 0.0, dt, n), rtol=0, atol=1e-15)
    for metrics in (m, m2):
        np.testing.assert_allclose(metrics[:18], mine, rtol=1e-8, atol=1e-12)
        assert metrics[18] == pytest.approx(res.metrics["V2"]["initial"], rel=1e-9)
        assert metrics[19] == pytest.approx(res.metrics["V2"]["final"], rel=1e-6)
    assert not np.array_equal(m, m2)  # two loops, two roundings
