"""Oracles nobody here wrote: sympy.physics.mechanics (KanesMethod with velocity constraints) for the
two-wheeled robot with an offset centre of mass and for the tractor towing an on-axle trailer, modelled
afresh from rigid bodies (not from the descriptions in derive/)."""

from __future__ import annotations

import sympy as sp
import sympy.physics.mechanics as me


def kane(trailer: bool):
    """Lambdified (mass_matrix_full, forcing_full) of KanesMethod, and its argument names in order.

    Speeds u = (x_dot, y_dot, phi_dot, theta_r_dot, theta_l_dot[, phi_1_dot]); the independent ones are
    the wheel rates, so KanesMethod orders the speed derivatives (u4, u5, dependent ones)."""
    names = ["x", "y", "phi", "th_r", "th_l"] + (["phi_1"] if trailer else [])
    q = me.dynamicsymbols(" ".join(names))
    n = len(q)
    u = me.dynamicsymbols(f"u1:{n + 1}")
    x, y, phi, th_r, th_l = q[:5]
    b, d_x, d_y, r, m_c, m_w, I_c, I_w, I_m, m_t, I_t, h, L, tau_r, tau_l = sp.symbols(
        "b d_x d_y r m_c m_w I_c I_w I_m m_t I_t h L tau_r tau_l")
    N = me.ReferenceFrame("N")
    O = me.Point("O")
    O.set_vel(N, 0)
    Bf = N.orientnew("B", "Axis", (phi, N.z))
    Wr = Bf.orientnew("Wr", "Axis", (th_r, Bf.y))
    Wl = Bf.orientnew("Wl", "Axis", (th_l, Bf.y))
    P0 = O.locatenew("P0", x * N.x + y * N.y)
    points = {"Pc": P0.locatenew("Pc", d_x * Bf.x + d_y * Bf.y), "Pr": P0.locatenew("Pr", -b * Bf.y),
              "Pl": P0.locatenew("Pl", b * Bf.y), "P0": P0}
    sub = {sp.diff(qi): ui for qi, ui in zip(q, u, strict=True)}
    Bf.set_ang_vel(N, u[2] * N.z)
    Wr.set_ang_vel(N, u[2] * N.z + u[3] * Bf.y)
    Wl.set_ang_vel(N, u[2] * N.z + u[4] * Bf.y)
    bodies = []
    if trailer:
        Tf = N.orientnew("T", "Axis", (q[5], N.z))
        Tf.set_ang_vel(N, u[5] * N.z)
        points["P1"] = P0.locatenew("H", -h * Bf.x).locatenew("P1", -L * Tf.x)
    for P in points.values():
        P.set_vel(N, P.pos_from(O).dt(N).subs(sub))
    bodies += [me.RigidBody("body", points["Pc"], Bf, m_c, (me.inertia(Bf, 0, 0, I_c), points["Pc"])),
               me.RigidBody("wr", points["Pr"], Wr, m_w, (me.inertia(Bf, I_m, I_w, I_m), points["Pr"])),
               me.RigidBody("wl", points["Pl"], Wl, m_w, (me.inertia(Bf, I_m, I_w, I_m), points["Pl"]))]
    # no side slip of P0, both wheels roll (contact points at rest), and the trailer's axle slips not
    cons = [points["P0"].vel(N).dot(Bf.y),
            (points["Pr"].vel(N) + Wr.ang_vel_in(N).cross(-r * N.z)).dot(Bf.x),
            (points["Pl"].vel(N) + Wl.ang_vel_in(N).cross(-r * N.z)).dot(Bf.x)]
    if trailer:
        bodies.append(me.RigidBody("trailer", points["P1"], Tf, m_t, (me.inertia(Tf, 0, 0, I_t), points["P1"])))
        cons.append(points["P1"].vel(N).dot(Tf.y))
    loads = [(Wr, tau_r * Bf.y), (Wl, tau_l * Bf.y), (Bf, -(tau_r + tau_l) * Bf.y)]
    dep = [u[0], u[1], u[2]] + ([u[5]] if trailer else [])
    km = me.KanesMethod(N, q_ind=q, u_ind=[u[3], u[4]], u_dependent=dep,
                        kd_eqs=[sp.diff(qi) - ui for qi, ui in zip(q, u, strict=True)], velocity_constraints=cons)
    km.kanes_equations(bodies, loads)
    args = [*q, *u, b, d_x, d_y, r, m_c, m_w, I_c, I_w, I_m, m_t, I_t, h, L, tau_r, tau_l]
    return sp.lambdify(args, (km.mass_matrix_full, km.forcing_full), "numpy"), n
