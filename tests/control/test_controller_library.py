"""The controller library (nhcodegen/control/library.py): its laws against the hand-written forms they
replace (derive/diffdrive.py and derive/unicycle.py before the library, written out here), Samson's
law against numpy, the unicycle map of each robot, and its one-line errors."""

from __future__ import annotations

import numpy as np
import pytest
import sympy as sp
from conftest import ROOT

from nhcodegen.control import library
from nhcodegen.errors import ControllerError
from nhcodegen.model import Coordinates, Robot
from nhcodegen.model.description import load_controllers


def _robot(name):
    return load_controllers(ROOT / "derive" / f"{name}.py")[0]


def test_unicycle_maps():
    r, b = sp.symbols("r b")
    assert library.unicycle_map(_robot("diffdrive")).N == sp.Matrix([[1 / r, b / r], [1 / r, -b / r]])
    assert library.unicycle_map(_robot("tractor_trailer")).N == sp.Matrix([[1 / r, b / r], [1 / r, -b / r]])
    um = library.unicycle_map(_robot("unicycle"))
    assert um.N == sp.eye(2) and um.a == (1, 1)
    cart = library.unicycle_map(_robot("cart"))  # left wheel first: a2 = b/r with n_w = (-1, 1)
    rw, bw = sp.symbols("r_wheel_joint b_wheel_joint")
    assert cart.a == (1 / rw, bw / rw) and cart.n == ((1, 1), (-1, 1))


def _hand_written(robot):
    """The laws as derive/diffdrive.py wrote them before the library (eqs. 34-47)."""
    x, y, phi = robot.pose
    c, s = sp.cos(phi), sp.sin(phi)
    x_r, y_r, phi_r, v_r, w_r, a1_hat, a2_hat = sp.symbols("x_r y_r phi_r v_r w_r a1_hat a2_hat")
    K1, K2, K3, gamma1, gamma2, delta, r_n, b_n, r, b = sp.symbols("K1 K2 K3 gamma1 gamma2 delta r_n b_n r b")
    e1, e2, e3 = sp.Matrix([[c, s, 0], [-s, c, 0], [0, 0, 1]]) * sp.Matrix([x_r - x, y_r - y, phi_r - phi])
    v_f = v_r * sp.cos(e3) + K1 * e1
    w_f = w_r + v_r * K2 * e2 + K3 * sp.sin(e3)
    f0 = gamma2 * w_f * sp.sin(e3) / K2
    proj = sp.Piecewise((0, a2_hat > delta), ((1 - a2_hat / delta) ** 2 * (f0**2 + 1), True))
    paper = {"nu_c": sp.Matrix([[a1_hat, a2_hat], [a1_hat, -a2_hat]]) * sp.Matrix([v_f, w_f]),
             "T": sp.Matrix([gamma1 * e1 * v_f, f0 + proj]),
             "V1": (e1**2 + e2**2) / 2 + (1 - sp.cos(e3)) / K2 + (a1_hat - 1 / r) ** 2 / (2 * gamma1 / r)
             + (a2_hat - b / r) ** 2 / (2 * gamma2 * b / r)}
    kanayama = {"nu_c": sp.Matrix([(v_f + b_n * w_f) / r_n, (v_f - b_n * w_f) / r_n]),
                "V1": (e1**2 + e2**2) / 2 + (1 - sp.cos(e3)) / K2}
    return paper, kanayama


def test_the_library_writes_the_laws_derive_diffdrive_wrote():
    robot = _robot("diffdrive")
    paper, kanayama = _hand_written(robot)
    P, K = library.paper(robot), library.kanayama(robot)
    assert (P.nu_c - paper["nu_c"]).applyfunc(sp.simplify) == sp.zeros(2, 1)
    assert (P.T - paper["T"]).applyfunc(sp.simplify) == sp.zeros(2, 1)
    assert sp.simplify(P.V1 - paper["V1"]) == 0
    assert (K.nu_c - kanayama["nu_c"]).applyfunc(sp.simplify) == sp.zeros(2, 1)
    assert sp.simplify(K.V1 - kanayama["V1"]) == 0
    assert {str(k): str(v) for k, v in K.assumes.items()} == {"r_n": "r", "b_n": "b"}
    assert [str(g) for g in K.gains] == ["K1", "K2", "K3", "k_d", "gamma", "lambda_", "r_n", "b_n"]
    assert [str(g) for g in P.gains] == ["K1", "K2", "K3", "k_d", "gamma1", "gamma2", "gamma", "lambda_", "delta"]


def test_samson_against_numpy_and_its_lyapunov_pair(rng):
    """Samson's law on cart (nu = N (v, w), N from the wheels): nu_c and V1_dot = -W along the kinematic
    loop of the unicycle, in numpy."""
    robot = _robot("cart")
    K = library.samson(robot)
    params = {**robot.parameters, **K.gains}
    r, b = params[sp.Symbol("r_wheel_joint")], params[sp.Symbol("b_wheel_joint")]
    syms = [*robot.q.q[:3], *K.q_r, *K.u_r]
    nu_c = sp.lambdify(syms, K.nu_c.xreplace(params), "numpy")
    V1 = sp.lambdify(syms, K.V1.xreplace(params), "numpy")
    k1, k2, k3 = (K.gains[sp.Symbol(n)] for n in ("K1", "K2", "K3"))
    for e3_scale in (1.0, 1e-4, 0.0):  # the Taylor branch of sin(e3)/e3 near 0, and e3 = 0 itself
        x, y, phi, x_r, y_r, phi_r = rng.uniform(-1, 1, 6)
        phi_r = phi + e3_scale * (phi_r - phi)
        v_r, w_r = rng.uniform(0.1, 1.0), rng.uniform(-1, 1)
        c, s = np.cos(phi), np.sin(phi)
        e1, e2, e3 = c * (x_r - x) + s * (y_r - y), -s * (x_r - x) + c * (y_r - y), phi_r - phi
        sinc = np.sinc(e3 / np.pi)
        v, w = v_r * np.cos(e3) + k1 * e1, w_r + k2 * v_r * e2 * sinc + k3 * e3
        want = np.array([(v - b * w) / r, (v + b * w) / r])  # left wheel at +b, right at -b
        got = np.asarray(nu_c(x, y, phi, x_r, y_r, phi_r, v_r, w_r), dtype=float).ravel()
        np.testing.assert_allclose(got, want, rtol=1e-13, atol=1e-13)
        # V1_dot along the unicycle and its reference, by central differences in time
        h = 1e-6

        def V1_at(t, x=x, y=y, phi=phi, x_r=x_r, y_r=y_r, phi_r=phi_r, v=v, w=w, v_r=v_r, w_r=w_r):
            return V1(x + t * v * np.cos(phi), y + t * v * np.sin(phi), phi + t * w, x_r + t * v_r * np.cos(phi_r),
                      y_r + t * v_r * np.sin(phi_r), phi_r + t * w_r, v_r, w_r)

        dV1 = (V1_at(h) - V1_at(-h)) / (2 * h)
        assert dV1 == pytest.approx(-(k1 * e1**2 + k3 / k2 * e3**2), abs=1e-7)


def test_library_errors_are_one_line():
    with pytest.raises(ControllerError, match=r"no controller 'pid' in the library \(paper, kanayama"):
        library.by_name(_robot("diffdrive"), "kanayama,pid")
    q = Coordinates("x y phi")
    phi = q.q[2]
    bare = Robot(name="bare", q=q, A=sp.Matrix([[sp.sin(phi), -sp.cos(phi), 0]]), T=(q.dq[0] ** 2 + q.dq[1] ** 2) / 2
                 + q.dq[2] ** 2 / 2, B=sp.Matrix([[sp.cos(phi), 0], [sp.sin(phi), 0], [0, 1]]), parameters={},
                 S=sp.Matrix([[sp.cos(phi), 0], [sp.sin(phi), 0], [0, 1]]))
    with pytest.raises(ControllerError, match=r"^bare: controller 'kanayama': the robot declares no pose"):
        library.kanayama(bare)
    with pytest.raises(ControllerError, match=r"unknown gain 'K9'"):
        library.kanayama(_robot("unicycle"), gains={"K9": 1.0})
