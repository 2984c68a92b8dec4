"""Robot descriptions written fresh for the base-parameter and feedforward tests (not shipped): known
parameters multiplying unknown ones, and dynamics partly or wholly known."""

from __future__ import annotations

import sympy as sp

from nhcodegen.model import Coordinates, Robot


def _speed2(vx, vy):
    return vx**2 + vy**2


def payload_robot() -> Robot:
    """A two-wheeled robot of known geometry (b, r, d) carrying a payload of unknown mass m_p at an
    unknown offset (d_x ahead of, d_y beside the axle midpoint); chassis and wheels unknown too."""
    q = Coordinates("x y phi theta_r theta_l")
    x, y, phi, th_r, th_l = q.q
    xd, yd, phid, thrd, thld = q.dq
    b, d, r, m_c, m_w, I_c, I_w, I_m, m_p, d_x, d_y = sp.symbols("b d r m_c m_w I_c I_w I_m m_p d_x d_y")
    c, s = sp.cos(phi), sp.sin(phi)
    px = d_x * c - d_y * s  # payload offset in the world frame
    py = d_x * s + d_y * c
    T = (m_c / 2 * _speed2(xd - d * s * phid, yd + d * c * phid) + I_c / 2 * phid**2
         + m_w / 2 * _speed2(xd + b * c * phid, yd + b * s * phid) + m_w / 2 * _speed2(xd - b * c * phid, yd - b * s * phid)
         + I_m * phid**2 + I_w / 2 * (thrd**2 + thld**2)
         + m_p / 2 * _speed2(xd + sp.diff(px, phi) * phid, yd + sp.diff(py, phi) * phid))
    A = sp.Matrix([[s, -c, 0, 0, 0], [c, s, b, -r, 0], [c, s, -b, 0, -r]])
    return Robot(name="payload", q=q, pose=(x, y, phi), A=A, T=T, U=0,
                 B=sp.Matrix([[0, 0], [0, 0], [0, 0], [1, 0], [0, 1]]),
                 parameters={b: 0.75, d: 0.3, r: 0.15, m_c: 30.0, m_w: 1.0, I_c: 15.625, I_w: 0.005, I_m: 0.0025,
                             m_p: 5.0, d_x: 0.2, d_y: -0.1},
                 unknown=[m_c, m_w, I_c, I_w, I_m, m_p, d_x, d_y], independent_velocities=[th_r, th_l],
                 input_names=("tau_r", "tau_l"))


def hitched_robot() -> Robot:
    """A two-wheeled tractor of known geometry towing an on-axle trailer on a known hitch (h behind the
    axle midpoint, axle L behind the hitch); every mass and inertia unknown."""
    q = Coordinates("x y phi theta_r theta_l phi_1")
    x, y, phi, th_r, th_l, phi_1 = q.q
    xd, yd, phid, thrd, thld, phi1d = q.dq
    b, r, m_c, I_c, I_w, m_t, I_t, h, L = sp.symbols("b r m_c I_c I_w m_t I_t h L")
    c, s, c1, s1 = sp.cos(phi), sp.sin(phi), sp.cos(phi_1), sp.sin(phi_1)
    P1d = sp.Matrix([xd + h * s * phid + L * s1 * phi1d, yd - h * c * phid - L * c1 * phi1d])
    no_slip = (-s1 * P1d[0] + c1 * P1d[1]).expand()
    A = sp.Matrix([[s, -c, 0, 0, 0, 0], [c, s, b, -r, 0, 0], [c, s, -b, 0, -r, 0], [no_slip.coeff(v) for v in q.dq]])
    T = (m_c / 2 * _speed2(xd, yd) + I_c / 2 * phid**2 + I_w / 2 * (thrd**2 + thld**2)
         + m_t / 2 * _speed2(P1d[0], P1d[1]) + I_t / 2 * phi1d**2)
    return Robot(name="hitched", q=q, pose=(x, y, phi), A=A, T=T, U=0,
                 B=sp.Matrix([[0, 0], [0, 0], [0, 0], [1, 0], [0, 1], [0, 0]]),
                 parameters={b: 0.5, r: 0.1, m_c: 20.0, I_c: 2.0, I_w: 0.01, m_t: 8.0, I_t: 1.5, h: 0.3, L: 0.8},
                 unknown=[m_c, I_c, I_w, m_t, I_t], independent_velocities=[th_r, th_l],
                 input_names=("tau_r", "tau_l"))
