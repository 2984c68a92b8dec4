"""The two-wheeled robot's closed loop written by hand, as an engineer would without the toolchain:
the baselines of the benchmarks (pure Python with math, and numpy on 1-D arrays).

Same state, reference and parameter order as the generated module (STATE_NAMES, REF_NAMES,
PARAM_NAMES); equations (28)-(29), (33)-(35), (41), (46)-(47), (52)-(55) of Fukao et al. (2000).
"""

from __future__ import annotations

import math

import numpy as np


def closed_loop_rhs(x, ref, p):
    """Pure Python (math), one state at a time."""
    X, Y, phi, _thr, _thl, nu1, nu2, xr, yr, phr, a1, a2, t11, t12, t21, t22, p1h, p2h, p3h = x
    v_r, w_r, v_r_dot, w_r_dot = ref
    b, d, r, m_c, m_w, I_c, I_w, I_m, K1, K2, K3, kd, g1, g2, gam, lam, delta = p
    c, s = math.cos(phi), math.sin(phi)
    # plant kinematics (28)
    v = r / 2 * (nu1 + nu2)
    w = r / (2 * b) * (nu1 - nu2)
    xd, yd, phid = v * c, v * s, w
    # reference robot (33)
    cr, sr = math.cos(phr), math.sin(phr)
    xrd, yrd, phrd = v_r * cr, v_r * sr, w_r
    # errors (34) and their rates
    dx, dy = xr - X, yr - Y
    e1 = c * dx + s * dy
    e2 = -s * dx + c * dy
    e3 = phr - phi
    e1d = phid * e2 + c * (xrd - xd) + s * (yrd - yd)
    e2d = -phid * e1 - s * (xrd - xd) + c * (yrd - yd)
    e3d = phrd - phid
    # kinematic controller (35), (41), (46)-(47)
    c3, s3 = math.cos(e3), math.sin(e3)
    vf = v_r * c3 + K1 * e1
    wf = w_r + v_r * K2 * e2 + K3 * s3
    f0 = g2 * wf * s3 / K2
    proj = 0.0 if a2 > delta else (1 - a2 / delta) ** 2 * (f0 * f0 + 1)
    a1d = g1 * e1 * vf
    a2d = f0 + proj
    nu1c = a1 * vf + a2 * wf
    nu2c = a1 * vf - a2 * wf
    vfd = v_r_dot * c3 - v_r * s3 * e3d + K1 * e1d
    wfd = w_r_dot + v_r_dot * K2 * e2 + v_r * K2 * e2d + K3 * c3 * e3d
    nu1cd = a1d * vf + a2d * wf + a1 * vfd + a2 * wfd
    nu2cd = a1d * vf - a2d * wf + a1 * vfd - a2 * wfd
    # dV1/dq (after eq. 55) and the torque (52)
    Vx = -e1 * c + e2 * s
    Vy = -e1 * s - e2 * c
    Vphi = -s3 / K2
    lin = Vx * c + Vy * s
    n1t, n2t = nu1 - nu1c, nu2 - nu2c
    tau_r = -kd * n1t + nu1cd * p1h + nu2cd * p2h + phid * nu2c * p3h - (t11 * lin + t12 * Vphi)
    tau_l = -kd * n2t + nu2cd * p1h + nu1cd * p2h - phid * nu1c * p3h - (t21 * lin - t22 * Vphi)
    # plant dynamics (29): M_bar nu_dot = tau - V_bar nu, solved as a 2x2 system
    m = m_c + 2 * m_w
    I = m_c * d * d + 2 * m_w * b * b + I_c + 2 * I_m
    k = r * r / (4 * b * b)
    M11 = k * (m * b * b + I) + I_w
    M12 = k * (m * b * b - I)
    vb = r * r / (2 * b) * m_c * d * phid
    rhs1 = tau_r - vb * nu2
    rhs2 = tau_l + vb * nu1
    det = M11 * M11 - M12 * M12
    nu1d = (M11 * rhs1 - M12 * rhs2) / det
    nu2d = (M11 * rhs2 - M12 * rhs1) / det
    # update laws (53)-(55)
    return [
        xd, yd, phid, nu1, nu2, nu1d, nu2d, xrd, yrd, phrd, a1d, a2d,
        lam * lin * n1t, lam * Vphi * n1t, lam * lin * n2t, -lam * Vphi * n2t,
        -gam * (nu1cd * n1t + nu2cd * n2t), -gam * (nu2cd * n1t + nu1cd * n2t), -gam * (phid * nu2c * n1t - phid * nu1c * n2t),
    ]


def closed_loop_rhs_numpy(x, ref, p):
    """The same with numpy functions on 1-D arrays (the usual right-hand side handed to solve_ivp)."""
    x = np.asarray(x)
    X, Y, phi = x[0], x[1], x[2]
    nu = x[5:7]
    xr, yr, phr = x[7], x[8], x[9]
    a1, a2 = x[10], x[11]
    th = x[12:16]
    ph = x[16:19]
    v_r, w_r, v_r_dot, w_r_dot = ref
    b, d, r, m_c, m_w, I_c, I_w, I_m, K1, K2, K3, kd, g1, g2, gam, lam, delta = p
    c, s = np.cos(phi), np.sin(phi)
    S = np.array([[r / 2 * c, r / 2 * c], [r / 2 * s, r / 2 * s], [r / (2 * b), -r / (2 * b)], [1.0, 0.0], [0.0, 1.0]])
    qd = S @ nu
    R = np.array([[c, s, 0.0], [-s, c, 0.0], [0.0, 0.0, 1.0]])
    qr_dot = np.array([v_r * np.cos(phr), v_r * np.sin(phr), w_r])
    dq = np.array([xr - X, yr - Y, phr - phi])
    e = R @ dq
    Rd = qd[2] * np.array([[-s, c, 0.0], [-c, -s, 0.0], [0.0, 0.0, 0.0]])
    ed = Rd @ dq + R @ (qr_dot - qd[:3])
    vf = v_r * np.cos(e[2]) + K1 * e[0]
    wf = w_r + v_r * K2 * e[1] + K3 * np.sin(e[2])
    f0 = g2 * wf * np.sin(e[2]) / K2
    proj = 0.0 if a2 > delta else (1 - a2 / delta) ** 2 * (f0 * f0 + 1)
    ad = np.array([g1 * e[0] * vf, f0 + proj])
    A = np.array([[a1, a2], [a1, -a2]])
    Ad = np.array([[ad[0], ad[1]], [ad[0], -ad[1]]])
    nu_c = A @ np.array([vf, wf])
    vfd = v_r_dot * np.cos(e[2]) - v_r * np.sin(e[2]) * ed[2] + K1 * ed[0]
    wfd = w_r_dot + v_r_dot * K2 * e[1] + v_r * K2 * ed[1] + K3 * np.cos(e[2]) * ed[2]
    nu_c_dot = Ad @ np.array([vf, wf]) + A @ np.array([vfd, wfd])
    dV = np.array([-e[0] * c + e[1] * s, -e[0] * s - e[1] * c, -np.sin(e[2]) / K2, 0.0, 0.0])
    Yc = np.array([[nu_c_dot[0], nu_c_dot[1], qd[2] * nu_c[1]], [nu_c_dot[1], nu_c_dot[0], -qd[2] * nu_c[0]]])
    sig = np.array([[c, s, 0, 0, 0], [0, 0, 1, 0, 0], [c, s, 0, 0, 0], [0, 0, -1, 0, 0]], dtype=float)
    S_hat = np.array([th[0] * sig[0] + th[1] * sig[1], th[2] * sig[2] + th[3] * sig[3]]).T
    S_hat[3, 0] = 1.0
    S_hat[4, 1] = 1.0
    nt = nu - nu_c
    tau = -kd * nt + Yc @ ph - (dV @ S_hat)
    m = m_c + 2 * m_w
    I = m_c * d**2 + 2 * m_w * b**2 + I_c + 2 * I_m
    k = r**2 / (4 * b**2)
    M = np.array([[k * (m * b**2 + I) + I_w, k * (m * b**2 - I)], [k * (m * b**2 - I), k * (m * b**2 + I) + I_w]])
    vb = r**2 / (2 * b) * m_c * d * qd[2]
    V = np.array([[0.0, vb], [-vb, 0.0]])
    nu_dot = np.linalg.solve(M, tau - V @ nu)
    th_dot = lam * np.array([dV @ sig[0] * nt[0], dV @ sig[1] * nt[0], dV @ sig[2] * nt[1], dV @ sig[3] * nt[1]])
    p_dot = -gam * Yc.T @ nt
    return np.concatenate([qd, nu_dot, qr_dot, ad, th_dot, p_dot])
