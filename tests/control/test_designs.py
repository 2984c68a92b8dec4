"""The closed-loop designs beyond the paper's: the unicycle and the two-wheeled robot with Kanayama's
law (known kinematics), the robot with an offset centre of mass and the tractor with a trailer (the
paper's law). For each: its kinematic law and tau (eq. 13) against hand-written numpy versions
(tests/kanayama.py, tests/paper.py, tests/two_wheeled.py) at random points on both backends; V2 of (17)
non-increasing along a run, and a mutated controller (Y_c p_hat dropped from tau) that fails the same
check; the tracking errors going to zero on the straight or circular parts of the shipped scenarios.
"""

from __future__ import annotations

import dataclasses

import kanayama
import numpy as np
import paper
import pytest
import sympy as sp
import two_wheeled
from v2_series import rk4_V2

import nhcodegen
from nhcodegen.runtime.simulation.scenario_schema import load_scenario

N = 200
PAPER_LAW = ("diffdrive_offset", "tractor_trailer")  # the paper's adaptive kinematic controller
DESIGNS = ("unicycle", "diffdrive_kanayama", *PAPER_LAW)


def close(a, b, rtol=1e-11, by_row=False):
    """|a - b| <= rtol max(|b|, 1), entrywise, or relative to each row's largest entry (``by_row``: for
    entries that are sums of large terms cancelling)."""
    a, b = np.asarray(a, float), np.asarray(b, float)
    assert a.shape == b.shape, (a.shape, b.shape)
    scale = np.abs(b).max(axis=-1, keepdims=True) if by_row else np.abs(b)
    err = np.abs(a - b) / np.maximum(scale, 1.0)
    assert err.max() <= rtol, err.max()


def physical(gen) -> dict[str, float]:
    return dict(gen.PHYSICAL_DEFAULTS)


def points(gen, rng):
    """Random inputs of the generated functions, sized by the module's declarations."""
    G = gen.STATE_GROUPS
    n, n_nu = len(G["q"]), len(G["nu"])
    q = rng.uniform(-3, 3, (N, n))
    gains = {k: rng.uniform(0.5, 6.0, N) for k in gen.DESIGN_NAMES}
    phys = physical(gen)
    for k in gen.DESIGN_NAMES:
        if k in phys:  # known physical parameters (h, L): their true values
            gains[k] = np.full(N, phys[k])
    if "delta" in gains:
        gains["delta"] = np.full(N, 0.5)
    if "r_n" in gains:
        gains["r_n"], gains["b_n"] = rng.uniform(0.1, 0.3, N), rng.uniform(0.4, 1.0, N)
    a_hat = rng.uniform(0.1, 8, (N, len(G["a_hat"])))
    if a_hat.shape[1]:
        a_hat[: N // 3, 1] = rng.uniform(0.0, 0.5, N // 3)  # projection (47) active for a third
    return dict(
        q=q, q_dot=rng.uniform(-2, 2, (N, n)), nu=rng.uniform(-4, 4, (N, n_nu)),
        q_r=q[:, :3] + rng.uniform(-1, 1, (N, 3)), a_hat=a_hat,
        theta_hat=rng.uniform(0, 1, (N, len(G["theta_hat"]))), p_hat=rng.uniform(-1, 1, (N, len(G["p_hat"]))),
        u_r=rng.uniform(-1, 1, (N, 2)), u_r_dot=rng.uniform(-1, 1, (N, 2)), g=gains,
        design=np.stack([gains[k] for k in gen.DESIGN_NAMES], -1),
    )


@pytest.fixture(scope="module", params=[(d, b) for d in DESIGNS for b in ("python", "c")],
                ids=lambda p: f"{p[0]}-{p[1]}")
def case(request):
    name, backend = request.param
    gen = nhcodegen.load(name, backend)
    return name, gen, points(gen, np.random.default_rng(len(name)))


# ---- the hand-written kinematic laws ----------------------------------------------------------------

def hand_nu_c(name, P):
    if name in PAPER_LAW:
        e = paper.errors(P["q"], P["q_r"])
        v_f, w_f = paper.vf_wf(e, P["u_r"][:, 0], P["u_r"][:, 1], P["g"]["K1"], P["g"]["K2"], P["g"]["K3"])
        return paper.nu_c(P["a_hat"], v_f, w_f)
    vw = kanayama.vw_c(P["q"], P["q_r"], P["u_r"], P["g"])
    return vw if name == "unicycle" else kanayama.wheel_rates(vw, P["g"])


def hand_nu_c_dot(name, P):
    if name in PAPER_LAW:
        return paper.nu_c_dot(P["q"], P["q_dot"], P["q_r"], P["a_hat"], P["u_r"], P["u_r_dot"], P["g"])
    vwd = kanayama.vw_c_dot(P["q"], P["q_dot"], P["q_r"], P["u_r"], P["u_r_dot"], P["g"])
    return vwd if name == "unicycle" else kanayama.wheel_rates(vwd, P["g"])


def hand_dV1_dq(name, P):
    return kanayama.dV1_dq(P["q"], P["q_r"], P["g"], P["q"].shape[1])  # V1 of (37): the same for all four


def test_nu_c(case):
    name, gen, P = case
    got = gen.nu_c(P["q"], P["q_r"], P["a_hat"], P["u_r"], P["design"])
    close(got, hand_nu_c(name, P))


def test_nu_c_dot(case):
    name, gen, P = case
    got = gen.nu_c_dot(P["q"], P["q_dot"], P["q_r"], P["a_hat"], P["u_r"], P["u_r_dot"], P["design"])
    close(got, hand_nu_c_dot(name, P))


def test_a_hat_dot(case):
    name, gen, P = case
    got = gen.a_hat_dot(P["q"], P["q_r"], P["a_hat"], P["u_r"], P["design"])
    if name not in PAPER_LAW:
        assert np.asarray(got).shape[-1] == 0  # Kanayama's law adapts nothing
        return
    e = paper.errors(P["q"], P["q_r"])
    v_f, w_f = paper.vf_wf(e, P["u_r"][:, 0], P["u_r"][:, 1], P["g"]["K1"], P["g"]["K2"], P["g"]["K3"])
    close(got, paper.a_hat_dot(e, v_f, w_f, P["a_hat"], P["g"]))


def test_dV1_dq(case):
    name, gen, P = case
    close(gen.dV1_dq(P["q"], P["q_r"], P["design"]), hand_dV1_dq(name, P))


# ---- the hand-written dynamics and tau of eq. (13) ---------------------------------------------------

def hand_Y_c(name, gen, P, nu, nu_dot):
    """The regressor at (nu, nu_dot): by hand for the unicycle and the paper's robot; from the bodies
    (tests/two_wheeled.py) for the offset robot and the trailer, over len(p) random true robots."""
    if name == "unicycle":
        z = np.zeros(N)
        return np.stack([np.stack([nu_dot[:, 0], z], -1), np.stack([z, nu_dot[:, 1]], -1)], -2)
    if name == "diffdrive_kanayama":
        return paper.Y_c(P["q_dot"][:, 2], nu, nu_dot)
    rng = np.random.default_rng(5)
    base = physical(gen)
    unknown = [k for k in gen.PHYSICAL_NAMES if k not in gen.DESIGN_NAMES]
    sets = [{**base, **{k: base[k] * rng.uniform(0.5, 1.5) for k in unknown}} for _ in gen.P_NAMES]
    P_mat = np.stack([np.asarray(gen.p_true([s[k] for k in gen.PHYSICAL_NAMES])).ravel() for s in sets], -1)
    return two_wheeled.regressor(P["q"], P["q_dot"], nu, nu_dot, sets, P_mat)


def hand_S_hat(name, gen, P):
    if name == "unicycle":
        c, s = np.cos(P["q"][:, 2]), np.sin(P["q"][:, 2])
        z, o = np.zeros(N), np.ones(N)
        return np.stack([np.stack([c, z], -1), np.stack([s, z], -1), np.stack([z, o], -1)], -2)
    return two_wheeled.S_hat(P["q"], P["theta_hat"], physical(gen))


def test_tau_eq13(case):
    name, gen, P = case
    args = (P["q"], P["q_dot"], P["nu"], P["q_r"], P["a_hat"], P["theta_hat"], P["p_hat"], P["u_r"], P["u_r_dot"])
    got = gen.tau(*args, P["design"])
    nc, ncd = hand_nu_c(name, P), hand_nu_c_dot(name, P)
    Yc = hand_Y_c(name, gen, P, nc, ncd)
    want = two_wheeled.tau(hand_dV1_dq(name, P), hand_S_hat(name, gen, P), P["nu"], nc, Yc, P["p_hat"],
                           P["g"]["k_d"], B_bar=np.eye(2))
    close(got, want, 1e-9)
    if name == "unicycle":  # and the unicycle's own closed form
        close(got, kanayama.unicycle_tau(P["q"], P["q_dot"], P["nu"], P["q_r"], P["p_hat"], P["u_r"], P["u_r_dot"],
                                         P["g"]))


def test_p_hat_and_theta_hat_laws(case):
    """eq. (16) p_hat_dot = -gamma Y_c^T nu_tilde; eq. (15) theta_hat_dot = lambda (dV1/dq sigma_ij) nu_tilde_i."""
    name, gen, P = case
    args = (P["q"], P["q_dot"], P["nu"], P["q_r"], P["a_hat"], P["u_r"], P["u_r_dot"])
    nt = P["nu"] - hand_nu_c(name, P)
    Yc = hand_Y_c(name, gen, P, hand_nu_c(name, P), hand_nu_c_dot(name, P))
    close(gen.p_hat_dot(*args, P["design"]), -P["g"]["gamma"][:, None] * np.einsum("nji,nj->ni", Yc, nt), 1e-10,
          by_row=True)
    got = gen.theta_hat_dot(P["q"], P["nu"], P["q_r"], P["a_hat"], P["u_r"], P["design"])
    if name == "unicycle":
        assert np.asarray(got).shape[-1] == 0
        return
    dV = hand_dV1_dq(name, P)
    lin = dV[:, 0] * np.cos(P["q"][:, 2]) + dV[:, 1] * np.sin(P["q"][:, 2])
    lam = P["g"]["lambda"]
    close(got, np.stack([lam * lin * nt[:, 0], lam * dV[:, 2] * nt[:, 0], lam * lin * nt[:, 1],
                         -lam * dV[:, 2] * nt[:, 1]], -1))


@pytest.mark.parametrize("name", PAPER_LAW)
def test_plant_against_the_bodies(name):
    """S, M_bar, V_bar of the generated plant against tests/two_wheeled.py, at the true parameters."""
    gen = nhcodegen.load(name)
    rng = np.random.default_rng(3)
    n = len(gen.STATE_GROUPS["q"])
    q, q_dot = rng.uniform(-3, 3, (N, n)), rng.uniform(-2, 2, (N, n))
    phys = physical(gen)
    ph = np.array([phys[k] for k in gen.PHYSICAL_NAMES])
    M, V = two_wheeled.M_V_bar(q, q_dot, phys)
    close(gen.S(q, ph), two_wheeled.S(q, phys))
    close(gen.M_bar(q, ph), M)
    close(gen.V_bar(q, q_dot, ph), V)
    assert np.abs(M[:, 0, 1]).min() > 0 and np.abs(V).max() > 0.1
    if name == "diffdrive_offset":  # M_bar's diagonal entries differ: not the paper's [[p1, p2], [p2, p1]]
        close(gen.p_true(ph), two_wheeled.p_offset(**phys))
        assert np.all(np.abs(M[:, 0, 0] - M[:, 1, 1]) > 0.05)


# ---- V2 of (17) along runs, and the mutated controller ------------------------------------------------

SCENARIO = {"unicycle": "unicycle_circle", "diffdrive_kanayama": "kanayama_fukao2000",
            "diffdrive_offset": "diffdrive_offset", "tractor_trailer": "tractor_trailer"}


@pytest.mark.parametrize("name", DESIGNS)
def test_V2_check_fails_when_the_cancellation_is_broken(results, name):
    """The same monotonicity check passes for the design and fails once Y_c p_hat is dropped from tau (13)."""
    from nhcodegen.control.functions import module_spec
    from nhcodegen.spec.to_casadi import casadi_function

    res = results[name]
    C = res.design
    sc = load_scenario(SCENARIO[name])
    rises = []
    for design in (C, dataclasses.replace(C, tau_pre=C.tau_pre - C.Y_c * sp.Matrix(C.p_hat))):
        spec = module_spec(res.derivation, design, module=name)
        rhs = casadi_function(spec.function("closed_loop_rhs"))
        V2 = casadi_function(spec.function("V2"))
        rises.append(np.diff(rk4_V2(rhs, V2, sc.x0(), sc.reference, sc.params(), t_end=4.0, dt=2e-3)).max())
    assert rises[0] <= 1e-10
    assert rises[1] > 1e-5


# ---- the shipped scenarios: V2 never increases, the errors go to zero --------------------------------

# (scenario, a time after which the reference is a straight line or a circle, bound on |e| there)
TRACKING = [
    ("unicycle_circle", 20.0, 1e-3),
    ("kanayama_fukao2000", 50.0, 1e-3),
    ("diffdrive_offset", 50.0, 2e-2),
    ("tractor_trailer", 50.0, 2e-2),
]


@pytest.fixture(scope="module")
def runs():
    out = {}
    for name in [*(s for s, _, _ in TRACKING), "unicycle_figure8"]:
        out[name] = nhcodegen.simulate(name, backend="c")
    return out


@pytest.mark.parametrize("name", [*(s for s, _, _ in TRACKING), "unicycle_figure8"])
def test_V2_non_increasing_along_the_scenario(runs, name):
    res = runs[name]
    V2 = res.V2
    assert V2[-1] < 0.9 * V2[0]  # it really decreases (what remains is mostly the estimates' error)
    assert np.diff(V2).max() <= 1e-10 * V2[0]
    if "a2_hat" in res.state_names:  # the projection (47) never acts: (18) holds strictly
        assert res.state("a2_hat").min() > res.scenario.gains["delta"]


@pytest.mark.parametrize("name,t_from,bound", TRACKING)
def test_errors_go_to_zero(runs, name, t_from, bound):
    res = runs[name]
    late = res.t >= t_from
    e = np.abs(res.e)
    assert e[late].max() < bound, e[late].max(axis=0)
    assert np.all(e[-1] <= e[late][0] + 1e-12)  # and still shrinking
    assert np.all(np.abs(res.e[-1]) < 0.5 * bound)


def test_figure8_errors_shrink_lap_by_lap(runs):
    res = runs["unicycle_figure8"]
    lap1, lap2 = res.t < 30.0, res.t >= 30.0
    rms = [np.sqrt(np.mean(res.e[s] ** 2, axis=0)) for s in (lap1, lap2)]
    assert np.all(rms[1] < 0.1 * rms[0])
    assert np.abs(res.e[res.t >= 50.0]).max() < 2e-2  # slowly shrinking further with the inertia estimate


def test_trailer_angle_stays_bounded_and_aligns(runs):
    """The trailer follows by its own dynamics: the hitch angle stays well below a jackknife and ends aligned."""
    res = runs["tractor_trailer"]
    psi = res.state("phi") - res.state("phi_1")
    assert np.abs(psi).max() < 1.2
    assert abs(psi[-1]) < 1e-2


def test_kanayama_with_known_kinematics_beats_the_adaptive_law_on_the_curve(runs):
    """Known r, b: the S-curve's errors are far smaller than with the paper's adaptive kinematic law."""
    kan = runs["kanayama_fukao2000"]
    fuk = nhcodegen.simulate("fukao2000", backend="c")
    sel = (kan.t >= 25.0) & (kan.t < 35.0)
    rms = [np.sqrt(np.mean(r.e[sel] ** 2, axis=0)) for r in (kan, fuk)]
    assert np.all(rms[0] < 0.2 * rms[1])
