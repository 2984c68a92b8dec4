"""A family of robots of growing size: the two-wheeled robot of Section IV pulling N on-axle trailers.

q = (x, y, phi, theta_r, theta_l, phi_1, ..., phi_N); trailer i's axle centre sits a known distance L
behind the previous body's axle centre, and has no lateral velocity. Derived from A(q) and the
kinetic energy like any other robot (plant only, no controller). Used by benchmarks/run.py.
"""

from __future__ import annotations

import sympy as sp

from nhcodegen.model import Coordinates, Robot


def trailer_robot(N: int) -> Robot:
    names = ["x", "y", "phi", "theta_r", "theta_l", *(f"phi_{i}" for i in range(1, N + 1))]
    q = Coordinates(names)
    x, y, phi, th_r, th_l, *phis = q.q
    xd, yd, phid, thrd, thld, *phids = q.dq
    b, d, r, m_c, m_w, I_c, I_w, I_m, m_t, I_t, L = sp.symbols("b d r m_c m_w I_c I_w I_m m_t I_t L")
    c, s = sp.cos(phi), sp.sin(phi)
    n = len(names)
    rows = [[s, -c, 0, 0, 0], [c, s, b, -r, 0], [c, s, -b, 0, -r]]
    A = [row + [0] * N for row in rows]
    # axle centres and their velocities
    P = sp.Matrix([x, y])
    T = (m_c / 2 * ((xd - d * s * phid) ** 2 + (yd + d * c * phid) ** 2) + I_c / 2 * phid**2
         + m_w / 2 * ((xd + b * c * phid) ** 2 + (yd + b * s * phid) ** 2)
         + m_w / 2 * ((xd - b * c * phid) ** 2 + (yd - b * s * phid) ** 2)
         + I_m * phid**2 + I_w / 2 * (thrd**2 + thld**2))
    for i, (ph, phd) in enumerate(zip(phis, phids, strict=True)):
        P = P - L * sp.Matrix([sp.cos(ph), sp.sin(ph)])
        V = P.jacobian(sp.Matrix(q.q)) * sp.Matrix(q.dq)
        row = (-sp.sin(ph) * V[0] + sp.cos(ph) * V[1]).expand()
        A.append([row.coeff(v) for v in q.dq])
        T += m_t / 2 * (V[0] ** 2 + V[1] ** 2) + I_t / 2 * phd**2
        assert i < N
    B = sp.zeros(n, 2)
    B[3, 0] = B[4, 1] = 1
    params = {b: 0.75, d: 0.3, r: 0.15, m_c: 30.0, m_w: 1.0, I_c: 15.625, I_w: 0.005, I_m: 0.0025}
    if N:
        params.update({m_t: 10.0, I_t: 2.0, L: 1.0})
    unknown = [k for k in params if k != L]
    return Robot(name=f"trailers{N}", q=q, A=sp.Matrix(A), T=T, U=0, B=B, parameters=params, unknown=unknown,
                 independent_velocities=[th_r, th_l], input_names=("tau_r", "tau_l"),
                 description=f"two-wheeled robot pulling {N} on-axle trailers")
