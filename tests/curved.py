"""The curved design (derive/diffdrive.py, controller "curved") written by hand in plain numpy.

Independent of the toolchain: nothing here touches sympy or the generated code. Arrays carry a
leading batch axis N; e is the error of eq. (34) (paper.errors). The design, from its description:

    alpha = -2 atan(K4 e2),  alpha' = d alpha/d e2,  z = e3 - alpha
    w_f = w_r - alpha' v_r sin e3 + K2 v_r e2 cos((e3 + alpha)/2) + 2 K3 sin(z/2)
    A   = v_r cos e3 + (2/K2) sin(z/2) alpha' w_f
    nu1 + nu2 = 2 (a1_hat A + K1 e1),  nu1 - nu2 = 2 a2_hat w_f
    a1_hat_dot = gamma1 e1 A,  a2_hat_dot = gamma2 (2/K2) sin(z/2) (1 - alpha' e1) w_f
    V1 = (e1^2 + e2^2)/2 + 4 (1 - cos(z/2))/K2 + (a1_hat - 1/r)^2 r/(2 gamma1) + (a2_hat - b/r)^2 r/(2 gamma2 b)
"""

from __future__ import annotations

import numpy as np

GAINS = ("K1", "K2", "K3", "K4", "k_d", "gamma1", "gamma2", "gamma", "lambda")


def _parts(e, u_r, g):
    e1, e2, e3 = e[:, 0], e[:, 1], e[:, 2]
    v_r, w_r = u_r[:, 0], u_r[:, 1]
    K2, K3, K4 = g["K2"], g["K3"], g["K4"]
    alpha = -2 * np.arctan(K4 * e2)
    alpha_p = -2 * K4 / (1 + (K4 * e2) ** 2)
    sz = np.sin((e3 - alpha) / 2)
    w_f = w_r - alpha_p * v_r * np.sin(e3) + K2 * v_r * e2 * np.cos((e3 + alpha) / 2) + 2 * K3 * sz
    A = v_r * np.cos(e3) + 2 / K2 * sz * alpha_p * w_f
    return e1, alpha, alpha_p, sz, w_f, A


def nu_c(e, a_hat, u_r, g):
    e1, _, _, _, w_f, A = _parts(e, u_r, g)
    u1 = a_hat[:, 0] * A + g["K1"] * e1
    u2 = a_hat[:, 1] * w_f
    return np.stack([u1 + u2, u1 - u2], -1)


def a_hat_dot(e, a_hat, u_r, g):
    e1, _, alpha_p, sz, w_f, A = _parts(e, u_r, g)
    return np.stack([g["gamma1"] * e1 * A, g["gamma2"] * 2 / g["K2"] * sz * (1 - alpha_p * e1) * w_f], -1)


def V1(e, a_hat, b, r, g):
    e1, e2, e3 = e[:, 0], e[:, 1], e[:, 2]
    alpha = -2 * np.arctan(g["K4"] * e2)
    a1, a2 = 1 / r, b / r
    return ((e1**2 + e2**2) / 2 + 4 * (1 - np.cos((e3 - alpha) / 2)) / g["K2"]
            + (a_hat[:, 0] - a1) ** 2 / (2 * g["gamma1"] * a1) + (a_hat[:, 1] - a2) ** 2 / (2 * g["gamma2"] * a2))


def W(e, u_r, r, g):
    """The dissipation: V1_dot = -W along the kinematic closed loop; W >= 0 for v_r >= 0."""
    e1, e2, e3 = e[:, 0], e[:, 1], e[:, 2]
    alpha = -2 * np.arctan(g["K4"] * e2)
    return (g["K1"] * r * e1**2 + 2 * g["K4"] * u_r[:, 0] * e2**2 / (1 + (g["K4"] * e2) ** 2)
            + 4 * g["K3"] / g["K2"] * np.sin((e3 - alpha) / 2) ** 2)


def kinematic_e_dot(e, nu, u_r, b, r):
    """eq. (36) with v = r (nu1 + nu2)/2, w = r (nu1 - nu2)/(2 b) (eq. 31)."""
    v = r * (nu[:, 0] + nu[:, 1]) / 2
    w = r * (nu[:, 0] - nu[:, 1]) / (2 * b)
    e1, e2, e3 = e[:, 0], e[:, 1], e[:, 2]
    return np.stack([w * e2 - v + u_r[:, 0] * np.cos(e3), -w * e1 + u_r[:, 0] * np.sin(e3), u_r[:, 1] - w], -1)
