"""The scheduled design of derive/diffdrive.py: the generated law against a hand-written numpy version
(tests/scheduled.py) and, where the reference has never turned (sigma = 0), against the paper's
generated law; its Lyapunov claim along the kinematic loop checked independently; and the closed loop
the issue asks for: on a circle every error below 1e-3 within 60 s with V2 non-increasing, and on the
paper's reference no worse than the paper's design on either straight segment."""

import re
from pathlib import Path

import curved
import numpy as np
import paper
import pytest
import scheduled
from conftest import rtol_close

import nhcodegen
from nhcodegen.errors import ScenarioError

N = 300


@pytest.fixture(scope="module", params=["python", "c"])
def gen(request):
    return nhcodegen.load("diffdrive_scheduled", request.param)


@pytest.fixture(scope="module")
def pts():
    rng = np.random.default_rng(2013)
    q = rng.uniform(-3, 3, (N, 5))
    q_r = np.concatenate([q[:, :3] + rng.uniform(-1, 1, (N, 3)), rng.uniform(0, 1, (N, 1))], -1)
    gains = rng.uniform(0.5, 6, (N, len(scheduled.GAINS)))
    u_r = np.stack([rng.uniform(0, 1, N), rng.uniform(-1, 1, N)], -1)
    phys = np.tile([0.75, 0.3, 0.15, 30.0, 1.0, 15.625, 0.005, 0.0025], (N, 1))
    phys[:, 0] = rng.uniform(0.5, 1.0, N)  # b
    phys[:, 2] = rng.uniform(0.1, 0.2, N)  # r
    a_hat = rng.uniform(0.1, 8, (N, 2))
    a_hat[: N // 5, 1] = rng.uniform(0.05, 0.5, N // 5)  # some below delta: the projection (47) acts
    return dict(q=q, q_r=q_r, a_hat=a_hat, u_r=u_r, gains=gains, phys=phys,
                g={k: gains[:, i] for i, k in enumerate(scheduled.GAINS)}, e=paper.errors(q, q_r[:, :3]),
                sigma=q_r[:, 3])


def test_design_names_are_the_oracles(gen):
    assert gen.DESIGN_NAMES == scheduled.GAINS
    assert gen.REF_NAMES[:2] == ("v_r", "w_r")
    assert gen.STATE_NAMES[7:11] == ("x_r", "y_r", "phi_r", "sigma")


def test_nu_c(gen, pts):
    P = pts
    rtol_close(gen.nu_c(P["q"], P["q_r"], P["a_hat"], P["u_r"], P["gains"]),
               scheduled.nu_c(P["e"], P["sigma"], P["a_hat"], P["u_r"], P["g"]), rtol=1e-10)


def test_a_hat_dot(gen, pts):
    P = pts
    got = gen.a_hat_dot(P["q"], P["q_r"], P["a_hat"], P["u_r"], P["gains"])
    rtol_close(got, scheduled.a_hat_dot(P["e"], P["sigma"], P["a_hat"], P["u_r"], P["g"]), rtol=1e-10)


def test_the_turn_rate_filter(gen, pts):
    P = pts
    got = np.asarray(gen.reference_rhs(P["q_r"], P["u_r"], P["gains"]))
    rtol_close(got[:, 3], scheduled.sigma_dot(P["sigma"], P["u_r"], P["g"]))


def test_V1(gen, pts):
    P = pts
    got = gen.V1(P["q"], P["q_r"], P["a_hat"], P["phys"], P["gains"])[:, 0]
    rtol_close(got, scheduled.V1(P["e"], P["sigma"], P["a_hat"], P["phys"][:, 0], P["phys"][:, 2], P["g"]))


def test_where_the_reference_never_turned_it_is_the_papers_law(gen, pts):
    """sigma = 0 and w_r = 0 (so sigma stays 0): nu_c, the estimate laws and V1 equal the paper's
    generated ones (eqs. 41, 46-47, 44)."""
    P = pts
    fukao = nhcodegen.load("diffdrive", gen.backend)
    q_r0 = P["q_r"].copy()
    q_r0[:, 3] = 0.0
    u_r = P["u_r"].copy()
    u_r[:, 1] = 0.0
    cols = [scheduled.GAINS.index(n) for n in fukao.DESIGN_NAMES]
    g_paper = P["gains"][:, cols]
    rtol_close(gen.nu_c(P["q"], q_r0, P["a_hat"], u_r, P["gains"]),
               fukao.nu_c(P["q"], P["q_r"][:, :3], P["a_hat"], u_r, g_paper))
    rtol_close(gen.a_hat_dot(P["q"], q_r0, P["a_hat"], u_r, P["gains"]),
               fukao.a_hat_dot(P["q"], P["q_r"][:, :3], P["a_hat"], u_r, g_paper))
    assert np.all(np.asarray(gen.reference_rhs(q_r0, u_r, P["gains"]))[:, 3] == 0.0)
    rtol_close(gen.V1(P["q"], q_r0, P["a_hat"], P["phys"], P["gains"]),
               fukao.V1(P["q"], P["q_r"][:, :3], P["a_hat"], P["phys"], g_paper))


def test_kinematic_V1_dot_is_minus_W_by_central_differences(pts):
    """The design's claim, independently of the toolchain: V1 along the kinematic flow (36) with the
    oracle's nu_c, estimate laws and filter decreases at the rate W >= 0 (v_r >= 0, a2_hat > delta)."""
    P = pts
    b, r = P["phys"][:, 0], P["phys"][:, 2]
    e, s, a_hat, u_r, g = P["e"], P["sigma"], P["a_hat"], P["u_r"], P["g"]
    keep = (a_hat[:, 1] > g["delta"]) & (np.abs(e[:, 2] + 2 * np.arctan(g["K4"] * s * e[:, 1])) < 2.5)
    e, s, a_hat, u_r, b, r = e[keep], s[keep], a_hat[keep], u_r[keep], b[keep], r[keep]
    g = {k: v[keep] for k, v in g.items()}
    assert keep.sum() > N // 3
    e_dot = curved.kinematic_e_dot(e, scheduled.nu_c(e, s, a_hat, u_r, g), u_r, b, r)
    a_dot = scheduled.a_hat_dot(e, s, a_hat, u_r, g)
    s_dot = scheduled.sigma_dot(s, u_r, g)
    h = 1e-6
    V1p = scheduled.V1(e + h * e_dot, s + h * s_dot, a_hat + h * a_dot, b, r, g)
    V1m = scheduled.V1(e - h * e_dot, s - h * s_dot, a_hat - h * a_dot, b, r, g)
    V1_dot = (V1p - V1m) / (2 * h)
    W = scheduled.W(e, s, u_r, g)
    assert np.all(W >= 0)
    assert np.abs(V1_dot + W).max() <= 1e-6 * (1 + np.abs(W).max())


def _simulate(name):
    return nhcodegen.simulate(name, backend="c", method="rk4")


def test_circle_errors_below_1e_3_within_60_s_and_V2_non_increasing():
    res = _simulate("scheduled_circle")
    t, e, V2 = res.t, res.e, res.V2
    assert res.scenario.controller == "scheduled"
    ref = res.scenario.reference(t)
    assert ref[:, 0].min() >= 0.4 and abs(ref[:, 1]).min() > 0.1  # v_r >= v_min > 0; w_r away from zero
    above = np.flatnonzero(np.abs(e).max(axis=1) > 1e-3)
    assert above.size and t[above[-1]] < 60.0 - 5.0  # below 1e-3 from some time before 55 s on
    assert np.abs(e[-1]).max() < 1e-3
    assert np.diff(V2).max() <= 1e-10 * V2[0]


def _rms(res, lo, hi):
    sel = (res.t >= lo) & (res.t <= hi)
    return np.sqrt(np.mean(res.e[sel] ** 2, axis=0))


def test_on_the_papers_reference_no_worse_than_the_paper_on_the_straight_segments():
    """Identical on [0, 25] s (the reference has not turned: the paper's law), better in every error on
    [35, 60] s; and V2 non-increasing."""
    new, old = _simulate("scheduled_fukao2000"), _simulate("fukao2000")
    assert np.array_equal(new.t, old.t)
    np.testing.assert_allclose(_rms(new, 0, 25), _rms(old, 0, 25), rtol=1e-9)
    first = new.t <= 25
    np.testing.assert_allclose(new.e[first], old.e[first], rtol=0, atol=1e-9)
    assert np.all(_rms(new, 35, 60) < _rms(old, 35, 60))
    assert np.all(new.state("sigma")[first] == 0.0) and new.state("sigma").max() > 0.9  # on during the S-curve
    assert np.diff(new.V2).max() <= 1e-10 * new.V2[0]


@pytest.mark.parametrize("sigma", [-0.1, 1.5])
def test_a_filter_start_outside_its_domain_is_refused(sigma, tmp_path):
    """W >= 0 needs sigma in [0, 1] (declared in the controller's domains): a scenario starting outside
    is refused with one line naming the key."""
    src = Path(nhcodegen.__file__).parent / "scenarios" / "scheduled_circle.toml"
    bad = tmp_path / "bad.toml"
    bad.write_text(re.sub(r"(?m)^sigma = .*$", f"sigma = {sigma}", src.read_text()))
    with pytest.raises(ScenarioError, match=r"key 'initial.sigma' = \S+ must be in \[0.0, 1.0\]"):
        nhcodegen.simulate(str(bad), backend="c")
