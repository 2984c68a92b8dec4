"""A necessary condition of a sampled-data run, checked before it starts: the velocity loop of the
torque law (eq. 13) under a zero-order hold.

Theorem III.1's law feeds the velocity error z = nu - nu_c back through k_d: to first order near a
state, M_bar z' = -K z with K = -B_bar d(tau)/d(nu) (k_d I for the law as derived: B_bar tau = ... -
k_d z). Held over a control period T and sent m = ceil(D / T) periods late (no delay, or the predictor:
m = 0), the error of sample k + 1 is z_k - T M_bar^-1 K z_(k-m). For every eigenvalue a of
T M_bar^-1 K the roots of s^(m+1) - s^m + a must then lie inside the unit circle (for real a: 0 < a < 2
without delay, a < 1 one period late, a < 2 sin(pi / (2 (2 m + 1))) in general). The continuous-time
loop is stable for any k_d; the sampled one is not once T k_d / lambda_min(M_bar) reaches 2, which a
light robot (a small M_bar) meets at ordinary rates. The condition says nothing of the slower
kinematic loop: it is necessary, not sufficient. d(tau)/d(nu) is taken by central differences of the
generated tau at the run's start (q_dot as the controller estimates it from nu, Ŝ(q) nu)."""

from __future__ import annotations

import math

import numpy as np


def velocity_loop(model, ctl, physical: np.ndarray, q, nu, reference, period: float, delay: float,
                  compensate: bool) -> dict:
    """The check of the module doc at the state (q, nu) and the controller ``ctl``'s (a DigitalController)
    own state at t = 0, with the true parameters ``physical`` (PHYSICAL_NAMES order). Returns
    ``{"gain": largest |a|, "delay_periods": m, "bound": the bound on a real a for that m, "holds": bool,
    "rate_needed": the rate in Hz above which the loop would hold without delay}``."""
    q, nu = np.asarray(q, dtype=float), np.asarray(nu, dtype=float)
    q_r, a_hat, theta_hat, p_hat = ctl._parts(ctl.x_c)
    u_r, u_r_dot = ctl._ref(reference, 0.0)

    def tau(v):
        q_dot = np.asarray(ctl.q_dot_hat(q, v, theta_hat), dtype=float).ravel()
        return np.asarray(model.tau(q, q_dot, v, q_r, a_hat, theta_hat, p_hat, u_r, u_r_dot, ctl.design),
                          dtype=float).ravel()

    n = nu.size
    J = np.empty((len(model.TAU_NAMES), n))
    for j in range(n):
        h = 1e-6 * max(1.0, abs(nu[j]))
        e = np.zeros(n)
        e[j] = h
        J[:, j] = (tau(nu + e) - tau(nu - e)) / (2 * h)
    M = np.asarray(model.M_bar(q, physical), dtype=float).reshape(n, n)
    B = np.asarray(model.B_bar(q, physical), dtype=float).reshape(n, -1)
    lam = np.linalg.eigvals(np.linalg.solve(M, -B @ J))
    m = 0 if compensate or delay <= 0 else math.ceil(delay / period - 1e-9)
    holds = bool(np.all(np.isfinite(lam)))
    for a in period * lam:
        roots = np.roots([1.0, -1.0, *([0.0] * max(0, m - 1)), a] if m > 0 else [1.0, a - 1.0])
        holds = holds and bool(np.all(np.abs(roots) < 1.0))
    largest = float(np.max(np.abs(lam))) if lam.size else 0.0
    return {"gain": period * largest, "delay_periods": m, "bound": 2.0 * math.sin(math.pi / (2 * (2 * m + 1))),
            "holds": holds, "rate_needed": largest / 2.0}
