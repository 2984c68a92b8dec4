"""The reduced dynamics of two-wheeled robots built from their rigid bodies, by hand in plain numpy:
the body with its centre of mass offset ahead of (d_x) and beside (d_y) the axle midpoint, and a tractor
towing an on-axle trailer (hitch h behind the axle midpoint, trailer axle L behind the hitch).

Every body contributes through the velocity of its centre of mass, written as G(q) (v, w) with
(v, w) = J nu (J of the wheel radius and half-track), and its yaw rate j(q) (v, w):
    M_bar = sum m (G J)^T (G J) + sum I (j J)^T (j J) + I_w 1,
    V_bar = sum m (G J)^T d/dt(G J) + sum I (j J)^T d/dt(j J)
(for a point mass the Christoffel form of the inertia matrix is (dP/dq)^T d/dt(dP/dq), so this is
S^T (M S_dot + V S) of eq. 5). Nothing here touches sympy or the generated code; arrays carry a
leading batch axis N.
"""

from __future__ import annotations

import numpy as np

DEFAULTS = {"d": 0.0, "d_x": 0.0, "d_y": 0.0, "m_t": 0.0, "I_t": 0.0, "h": 0.0, "L": 1.0}


def _p(phys: dict) -> dict:
    out = {**DEFAULTS, **phys}
    if "d" in phys:
        out["d_x"] = phys["d"]
    return out


def J(b, r):
    """(v, w) = J nu, nu = (theta_r_dot, theta_l_dot)."""
    return np.array([[r / 2, r / 2], [r / (2 * b), -r / (2 * b)]])


def _unit(a):
    return np.stack([np.cos(a), np.sin(a)], -1)  # (N, 2)


def _perp(a):
    return np.stack([-np.sin(a), np.cos(a)], -1)


def _cols(*cols):
    return np.stack(cols, -1)  # (N, 2, k)


def bodies(q, q_dot, P):
    """[(mass, G, G_dot)] of the points and [(inertia, j, j_dot)] of the yaw rates, in (v, w)."""
    phi, w = q[:, 2], q_dot[:, 2]
    ex, ey = _unit(phi), _perp(phi)
    W = w[:, None]
    pts = [
        (P["m_c"], _cols(ex, P["d_x"] * ey - P["d_y"] * ex), _cols(W * ey, -W * (P["d_x"] * ex + P["d_y"] * ey))),
        (P["m_w"], _cols(ex, P["b"] * ex), _cols(W * ey, P["b"] * W * ey)),  # right wheel, at -b e_y
        (P["m_w"], _cols(ex, -P["b"] * ex), _cols(W * ey, -P["b"] * W * ey)),  # left wheel, at +b e_y
    ]
    one = np.stack([np.zeros_like(phi), np.ones_like(phi)], -1)
    rot = [(P["I_c"] + 2 * P["I_m"], one, np.zeros_like(one))]
    if q.shape[1] > 5 and P["m_t"] + P["I_t"]:
        phi1, w1 = q[:, 5], q_dot[:, 5]
        psi, psi_dot = phi - phi1, w - w1
        e1x, e1y = _unit(phi1), _perp(phi1)
        # trailer axle speed v1 = v cos psi + h w sin psi along e_x(phi_1)
        k = np.stack([np.cos(psi), P["h"] * np.sin(psi)], -1)
        k_dot = psi_dot[:, None] * np.stack([-np.sin(psi), P["h"] * np.cos(psi)], -1)
        G = e1x[:, :, None] * k[:, None, :]
        G_dot = w1[:, None, None] * e1y[:, :, None] * k[:, None, :] + e1x[:, :, None] * k_dot[:, None, :]
        pts.append((P["m_t"], G, G_dot))
        # phi_1_dot = (v sin psi - h w cos psi) / L
        j = np.stack([np.sin(psi), -P["h"] * np.cos(psi)], -1) / P["L"]
        j_dot = psi_dot[:, None] * np.stack([np.cos(psi), P["h"] * np.sin(psi)], -1) / P["L"]
        rot.append((P["I_t"], j, j_dot))
    return pts, rot


def M_V_bar(q, q_dot, phys):
    """M_bar (N, 2, 2) and V_bar (N, 2, 2) at q, q_dot."""
    P = _p(phys)
    Jm = J(P["b"], P["r"])
    pts, rot = bodies(q, q_dot, P)
    N = q.shape[0]
    M = np.broadcast_to(P["I_w"] * np.eye(2), (N, 2, 2)).copy()
    V = np.zeros((N, 2, 2))
    for m, G, Gd in pts:
        GJ, GdJ = G @ Jm, Gd @ Jm
        M += m * np.einsum("nki,nkj->nij", GJ, GJ)
        V += m * np.einsum("nki,nkj->nij", GJ, GdJ)
    for inertia, j, jd in rot:
        jJ, jdJ = j @ Jm, jd @ Jm
        M += inertia * jJ[:, :, None] * jJ[:, None, :]
        V += inertia * jJ[:, :, None] * jdJ[:, None, :]
    return M, V


def phi_1_dot(q, nu, phys):
    """The trailer's angle rate of its no-slip constraint."""
    P = _p(phys)
    vw = nu @ J(P["b"], P["r"]).T
    psi = q[:, 2] - q[:, 5]
    return (vw[:, 0] * np.sin(psi) - P["h"] * vw[:, 1] * np.cos(psi)) / P["L"]


def S(q, phys):
    """q_dot = S(q) nu: x, y, phi, theta_r, theta_l (and phi_1 with a trailer); (N, n, 2)."""
    P = _p(phys)
    Jm = J(P["b"], P["r"])
    phi = q[:, 2]
    N, n = q.shape
    out = np.zeros((N, n, 2))
    out[:, 0] = np.cos(phi)[:, None] * Jm[0]
    out[:, 1] = np.sin(phi)[:, None] * Jm[0]
    out[:, 2] = Jm[1]
    out[:, 3, 0] = out[:, 4, 1] = 1.0
    if n > 5:
        psi = phi - q[:, 5]
        out[:, 5] = (np.sin(psi)[:, None] * Jm[0] - P["h"] * np.cos(psi)[:, None] * Jm[1]) / P["L"]
    return out


def S_hat(q, theta_hat, phys):
    """S(q, theta_hat), theta = (r/2, r/2b) per column (eq. 28's structure); known h, L from phys."""
    P = _p(phys)
    phi = q[:, 2]
    N, n = q.shape
    t11, t12, t21, t22 = theta_hat.T
    v_row = np.stack([t11, t21], -1)  # dv / dnu
    w_row = np.stack([t12, -t22], -1)  # dw / dnu
    out = np.zeros((N, n, 2))
    out[:, 0] = np.cos(phi)[:, None] * v_row
    out[:, 1] = np.sin(phi)[:, None] * v_row
    out[:, 2] = w_row
    out[:, 3, 0] = out[:, 4, 1] = 1.0
    if n > 5:
        psi = phi - q[:, 5]
        out[:, 5] = (np.sin(psi)[:, None] * v_row - P["h"] * np.cos(psi)[:, None] * w_row) / P["L"]
    return out


def regressor(q, q_dot, nu, nu_dot, phys_sets, p_sets):
    """Y (N, 2, n_p) with Y p = M_bar nu_dot + V_bar nu for every p, from len(p) physical parameter sets
    whose p (columns of ``p_sets``) span the parameter space: p = P alpha, Y p = sum alpha_j (M_j nu_dot + V_j nu)."""
    D = 1.0 / np.abs(p_sets).max(axis=1)  # rows equilibrated: the entries of p differ in scale
    Pinv = np.linalg.inv(D[:, None] * p_sets) * D[None, :]
    cols = []
    for phys in phys_sets:
        M, V = M_V_bar(q, q_dot, phys)
        cols.append(np.einsum("nij,nj->ni", M, nu_dot) + np.einsum("nij,nj->ni", V, nu))
    F = np.stack(cols, -1)  # (N, 2, n_sets)
    return F @ Pinv


def tau(dV1_dq, S_hat_, nu, nu_c, Y_c, p_hat, k_d, B_bar=None):
    """eq. (13): B_bar tau = -K_d nu_tilde + Y_c p_hat - (dV1/dq S_hat)^T, solved for tau (B_bar = 1 here)."""
    rhs = -np.asarray(k_d)[..., None] * (nu - nu_c) + np.einsum("nij,nj->ni", Y_c, p_hat) \
        - np.einsum("ni,nij->nj", dV1_dq, S_hat_)
    return rhs if B_bar is None else np.linalg.solve(B_bar, rhs[..., None])[..., 0]


def p_offset(b, d_x, d_y, r, m_c, m_w, I_c, I_w, I_m):
    """M_bar = [[p1, p2], [p2, p4]], V_bar = [[0, p3 phi_dot], [-p3 phi_dot, 0]] of the offset robot."""
    m = m_c + 2 * m_w
    I = I_c + m_c * (d_x**2 + d_y**2) + 2 * m_w * b**2 + 2 * I_m
    k = r**2 / (4 * b**2)
    return np.array([k * (m * b**2 + I) - r**2 * m_c * d_y / (2 * b) + I_w, k * (m * b**2 - I),
                     r**2 * m_c * d_x / (2 * b), k * (m * b**2 + I) + r**2 * m_c * d_y / (2 * b) + I_w])
