"""The classical fourth-order Runge-Kutta step, written once for every Python loop of the runtime.

The simulation's RK4 (the reference sampled at the half steps), the digital controller's states over a
sampling period and the delay predictor take this step on numpy arrays; the model plant on the Python
backend takes it on lists of floats (rk4_step_floats: the same operations in the same order, so the
same bits). The C loops, the C backend's plant among them, take the same step from templates/c/rk4.j2.
Same formula, same order of operations: a run in Python and in C agree to rounding.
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


def rk4_step_floats(f: Callable[[list[float], Any], list[float]], x: list[float], h: float,
                    u_start: Any, u_mid: Any, u_end: Any) -> list[float]:
    """rk4_step on a list of floats, ``f`` returning lists: the same formula in the same order of
    operations, so the same bits as rk4_step's numpy arithmetic, without numpy's cost per operation
    on a handful of entries (the Python backend's model plant, through the generated ``.lists`` calls)."""
    hh = h / 2
    k1 = f(x, u_start)
    k2 = f([a + hh * b for a, b in zip(x, k1, strict=True)], u_mid)
    k3 = f([a + hh * b for a, b in zip(x, k2, strict=True)], u_mid)
    k4 = f([a + h * b for a, b in zip(x, k3, strict=True)], u_end)
    h6 = h / 6
    return [a + h6 * (b1 + 2 * b2 + 2 * b3 + b4) for a, b1, b2, b3, b4 in zip(x, k1, k2, k3, k4, strict=True)]
