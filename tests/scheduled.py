"""The scheduled design (derive/diffdrive.py, controller "scheduled") written by hand in plain numpy.

Independent of the toolchain: nothing here touches sympy or the generated code. Arrays carry a
leading batch axis N; e is the error of eq. (34) (paper.errors) and sigma the reference's turn-rate
filter. The design, from its description:

    sigma_dot = k_sigma (w_r^2/(w_r^2 + omega_0^2) - sigma)
    alpha = -2 atan(K4 sigma e2),  z = e3 - alpha
    w_f = w_r - alpha_e2 v_r sin e3 - alpha_sigma sigma_dot + K2 v_r e2 (cos alpha - sin alpha tan(z/2)) + K3 sin z
    v_f = v_r cos e3 + (sin z/K2) alpha_e2 w_f + K1 e1/(1 + K5 sigma)
    nu_c = (a1_hat v_f + a2_hat w_f, a1_hat v_f - a2_hat w_f)                      eq. (41)
    a1_hat_dot = gamma1 e1 v_f,  a2_hat_dot = f0 + f(a2_hat, f0),  f0 = gamma2 (1 - alpha_e2 e1) w_f sin z/K2
    V1 = (e1^2 + e2^2)/2 + (1 - cos z)/K2 + (a1_hat - 1/r)^2 r/(2 gamma1) + (a2_hat - b/r)^2 r/(2 gamma2 b)

With sigma = 0 every line is the paper's (tests/paper.py).
"""

from __future__ import annotations

import numpy as np
import paper

GAINS = ("K1", "K2", "K3", "K4", "K5", "k_sigma", "omega_0", "k_d", "gamma1", "gamma2", "gamma", "lambda", "delta")


def sigma_dot(sigma, u_r, g):
    w_r = u_r[:, 1]
    return g["k_sigma"] * (w_r**2 / (w_r**2 + g["omega_0"] ** 2) - sigma)


def _parts(e, sigma, u_r, g):
    e1, e2, e3 = e[:, 0], e[:, 1], e[:, 2]
    v_r, w_r = u_r[:, 0], u_r[:, 1]
    K2, K3, K4 = g["K2"], g["K3"], g["K4"]
    u = K4 * sigma * e2
    alpha = -2 * np.arctan(u)
    alpha_e2 = -2 * K4 * sigma / (1 + u**2)
    alpha_sigma = -2 * K4 * e2 / (1 + u**2)
    z = e3 - alpha
    w_f = (w_r - alpha_e2 * v_r * np.sin(e3) - alpha_sigma * sigma_dot(sigma, u_r, g)
           + K2 * v_r * e2 * (np.cos(alpha) - np.sin(alpha) * np.tan(z / 2)) + K3 * np.sin(z))
    v_f = v_r * np.cos(e3) + np.sin(z) / K2 * alpha_e2 * w_f + g["K1"] * e1 / (1 + g["K5"] * sigma)
    return e1, alpha, alpha_e2, z, w_f, v_f


def nu_c(e, sigma, a_hat, u_r, g):
    _, _, _, _, w_f, v_f = _parts(e, sigma, u_r, g)
    return np.stack([a_hat[:, 0] * v_f + a_hat[:, 1] * w_f, a_hat[:, 0] * v_f - a_hat[:, 1] * w_f], -1)


def a_hat_dot(e, sigma, a_hat, u_r, g):
    e1, _, alpha_e2, z, w_f, v_f = _parts(e, sigma, u_r, g)
    f0 = g["gamma2"] * (1 - alpha_e2 * e1) * w_f * np.sin(z) / g["K2"]
    return np.stack([g["gamma1"] * e1 * v_f, f0 + paper.projection(a_hat[:, 1], f0, g["delta"])], -1)


def V1(e, sigma, a_hat, b, r, g):
    e1, e2, e3 = e[:, 0], e[:, 1], e[:, 2]
    z = e3 + 2 * np.arctan(g["K4"] * sigma * e2)
    a1, a2 = 1 / r, b / r
    return ((e1**2 + e2**2) / 2 + (1 - np.cos(z)) / g["K2"]
            + (a_hat[:, 0] - a1) ** 2 / (2 * g["gamma1"] * a1) + (a_hat[:, 1] - a2) ** 2 / (2 * g["gamma2"] * a2))


def W(e, sigma, u_r, g):
    """The dissipation where a2_hat > delta: V1_dot = -W along the kinematic closed loop, W >= 0 for v_r >= 0."""
    e1, e2, e3 = e[:, 0], e[:, 1], e[:, 2]
    u = g["K4"] * sigma * e2
    z = e3 + 2 * np.arctan(u)
    return (g["K1"] * e1**2 / (1 + g["K5"] * sigma) + 2 * g["K4"] * sigma * u_r[:, 0] * e2**2 / (1 + u**2)
            + g["K3"] / g["K2"] * np.sin(z) ** 2)
