"""The paper's equations for the two-wheeled robot, written by hand in plain numpy.

Independent of the toolchain: nothing here touches sympy or the generated code. Arrays carry a
leading batch axis N. Equation numbers are Fukao, Nakagawa & Adachi (2000), read as docs/paper-notes.md says.
"""

from __future__ import annotations

import numpy as np

PHYS = ("b", "d", "r", "m_c", "m_w", "I_c", "I_w", "I_m")
GAINS = ("K1", "K2", "K3", "k_d", "gamma1", "gamma2", "gamma", "lambda", "delta")


def S(phi, b, r):
    """eq. (28) with its fifth row [0, 1] (eq. 30); shape (N, 5, 2)."""
    c, s = np.cos(phi), np.sin(phi)
    z, o = np.zeros_like(phi), np.ones_like(phi)
    return np.stack([
        np.stack([r / 2 * c, r / 2 * c], -1),
        np.stack([r / 2 * s, r / 2 * s], -1),
        np.stack([r / (2 * b) * o, -r / (2 * b) * o], -1),
        np.stack([o, z], -1),
        np.stack([z, o], -1),
    ], -2)


def inertia(b, d, r, m_c, m_w, I_c, I_w, I_m):
    m = m_c + 2 * m_w
    I = m_c * d**2 + 2 * m_w * b**2 + I_c + 2 * I_m
    return m, I


def p_true(b, d, r, m_c, m_w, I_c, I_w, I_m):
    """p1, p2, p3 printed after eq. (55)."""
    m, I = inertia(b, d, r, m_c, m_w, I_c, I_w, I_m)
    return np.array([
        r**2 / (4 * b**2) * (m * b**2 + I) + I_w,
        r**2 / (4 * b**2) * (m * b**2 - I),
        r**2 / (2 * b) * m_c * d,
    ])


def M_bar(b, d, r, m_c, m_w, I_c, I_w, I_m):
    """eq. (29)."""
    p1, p2, _ = p_true(b, d, r, m_c, m_w, I_c, I_w, I_m)
    return np.array([[p1, p2], [p2, p1]])


def V_bar(phi_dot, b, d, r, m_c):
    """eq. (29); shape (N, 2, 2)."""
    k = r**2 / (2 * b) * m_c * d * phi_dot
    z = np.zeros_like(phi_dot)
    return np.stack([np.stack([z, k], -1), np.stack([-k, z], -1)], -2)


def errors(q, q_r):
    """eq. (34)."""
    x, y, phi = q[:, 0], q[:, 1], q[:, 2]
    dx, dy, dphi = q_r[:, 0] - x, q_r[:, 1] - y, q_r[:, 2] - phi
    c, s = np.cos(phi), np.sin(phi)
    return np.stack([c * dx + s * dy, -s * dx + c * dy, dphi], -1)


def vf_wf(e, v_r, w_r, K1, K2, K3):
    """eq. (35), as printed."""
    e1, e2, e3 = e[:, 0], e[:, 1], e[:, 2]
    return v_r * np.cos(e3) + K1 * e1, w_r + v_r * K2 * e2 + K3 * np.sin(e3)


def nu_c(a_hat, v_f, w_f):
    """eq. (41)."""
    a1, a2 = a_hat[:, 0], a_hat[:, 1]
    return np.stack([a1 * v_f + a2 * w_f, a1 * v_f - a2 * w_f], -1)


def projection(a2_hat, f0, delta):
    """f of eq. (47)."""
    return np.where(a2_hat > delta, 0.0, (1 - a2_hat / delta) ** 2 * (f0**2 + 1))


def a_hat_dot(e, v_f, w_f, a_hat, g):
    """eqs. (46)-(47)."""
    f0 = g["gamma2"] * w_f * np.sin(e[:, 2]) / g["K2"]
    return np.stack([g["gamma1"] * e[:, 0] * v_f, f0 + projection(a_hat[:, 1], f0, g["delta"])], -1)


def dV1_dq(q, e, K2):
    """The gradient printed after eq. (55); zero in theta_r, theta_l."""
    phi = q[:, 2]
    c, s = np.cos(phi), np.sin(phi)
    e1, e2, e3 = e[:, 0], e[:, 1], e[:, 2]
    z = np.zeros_like(phi)
    return np.stack([-e1 * c + e2 * s, -e1 * s - e2 * c, -np.sin(e3) / K2, z, z], -1)


def nu_c_dot(q, q_dot, q_r, a_hat, u_r, u_r_dot, g):
    """The total derivative of eq. (41), by hand with the chain rule (q_dot measured)."""
    e = errors(q, q_r)
    v_r, w_r = u_r[:, 0], u_r[:, 1]
    v_r_dot, w_r_dot = u_r_dot[:, 0], u_r_dot[:, 1]
    phi, phi_r = q[:, 2], q_r[:, 2]
    c, s = np.cos(phi), np.sin(phi)
    xr_dot, yr_dot = v_r * np.cos(phi_r), v_r * np.sin(phi_r)  # eq. (33)
    dx, dy = xr_dot - q_dot[:, 0], yr_dot - q_dot[:, 1]
    e1, e2, e3 = e[:, 0], e[:, 1], e[:, 2]
    e1_dot = q_dot[:, 2] * e2 + c * dx + s * dy
    e2_dot = -q_dot[:, 2] * e1 - s * dx + c * dy
    e3_dot = w_r - q_dot[:, 2]
    v_f, w_f = vf_wf(e, v_r, w_r, g["K1"], g["K2"], g["K3"])
    vf_dot = v_r_dot * np.cos(e3) - v_r * np.sin(e3) * e3_dot + g["K1"] * e1_dot
    wf_dot = w_r_dot + v_r_dot * g["K2"] * e2 + v_r * g["K2"] * e2_dot + g["K3"] * np.cos(e3) * e3_dot
    ad = a_hat_dot(e, v_f, w_f, a_hat, g)
    a1, a2 = a_hat[:, 0], a_hat[:, 1]
    return np.stack([
        ad[:, 0] * v_f + ad[:, 1] * w_f + a1 * vf_dot + a2 * wf_dot,
        ad[:, 0] * v_f - ad[:, 1] * w_f + a1 * vf_dot - a2 * wf_dot,
    ], -1)


def Y_c(phi_dot, nu_c_, nu_c_dot_):
    """The regressor of eq. (52), shape (N, 2, 3)."""
    n1, n2 = nu_c_[:, 0], nu_c_[:, 1]
    d1, d2 = nu_c_dot_[:, 0], nu_c_dot_[:, 1]
    return np.stack([np.stack([d1, d2, phi_dot * n2], -1), np.stack([d2, d1, -phi_dot * n1], -1)], -2)


def tau(q, q_dot, nu, q_r, a_hat, theta_hat, p_hat, u_r, u_r_dot, g):
    """eq. (52)."""
    e = errors(q, q_r)
    v_f, w_f = vf_wf(e, u_r[:, 0], u_r[:, 1], g["K1"], g["K2"], g["K3"])
    nc = nu_c(a_hat, v_f, w_f)
    ncd = nu_c_dot(q, q_dot, q_r, a_hat, u_r, u_r_dot, g)
    Yc = Y_c(q_dot[:, 2], nc, ncd)
    dV = dV1_dq(q, e, g["K2"])
    c, s = np.cos(q[:, 2]), np.sin(q[:, 2])
    lin = dV[:, 0] * c + dV[:, 1] * s
    th = theta_hat
    kin = np.stack([th[:, 0] * lin + th[:, 1] * dV[:, 2], th[:, 2] * lin - th[:, 3] * dV[:, 2]], -1)
    return -np.asarray(g["k_d"])[..., None] * (nu - nc) + np.einsum("nij,nj->ni", Yc, p_hat) - kin


def p_hat_dot(q, q_dot, nu, q_r, a_hat, u_r, u_r_dot, g):
    """eq. (53)."""
    e = errors(q, q_r)
    v_f, w_f = vf_wf(e, u_r[:, 0], u_r[:, 1], g["K1"], g["K2"], g["K3"])
    nc = nu_c(a_hat, v_f, w_f)
    ncd = nu_c_dot(q, q_dot, q_r, a_hat, u_r, u_r_dot, g)
    Yc = Y_c(q_dot[:, 2], nc, ncd)
    return -np.asarray(g["gamma"])[..., None] * np.einsum("nji,nj->ni", Yc, nu - nc)


def theta_hat_dot(q, nu, q_r, a_hat, u_r, g):
    """eqs. (54)-(55)."""
    e = errors(q, q_r)
    v_f, w_f = vf_wf(e, u_r[:, 0], u_r[:, 1], g["K1"], g["K2"], g["K3"])
    nt = nu - nu_c(a_hat, v_f, w_f)
    dV = dV1_dq(q, e, g["K2"])
    c, s = np.cos(q[:, 2]), np.sin(q[:, 2])
    lin = dV[:, 0] * c + dV[:, 1] * s
    lam = g["lambda"]
    return np.stack([lam * lin * nt[:, 0], lam * dV[:, 2] * nt[:, 0],
                     lam * lin * nt[:, 1], -lam * dV[:, 2] * nt[:, 1]], -1)
