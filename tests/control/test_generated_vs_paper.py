"""Every generated function of the two-wheeled robot against the paper's hand-written equations.

Hundreds of random points, scalar and batch calls, Python and C backends, to 1e-12 relative.
"""

import numpy as np
import paper
import pytest
from conftest import rtol_close

import nhcodegen

N = 300


@pytest.fixture(scope="module", params=["python", "c"])
def gen(request):
    return nhcodegen.load("diffdrive", request.param)


@pytest.fixture(scope="module")
def pts():
    rng = np.random.default_rng(2000)
    q = rng.uniform(-3, 3, (N, 5))
    q_r = q[:, :3] + rng.uniform(-1, 1, (N, 3))
    a_hat = rng.uniform(0.1, 8, (N, 2))
    a_hat[: N // 3, 1] = rng.uniform(0.0, 0.5, N // 3)  # projection (47) active: a2_hat <= delta = 0.5
    g = dict(zip(paper.GAINS, [5.0, 5.0, 5.0, 5.0, 5.0, 5.0, 5.0, 5.0, 0.5], strict=True))
    gains = rng.uniform(0.5, 6, (N, 9))
    gains[:, 8] = 0.5
    return dict(
        q=q, q_dot=rng.uniform(-2, 2, (N, 5)), nu=rng.uniform(-4, 4, (N, 2)), q_r=q_r, a_hat=a_hat,
        theta_hat=rng.uniform(0, 1, (N, 4)), p_hat=rng.uniform(-1, 1, (N, 3)), u_r=rng.uniform(-1, 1, (N, 2)),
        u_r_dot=rng.uniform(-1, 1, (N, 2)), g=g, gains=gains,
        gd={k: gains[:, i] for i, k in enumerate(paper.GAINS)},
        phys=np.array([0.75, 0.3, 0.15, 30.0, 1.0, 15.625, 0.005, 0.0025]),
    )


def both(fn, *args):
    """Batch call, plus a scalar call of every 10th row, stacked to compare."""
    batch = fn(*args)
    rows = range(0, N, 10)
    single = np.array([fn(*[a[k] if np.ndim(a) == 2 else a for a in args]) for k in rows])
    rtol_close(single, batch[list(rows)], 1e-15)
    return batch


def test_nu_c_eq41(gen, pts):
    P = pts
    got = both(gen.nu_c, P["q"], P["q_r"], P["a_hat"], P["u_r"], P["gains"])
    e = paper.errors(P["q"], P["q_r"])
    v_f, w_f = paper.vf_wf(e, P["u_r"][:, 0], P["u_r"][:, 1], P["gd"]["K1"], P["gd"]["K2"], P["gd"]["K3"])
    rtol_close(got, paper.nu_c(P["a_hat"], v_f, w_f))


def test_errors_eq34(gen, pts):
    rtol_close(both(gen.errors, pts["q"], pts["q_r"], pts["gains"]), paper.errors(pts["q"], pts["q_r"]))


def test_a_hat_dot_eq46_47_projection_active_and_inactive(gen, pts):
    P = pts
    got = both(gen.a_hat_dot, P["q"], P["q_r"], P["a_hat"], P["u_r"], P["gains"])
    e = paper.errors(P["q"], P["q_r"])
    v_f, w_f = paper.vf_wf(e, P["u_r"][:, 0], P["u_r"][:, 1], P["gd"]["K1"], P["gd"]["K2"], P["gd"]["K3"])
    want = paper.a_hat_dot(e, v_f, w_f, P["a_hat"], P["gd"])
    rtol_close(got, want)
    active = P["a_hat"][:, 1] <= 0.5
    assert 50 < active.sum() < N - 50  # both branches of (47) are exercised
    f0 = P["gd"]["gamma2"] * w_f * np.sin(e[:, 2]) / P["gd"]["K2"]
    assert np.all(got[active, 1] - f0[active] > 0)  # f of (47) adds a positive push
    rtol_close(got[~active, 1], f0[~active])  # f = 0 above delta


def test_dV1_dq(gen, pts):
    P = pts
    got = both(gen.dV1_dq, P["q"], P["q_r"], P["gains"])
    rtol_close(got, paper.dV1_dq(P["q"], paper.errors(P["q"], P["q_r"]), P["gd"]["K2"]))


def test_nu_c_dot_chain_rule(gen, pts):
    P = pts
    got = both(gen.nu_c_dot, P["q"], P["q_dot"], P["q_r"], P["a_hat"], P["u_r"], P["u_r_dot"], P["gains"])
    rtol_close(got, paper.nu_c_dot(P["q"], P["q_dot"], P["q_r"], P["a_hat"], P["u_r"], P["u_r_dot"], P["gd"]))


def test_tau_eq52(gen, pts):
    P = pts
    args = (P["q"], P["q_dot"], P["nu"], P["q_r"], P["a_hat"], P["theta_hat"], P["p_hat"], P["u_r"], P["u_r_dot"])
    got = both(gen.tau, *args, P["gains"])
    rtol_close(got, paper.tau(*args, P["gd"]))


def test_p_hat_dot_eq53(gen, pts):
    P = pts
    args = (P["q"], P["q_dot"], P["nu"], P["q_r"], P["a_hat"], P["u_r"], P["u_r_dot"])
    rtol_close(both(gen.p_hat_dot, *args, P["gains"]), paper.p_hat_dot(*args, P["gd"]))


def test_theta_hat_dot_eq54_55(gen, pts):
    P = pts
    args = (P["q"], P["nu"], P["q_r"], P["a_hat"], P["u_r"])
    rtol_close(both(gen.theta_hat_dot, *args, P["gains"]), paper.theta_hat_dot(*args, P["gd"]))


def test_plant_objects_eq28_29(gen, pts):
    P = pts
    phys = P["phys"]
    b, d, r, m_c = phys[:4]
    rtol_close(both(gen.S, P["q"], phys), paper.S(P["q"][:, 2], b, r))
    rtol_close(gen.M_bar(P["q"][0], phys), paper.M_bar(*phys))
    rtol_close(both(gen.V_bar, P["q"], P["q_dot"], phys), paper.V_bar(P["q_dot"][:, 2], b, d, r, m_c))
    rtol_close(gen.B_bar(P["q"][0], phys), np.eye(2))
    rtol_close(gen.p_true(phys), paper.p_true(*phys))


def test_regressor_eq52(gen, pts):
    P = pts
    nu_dot = P["u_r_dot"]
    got = both(gen.regressor, P["q"], P["q_dot"], P["nu"], nu_dot, P["gains"])
    rtol_close(got, paper.Y_c(P["q_dot"][:, 2], P["nu"], nu_dot))


def test_closed_loop_rhs_assembles_the_pieces(gen, pts):
    """closed_loop_rhs against a numpy assembly of the hand-written laws (plant solved with numpy)."""
    P = pts
    phys = P["phys"]
    b, d, r, m_c = phys[:4]
    q, nu = P["q"], P["nu"]
    x = np.concatenate([q, nu, P["q_r"], P["a_hat"], P["theta_hat"], P["p_hat"]], axis=1)
    ref = np.concatenate([P["u_r"], P["u_r_dot"]], axis=1)
    params = np.concatenate([np.broadcast_to(phys, (N, 8)), P["gains"]], axis=1)
    got = both(gen.closed_loop_rhs, x, ref, params)
    S = paper.S(q[:, 2], b, r)
    q_dot = np.einsum("nij,nj->ni", S, nu)
    tau = paper.tau(q, q_dot, nu, P["q_r"], P["a_hat"], P["theta_hat"], P["p_hat"], P["u_r"], P["u_r_dot"], P["gd"])
    rhs = tau - np.einsum("nij,nj->ni", paper.V_bar(q_dot[:, 2], b, d, r, m_c), nu)
    nu_dot = np.linalg.solve(paper.M_bar(*phys), rhs.T).T
    phi_r, v_r = P["q_r"][:, 2], P["u_r"][:, 0]
    q_r_dot = np.stack([v_r * np.cos(phi_r), v_r * np.sin(phi_r), P["u_r"][:, 1]], -1)
    e = paper.errors(q, P["q_r"])
    v_f, w_f = paper.vf_wf(e, P["u_r"][:, 0], P["u_r"][:, 1], P["gd"]["K1"], P["gd"]["K2"], P["gd"]["K3"])
    want = np.concatenate([
        q_dot, nu_dot, q_r_dot, paper.a_hat_dot(e, v_f, w_f, P["a_hat"], P["gd"]),
        paper.theta_hat_dot(q, nu, P["q_r"], P["a_hat"], P["u_r"], P["gd"]),
        paper.p_hat_dot(q, q_dot, nu, P["q_r"], P["a_hat"], P["u_r"], P["u_r_dot"], P["gd"]),
    ], axis=1)
    rtol_close(got, want, 1e-11)
