"""An oracle nobody here wrote: sympy.physics.mechanics (KanesMethod with the velocity constraints).

The two-wheeled robot is modelled afresh from rigid bodies (body with its centre of mass d ahead of
the axle, two wheels spinning about the axle); its independent accelerations must equal the
generated nu_dot = M_bar^-1 (B_bar tau - V_bar nu - G_bar) at random states.
"""

import numpy as np
import sympy as sp
import sympy.physics.mechanics as me

import nhcodegen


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


def _check(name: str, incline: bool):
    f, _ = kane_diffdrive(incline)
    gen = nhcodegen.load(name)
    rng = np.random.default_rng(7)
    phys = np.array([gen.PHYSICAL_DEFAULTS[k] for k in gen.PHYSICAL_NAMES])
    for _ in range(25):
        q = rng.uniform(-2, 2, 5)
        nu = rng.uniform(-3, 3, 2)
        tau = rng.uniform(-2, 2, 2)
        S = gen.S(q, phys)
        u = S @ nu  # constraint-consistent generalized speeds
        vals = dict(zip(gen.PHYSICAL_NAMES, phys, strict=True))
        g_al = [vals.get("g", 0.0), vals.get("alpha", 0.0)]
        MM, F = f(*q, *u, *phys[:8], *g_al, *tau)
        MM, F = np.array(MM, dtype=float), np.array(F, dtype=float).ravel()
        # KanesMethod orders the speeds independent first: u_dot = (u4, u5, u1, u2, u3)
        sol = np.linalg.solve(MM, F)[5:7]
        rhs = gen.plant_rhs(np.concatenate([q, nu]), tau, phys)
        np.testing.assert_allclose(rhs[-2:], sol, rtol=1e-10, atol=1e-12)


def test_kane_oracle_diffdrive():
    _check("diffdrive", incline=False)


def test_kane_oracle_incline():
    _check("diffdrive_incline", incline=True)
