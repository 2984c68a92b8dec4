"""An oracle for the tractor pulling N on-axle trailers: sympy.physics.mechanics (KanesMethod with the
velocity constraints), modelled afresh from rigid bodies.

The tractor is the two-wheeled robot (body with its centre of mass d ahead of the axle, two wheels
spinning about the axle); trailer i is a rigid body with its centre of mass on its axle, hitched at
the previous body's axle centre, the axle a distance L behind the hitch. The constraints are stated
on the bodies: no lateral velocity of the tractor's axle centre and of each trailer's axle centre,
and rolling without slip of both wheels (the contact point's forward velocity equals r times the
wheel's rate). Nothing here comes from the toolchain.
"""

from __future__ import annotations

import sympy as sp
import sympy.physics.mechanics as me


def kane_trailers(N: int):
    """(f, n): f(*q, *u, *physical, tau_r, tau_l) -> (mass_matrix_full, forcing_full), with the speeds
    u = (x_dot, y_dot, phi_dot, theta_r_dot, theta_l_dot, phi_1_dot, ...); KanesMethod orders the
    independent speeds (theta_r_dot, theta_l_dot) first, so their rates are rows n, n + 1 of the solution."""
    names = ["x", "y", "phi", "th_r", "th_l", *(f"phi_{i}" for i in range(1, N + 1))]
    q = list(me.dynamicsymbols(" ".join(names)))
    n = len(q)
    u = list(me.dynamicsymbols(f"u1:{n + 1}"))
    b, d, r, m_c, m_w, I_c, I_w, I_m, m_t, I_t, L, tau_r, tau_l = sp.symbols(
        "b d r m_c m_w I_c I_w I_m m_t I_t L tau_r tau_l")
    x, y, phi, th_r, th_l, *phis = q
    Nf = me.ReferenceFrame("N")
    O = me.Point("O")
    O.set_vel(Nf, 0)
    Bf = Nf.orientnew("B", "Axis", (phi, Nf.z))
    Wr = Bf.orientnew("Wr", "Axis", (th_r, Bf.y))
    Wl = Bf.orientnew("Wl", "Axis", (th_l, Bf.y))
    sub = {sp.diff(qi): ui for qi, ui in zip(q, u, strict=True)}
    P0 = O.locatenew("P0", x * Nf.x + y * Nf.y)
    P0.set_vel(Nf, u[0] * Nf.x + u[1] * Nf.y)
    Bf.set_ang_vel(Nf, u[2] * Nf.z)
    Wr.set_ang_vel(Nf, u[2] * Nf.z + u[3] * Bf.y)
    Wl.set_ang_vel(Nf, u[2] * Nf.z + u[4] * Bf.y)
    Pc = P0.locatenew("Pc", d * Bf.x)
    Pr = P0.locatenew("Pr", -b * Bf.y)
    Pl = P0.locatenew("Pl", b * Bf.y)
    for P in (Pc, Pr, Pl):
        P.v2pt_theory(P0, Nf, Bf)
    bodies = [
        me.RigidBody("body", Pc, Bf, m_c, (me.inertia(Bf, 0, 0, I_c), Pc)),
        me.RigidBody("wr", Pr, Wr, m_w, (me.inertia(Bf, I_m, I_w, I_m), Pr)),
        me.RigidBody("wl", Pl, Wl, m_w, (me.inertia(Bf, I_m, I_w, I_m), Pl)),
    ]
    cons = [P0.vel(Nf).dot(Bf.y), Pr.vel(Nf).dot(Bf.x) - r * u[3], Pl.vel(Nf).dot(Bf.x) - r * u[4]]
    hitch = P0
    for i, ph in enumerate(phis):
        Tf = Nf.orientnew(f"T{i + 1}", "Axis", (ph, Nf.z))
        Tf.set_ang_vel(Nf, u[5 + i] * Nf.z)
        axle = hitch.locatenew(f"A{i + 1}", -L * Tf.x)
        axle.v2pt_theory(hitch, Nf, Tf)
        bodies.append(me.RigidBody(f"trailer{i + 1}", axle, Tf, m_t, (me.inertia(Tf, 0, 0, I_t), axle)))
        cons.append(axle.vel(Nf).dot(Tf.y))
        hitch = axle
    cons = [sp.expand(c.subs(sub)) for c in cons]
    loads = [(Wr, tau_r * Bf.y), (Wl, tau_l * Bf.y), (Bf, -(tau_r + tau_l) * Bf.y)]
    kd = [sp.diff(qi) - ui for qi, ui in zip(q, u, strict=True)]
    dep = [u[0], u[1], u[2], *u[5:]]
    km = me.KanesMethod(Nf, q_ind=q, u_ind=[u[3], u[4]], u_dependent=dep, kd_eqs=kd, velocity_constraints=cons)
    km.kanes_equations(bodies, loads)
    syms = [*q, *u, b, d, r, m_c, m_w, I_c, I_w, I_m, m_t, I_t, L, tau_r, tau_l]
    return sp.lambdify(syms, (km.mass_matrix_full, km.forcing_full), "numpy", cse=True), n
