"""V2 of eq. (17) along a fixed-step RK4 run of a closed_loop_rhs (CasADi functions of a spec), the
series the mutation tests check for monotonicity: it rises once a cancellation of Theorem III.1 is broken."""

from __future__ import annotations

import numpy as np

from nhcodegen.runtime.simulation.reference import half_step_samples


def rk4_V2(rhs, V2, x0, reference, params, t_end: float, dt: float) -> np.ndarray:
    """V2 after each of the round(t_end / dt) RK4 steps; ``reference(t)`` gives u_r, u_r_dot at t,
    evaluated once at every half step (half_step_samples, as the runtime's RK4 loops take it)."""
    n = round(t_end / dt)
    R = half_step_samples(reference, 0.0, dt, n)
    if R.ndim == 1:  # a constant reference: one row for every t
        R = np.broadcast_to(R, (2 * n + 1, R.size))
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
