"""V2 of eq. (17) along a fixed-step RK4 run of a closed_loop_rhs (CasADi functions of a spec), the
series the mutation tests check for monotonicity: it rises once a cancellation of Theorem III.1 is broken."""

from __future__ import annotations

import numpy as np


def rk4_V2(rhs, V2, x0, reference, params, t_end: float, dt: float) -> np.ndarray:
    """V2 after each of the round(t_end / dt) RK4 steps; ``reference(t)`` gives u_r, u_r_dot at t (the
    value at a step's end is reused at the next step's start: the same float t). ``reference`` is called
    once, with every t the loop reaches (accumulated as the loop adds dt) and every midpoint."""
    n = round(t_end / dt)
    ends = [0.0]
    for _ in range(n):
        ends.append(ends[-1] + dt)
    ts = np.empty(2 * n + 1)
    ts[0::2] = ends
    ts[1::2] = [t + dt / 2 for t in ends[:-1]]
    R = np.asarray(reference(ts), dtype=float)
    if R.ndim == 1:  # a constant reference: one row for every t
        R = np.broadcast_to(R, (len(ts), R.size))
    x, out = np.array(x0, float), []
    for k in range(n):
        r0, r1, r2 = R[2 * k], R[2 * k + 1], R[2 * k + 2]
        k1 = np.array(rhs(x, r0, params)).ravel()
        k2 = np.array(rhs(x + dt / 2 * k1, r1, params)).ravel()
        k3 = np.array(rhs(x + dt / 2 * k2, r1, params)).ravel()
        k4 = np.array(rhs(x + dt * k3, r2, params)).ravel()
        x = x + dt / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
        out.append(float(V2(x, r2, params)))
    return np.array(out)
