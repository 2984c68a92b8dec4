"""The runtime on the paper's experiment: integrators and backends agree, and the paper's claims hold."""

import math

import numpy as np
import pytest

import nhcodegen
from nhcodegen.runtime.simulation.reference import SampledReference
from nhcodegen.runtime.simulation.scenario_schema import load_scenario


@pytest.fixture(scope="module")
def run_c():
    return nhcodegen.simulate("fukao2000", backend="c")


def test_rk4_against_solve_ivp(run_c):
    ref = nhcodegen.simulate("fukao2000", backend="c", method="solve_ivp", rtol=1e-10, atol=1e-10)
    assert ref.t.shape == run_c.t.shape
    np.testing.assert_allclose(run_c.states, ref.states, rtol=0, atol=1e-6)


def test_python_backend_equals_c_backend(run_c):
    py = nhcodegen.simulate("fukao2000", backend="python")
    np.testing.assert_allclose(py.states, run_c.states, rtol=0, atol=1e-10)
    np.testing.assert_allclose(py.outputs, run_c.outputs, rtol=0, atol=1e-10)


def _at(res, t):
    return res.e[np.argmin(np.abs(res.t - t))]


def test_errors_converge_on_the_straight_segments(run_c):
    """e1, e2 and sin e3 small at t = 25 s and t = 60 s relative to the initial error (Theorem IV.1)."""
    e0 = np.abs(run_c.e[0]).max()
    for t in (25.0, 60.0):
        e = _at(run_c, t)
        assert abs(e[0]) < 0.01 * e0 and abs(e[1]) < 0.01 * e0 and abs(math.sin(e[2])) < 0.01 * e0, (t, e)


def test_errors_grow_on_the_S_curve(run_c):
    """Remark IV.1: with w_r != 0 the errors grow, and shrink again afterwards."""
    t, e = run_c.t, np.abs(run_c.e)
    curve = e[(t >= 25) & (t < 35)].max(axis=0)
    start = np.abs(_at(run_c, 25.0))
    assert np.all(curve > 10 * start)
    assert np.all(np.abs(_at(run_c, 60.0)) < 0.1 * curve)


def test_V2_never_increases_while_projection_inactive(run_c):
    m = run_c.metrics
    assert m["projections"]["a2_hat"]["projection_active_samples"] == 0
    assert m["V2"]["max_increase_projection_inactive"] <= 1e-10 * m["V2"]["initial"]


def test_a2_hat_bound_eq51_with_the_projection_acting():
    res = nhcodegen.simulate("fukao2000_projection", backend="c")
    m = res.metrics["projections"]["a2_hat"]
    assert m["projection_active_samples"] > 100  # f of (47) really acts
    assert m["bound"] == pytest.approx((2 - math.sqrt(2)) / 2 * 0.5)  # eq. (51), declared in derive/diffdrive.py
    assert m["min"] >= m["bound"]
    assert res.state("a2_hat").min() == m["min"]


def test_eq51_pointwise():
    """Below ((2 - sqrt 2)/2) delta the law gives a2_hat_dot >= (f0 + 1)^2 / 2 >= 0 (eq. 51)."""
    g = nhcodegen.load("diffdrive")
    rng = np.random.default_rng(51)
    gains = np.array([g.DESIGN_DEFAULTS[k] for k in g.DESIGN_NAMES])
    delta = g.DESIGN_DEFAULTS["delta"]
    q = rng.uniform(-2, 2, (500, 5))
    q_r = q[:, :3] + rng.uniform(-1, 1, (500, 3))
    a_hat = np.column_stack([rng.uniform(1, 8, 500), rng.uniform(-1, (2 - math.sqrt(2)) / 2 * delta, 500)])
    u = rng.uniform(-1, 1, (500, 2))
    rate = g.a_hat_dot(q, q_r, a_hat, u, gains)[:, 1]
    e = g.errors(q, q_r, gains)
    w_f = u[:, 1] + u[:, 0] * 5 * e[:, 1] + 5 * np.sin(e[:, 2])
    f0 = 5 * w_f * np.sin(e[:, 2]) / 5
    assert np.all(rate >= 0.5 * (f0 + 1) ** 2 - 1e-12)


def _paper_by_hand(t):
    """Section IV-D's reference written out by hand (independent of the shipped expression file)."""
    v = np.select([t < 5, t < 20, t < 25, t < 35, t < 40],
                  [0.25 * (1 - np.cos(np.pi * t / 5)), 0.5 + 0 * t, 0.25 * (1 + np.cos(np.pi * t / 5)),
                   0.15 * np.pi * (1 - np.cos(2 * np.pi * t / 5)), 0.25 * (1 + np.cos(np.pi * t / 5))], 0.5)
    w = np.select([t < 25, t < 30, t < 35], [0 * t, -v / 1.5, v / 1.5], 0.0)
    return v, w


def test_paper_reference_is_continuous_with_exact_derivatives():
    ref = load_scenario("fukao2000").reference
    assert ref.names == ("v_r", "w_r") and ref.breakpoints == (5.0, 20.0, 25.0, 30.0, 35.0, 40.0)
    t = np.linspace(0, 60, 600001)
    r = ref(t)
    v, w = _paper_by_hand(t)
    np.testing.assert_allclose(r[:, 0], v, atol=1e-15)
    np.testing.assert_allclose(r[:, 1], w, atol=1e-15)
    assert np.abs(np.diff(r[:, 0])).max() < 1e-4  # v_r continuous, also at 5, 20, 25, 30, 35, 40 s
    dv = np.gradient(r[:, 0], t)
    dw = np.gradient(r[:, 1], t)
    inner = np.ones_like(t, bool)
    inner[[0, -1]] = False  # np.gradient is one-sided there
    for b in ref.breakpoints:
        inner &= np.abs(t - b) > 1e-3
    np.testing.assert_allclose(dv[inner], r[inner, 2], atol=1e-6)
    np.testing.assert_allclose(dw[inner], r[inner, 3], atol=1e-6)
    np.testing.assert_allclose(ref([0.0, 25.0, 30.0, 35.0])[:, 0], 0.0, atol=1e-15)
    assert r[np.searchsorted(t, 27.5), 1] < 0 < r[np.searchsorted(t, 32.5), 1]  # right, then left


def test_sampled_reference_reproduces_its_samples_and_derivatives():
    t = np.linspace(0, 10, 2001)
    v, vd = np.sin(t), np.cos(t)
    ref = SampledReference(t, {"v_r": v, "w_r": 0.5 * v}, {"v_r": vd, "w_r": 0.5 * vd})
    tt = np.linspace(0, 10, 777)
    r = ref(tt)
    np.testing.assert_allclose(r[:, 0], np.sin(tt), atol=1e-9)
    np.testing.assert_allclose(r[:, 2], np.cos(tt), atol=1e-6)


def test_adaptation_off_holds_the_estimates():
    sc = load_scenario("fukao2000").with_(adaptation=False, t_end=5.0)
    res = nhcodegen.simulate(sc, backend="c")
    py = nhcodegen.simulate(sc, backend="python")
    est = [res.state_names.index(n) for n in nhcodegen.load("diffdrive").ESTIMATE_NAMES]
    assert np.all(res.states[:, est] == res.states[0, est])
    np.testing.assert_allclose(py.states, res.states, atol=1e-10)


def test_result_api(run_c, tmp_path):
    p = run_c.to_csv(tmp_path / "t.csv")
    head = p.read_text().splitlines()[0].split(",")
    assert head[:20] == ["t", *run_c.state_names]
    assert head[20:] == ["e1", "e2", "e3", "nu1_c", "nu2_c", "tau_r", "tau_l", "V2"]
    assert len(p.read_text().splitlines()) == 6002


def test_function_reference_drives_a_circle():
    """A user-given reference as functions: constant v_r, w_r trace a circle of radius v_r / w_r."""
    from nhcodegen.runtime.simulation.reference import FunctionReference

    ref = FunctionReference(("v_r", "w_r"), (lambda t: 0.4 + 0 * t, lambda t: 0.2 + 0 * t), (lambda t: 0 * t, lambda t: 0 * t))
    sc = load_scenario("fukao2000").with_(reference=ref, t_end=20.0)
    res = nhcodegen.simulate(sc, backend="c")
    r = np.hypot(res.state("x_r") - 0.0, res.state("y_r") - 2.0)  # centre (0, v_r / w_r)
    np.testing.assert_allclose(r, 2.0, atol=1e-9)
    # on a circle (w_r != 0) the errors stay bounded but need not vanish (Remark IV.1)
    assert np.abs(res.e).max() < 0.6 and np.all(np.isfinite(res.states))


def test_incline_adapts_the_gravity_terms():
    """The robot on a slope (Gbar != 0): Theorem III.1 adds gravity columns to Y, V2 still never increases,
    and the estimate of the dominant gravity term p5 = r m / 2 converges."""
    g = nhcodegen.load("diffdrive_incline")
    assert g.STATE_NAMES[-2:] == ("p4_hat", "p5_hat")  # the robot has its controller
    res = nhcodegen.simulate("incline", backend="c")
    m = res.metrics
    assert m["V2"]["max_increase_projection_inactive"] <= 1e-9 * m["V2"]["initial"]
    est = m["estimates"]["p5_hat"]
    assert abs(est["final"] - est["true"]) < 0.02 * abs(est["true"])  # started at 0
    assert np.abs(res.e[-1]).max() < 0.01
    flat = nhcodegen.simulate(load_scenario("fukao2000").with_(adaptation=True), backend="c")
    assert np.abs(res.e[-1] - flat.e[-1]).max() < 0.01  # tracks as well as on the flat


def test_expression_reference_with_a_constant_input():
    """A constant entry has a structurally zero derivative; it is still a column (of zeros)."""
    from nhcodegen.runtime.simulation.reference import ExpressionReference

    r = ExpressionReference({"v_r": "0.5", "w_r": "sin(t)"})([0.1, 0.2])
    assert r.shape == (2, 4)
    np.testing.assert_allclose(r, [[0.5, np.sin(0.1), 0.0, np.cos(0.1)], [0.5, np.sin(0.2), 0.0, np.cos(0.2)]])
