"""The two-wheeled robot modelled independently with sympy.physics.mechanics (KanesMethod with the
velocity constraints of eq. 25): the tests' oracle and the derivation benchmark's baseline.

Run as a script it times, in this fresh process, import -> equations of motion -> a numerically
usable mass matrix and forcing (lambdified), and prints JSON.
"""

import json
import sys
import time

T0 = time.perf_counter()

import sympy as sp  # noqa: E402
import sympy.physics.mechanics as me  # noqa: E402


def kane_diffdrive(incline: bool):
    x, y, phi, th_r, th_l = me.dynamicsymbols("x y phi th_r th_l")
    u = me.dynamicsymbols("u1:6")
    b, d, r, m_c, m_w, I_c, I_w, I_m, g, alpha, tau_r, tau_l = sp.symbols(
        "b d r m_c m_w I_c I_w I_m g alpha tau_r tau_l")
    N = me.ReferenceFrame("N")
    O = me.Point("O")
    O.set_vel(N, 0)
    Bf = N.orientnew("B", "Axis", (phi, N.z))
    Wr = Bf.orientnew("Wr", "Axis", (th_r, Bf.y))
    Wl = Bf.orientnew("Wl", "Axis", (th_l, Bf.y))
    P0 = O.locatenew("P0", x * N.x + y * N.y)
    Pc = P0.locatenew("Pc", d * Bf.x)
    Pr = P0.locatenew("Pr", -b * Bf.y)
    Pl = P0.locatenew("Pl", b * Bf.y)
    q = [x, y, phi, th_r, th_l]
    qd = [sp.diff(v) for v in q]
    kd = [qd[i] - u[i] for i in range(5)]
    sub = dict(zip(qd, u, strict=True))
    P0.set_vel(N, (sp.diff(x) * N.x + sp.diff(y) * N.y).subs(sub))
    for P in (Pc, Pr, Pl):
        P.v2pt_theory(P0, N, Bf)
        P.set_vel(N, P.vel(N).subs(sub))
    Bf.set_ang_vel(N, u[2] * N.z)
    Wr.set_ang_vel(N, u[2] * N.z + u[3] * Bf.y)
    Wl.set_ang_vel(N, u[2] * N.z + u[4] * Bf.y)
    body = me.RigidBody("body", Pc, Bf, m_c, (me.inertia(Bf, 0, 0, I_c), Pc))
    wr = me.RigidBody("wr", Pr, Wr, m_w, (me.inertia(Bf, I_m, I_w, I_m), Pr))
    wl = me.RigidBody("wl", Pl, Wl, m_w, (me.inertia(Bf, I_m, I_w, I_m), Pl))
    # the constraints of eq. (25), in the generalized speeds
    c, s = sp.cos(phi), sp.sin(phi)
    cons = [s * u[0] - c * u[1], c * u[0] + s * u[1] + b * u[2] - r * u[3], c * u[0] + s * u[1] - b * u[2] - r * u[4]]
    loads = [(Wr, tau_r * Bf.y), (Wl, tau_l * Bf.y), (Bf, -(tau_r + tau_l) * Bf.y)]
    if incline:  # the plane rises along N.x: gravity pulls towards -x with g sin(alpha)
        for P, mass in ((Pc, m_c), (Pr, m_w), (Pl, m_w)):
            loads.append((P, -mass * g * sp.sin(alpha) * N.x))
    km = me.KanesMethod(N, q_ind=q, u_ind=[u[3], u[4]], u_dependent=[u[0], u[1], u[2]], kd_eqs=kd,
                        velocity_constraints=cons)
    km.kanes_equations([body, wr, wl], loads)
    # the full system in (q_dot, u_dot): kinematic, dynamic and differentiated constraint rows
    MM, F = km.mass_matrix_full, km.forcing_full
    syms = [*q, *u, b, d, r, m_c, m_w, I_c, I_w, I_m, g, alpha, tau_r, tau_l]
    return sp.lambdify(syms, (MM, F), "numpy"), u


if __name__ == "__main__":
    t_import = time.perf_counter() - T0
    t1 = time.perf_counter()
    f, _ = kane_diffdrive("--incline" in sys.argv)
    t_total = time.perf_counter() - T0
    print(json.dumps({"import_s": t_import, "eom_and_lambdify_s": time.perf_counter() - t1, "total_s": t_total}))
