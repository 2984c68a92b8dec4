"""Kanayama et al. (1990)'s kinematic tracking law, written by hand in plain numpy, for the unicycle
(nu = (v, w)) and for the two-wheeled robot with the kinematics known to the designer (wheel rates,
Fierro & Lewis 1997). Independent of the toolchain; arrays carry a leading batch axis N.
"""

from __future__ import annotations

import numpy as np

UNICYCLE_GAINS = ("K1", "K2", "K3", "k_d", "gamma", "lambda")
DIFFDRIVE_GAINS = ("K1", "K2", "K3", "k_d", "gamma", "lambda", "r_n", "b_n")


def errors(q, q_r):
    """The reference robot's pose in the robot's frame (e1 ahead, e2 to the left, e3 heading)."""
    x, y, phi = q[:, 0], q[:, 1], q[:, 2]
    dx, dy = q_r[:, 0] - x, q_r[:, 1] - y
    c, s = np.cos(phi), np.sin(phi)
    return np.stack([c * dx + s * dy, -s * dx + c * dy, q_r[:, 2] - phi], -1)


def errors_dot(q, q_dot, q_r, u_r):
    """Time derivative of the errors along the measured q_dot and the reference robot's unicycle kinematics."""
    e = errors(q, q_r)
    phi, phi_r, v_r, w_r = q[:, 2], q_r[:, 2], u_r[:, 0], u_r[:, 1]
    c, s = np.cos(phi), np.sin(phi)
    dx, dy = v_r * np.cos(phi_r) - q_dot[:, 0], v_r * np.sin(phi_r) - q_dot[:, 1]
    return np.stack([q_dot[:, 2] * e[:, 1] + c * dx + s * dy, -q_dot[:, 2] * e[:, 0] - s * dx + c * dy,
                     w_r - q_dot[:, 2]], -1)


def vw_c(q, q_r, u_r, g):
    """Kanayama's (v_c, w_c) = (v_r cos e3 + K1 e1, w_r + v_r K2 e2 + K3 sin e3); shape (N, 2)."""
    e = errors(q, q_r)
    v_r, w_r = u_r[:, 0], u_r[:, 1]
    return np.stack([v_r * np.cos(e[:, 2]) + g["K1"] * e[:, 0],
                     w_r + v_r * g["K2"] * e[:, 1] + g["K3"] * np.sin(e[:, 2])], -1)


def vw_c_dot(q, q_dot, q_r, u_r, u_r_dot, g):
    """The total time derivative of (v_c, w_c), by the chain rule."""
    e, ed = errors(q, q_r), errors_dot(q, q_dot, q_r, u_r)
    v_r, vd, wd = u_r[:, 0], u_r_dot[:, 0], u_r_dot[:, 1]
    return np.stack([
        vd * np.cos(e[:, 2]) - v_r * np.sin(e[:, 2]) * ed[:, 2] + g["K1"] * ed[:, 0],
        wd + vd * g["K2"] * e[:, 1] + v_r * g["K2"] * ed[:, 1] + g["K3"] * np.cos(e[:, 2]) * ed[:, 2],
    ], -1)


def dV1_dq(q, q_r, g, n):
    """Gradient of V1 = (e1^2 + e2^2)/2 + (1 - cos e3)/K2 in q (n entries, zero beyond x, y, phi)."""
    e = errors(q, q_r)
    c, s = np.cos(q[:, 2]), np.sin(q[:, 2])
    out = np.zeros((q.shape[0], n))
    out[:, 0] = -e[:, 0] * c + e[:, 1] * s
    out[:, 1] = -e[:, 0] * s - e[:, 1] * c
    out[:, 2] = -np.sin(e[:, 2]) / g["K2"]
    return out


def V1(q, q_r, g):
    e = errors(q, q_r)
    return (e[:, 0] ** 2 + e[:, 1] ** 2) / 2 + (1 - np.cos(e[:, 2])) / g["K2"]


def wheel_rates(vw, g):
    """(v, w) -> (theta_r_dot, theta_l_dot) = ((v + b_n w) / r_n, (v - b_n w) / r_n)."""
    v, w = vw[:, 0], vw[:, 1]
    return np.stack([(v + g["b_n"] * w) / g["r_n"], (v - g["b_n"] * w) / g["r_n"]], -1)


def unicycle_tau(q, q_dot, nu, q_r, p_hat, u_r, u_r_dot, g):
    """eq. (13) for the unicycle: M_bar = diag(m, I), V_bar = 0, B_bar = I, theta empty, p = (m, I)."""
    nc = vw_c(q, q_r, u_r, g)
    ncd = vw_c_dot(q, q_dot, q_r, u_r, u_r_dot, g)
    dV = dV1_dq(q, q_r, g, 3)
    c, s = np.cos(q[:, 2]), np.sin(q[:, 2])
    dVS = np.stack([dV[:, 0] * c + dV[:, 1] * s, dV[:, 2]], -1)  # S = [[c, 0], [s, 0], [0, 1]] exactly
    Yp = np.stack([p_hat[:, 0] * ncd[:, 0], p_hat[:, 1] * ncd[:, 1]], -1)
    return -np.asarray(g["k_d"])[..., None] * (nu - nc) + Yp - dVS
