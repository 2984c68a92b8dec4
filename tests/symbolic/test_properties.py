"""Properties every robot in derive/ must have: A S = 0, M_bar SPD, Property 3', Y p = M_bar nu_dot + ..."""

import numpy as np
import pytest
import sympy as sp
from conftest import ROBOTS

from nhcodegen.symbolic.dynamics import time_derivative


def _num(robot, expr, syms, rng, n=40):
    vals = {k: v * rng.uniform(0.7, 1.3) for k, v in robot.parameters.items()}
    e = sp.Matrix(expr).xreplace({k: sp.Float(v) for k, v in vals.items()})
    f = sp.lambdify(list(syms), e, "numpy")
    return [np.array(f(*rng.uniform(-3, 3, len(syms))), dtype=float) for _ in range(n)]


@pytest.mark.parametrize("name", ROBOTS)
def test_A_S_is_zero(results, name):
    D = results[name].derivation
    AS = (D.robot.A * D.S).applyfunc(sp.simplify)
    assert AS == sp.zeros(*AS.shape)


@pytest.mark.parametrize("name", ROBOTS)
def test_M_bar_symmetric_positive_definite(results, name, rng):
    D = results[name].derivation
    assert (D.M_bar - D.M_bar.T).applyfunc(sp.simplify) == sp.zeros(*D.M_bar.shape)
    for M in _num(D.robot, D.M_bar, D.robot.q.q, rng):
        assert np.linalg.eigvalsh(M).min() > 0


@pytest.mark.parametrize("name", ROBOTS)
def test_property_3prime_skew(results, name, rng):
    """dM_bar/dt - 2 V_bar is skew-symmetric (q_dot free), symbolically and at random points."""
    D = results[name].derivation
    r = D.robot
    Md = D.M_bar.applyfunc(lambda e: time_derivative(e, r.q.q, r.q.dq))
    N = Md - 2 * D.V_bar
    assert (N + N.T).applyfunc(sp.simplify) == sp.zeros(*N.shape)
    syms = (*r.q.q, *r.q.dq)
    for a, b in zip(_num(r, Md, syms, np.random.default_rng(2)), _num(r, 2 * D.V_bar, syms, np.random.default_rng(2)),
                    strict=True):
        x = rng.normal(size=a.shape[0])
        # relative to the size of the two terms, which cancel (tan(psi) can be large)
        assert abs(x @ (a - b) @ x) <= 1e-10 * (abs(x @ a @ x) + abs(x @ b @ x) + 1)


@pytest.mark.parametrize("name", ROBOTS)
def test_regressor_times_p(results, name, rng):
    D = results[name].derivation
    r = D.robot
    lhs = D.M_bar * sp.Matrix(r.nu_dot) + D.V_bar * sp.Matrix(r.nu) + D.G_bar
    rhs = D.Y * sp.Matrix(list(D.p.values()))
    syms = (*r.q.q, *r.q.dq, *r.nu, *r.nu_dot)
    for a, b in zip(_num(r, lhs, syms, np.random.default_rng(1)), _num(r, rhs, syms, np.random.default_rng(1)),
                    strict=True):
        np.testing.assert_allclose(a, b, rtol=1e-12, atol=1e-12)
    # Y is free of unknown parameters
    assert not D.Y.free_symbols & set(r.unknown)


@pytest.mark.parametrize("name", ROBOTS)
def test_kinematic_parameterization_rebuilds_S(results, name):
    D = results[name].derivation
    k = D.kinematic
    S = k.S_of(k.theta)
    assert (S - D.S).applyfunc(sp.simplify) == sp.zeros(*S.shape)
    for col in k.sigma0 + tuple(s for sig in k.sigma for s in sig):
        assert not col.free_symbols & set(D.robot.unknown)


def test_incline_has_gravity(results):
    D = results["diffdrive_incline"].derivation
    assert D.G_bar != sp.zeros(2, 1)
    assert len(D.p) == 5
