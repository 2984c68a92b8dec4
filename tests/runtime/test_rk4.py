"""The one Python RK4 step (nhcodegen.runtime.rk4) against what the classical method must give."""

from __future__ import annotations

import numpy as np

from nhcodegen.runtime.rk4 import rk4_step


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
