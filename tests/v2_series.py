"""V2 of eq. (17) along a fixed-step RK4 run of a closed_loop_rhs (CasADi functions of a spec), the
series the mutation tests check for monotonicity: it rises once a cancellation of Theorem III.1 is broken."""

from __future__ import annotations

import casadi as ca
import numpy as np

from nhcodegen.runtime.simulation.reference import half_step_samples


def rk4_V2(rhs, V2, x0, reference, params, t_end: float, dt: float) -> np.ndarray:
    """V2 after each of the round(t_end / dt) RK4 steps; ``reference(t)`` gives u_r, u_r_dot at t,
    evaluated once at every half step (half_step_samples, as the runtime's RK4 loops take it).

    The steps run inside CasADi (one step function, mapaccum over the run): the same arithmetic as an
    RK4 loop in numpy, without a Python call per stage."""
    n = round(t_end / dt)
    if n == 0:
        return np.empty(0)
    R = half_step_samples(reference, 0.0, dt, n)
    if R.ndim == 1:  # a constant reference: one row for every t
        R = np.broadcast_to(R, (2 * n + 1, R.size))
    R = np.asarray(R, dtype=float)
    p = np.asarray(params, dtype=float).ravel()
    x = ca.MX.sym("x", len(np.ravel(x0)))
    r0, r1, r2 = (ca.MX.sym(f"r{i}", R.shape[1]) for i in range(3))
    P = ca.MX.sym("p", p.size)
    k1 = rhs(x, r0, P)
    k2 = rhs(x + dt / 2 * k1, r1, P)
    k3 = rhs(x + dt / 2 * k2, r1, P)
    k4 = rhs(x + dt * k3, r2, P)
    x1 = x + dt / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
    step = ca.Function("step", [x, r0, r1, r2, P], [x1, V2(x1, r2, P)])
    run = step.mapaccum("run", n, [0], [0])  # x accumulates; each step's V2 is a column of the output
    _, v = run(np.array(x0, dtype=float), R[0:-1:2].T, R[1::2].T, R[2::2].T, p)
    return np.array(v, dtype=float).ravel()
