"""Properties every robot in derive/ must have: A S = 0, M_bar SPD, Property 3', Y p = M_bar nu_dot + ...

Each identity is checked numerically at states the robot can be in (q random, q_dot = S(q) nu), with the
derivation evaluated in CasADi (a factored derivation's definitions bound in order, as the generated
code evaluates them), and symbolically as well where sp.simplify can afford it."""

import casadi as ca
import numpy as np
import pytest
import sympy as sp
from conftest import ROBOTS

from nhcodegen.spec.to_casadi import Converter, bind
from nhcodegen.symbolic import base_parameters as bp
from nhcodegen.symbolic.dynamics import time_derivative

# sp.simplify is exact but its cost grows steeply with the size of what it simplifies: on the bicycle's
# A S it had not finished after 5 minutes. Identities between expressions larger than this (or written
# in a factored derivation's definition symbols) are checked numerically only.
SYMBOLIC_OPS = 4000


def _trig_polynomial_is_zero(e: sp.Expr) -> bool | None:
    """Whether ``e`` is identically zero, decided exactly when it is a rational function of symbols and
    of sin, cos of single symbols (after expand_trig); None for any other expression. With s_a = sin(a),
    c_a = cos(a), the numerator is a polynomial, and it vanishes for every angle exactly when its
    remainder modulo the relations s_a**2 + c_a**2 - 1 (a Groebner basis: one per angle, in disjoint
    variables) is the zero polynomial. On the tractor-trailer's Property 3' this takes 0.5 s where
    sp.simplify takes 5 to 7."""
    e = sp.expand_trig(e)
    angles = set()
    for f in e.atoms(sp.Function):
        if not isinstance(f, (sp.sin, sp.cos)) or not f.args[0].is_Symbol:
            return None
        angles.add(f.args[0])
    order = sorted(angles, key=str)
    s = {a: sp.Dummy(f"s_{a}") for a in order}
    c = {a: sp.Dummy(f"c_{a}") for a in order}
    polynomial = e.xreplace({**{sp.sin(a): s[a] for a in order}, **{sp.cos(a): c[a] for a in order}})
    if polynomial.atoms(sp.Function):  # a function of an angle's sine, say: not a rational function
        return None
    numerator = sp.expand(sp.fraction(sp.together(polynomial))[0])
    if not order or numerator == 0:
        return numerator == 0
    _quotients, remainder = sp.reduced(numerator, [s[a] ** 2 + c[a] ** 2 - 1 for a in order],
                                       *(c[a] for a in order), *(s[a] for a in order))
    return sp.expand(remainder) == 0


def _simplifies_to_zero(D, expr: sp.Matrix) -> bool | None:
    """True/False entry by entry, from _trig_polynomial_is_zero where it decides and sp.simplify where it
    does not; None when ``expr`` is too large to simplify."""
    if D.factored is not None or any(sp.count_ops(e) > SYMBOLIC_OPS for e in expr):
        return None
    for e in expr:
        zero = _trig_polynomial_is_zero(e)
        if zero is None:
            zero = sp.simplify(e) == 0
        if not zero:
            return False
    return True


def test_the_exact_zero_test_decides_trig_polynomials_and_can_fail():
    x, y, m = sp.symbols("x y m", positive=True)
    assert _trig_polynomial_is_zero(m * (sp.sin(x) ** 2 + sp.cos(x) ** 2) / (1 + m) - m / (1 + m)) is True
    assert _trig_polynomial_is_zero(sp.sin(x + y) - sp.sin(x) * sp.cos(y) - sp.cos(x) * sp.sin(y)) is True
    assert _trig_polynomial_is_zero(sp.sin(x) ** 2 - sp.cos(x) ** 2) is False
    assert _trig_polynomial_is_zero(sp.sin(x) * sp.cos(y) - sp.sin(y) * sp.cos(x)) is False
    assert _trig_polynomial_is_zero(sp.tan(x) - sp.sin(x) / sp.cos(x)) is None  # left to sp.simplify
    D = type("D", (), {"factored": None})
    assert _simplifies_to_zero(D, sp.Matrix([sp.tan(x) - sp.sin(x) / sp.cos(x), 0])) is True
    assert _simplifies_to_zero(D, sp.Matrix([0, sp.sin(x) - sp.cos(x)])) is False


def _evaluator(D, mats, scale: float = 1.0, seed: int = 0):
    """x = (q, q_dot, nu, nu_dot) -> [numpy value of each matrix of ``mats``], the parameters at their
    values, each times a random factor in [1 - 0.3 scale, 1 + 0.3 scale] (seeded)."""
    r = D.robot
    rng = np.random.default_rng(seed)
    syms = [*r.q.q, *r.q.dq, *r.nu, *r.nu_dot]
    x = ca.SX.sym("x", len(syms))
    env = {s: x[k] for k, s in enumerate(syms)}
    env.update({k: ca.SX(float(v) * rng.uniform(1 - 0.3 * scale, 1 + 0.3 * scale)) for k, v in r.parameters.items()})
    conv = Converter(env)
    for b in D.factored.definitions if D.factored is not None else ():
        bind(conv, b)
    f = ca.Function("f", [x], [conv.matrix(sp.Matrix(m)) for m in mats])
    return lambda point: [np.array(v, dtype=float) for v in f.call([ca.DM(point)])]


def _states(D, n=24, seed=7):
    """Random states of motion (q, q_dot = S(q) nu, nu, nu_dot), S evaluated with its definitions."""
    r = D.robot
    S = _evaluator(D, [D.S], scale=0.0)
    return bp._motions(r, lambda q: S(np.concatenate([q, np.zeros(len(r.q.dq) + 2 * len(r.nu))]))[0], n, seed)


def _close(a, b, rtol=1e-10):
    assert np.isfinite(a).all() and np.isfinite(b).all()
    assert np.abs(a - b).max() <= rtol * (np.abs(a).max() + np.abs(b).max() + 1)


@pytest.mark.parametrize("name", ROBOTS)
def test_A_S_is_zero(results, name):
    D = results[name].derivation
    r = D.robot
    assert _simplifies_to_zero(D, r.A * D.S) in (True, None)
    f = _evaluator(D, [r.A, D.S], scale=0.0)
    for x in _states(D):
        A, S = f(x)
        assert np.isfinite(S).all()
        assert np.abs(A @ S).max() <= 1e-12 * (np.abs(A).max() * np.abs(S).max() + 1)


@pytest.mark.parametrize("name", ROBOTS)
def test_M_bar_symmetric_positive_definite(results, name):
    D = results[name].derivation
    assert _simplifies_to_zero(D, D.M_bar - D.M_bar.T) in (True, None)
    f = _evaluator(D, [D.M_bar], scale=1.0, seed=1)
    for x in _states(D):
        (M,) = f(x)
        _close(M, M.T, 1e-12)
        assert np.linalg.eigvalsh(M).min() > 0


@pytest.mark.parametrize("name", ROBOTS)
def test_property_3prime_skew(results, name, rng):
    """dM_bar/dt - 2 V_bar is skew-symmetric: symbolically where affordable; numerically along motions,
    dM_bar/dt by central differences of M_bar(q + h q_dot) (independent of the derivation's own rules)."""
    D = results[name].derivation
    r = D.robot
    if D.factored is None:
        Md = D.M_bar.applyfunc(lambda e: time_derivative(e, r.q.q, r.q.dq))
        N = Md - 2 * D.V_bar
        W = N + N.T  # symmetric: its entries on and above the diagonal are all of it
        upper = sp.Matrix([W[i, j] for i in range(W.rows) for j in range(i, W.cols)])
        assert _simplifies_to_zero(D, upper) in (True, None)
    f = _evaluator(D, [D.M_bar, D.V_bar], scale=1.0, seed=2)
    n_q = len(r.q.q)
    h = 1e-6
    for x in _states(D):
        qd = x[n_q:2 * n_q]
        Mp = f(np.concatenate([x[:n_q] + h * qd, x[n_q:]]))[0]
        Mm = f(np.concatenate([x[:n_q] - h * qd, x[n_q:]]))[0]
        Md = (Mp - Mm) / (2 * h)
        N = Md - 2 * f(x)[1]
        v = rng.normal(size=N.shape[0])
        # relative to the size of the two terms, which cancel (tan(psi) can be large)
        assert abs(v @ N @ v) <= 1e-6 * (abs(v @ Md @ v) + abs(v @ (2 * f(x)[1]) @ v) + 1)


@pytest.mark.parametrize("name", ROBOTS)
def test_regressor_times_p(results, name):
    D = results[name].derivation
    r = D.robot
    lhs = D.M_bar * sp.Matrix(r.nu_dot) + D.V_bar * sp.Matrix(r.nu) + D.G_bar
    if not D.p:  # nothing unknown: the whole of the left side is known dynamics, Y has no column
        assert D.Y.cols == 0
        return
    rhs = D.Y * sp.Matrix(list(D.p.values()))
    f = _evaluator(D, [lhs, rhs], scale=1.0, seed=3)
    for x in _states(D):
        a, b = f(x)
        _close(a, b, 1e-11)
    # Y is free of unknown parameters
    assert not D.Y.free_symbols & set(r.unknown)


@pytest.mark.parametrize("name", ROBOTS)
def test_kinematic_parameterization_rebuilds_S(results, name):
    D = results[name].derivation
    k = D.kinematic
    S = k.S_of(k.theta)
    assert _simplifies_to_zero(D, S - D.S) in (True, None)
    f = _evaluator(D, [S, D.S], scale=1.0, seed=4)
    for x in _states(D):
        a, b = f(x)
        _close(a, b, 1e-12)
    for col in k.sigma0 + tuple(s for sig in k.sigma for s in sig):
        assert not col.free_symbols & set(D.robot.unknown)


def test_incline_has_gravity(results):
    D = results["diffdrive_incline"].derivation
    assert D.G_bar != sp.zeros(2, 1)
    assert len(D.p) == 5


def test_a_broken_identity_is_caught(results):
    """The numeric checks can fail: M_bar with one off-diagonal entry perturbed is not symmetric."""
    D = results["diffdrive"].derivation
    M = D.M_bar.copy()
    M[0, 1] += sp.Rational(1, 10**6)
    (Mx,) = _evaluator(D, [M], scale=0.0)(_states(D, n=1)[0])
    with pytest.raises(AssertionError):
        _close(Mx, Mx.T, 1e-12)
