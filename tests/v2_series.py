"""V2 of eq. (17) along a fixed-step RK4 run of a closed_loop_rhs (CasADi functions of a spec), the
series the mutation tests check for monotonicity: it rises once a cancellation of Theorem III.1 is broken."""

from __future__ import annotations

import numpy as np


def rk4_V2(rhs, V2, x0, reference, params, t_end: float, dt: float) -> np.ndarray:
    """V2 after each of the round(t_end / dt) RK4 steps; ``reference(t)`` gives u_r, u_r_dot at t (the
    value at a step's end is reused at the next step's start: the same float t)."""
    x, t, out = np.array(x0, float), 0.0, []
    r0 = reference(t)
    for _ in range(round(t_end / dt)):
        r1, r2 = reference(t + dt / 2), reference(t + dt)
        k1 = np.array(rhs(x, r0, params)).ravel()
        k2 = np.array(rhs(x + dt / 2 * k1, r1, params)).ravel()
        k3 = np.array(rhs(x + dt / 2 * k2, r1, params)).ravel()
        k4 = np.array(rhs(x + dt * k3, r2, params)).ravel()
        x = x + dt / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
        t += dt  # the same float as t + dt above: r2 is the reference at the new t
        out.append(float(V2(x, r2, params)))
        r0 = r2
    return np.array(out)
