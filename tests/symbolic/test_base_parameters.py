"""Base parameters (issue 20): p is minimal over the motions the robot can make.

For every shipped robot and for descriptions written fresh where known parameters multiply unknown ones
(tests/fresh_robots.py), the rank of Y stacked along motions equals len(p), and Y p reproduces the
reduced dynamics M_bar nu_dot + V_bar nu computed body by body in plain numpy (tests/two_wheeled.py),
so folding columns together lost nothing."""

from __future__ import annotations

import json
import sys

import fresh_robots
import numpy as np
import pytest
import sympy as sp
import two_wheeled
from conftest import ROBOTS, ROOT

from nhcodegen.symbolic import base_parameters as bp
from nhcodegen.symbolic.derivation import derive, to_dict, to_markdown
from nhcodegen.symbolic.linear import linear_form

sys.path.insert(0, str(ROOT / "derive"))


def _numeric(D, expr):
    r = D.robot
    vals = {k: sp.Float(v) for k, v in r.parameters.items()}
    return sp.lambdify([[*r.q.q, *r.q.dq, *r.nu, *r.nu_dot]], sp.Matrix(expr).xreplace(vals), "numpy")


def _Yp(D, pts):
    fY = _numeric(D, D.Y)
    p = np.array([float(e.xreplace(D.robot.parameters)) for e in D.p.values()])
    return np.array([np.asarray(fY(x), float) @ p for x in pts])


def _points(D, n=12, seed=3):
    return bp.motion_samples(D.robot, D.S, n, seed)


@pytest.fixture(scope="module")
def shipped(results):
    """The derivation of every shipped robot (the session's, conftest.results): expanded, except the
    bicycle's, which is factored and has no unknown parameter (p and Y empty)."""
    out = {name: results[name].derivation for name in ROBOTS}
    assert all(D.factored is None or not D.p for D in out.values())
    return out


@pytest.mark.parametrize("name", ROBOTS)
def test_rank_along_motions_is_len_p_for_every_shipped_robot(shipped, name):
    D = shipped[name]
    rank, dependent = bp.rank_along_motions(D.robot, D.S, D.Y, n_points=64, seed=99)
    assert rank == len(D.p) == D.regressor.rank and not dependent


def test_tractor_trailer_has_seven_base_parameters(shipped):
    D = shipped["tractor_trailer"]
    assert len(D.p) == 7
    # linear_form alone gives 9 (distinct monomials of the unknowns); two columns were folded
    assert len(D.regressor.folded) == 2


def _oracle(phys_list, q, q_dot, nu, nu_dot):
    """sum over body sets of M_bar nu_dot + V_bar nu (tests/two_wheeled.py), summed since it is linear."""
    out = 0
    for phys in phys_list:
        M, V = two_wheeled.M_V_bar(q, q_dot, phys)
        out = out + np.einsum("nij,nj->ni", M, nu_dot) + np.einsum("nij,nj->ni", V, nu)
    return out


def _split(D, pts):
    r = D.robot
    n = len(r.q.q)
    X = np.array(pts)
    return X[:, :n], X[:, n:2 * n], X[:, 2 * n:2 * n + 2], X[:, 2 * n + 2:]


def test_tractor_trailer_Yp_is_the_reduced_dynamics(shipped):
    D = shipped["tractor_trailer"]
    pts = _points(D)
    P = {str(k): v for k, v in D.robot.parameters.items()}
    np.testing.assert_allclose(_Yp(D, pts), _oracle([P], *_split(D, pts)), rtol=1e-9, atol=1e-9)


def test_payload_at_unknown_offset_on_known_geometry():
    D = derive(fresh_robots.payload_robot(), factor=False)
    # the monomials of the unknowns alone: 7 entries; along motions only 4 can be told apart
    r = D.robot
    E = D.M_bar * sp.Matrix(r.nu_dot) + D.V_bar * sp.Matrix(r.nu) + D.G_bar
    signals = set(r.q.q) | set(r.q.dq) | set(r.nu) | set(r.nu_dot) | set(r.known)
    assert len(linear_form(E, r.unknown, signals, model="payload", what="E").p) == 7
    assert len(D.p) == D.regressor.rank == 4
    P = {str(k): v for k, v in r.parameters.items()}
    chassis = {**P, "d_x": P["d"], "d_y": 0.0}
    payload = {"b": P["b"], "r": P["r"], "m_c": P["m_p"], "d_x": P["d_x"], "d_y": P["d_y"], "m_w": 0.0, "I_c": 0.0,
               "I_w": 0.0, "I_m": 0.0}
    pts = _points(D)
    np.testing.assert_allclose(_Yp(D, pts), _oracle([chassis, payload], *_split(D, pts)), rtol=1e-9, atol=1e-9)


def test_trailer_on_a_known_hitch():
    D = derive(fresh_robots.hitched_robot(), factor=False)
    assert len(D.p) == D.regressor.rank
    rank, _ = bp.rank_along_motions(D.robot, D.S, D.Y, n_points=80, seed=5)
    assert rank == len(D.p)
    P = {str(k): v for k, v in D.robot.parameters.items()}
    P.update(m_w=0.0, I_m=0.0)
    pts = _points(D)
    np.testing.assert_allclose(_Yp(D, pts), _oracle([P], *_split(D, pts)), rtol=1e-9, atol=1e-9)
    # the known-hitch relations are exact for any h, L: no known parameter is left in a denominator of p
    for e in D.p.values():
        assert not sp.fraction(sp.together(e))[1].free_symbols & set(D.robot.known)


def test_exact_confirmation_refuses_a_numerical_coincidence():
    """A column equal to another only at the known parameters' values (c h = 1 at h = 1) is not folded."""
    x, xd, h = sp.symbols("x x_dot h")
    robot = type("R", (), {"known": (h,), "parameters": {h: 1.0}})()
    Y = sp.Matrix([[xd * sp.cos(x), h * xd * sp.cos(x), xd * sp.cos(x) + (h - 1) * xd**2]])
    assert bp._exact_combination(robot, Y, [0], 1) == {0: h}
    assert bp._exact_combination(robot, Y, [0], 2) is None  # equal at h = 1 only


def test_derivation_states_the_rank(shipped):
    D = shipped["tractor_trailer"]
    assert to_dict(D)["rank"] == 7
    assert "rank of Y stacked along motions (q_dot = S nu, random points): 7 = len(p) = 7" in to_markdown(D)
    assert json.loads(json.dumps(to_dict(D)))["p"].keys() == D.p.keys()


def test_a_dependence_through_the_sine_of_a_sum_of_angles_is_confirmed():
    """A trailer's heading phi + beta: sin(phi + beta) is an opaque atom of the trig normal form, so a
    column written with it and one written with sin(phi) cos(beta) + cos(phi) sin(beta) only agree once
    it is expanded (the URDF trailer of tests/model/test_urdf.py was refused before)."""
    phi, beta, xd, h = sp.symbols("phi beta x_dot h")
    robot = type("R", (), {"known": (h,), "parameters": {h: 0.5}})()
    Y = sp.Matrix([[xd * (sp.sin(phi) * sp.cos(beta) + sp.cos(phi) * sp.sin(beta)) + xd * sp.cos(phi) ** 2,
                    h * xd * sp.sin(phi + beta) + h * xd * (1 - sp.sin(phi) ** 2),
                    xd * sp.sin(phi + beta) + h * xd]])
    assert bp._exact_combination(robot, Y, [0], 1) == {0: h}
    assert bp._exact_combination(robot, Y, [0], 2) is None  # sin(phi + beta) + h is no multiple of column 1


def _offset_mass(h: float):
    """A cart (x, y, th; forward speed and turn rate) with an unknown mass on its axle, an unknown point mass
    m2 at a known distance h ahead and an unknown yaw inertia J: at h != 0 the term m2 h th_dot v of V_bar
    tells m2 apart (3 base parameters); at h = 0 it vanishes and m2 is a mass on the axle."""
    from nhcodegen.model import Coordinates, Robot

    q = Coordinates("X Y th")
    X, Y, th = q.q
    Xd, Yd, thd = q.dq
    mass, m2, J, hh = sp.symbols("mass m2 J h")
    c, s = sp.cos(th), sp.sin(th)
    S = sp.Matrix([[c, 0], [s, 0], [0, 1]])
    T = mass / 2 * (Xd**2 + Yd**2) + m2 / 2 * ((Xd - hh * s * thd)**2 + (Yd + hh * c * thd)**2) + J / 2 * thd**2
    return Robot(name="offset_mass", q=q, pose=(X, Y, th), A=sp.Matrix([[s, -c, 0]]), T=T, U=0, B=S,
                 parameters={mass: 12.0, m2: 3.0, J: 0.8, hh: h}, unknown=[mass, m2, J], S=S,
                 nu_names=("v", "w"), input_names=("push", "twist"))


def test_a_known_parameter_at_zero_that_removes_a_term_is_named():
    from nhcodegen.errors import ModelError

    assert len(derive(_offset_mass(0.4), factor=False).p) == 3
    with pytest.raises(ModelError, match=r"rank 2 along motions .* for 3 parameters: p2 cannot be told apart from the "
                                         r"others by any motion, at the known value\(s\) h = 0 \(at other values every "
                                         r"entry is told apart\): write the description with that term left out"):
        derive(_offset_mass(0.0), factor=False)
