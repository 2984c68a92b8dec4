"""The one Python RK4 step (nhcodegen.runtime.rk4) against what the classical method must give, and its
form on lists of floats against it bit for bit."""

from __future__ import annotations

import numpy as np

from nhcodegen.runtime.rk4 import rk4_step, rk4_step_floats


def test_linear_system_gives_the_fourth_order_taylor_polynomial():
    """For x_dot = A x one step is exactly (I + hA + (hA)^2/2 + (hA)^3/6 + (hA)^4/24) x."""
    A = np.array([[0.0, 1.0], [-4.0, -0.3]])
    x, h = np.array([1.0, -0.5]), 0.07
    hA = h * A
    taylor = np.eye(2) + hA + hA @ hA / 2 + hA @ hA @ hA / 6 + hA @ hA @ hA @ hA / 24
    got = rk4_step(lambda s, u: A @ s, x, h, None, None, None)
    np.testing.assert_allclose(got, taylor @ x, rtol=1e-15, atol=1e-16)


def test_an_input_at_three_points_integrates_by_simpsons_rule():
    """x_dot = u(t): the step is x + h/6 (u_start + 4 u_mid + u_end)."""
    x, h = np.array([0.25]), 0.1
    got = rk4_step(lambda s, u: np.array([u]), x, h, 1.0, 3.0, -2.0)
    np.testing.assert_allclose(got, x + h / 6 * (1.0 + 4 * 3.0 - 2.0), rtol=1e-15)


def test_fourth_order_convergence():
    """Halving h divides the error after a fixed time by about 16 (x_dot = -x sin t, exact exp(cos t - 1))."""
    def error(n: int) -> float:
        h, x = 2.0 / n, np.array([1.0])
        for k in range(n):
            x = rk4_step(lambda s, t: -s * np.sin(t), x, h, k * h, (k + 0.5) * h, (k + 1) * h)
        return abs(x[0] - np.exp(np.cos(2.0) - 1.0))

    ratio = error(20) / error(40)
    assert 14.0 < ratio < 18.0, ratio


def test_the_float_step_is_the_numpy_step_bit_for_bit():
    """rk4_step_floats performs rk4_step's operations in its order: the same bits, on a right-hand side
    with every kind of operation and inputs differing at the three points. The comparison can fail: the
    same step with the final sum reordered gives other bits on some of these states."""
    rng = np.random.default_rng(4)
    W = rng.normal(size=(5, 5))

    def f(s, u):
        s = np.asarray(s)
        return np.sin(W @ s) * u + np.sqrt(1.0 + s * s) / (2.0 + np.cos(s))

    def reordered(x, h, u):
        k1 = f(x, u[0])
        k2 = f(x + h / 2 * k1, u[1])
        k3 = f(x + h / 2 * k2, u[1])
        k4 = f(x + h * k3, u[2])
        return x + h / 6 * (k1 + k4 + 2 * k2 + 2 * k3)

    differ = 0
    for _ in range(50):
        x, h = rng.normal(size=5), float(rng.uniform(1e-4, 0.3))
        u = rng.normal(size=3)
        want = rk4_step(f, x, h, *u)
        got = rk4_step_floats(lambda s, v: f(s, v).tolist(), x.tolist(), h, *u)
        assert all(isinstance(v, float) for v in got)
        assert np.array_equal(np.array(got), want)
        differ += not np.array_equal(reordered(x, h, u), want)
    assert differ > 0
