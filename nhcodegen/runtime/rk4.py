"""The classical fourth-order Runge-Kutta step, written once for every Python loop of the runtime.

The simulation's RK4 (the reference sampled at the half steps), the model plant between samples, the
digital controller's states over a sampling period and the delay predictor all take this step; the C
loops take the same step from templates/c/rk4.j2. Same formula, same order of operations: a run in
Python and in C agree to rounding.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import numpy as np


def rk4_step(f: Callable[[np.ndarray, Any], np.ndarray], x: np.ndarray, h: float,
             u_start: Any, u_mid: Any, u_end: Any) -> np.ndarray:
    """x(t + h) for x_dot = f(x, u) by one classical RK4 step: u at the start, the middle and the end
    of the step (the same u three times for an input held over the step; a time offset 0, h/2, h for
    a right-hand side of time)."""
    k1 = f(x, u_start)
    k2 = f(x + h / 2 * k1, u_mid)
    k3 = f(x + h / 2 * k2, u_mid)
    k4 = f(x + h * k3, u_end)
    return x + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
