"""The fast paths against the scalar ones (1e-12): the vectorized batch loop (<robot>_simulate_lanes, 8
robots per instruction) against <robot>_simulate_many for every robot with a controller, and the
reference compiled to C (runtime/simulation/c_reference.py) against the numpy-sampled reference, alone and
inside nhcodegen.simulate."""

from __future__ import annotations

import ctypes
import math
import shutil

import numpy as np
import pytest
from conftest import MODULES, ROOT
from strict_c import compile_strict

import nhcodegen
import nhcodegen.runtime.simulation.simulate as simulate_mod
from nhcodegen.errors import InputError, SimulationError
from nhcodegen.runtime import cbuild
from nhcodegen.runtime.simulation import c_reference
from nhcodegen.runtime.simulation.reference import (
    ConstantReference,
    ExpressionReference,
    SampledReference,
    half_step_samples,
)
from nhcodegen.runtime.simulation.scenario_files import shipped_scenarios
from nhcodegen.runtime.simulation.scenario_schema import load_scenario

pytestmark = pytest.mark.skipif(shutil.which("cc") is None and shutil.which("gcc") is None, reason="no C compiler")
CLOSED_LOOP = [m for m in MODULES if (ROOT / "generated" / m / f"{m}_batch.c").exists()]
TOL = {"rtol": 1e-12, "atol": 1e-12}


def test_every_controller_has_a_batch_source():
    import importlib

    with_cl = [m for m in MODULES if "closed_loop_rhs" in importlib.import_module(f"generated.{m}").FUNCTIONS]
    assert with_cl and CLOSED_LOOP == with_cl


def _shipped() -> dict:
    """A shipped closed-loop scenario of every module that has one (its start, reference and draws)."""
    out: dict = {}
    for key in sorted(shipped_scenarios()):
        try:
            sc = load_scenario(key)
        except Exception:
            continue
        if sc.closed_loop:
            out.setdefault(sc.module_name, sc)
    return out


SHIPPED = _shipped()


def _problem(name: str, n: int, seed: int = 0):
    """n robots of module ``name``: from its shipped scenario (unknown parameters drawn +-10 %), or
    else unknown parameters drawn +-20 % around the defaults, estimates started at 0.6-1.4 x the first
    robot's true values, 0.3 m beside a time-varying reference."""
    mod = nhcodegen.load(name, "c")
    rng = np.random.default_rng(seed)
    if name in SHIPPED and name != "diffdrive":  # diffdrive: the generic problem (fukao2000 is used below)
        sc = SHIPPED[name]
        P = np.tile(sc.params(), (n, 1))
        for k in mod.UNKNOWN_NAMES:
            P[:, mod.PARAM_NAMES.index(k)] *= rng.uniform(0.9, 1.1, n)
        return mod, np.tile(sc.x0(), (n, 1)), P, sc.reference
    both = {**mod.PHYSICAL_DEFAULTS, **mod.DESIGN_DEFAULTS}
    P = np.tile([both[k] for k in mod.PARAM_NAMES], (n, 1))
    for k in mod.UNKNOWN_NAMES:
        P[:, mod.PARAM_NAMES.index(k)] *= rng.uniform(0.8, 1.2, n)
    phys = P[0, :len(mod.PHYSICAL_NAMES)]
    X0 = np.zeros((n, len(mod.STATE_NAMES)))
    X0[:, mod.STATE_NAMES.index("y")] = -0.3
    truth = {}
    for fn, names in (("a_true", mod.A_NAMES), ("theta_true", mod.THETA_NAMES), ("p_true", mod.P_NAMES)):
        vals = np.asarray(getattr(mod, fn)(phys)).ravel()
        hats = names if fn == "a_true" else tuple(f"{v}_hat" for v in names)
        truth.update(zip(hats, vals, strict=True))
    for k, v in truth.items():
        X0[:, mod.STATE_NAMES.index(k)] = v * rng.uniform(0.6, 1.4, n)
    nu = len(mod.REF_NAMES) // 2
    exprs = {mod.REF_NAMES[i]: f"0.3 + 0.1 * sin({i + 1} * t)" if i == 0 else f"0.2 * cos(0.5 * t + {i})"
             for i in range(nu)}
    return mod, X0, P, ExpressionReference(exprs)


@pytest.mark.parametrize("name", CLOSED_LOOP)
@pytest.mark.parametrize("adaptation", [True, False])
def test_lanes_equal_the_scalar_batch_loop(name, adaptation):
    mod, X0, P, ref = _problem(name, 11)  # one full block of 8 lanes and a partial one
    if mod.batch_function("lanes") is None:
        pytest.skip("no -march=native build here: the batch loop runs scalar")
    dt, n = 0.001, 2000
    R = half_step_samples(ref, 0.0, dt, n)
    hold = None if adaptation else np.array([1.0 if s in mod.ESTIMATE_NAMES else 0.0 for s in mod.STATE_NAMES])
    a = mod.simulate_many(X0, R, P, dt, n, 7, hold, lanes=False)
    b = mod.simulate_many(X0, R, P, dt, n, 7, hold, lanes=True)
    assert np.array_equal(a["status"], b["status"]) and not a["status"].any()
    # libmvec's sin/cos are a few ulps from libm's: each output's metrics to 1e-12 of its largest
    # |value| (diffdrive_curved's tau_r reaches 7e3 and ends at 0.03: its last value differs by 7e-12)
    scale = np.maximum(1.0, a["metrics"][:, :, 1].max(axis=0))[None, :, None]
    assert (np.abs(b["metrics"] - a["metrics"]) <= TOL["atol"] * scale + TOL["rtol"] * np.abs(a["metrics"])).all()
    np.testing.assert_allclose(b["final"], a["final"], **TOL)
    assert np.abs(a["final"] - X0).max() > 1e-3  # the robots moved
    if not adaptation:
        est = [mod.STATE_NAMES.index(s) for s in mod.ESTIMATE_NAMES]
        assert np.array_equal(b["final"][:, est], X0[:, est])


def test_the_lane_library_holds_the_lane_loop_alone():
    """The lane library is built with -DNHC_LANES_ONLY: <robot>.c's functions are static there and the
    compiler leaves out those its loops do not call (half the build's time); the loops stay exported."""
    try:
        path = cbuild.build_batch(ROOT / "generated" / "diffdrive", "diffdrive", native=True)
    except cbuild.BuildError as exc:
        pytest.skip(str(exc))
    lib = ctypes.CDLL(str(path))
    assert all(hasattr(lib, f"diffdrive_{n}") for n in ("simulate_lanes", "batch_lanes", "simulate_ref"))
    left_out = ("closed_loop_rhs", "closed_loop_rhs_batch", "rk4_step", "simulate", "simulate_many")
    assert not any(hasattr(lib, f"diffdrive_{n}") for n in left_out)


def test_lanes_record_failures_like_the_scalar_loop():
    mod, X0, P, ref = _problem("diffdrive", 10, seed=3)
    if mod.batch_function("lanes") is None:
        pytest.skip("no -march=native build here")
    P[2, 3] = -30.0  # a negative body mass: M_bar is not positive-definite, the state becomes NaN
    P[6, 2] = 1e-9  # a vanishing wheel radius: the estimates blow up
    dt, n = 0.002, 1500
    R = half_step_samples(ref, 0.0, dt, n)
    a = mod.simulate_many(X0, R, P, dt, n, 10, None, 1e6, lanes=False)
    b = mod.simulate_many(X0, R, P, dt, n, 10, None, 1e6, lanes=True)
    assert a["status"][2] != 0 and a["status"][6] != 0 and (a["status"] != 0).sum() == 2
    assert np.array_equal(a["status"], b["status"])  # the same step for every failure
    ok = a["status"] == 0  # a diverging run amplifies libmvec's last-bit differences: compared by status only
    np.testing.assert_allclose(b["final"][ok], a["final"][ok], **TOL)
    np.testing.assert_allclose(b["metrics"][ok], a["metrics"][ok], **TOL)
    assert np.isnan(b["final"][2]).any() and not np.isfinite(a["final"][2]).all()


@pytest.mark.parametrize("name", ["diffdrive", "tractor_trailer"])
def test_float_lanes_follow_the_double_ones_to_float_precision(name):
    """simulate_many(real="float"): the batch library computed in float (16 robots per block where it
    is vectorized), 19 robots (a full block and a partial one) over 3 s; its RMS and largest values of
    every output are the double run's to 1e-3 of that output's largest value over the robots, its final
    states to 1e-3 of their scale; a diverging robot is reported at the step the double run reports it."""
    mod, X0, P, ref = _problem(name, 19)
    diverging = name == "diffdrive"
    if diverging:  # a negative body mass: M_bar is not positive-definite, the state becomes NaN
        P[4, mod.PARAM_NAMES.index("m_c")] = -30.0
    dt, n = 0.001, 3000
    R = half_step_samples(ref, 0.0, dt, n)
    d = mod.simulate_many(X0, R, P, dt, n, 10)
    f = mod.simulate_many(X0, R, P, dt, n, 10, real="float")
    if mod.batch_function("lanes") is not None:
        assert f["lanes"] == 16
    assert (d["status"] != 0).sum() == (f["status"] != 0).sum() == int(diverging)
    if diverging:
        assert d["status"][4] != 0 and abs(f["status"][4] - d["status"][4]) <= 10
    ok = d["status"] == 0
    for k in (0, 1):  # RMS, largest |value|
        D, F = d["metrics"][ok, :, k], f["metrics"][ok, :, k]
        assert (np.abs(F - D).max(axis=0) <= 1e-3 * np.abs(D).max(axis=0) + 1e-6).all(), k
    scale = np.maximum(1.0, np.abs(d["final"][ok]).max(axis=0))
    assert (np.abs(f["final"][ok] - d["final"][ok]).max(axis=0) <= 1e-3 * scale).all()
    assert f["final"].dtype == np.float64 and np.abs(f["final"][ok] - X0[ok]).max() > 1e-3
    # computed in float: every number a float32, and not the double run's
    assert np.array_equal(f["final"][ok], f["final"][ok].astype(np.float32).astype(np.float64))
    assert np.abs(f["final"][ok] - d["final"][ok]).max() > 1e-7
    s = mod.simulate_many(X0[:3], R, P[:3], dt, n, 10, real="float", lanes=False)  # the float scalar loop
    np.testing.assert_allclose(s["final"], f["final"][:3], rtol=1e-4, atol=1e-5)


def test_float_is_the_only_other_precision():
    mod = nhcodegen.load("diffdrive", "c")
    with pytest.raises(InputError, match="real must be 'double' or 'float'"):
        mod.simulate_many(np.zeros((1, len(mod.STATE_NAMES))), np.zeros((3, len(mod.REF_NAMES))),
                          np.zeros(len(mod.PARAM_NAMES)), 0.01, 1, real="half")


@pytest.mark.parametrize("real", ["double", "float"])
def test_simulate_many_names_what_is_wrong(real):
    """Bad tables, bounds and robots without a closed loop are one-line InputErrors, in either precision."""
    mod = nhcodegen.load("diffdrive", "c")
    nx, nr, npar = len(mod.STATE_NAMES), len(mod.REF_NAMES), len(mod.PARAM_NAMES)
    X0, R, P = np.zeros((5, nx)), np.zeros((3, nr)), np.ones((5, npar))
    cases = [
        ((X0, R, P[:, :-1]), {}, rf"'params' has shape \(5, {npar - 1}\), expected \({npar},\) or \(n, {npar}\)"),
        ((X0, R, P[:2]), {}, "'params' has 2 rows, expected 1 or 5"),
        (("abc", R, P), {}, "'x0' must be real numbers"),
        ((np.zeros((2, 2, nx)), R, P), {}, rf"'x0' has shape \(2, 2, {nx}\)"),
        ((X0, R, P), {"bound": "x"}, "'bound' must be a number"),
    ]
    for args, kw, message in cases:
        with pytest.raises(InputError, match=message):
            mod.simulate_many(*args, 0.01, 1, real=real, **kw)
    plant = nhcodegen.load("carlike", "c")  # a plant without a controller (a small one: its C builds in a second)
    for call in (lambda: plant.simulate_many(np.zeros((1, 6)), np.zeros((3, 1)), np.zeros(1), 0.01, 1, real=real),
                 lambda: plant.simulate(np.zeros(6), np.zeros((3, 1)), np.zeros(1), 0.01, 1)):
        with pytest.raises(InputError, match="'carlike' has no closed loop"):
            call()


def test_float_lanes_on_two_threads_and_past_floats_range():
    mod, X0, P, ref = _problem("diffdrive", 37)
    dt, n = 0.001, 2000
    R = half_step_samples(ref, 0.0, dt, n)
    one = mod.simulate_many(X0, R, P, dt, n, 10, real="float")
    two = mod.simulate_many(X0, R, P, dt, n, 10, real="float", threads=2)
    assert not one["status"].any() and not two["status"].any()
    # the threads split the robots into other blocks: lanes and scalar loop differ to float's precision
    np.testing.assert_allclose(two["final"], one["final"], rtol=1e-4, atol=1e-4)
    assert mod.simulate_many(X0, R, P, dt, n, 10, real="float", bound=1e300)["status"].sum() == 0  # bound: float's max
    X = X0.copy()
    X[3, 0] = 1e39  # beyond float's range: inf, reported as a non-finite state at the first sample
    with np.errstate(all="raise"):
        status = mod.simulate_many(X, R, P, dt, n, 10, real="float")["status"]
    assert status[3] == 1 and (status != 0).sum() == 1


def _exact_library(tmp_path, name: str = "diffdrive", libmvec: bool = False) -> ctypes.CDLL:
    """<name>_batch.c (which includes <name>.c: the scalar loops and the lanes in one library) built with
    -DNHC_EXACT_TRIG, the scalar loops computing cos and sin at every RK4 stage instead of rotating them,
    and without libmvec unless asked."""
    d = ROOT / "generated" / name
    flags = tuple(f for f in cbuild.batch_flags(cbuild.compiler()) if libmvec or f != "-DNHC_LIBMVEC")
    return ctypes.CDLL(str(cbuild._cached_build(tmp_path / f"lib{name}_exact.so", cbuild.compiler(),
                                                (*flags, "-DNHC_EXACT_TRIG"), d / f"{name}_batch.c", "exact")))


def _runs_with(mod, fn, lanes: int, run):
    """run() with mod's lane function replaced by ``fn`` (the simulate_many contract)."""
    fn.restype, fn.argtypes = mod._many.restype, mod._many.argtypes
    fn.lanes = lanes
    mod.__dict__.setdefault("_batch_fns", {})
    saved = mod._batch_fns.get("lanes", "unset")
    mod._batch_fns["lanes"] = fn
    try:
        return run()
    finally:
        if saved == "unset":
            del mod._batch_fns["lanes"]
        else:
            mod._batch_fns["lanes"] = saved


def test_lane_code_is_casadis_arithmetic_bit_for_bit(tmp_path):
    """Built without libmvec the lane loop computes exactly the numbers of the scalar loop with cos and
    sin at every stage (-DNHC_EXACT_TRIG): every operation of the lane bodies is printed as CasADi prints
    it (codegen/c_printer.py), and GCC's scheduling flags (cbuild.GCC_BATCH_FLAGS, where the compiler is
    GCC) move instructions, not roundings. The scalar loop as built, cos and sin rotated between the
    stages, differs from it (the rotation is on) by a few ulps."""
    lib = _exact_library(tmp_path)
    mod, X0, P, ref = _problem("diffdrive", 9, seed=5)
    X1 = X0.copy()
    X1[3, mod.STATE_NAMES.index("phi_r")] += 0.1  # the first block's lanes no longer share the reference states
    R = half_step_samples(ref, 0.0, 0.002, 600)
    lanes = lib.diffdrive_batch_lanes()
    runs = [(_runs_with(mod, lib.diffdrive_simulate_many, lanes, lambda X=X: mod.simulate_many(X, R, P, 0.002, 600, 10)),
             _runs_with(mod, lib.diffdrive_simulate_lanes, lanes, lambda X=X: mod.simulate_many(X, R, P, 0.002, 600, 10)),
             mod.simulate_many(X, R, P, 0.002, 600, 10, lanes=False))
            for X in (X0, X1)]
    for a, b, rotated in runs:  # the reference states shared (the first block of X0, the partial one) and not (X1's first)
        assert np.array_equal(a["metrics"], b["metrics"]) and np.array_equal(a["final"], b["final"])
        assert not np.array_equal(rotated["final"], a["final"])
        np.testing.assert_allclose(rotated["final"], a["final"], rtol=1e-11, atol=1e-11)
    assert not np.array_equal(runs[0][0]["final"][3], runs[1][0]["final"][3])


def test_rotated_cos_and_sin_fall_back_to_libm_for_large_increments(tmp_path):
    """A fast turn on a coarse step: the heading advances by 0.013 rad a step, so the last stage (dt k)
    takes libm's branch of nhc_rotate (|h| >= 0.01) and the half steps (dt/2 k) the series'; the rotated loop stays
    within a few ulps of the one computing cos and sin at every stage. Every entry but the poses is held,
    so that the coarse step stays stable."""
    lib = _exact_library(tmp_path)
    mod, X0, P, ref = _problem("diffdrive", 1, seed=7)
    x0 = X0[0].copy()
    x0[mod.STATE_NAMES.index("nu1")], x0[mod.STATE_NAMES.index("nu2")] = 12.0, -12.0  # phi_dot about 4 rad/s
    poses = [mod.STATE_NAMES.index(s) for s in ("x", "y", "phi", "x_r", "y_r", "phi_r")]
    hold = np.ones(len(mod.STATE_NAMES))
    hold[poses] = 0.0
    dt, n = 0.005, 400
    R = np.ascontiguousarray(half_step_samples(ref, 0.0, dt, n))
    rotated = mod.simulate(x0, R, P[0], dt, n, 1, hold)
    exact = np.zeros_like(rotated)
    fn = lib.diffdrive_simulate
    fn.restype = ctypes.c_long
    vec = np.ctypeslib.ndpointer(np.float64, flags="C_CONTIGUOUS")
    fn.argtypes = [vec, vec, vec, ctypes.c_double, ctypes.c_long, ctypes.c_long, vec, vec]
    assert fn(x0, R, np.ascontiguousarray(P[0]), dt, n, 1, hold, exact) == 0
    turn = np.abs(np.diff(rotated[:, poses[2]]))
    assert 0.01 < turn.min() and turn.max() < 0.02  # dt k_phi above 0.01, dt/2 k_phi below
    assert not np.array_equal(rotated, exact)
    np.testing.assert_allclose(rotated, exact, rtol=1e-12, atol=1e-12)


def test_lanes_share_the_reference_states_computed_with_libm(tmp_path):
    """A block whose robots start from the same reference pose computes what depends on it alone once,
    in scalar code with libm (nhcodegen/codegen/lane_schedule.py), and a later block from the same pose
    reads those values back from the table the first one recorded: their reference states come out bit
    for bit the scalar loop's. A block whose lanes start apart computes them lane by lane (libmvec's
    vector sin/cos where the build has it); a block sharing another pose computes its own. The first
    block fails early here (a negative mass), so the table is recorded in part and the next block
    replays that part and records the rest. (The scalar loop compared is the one with cos and sin
    computed at every stage, -DNHC_EXACT_TRIG: the shared part computes them so.)"""
    mod, X0, P, ref = _problem("diffdrive", 40, seed=2)
    if mod.batch_function("lanes") is None:
        pytest.skip("no -march=native build here")
    rs = [mod.STATE_NAMES.index(s) for s in ("x_r", "y_r", "phi_r")]
    P[:8, mod.PARAM_NAMES.index("m_c")] = -30.0  # block 0: every robot diverges
    X0[16:24, rs[2]] += np.linspace(0.0, 0.05, 8)  # block 2: 8 reference headings
    X0[24:32, rs[2]] += 0.1  # block 3: another shared pose; blocks 1 and 4: block 0's
    dt, n = 0.001, 3000
    R = half_step_samples(ref, 0.0, dt, n)
    lib = _exact_library(tmp_path)  # the scalar loop with libm's cos and sin at every stage, as the shared part's
    a = _runs_with(mod, lib.diffdrive_simulate_many, 8, lambda: mod.simulate_many(X0, R, P, dt, n, 10))
    b = mod.simulate_many(X0, R, P, dt, n, 10)
    assert (a["status"][:8] != 0).all() and not a["status"][8:].any()
    assert np.array_equal(a["status"], b["status"])
    assert max(a["status"][:8]) < n // 2  # block 0 stopped early: its table holds part of the run
    for block in (1, 3, 4):  # shared: libm's cos and sin, computed (3) or read back (1, 4) and extended (1)
        rows = slice(8 * block, 8 * block + 8)
        assert np.array_equal(b["final"][rows][:, rs], a["final"][rows][:, rs]), block
        assert (b["final"][rows][:, rs] == b["final"][8 * block, rs]).all()
    assert not np.array_equal(b["final"][24, rs], b["final"][8, rs])
    np.testing.assert_allclose(b["final"][8:], a["final"][8:], **TOL)
    assert len({tuple(r) for r in b["final"][16:24][:, rs]}) == 8  # the headings kept apart


# ------------------------------------------------------------------------------------ the reference in C
REFERENCES = [
    load_scenario("fukao2000").reference,  # the paper's: piecewise, cos and their derivatives
    ConstantReference({"v_r": 0.4, "w_r": -0.2}),
    ExpressionReference({"v_r": "piecewise(t <= 1, t ** 2, t > 3 and t < 4, exp(-t), 2 <= t, max(sin(t), 0.1), "
                                "abs(cos(3 * t)) + sqrt(t))",
                         "w_r": "atan2(v_r, 1 + t) - min(t, 2.5) * tanh(t) + (t % 0.7) + (0.5 if t >= 2.5 else -1)"}),
]


@pytest.mark.parametrize("ref", REFERENCES, ids=["paper", "constant", "mixed"])
def test_reference_in_c_equals_numpy(ref):
    cr = c_reference.compiled(ref)
    assert cr is not None
    dt, n = 0.0005, 10000
    np.testing.assert_allclose(cr.half_steps(0.0, dt, n), half_step_samples(ref, 0.0, dt, n), **TOL)
    breaks = [b for b in c_reference.comparisons_with_input(c_reference.program(c_reference.reference_function(ref)))]
    t = np.array([*breaks, *(math.nextafter(b, -math.inf) for b in breaks), *(math.nextafter(b, math.inf) for b in breaks),
                  -1.0, 0.0, 100.0])
    for ti, want in zip(t, ref(t), strict=True):  # at, just below and just above every breakpoint
        np.testing.assert_allclose(cr(ti), want, **TOL)


def test_reference_in_c_computes_only_the_active_piece():
    src = c_reference.c_source(c_reference.reference_function(REFERENCES[0]))
    piece = src.split("if (t < 20.0) {")[1].split("}")[0]  # 5 < t < 20: v_r = 0.5, nothing to compute
    assert "cos" not in piece and "sin" not in piece and "0.5" in piece


def test_other_references_have_no_c_form_and_stay_in_numpy():
    t = np.linspace(0, 10, 11)
    s = SampledReference(t, {"v_r": np.sin(t), "w_r": np.cos(t)})
    assert c_reference.compiled(s) is None
    np.testing.assert_array_equal(c_reference.half_step_samples_fast(s, 0.0, 0.01, 500), half_step_samples(s, 0.0, 0.01, 500))


def test_without_a_compiler_the_reference_stays_in_numpy(monkeypatch, tmp_path):
    monkeypatch.setenv("CC", str(tmp_path / "no-such-cc"))
    monkeypatch.setenv("NHCODEGEN_CACHE", str(tmp_path / "cache"))
    ref = ExpressionReference({"v_r": "0.25 + 0.125 * t", "w_r": "0"})
    assert c_reference.compiled(ref) is None
    np.testing.assert_array_equal(c_reference.half_step_samples_fast(ref, 0.0, 0.01, 100), half_step_samples(ref, 0.0, 0.01, 100))


def _flat(d, prefix=""):
    for k, v in d.items():
        if isinstance(v, dict):
            yield from _flat(v, f"{prefix}{k}.")
        elif isinstance(v, float) and k != "wall_time_s":
            yield f"{prefix}{k}", v


@pytest.mark.parametrize("reference_in_c", [True, False], ids=["reference-in-c", "sampled-reference"])
def test_a_c_run_in_parts_equals_the_run_in_one_call(reference_in_c, monkeypatch):
    """A C run long against its wall-time budget runs in parts (the budget checked between them): the
    same samples as one call, to the bit on a sampled reference (the same rows of it), and to the
    rounding of the parts' start times with the reference computed in C."""
    if not reference_in_c:
        monkeypatch.setattr(simulate_mod, "has_c_loop", lambda *a, **k: False)
    one = nhcodegen.simulate("fukao2000", backend="c", t_end=8.0, sample=0.02)
    calls = []
    monkeypatch.setattr(simulate_mod, "C_STEPS_PER_S", 1.0)  # every run in parts
    monkeypatch.setattr(simulate_mod.Budget, "tick", lambda self, t, evaluations=0: calls.append(t))
    parts = nhcodegen.simulate("fukao2000", backend="c", t_end=8.0, sample=0.02)
    assert len(calls) >= 2 and calls == sorted(calls) and calls[-1] == pytest.approx(8.0)
    for a, b in ((one.states, parts.states), (one.outputs, parts.outputs), (one.reference, parts.reference)):
        assert a.shape == b.shape
        if reference_in_c:
            np.testing.assert_allclose(a, b, **TOL)
        else:
            np.testing.assert_array_equal(a, b)


def test_the_wall_time_budget_stops_a_long_c_run():
    """Budget(max_wall_s) reaches the C loop: 20000 s of the paper's run (20 million steps, seconds of C)
    stops with one line naming the time reached."""
    import time

    from nhcodegen.runtime.simulation.budget import Budget

    t = time.perf_counter()
    with pytest.raises(SimulationError, match=r"the run used its wall-time budget of 0.3 s at t = \d"):
        nhcodegen.simulate("fukao2000", backend="c", t_end=20000.0, sample=1.0, budget=Budget(max_wall_s=0.3))
    assert time.perf_counter() - t < 2.0


@pytest.mark.parametrize("case", [{}, {"adaptation": False, "sample": 0.05}, {"dt": 0.002, "t_end": 30.0}],
                         ids=["default", "adaptation-off", "dt-2ms"])
def test_simulate_with_the_reference_in_c_equals_the_sampled_path(case, monkeypatch):
    kw = {"t_end": 40.0, **case}
    fast = nhcodegen.simulate("fukao2000", backend="c", method="rk4", **kw)
    assert nhcodegen.load("diffdrive", "c").batch_function("ref") is not None
    monkeypatch.setattr(simulate_mod, "has_c_loop", lambda *a, **k: False)
    slow = nhcodegen.simulate("fukao2000", backend="c", method="rk4", **kw)
    for a, b in ((fast.states, slow.states), (fast.outputs, slow.outputs), (fast.reference, slow.reference)):
        assert a.shape == b.shape
        np.testing.assert_allclose(a, b, **TOL)
    fa, fb = dict(_flat(fast.metrics)), dict(_flat(slow.metrics))
    assert fa.keys() == fb.keys() and len(fa) > 20
    for k in fa:
        assert fa[k] == pytest.approx(fb[k], rel=1e-12, abs=1e-12), k


def test_simulate_ref_reports_a_non_finite_state():
    sc = load_scenario("fukao2000")
    p = sc.params()
    p[3] = -30.0  # a negative body mass: M_bar is not positive-definite, the state becomes NaN
    with pytest.raises(SimulationError, match="non-finite at step"):
        c_reference.simulate_c(nhcodegen.load("diffdrive", "c"), sc.reference, sc.x0(), p, 0.001, 20000, 10, None)


SIMD = ("-fopenmp-simd", "-DNHC_SIMD_PRAGMAS", "-DNHC_LIBMVEC", "-fno-math-errno", "-fno-trapping-math")


# every robot's source with the vector build's macros and pragmas under the front end's warnings; the
# optimizer's (its data flow, the vectorizer's) at -O3 on one robot: the loop around the bodies is the
# template's, the same text for every robot, and the bodies are straight-line assignments. The plain
# C99 build differs from the vector one only in the template's macros (no pragmas, libm for the vector
# functions): one robot suffices; so does the lane library's (-DNHC_LANES_ONLY: <robot>.c's functions static)
@pytest.mark.parametrize(("name", "flags", "mode"),
                         [*((n, SIMD, "syntax") for n in CLOSED_LOOP), ("diffdrive", SIMD, "-O3"), ("diffdrive", (), "-O3"),
                          ("diffdrive", (*SIMD, "-DNHC_LANES_ONLY"), "-O3")],
                         ids=[*(f"simd-{n}" for n in CLOSED_LOOP), "simd-O3-diffdrive", "plain-O3-diffdrive",
                              "lanes-only-O3-diffdrive"])
@pytest.mark.parametrize("real", ["double", "float"])
def test_batch_source_compiles_strictly(name, flags, mode, real, tmp_path):
    compile_strict(ROOT / "generated" / name / f"{name}_batch.c", real, mode, tmp_path, flags)
