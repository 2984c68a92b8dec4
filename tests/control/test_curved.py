"""The curved design of derive/diffdrive.py: the generated law against a hand-written numpy version
(tests/curved.py), its Lyapunov claim along the kinematic loop checked independently, and the closed
loop on a circle (errors below 1e-3 within 60 s, V2 non-increasing) where the paper's design keeps a
lateral offset (Remark IV.1)."""

import dataclasses

import curved
import numpy as np
import paper
import pytest
import sympy as sp
from conftest import rtol_close
from v2_series import rk4_V2

import nhcodegen

N = 300


@pytest.fixture(scope="module", params=["python", "c"])
def gen(request):
    return nhcodegen.load("diffdrive_curved", request.param)


@pytest.fixture(scope="module")
def pts():
    rng = np.random.default_rng(2012)
    q = rng.uniform(-3, 3, (N, 5))
    q_r = q[:, :3] + rng.uniform(-1, 1, (N, 3))
    gains = rng.uniform(0.5, 6, (N, 9))
    u_r = np.stack([rng.uniform(0, 1, N), rng.uniform(-1, 1, N)], -1)
    phys = np.tile([0.75, 0.3, 0.15, 30.0, 1.0, 15.625, 0.005, 0.0025], (N, 1))
    phys[:, 0] = rng.uniform(0.5, 1.0, N)  # b
    phys[:, 2] = rng.uniform(0.1, 0.2, N)  # r
    return dict(q=q, q_r=q_r, a_hat=rng.uniform(0.1, 8, (N, 2)), u_r=u_r, gains=gains, phys=phys,
                g={k: gains[:, i] for i, k in enumerate(curved.GAINS)}, e=paper.errors(q, q_r))


def test_design_names_are_the_oracles(gen):
    assert gen.DESIGN_NAMES == curved.GAINS
    assert gen.A_NAMES == ("a1_hat", "a2_hat") or gen.ESTIMATE_NAMES[:2] == ("a1_hat", "a2_hat")


def test_nu_c(gen, pts):
    P = pts
    rtol_close(gen.nu_c(P["q"], P["q_r"], P["a_hat"], P["u_r"], P["gains"]), curved.nu_c(P["e"], P["a_hat"], P["u_r"], P["g"]))


def test_a_hat_dot(gen, pts):
    P = pts
    got = gen.a_hat_dot(P["q"], P["q_r"], P["a_hat"], P["u_r"], P["gains"])
    rtol_close(got, curved.a_hat_dot(P["e"], P["a_hat"], P["u_r"], P["g"]))


def test_V1(gen, pts):
    P = pts
    got = gen.V1(P["q"], P["q_r"], P["a_hat"], P["phys"], P["gains"])[:, 0]
    rtol_close(got, curved.V1(P["e"], P["a_hat"], P["phys"][:, 0], P["phys"][:, 2], P["g"]))


def test_kinematic_V1_dot_is_minus_W_by_central_differences(pts):
    """The design's claim, independently of the toolchain: V1 along the kinematic flow (36), with the
    oracle's nu_c and estimate laws, decreases at the rate W >= 0 (v_r >= 0 here)."""
    P = pts
    b, r = P["phys"][:, 0], P["phys"][:, 2]
    e, a_hat, u_r, g = P["e"], P["a_hat"], P["u_r"], P["g"]
    e_dot = curved.kinematic_e_dot(e, curved.nu_c(e, a_hat, u_r, g), u_r, b, r)
    a_dot = curved.a_hat_dot(e, a_hat, u_r, g)
    h = 1e-6
    V1p = curved.V1(e + h * e_dot, a_hat + h * a_dot, b, r, g)
    V1m = curved.V1(e - h * e_dot, a_hat - h * a_dot, b, r, g)
    V1_dot = (V1p - V1m) / (2 * h)
    W = curved.W(e, u_r, r, g)
    assert np.all(W >= 0)
    assert np.abs(V1_dot + W).max() <= 1e-6 * (1 + np.abs(W).max())


def _simulate(name):
    return nhcodegen.simulate(name, backend="c", method="rk4")


def test_circle_errors_below_1e_3_within_60_s_and_V2_non_increasing():
    res = _simulate("curved_circle")
    t, e, V2 = res.t, res.e, res.V2
    assert res.scenario.controller == "curved"
    ref = res.scenario.reference(t)
    assert ref[:, 0].min() >= 0.4 and abs(ref[:, 1]).min() > 0.1  # the condition: v_r >= v_min > 0; w_r != 0
    above = np.flatnonzero(np.abs(e).max(axis=1) > 1e-3)
    assert above.size and t[above[-1]] < 60.0 - 1.0  # below 1e-3 from some time before 59 s on
    assert np.abs(e[-1]).max() < 1e-3
    assert np.diff(V2).max() <= 1e-10 * V2[0]
    assert V2[-1] < 0.2 * V2[0]


def test_paper_design_on_the_circle_keeps_a_lateral_offset():
    """Remark IV.1, measured: the paper's design (same robot, gains, estimates) leaves e2 ~ 0.09 m."""
    res = _simulate("fukao2000_circle")
    assert res.scenario.controller in (None, "fukao")
    assert abs(res.e[-1, 1]) > 0.05 and np.abs(res.e[-1, [0, 2]]).max() < 0.01


def test_curved_on_the_paper_reference_converges_after_the_curve():
    res = _simulate("curved_fukao2000")
    late = res.t >= 40.0
    assert np.abs(res.e[late][-1]).max() < 1e-4
    assert np.diff(res.V2).max() <= 1e-10 * res.V2[0]


CIRCLE = np.array([0.4, 0.2, 0.0, 0.0])  # u_r, u_r_dot of curved_circle: v_r = 0.4 m/s, w_r = 0.2 rad/s


def test_V2_check_fails_for_a_mutated_curved_controller(results):
    """Mutation: flip the sign of the a2_hat law; V2 then rises along the same run."""
    from nhcodegen.control.backstepping import backstepping
    from nhcodegen.control.functions import module_spec
    from nhcodegen.runtime.simulation.scenario_schema import load_scenario
    from nhcodegen.spec.to_casadi import casadi_function

    res = results["diffdrive_curved"]
    D, K = res.derivation, res.design.controller
    sc = load_scenario("curved_circle")
    x0, params = sc.x0(), sc.params()
    rises = []
    for k in (K, dataclasses.replace(K, T=sp.Matrix([K.T[0], -K.T[1]]))):
        spec = module_spec(D, backstepping(D, k))
        rhs = casadi_function(spec.function("closed_loop_rhs"))
        V2 = casadi_function(spec.function("V2"))
        v = rk4_V2(rhs, V2, x0, lambda t: CIRCLE, params, t_end=1.0, dt=1e-3)
        rises.append(np.nanmax(np.diff(v)))
        if k is K:
            assert np.all(np.isfinite(v))
    assert rises[0] <= 1e-10
    assert rises[1] > 1e-6  # it rises (and then diverges)


def _run(name, **changes):
    from nhcodegen.runtime.simulation.scenario_schema import load_scenario

    sc = load_scenario(name)
    sc = dataclasses.replace(sc, gains={**sc.gains, **changes.pop("gains", {})},
                             initial={**sc.initial, **changes.pop("initial", {})}, **changes)
    return nhcodegen.simulate(sc, backend="c")


def _rms_e(res, lo, hi, i):
    sel = (res.t >= lo) & (res.t <= hi)
    return float(np.sqrt(np.mean(res.e[sel, i] ** 2)))


def test_the_forward_channel_trade_the_readme_measures():
    """README, "What converging on curves costs": with gamma1 = 5 no K1 gives both |e1(60 s)| < 1e-3 on
    the circle and the paper's e1 RMS on its first segment, for the paper's law as for the curved one;
    with gamma1 = 50 the paper's gets both."""
    first, circle = {}, {}
    for k1 in (1.0, 5.0):
        first[k1] = _rms_e(_run("fukao2000", gains={"K1": k1}), 0, 25, 0)
        circle[k1] = abs(_run("fukao2000_circle", gains={"K1": k1}).e[-1, 0])
    assert circle[1.0] < 1e-3 < circle[5.0] and first[1.0] > 2 * first[5.0]
    curved_first = _rms_e(_run("curved_fukao2000"), 0, 25, 0)
    assert abs(_run("curved_circle").e[-1, 0]) < 1e-3 and curved_first > 4 * first[5.0]
    fast = {"gamma1": 50.0}
    assert _rms_e(_run("fukao2000", gains=fast), 0, 25, 0) < first[5.0]
    assert abs(_run("fukao2000_circle", gains=fast).e[-1, 0]) < 1e-3


def test_on_a_curve_the_errors_vanish_only_as_fast_as_a2_hat_learns():
    """Started on the circle the curved law has little to learn b/r from: |e| still above 1e-3 after 120 s
    while a2_hat creeps towards b/r = 5; from 0.3 m off, the approach teaches a2_hat and |e| < 1e-3."""
    on = _run("curved_circle", initial={"y": 0.0}, t_end=120.0)
    off = _run("curved_circle", t_end=120.0)
    a2 = on.state("a2_hat")
    assert np.abs(on.e[-1]).max() > 1e-3 and 2.5 < a2[on.t.size // 2] < a2[-1] < 4.0
    assert np.abs(off.e[-1]).max() < 1e-3 and off.state("a2_hat")[-1] > a2[-1]


def test_larger_adaptation_gains_are_no_cure_with_this_law():
    """README: with gamma1 = gamma2 = 20 (at 0.1 ms: the violent start is stiff) the on-path start learns
    faster, but the 0.3 m start drives a2_hat far past b/r = 5 and ends worse than with 5."""
    fast = {"gamma1": 20.0, "gamma2": 20.0}
    on = _run("curved_circle", gains=fast, initial={"y": 0.0}, dt=1e-4)
    off = _run("curved_circle", gains=fast, dt=1e-4)
    assert np.abs(on.e[-1]).max() < np.abs(_run("curved_circle", initial={"y": 0.0}).e[-1]).max()
    assert off.state("a2_hat").max() > 7.5 and np.abs(off.e[-1]).max() > 1e-3 > np.abs(_run("curved_circle").e[-1]).max()
