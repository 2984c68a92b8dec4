"""The mobile robot with two actuated wheels of Section IV (Fig. 1), eqs. (20)-(55)."""

import sympy as sp

from nhcodegen.model import Coordinates, KinematicController, Robot

q = Coordinates("x y phi theta_r theta_l")  # eq. (20)
x, y, phi, theta_r, theta_l = q.q
x_dot, y_dot, phi_dot, theta_r_dot, theta_l_dot = q.dq
b, d, r, m_c, m_w, I_c, I_w, I_m = sp.symbols("b d r m_c m_w I_c I_w I_m")
c, s = sp.cos(phi), sp.sin(phi)

# eq. (25): no side slip of P0, rolling of the right and the left wheel
A = sp.Matrix([
    [s, -c, 0, 0, 0],
    [c, s, b, -r, 0],
    [c, s, -b, 0, -r],
])


def speed2(vx, vy):
    return vx**2 + vy**2


# kinetic energy: body (centre of mass Pc a distance d ahead of P0), two wheels at -b and +b
T = (
    m_c / 2 * speed2(x_dot - d * s * phi_dot, y_dot + d * c * phi_dot)
    + I_c / 2 * phi_dot**2
    + m_w / 2 * speed2(x_dot + b * c * phi_dot, y_dot + b * s * phi_dot)  # right wheel
    + m_w / 2 * speed2(x_dot - b * c * phi_dot, y_dot - b * s * phi_dot)  # left wheel
    + I_m * phi_dot**2  # both wheels about a diameter
    + I_w / 2 * (theta_r_dot**2 + theta_l_dot**2)  # both wheels about the axle
)

# the motors' torques act on the wheel angles
B = sp.Matrix([[0, 0], [0, 0], [0, 0], [1, 0], [0, 1]])

robot = Robot(
    name="diffdrive",
    description="Mobile robot with two actuated wheels, Fukao et al. (2000) Section IV.",
    q=q,
    pose=(x, y, phi),
    A=A,
    T=T,
    U=0,
    B=B,
    parameters={b: 0.75, d: 0.3, r: 0.15, m_c: 30.0, m_w: 1.0, I_c: 15.625, I_w: 0.005, I_m: 0.0025},
    unknown=[b, d, r, m_c, m_w, I_c, I_w, I_m],
    independent_velocities=[theta_r, theta_l],  # nu = (theta_r_dot, theta_l_dot), eq. (30)
    domains={b: "positive", r: "positive", m_c: "positive", I_c: "positive", d: "nonnegative", m_w: "nonnegative",
             I_w: "nonnegative", I_m: "nonnegative"},
    input_names=("tau_r", "tau_l"),
    drawing={"body": (2.0, 1.3), "offset": "d", "wheels": [(0.0, "-b", "r"), (0.0, "b", "r")]},  # Fig. 1; a = 2 m
    plant_model="diffdrive.xml",  # the same robot in MuJoCo (sphere wheels, a frictionless caster)
    units={"x": "m", "y": "m", "phi": "rad", "theta_r": "rad", "theta_l": "rad", "nu1": "rad/s",
           "nu2": "rad/s", "b": "m", "d": "m", "r": "m", "m_c": "kg", "m_w": "kg", "I_c": "kg m^2",
           "I_w": "kg m^2", "I_m": "kg m^2", "tau_r": "N m", "tau_l": "N m"},
)

# ---- the adaptive kinematic controller of Section IV-B (a modified Kanayama controller) ----
x_r, y_r, phi_r = sp.symbols("x_r y_r phi_r")
v_r, w_r = sp.symbols("v_r w_r")
a1_hat, a2_hat = sp.symbols("a1_hat a2_hat")
K1, K2, K3, k_d, gamma1, gamma2, gamma, lambda_, delta = sp.symbols(
    "K1 K2 K3 k_d gamma1 gamma2 gamma lambda_ delta"
)

# eq. (34): the error of the reference robot seen from the real one
e = sp.Matrix([[c, s, 0], [-s, c, 0], [0, 0, 1]]) * sp.Matrix([x_r - x, y_r - y, phi_r - phi])
e1, e2, e3 = e
v_f = v_r * sp.cos(e3) + K1 * e1  # eq. (35)
w_f = w_r + v_r * K2 * e2 + K3 * sp.sin(e3)  # eq. (35), as printed (docs/paper-notes.md)
a1, a2 = 1 / r, b / r  # eq. (40)
q_r_dot = sp.Matrix([v_r * sp.cos(phi_r), v_r * sp.sin(phi_r), w_r])  # eq. (33): the reference robot
a2_projection = {a2_hat: (delta, (2 - sp.sqrt(2)) / 2 * delta)}  # f of (47) acts at or below delta; eq. (51)
REF_UNITS = {"x_r": "m", "y_r": "m", "phi_r": "rad", "v_r": "m/s", "w_r": "rad/s", "v_r_dot": "m/s^2",
             "w_r_dot": "rad/s^2"}
ERROR_UNITS = {"e1": "m", "e2": "m", "e3": "rad"}


def projection(f0):
    """f of eq. (47), the term that keeps a2_hat up, for the a2_hat law's own term f0."""
    return sp.Piecewise((0, a2_hat > delta), ((1 - a2_hat / delta) ** 2 * (f0**2 + 1), True))


f0 = gamma2 * w_f * sp.sin(e3) / K2

controller = KinematicController(
    name="fukao",
    pose=(x_r, y_r, phi_r),
    q_r=(x_r, y_r, phi_r),
    q_r_dot=q_r_dot,
    u_r=(v_r, w_r),
    a_hat=(a1_hat, a2_hat),
    a=(a1, a2),
    nu_c=sp.Matrix([[a1_hat, a2_hat], [a1_hat, -a2_hat]]) * sp.Matrix([v_f, w_f]),  # eq. (41)
    T=sp.Matrix([gamma1 * e1 * v_f, f0 + projection(f0)]),  # eqs. (46)-(47)
    V1=(e1**2 + e2**2) / 2 + (1 - sp.cos(e3)) / K2  # eqs. (37), (44)
    + (a1_hat - a1) ** 2 / (2 * gamma1 * a1) + (a2_hat - a2) ** 2 / (2 * gamma2 * a2),
    gains={K1: 5.0, K2: 5.0, K3: 5.0, k_d: 5.0, gamma1: 5.0, gamma2: 5.0, gamma: 5.0, lambda_: 5.0, delta: 0.5},
    dissipation=K1 * e1**2 + K3 * sp.sin(e3) ** 2 / K2,  # eq. (38); plus the projection term of eq. (48)
    outputs={"errors": (("e1", "e2", "e3"), e)},
    projections=a2_projection,
    converges_if={w_r: "zero", v_r: "positive"},  # Theorem IV.1: v_r does not go to zero, w_r does (Remark IV.1)
    domains={K1: "positive", K2: "positive", K3: "positive", gamma1: "positive", gamma2: "positive", delta: "positive"},
    equations={"projection_bounds": "eqs. 47, 51", "errors": "eq. 34",
               "nu_c": "eq. 41", "a_hat_dot": "eqs. 46-47", "V1": "eq. 44",
               "tau": "eqs. 13, 52", "theta_hat_dot": "eqs. 15, 54-55", "p_hat_dot": "eqs. 16, 53",
               "dV1_dq": "after eq. 55", "a": "eq. 40"},
    units={**ERROR_UNITS, **REF_UNITS},
)

# ---- a second controller: Kanayama et al. (1990) with known kinematics (Fierro & Lewis 1997) ----
# r and b are unknown to Theorem III.1 (it adapts theta and p), but this kinematic law is given them
# as design gains r_n, b_n ("known to the designer"); a scenario sets them to the true values.
r_n, b_n = sp.symbols("r_n b_n")
v_c = v_r * sp.cos(e3) + K1 * e1  # Kanayama et al. (1990), eq. (35)
w_c = w_r + v_r * K2 * e2 + K3 * sp.sin(e3)

kanayama = KinematicController(
    name="kanayama",
    description="Kanayama et al. (1990) with the kinematics known to the designer (Fierro & Lewis 1997).",
    pose=(x_r, y_r, phi_r),
    q_r=(x_r, y_r, phi_r),
    q_r_dot=q_r_dot,
    u_r=(v_r, w_r),
    a_hat=(),
    a=(),
    # (v_c, w_c) -> wheel rates through the designer's r_n, b_n: theta_r_dot = (v + b w) / r
    nu_c=sp.Matrix([(v_c + b_n * w_c) / r_n, (v_c - b_n * w_c) / r_n]),
    T=sp.zeros(0, 1),
    V1=(e1**2 + e2**2) / 2 + (1 - sp.cos(e3)) / K2,  # eq. (37)
    gains={K1: 5.0, K2: 5.0, K3: 5.0, k_d: 5.0, gamma: 5.0, lambda_: 5.0, r_n: 0.15, b_n: 0.75},
    dissipation=K1 * e1**2 + K3 * sp.sin(e3) ** 2 / K2,  # eq. (38) with exact kinematics
    assumes={r_n: r, b_n: b},  # the law is given the kinematics: its claim holds when r_n = r, b_n = b
    domains={K1: "positive", K2: "positive", K3: "positive", r_n: "positive", b_n: "positive"},
    outputs={"errors": (("e1", "e2", "e3"), e)},
    equations={"errors": "eq. 34", "nu_c": "eq. 35 (Kanayama), wheel rates", "V1": "eq. 37",
               "tau": "eq. 13", "theta_hat_dot": "eq. 15", "p_hat_dot": "eq. 16"},
    units={**REF_UNITS, "r_n": "m", "b_n": "m"},
)


# ---- a third controller, adaptive: e -> 0 on curved references too (beyond Remark IV.1) ----
# Adaptive backstepping on the heading (Jiang & Nijmeijer, "Tracking control of mobile robots: a case
# study in backstepping", Automatica 33(7), 1997, with the virtual heading error alpha(e2)), made
# adaptive in the paper's way (estimates of a1 = 1/r, a2 = b/r multiplying the commands, eq. 41) with
# the Lyapunov function and the cancellations derived here (README, "Beyond Remark IV.1"):
#
#   alpha = -2 atan(K4 e2)                      the heading error that steers e2 to zero
#   z     = e3 - alpha                          V1 = (e1^2 + e2^2)/2 + 4 (1 - cos(z/2))/K2 + sum a~^2/(2 gamma_i a_i)
#   w_f   = w_r - alpha' v_r sin e3 + K2 v_r e2 cos((e3 + alpha)/2) + 2 K3 sin(z/2)
#   A     = v_r cos e3 + (2/K2) sin(z/2) alpha' w_f,   nu1 + nu2 = 2 (a1_hat A + K1 e1),  nu1 - nu2 = 2 a2_hat w_f
#   a1_hat_dot = gamma1 e1 A,   a2_hat_dot = gamma2 (2/K2) sin(z/2) (1 - alpha' e1) w_f
#
# along the kinematic loop V1_dot = -W with W = K1 r e1^2 + 2 K4 v_r e2^2/(1 + K4^2 e2^2)
# + (4 K3/K2) sin^2(z/2) >= 0 whenever v_r >= 0; W vanishes only at e = 0 when v_r > 0, so e -> 0 for
# any bounded reference with v_r >= v_min > 0 and bounded derivatives (w_r need not go to zero), without
# projection and without assuming persistent excitation; on a curve e -> 0 forces a2_hat -> b/r, so the
# errors vanish as fast as a2_hat learns (README, "What converging on curves costs, measured").
K4 = sp.Symbol("K4")
atan_e2 = sp.atan(K4 * e2)
alpha = -2 * atan_e2
alpha_p = -2 * K4 / (1 + K4**2 * e2**2)  # d alpha / d e2
z_half = e3 / 2 + atan_e2  # (e3 - alpha)/2
w_c = w_r - alpha_p * v_r * sp.sin(e3) + K2 * v_r * e2 * sp.cos(e3 / 2 - atan_e2) + 2 * K3 * sp.sin(z_half)
A_c = v_r * sp.cos(e3) + 2 / K2 * sp.sin(z_half) * alpha_p * w_c

curved = KinematicController(
    name="curved",
    description="Adaptive backstepping on the heading (after Jiang & Nijmeijer 1997): converges on curved "
                "references with r and b unknown.",
    pose=(x_r, y_r, phi_r),
    q_r=(x_r, y_r, phi_r),
    q_r_dot=q_r_dot,
    u_r=(v_r, w_r),
    a_hat=(a1_hat, a2_hat),
    a=(a1, a2),
    nu_c=sp.Matrix([[a1_hat, a2_hat], [a1_hat, -a2_hat]]) * sp.Matrix([A_c, w_c]) + K1 * e1 * sp.Matrix([1, 1]),
    T=sp.Matrix([gamma1 * e1 * A_c, gamma2 * 2 / K2 * sp.sin(z_half) * (1 - alpha_p * e1) * w_c]),
    V1=(e1**2 + e2**2) / 2 + 4 * (1 - sp.cos(z_half)) / K2
    + (a1_hat - a1) ** 2 / (2 * gamma1 * a1) + (a2_hat - a2) ** 2 / (2 * gamma2 * a2),
    gains={K1: 5.0, K2: 5.0, K3: 5.0, K4: 4.0, k_d: 5.0, gamma1: 5.0, gamma2: 5.0, gamma: 5.0, lambda_: 5.0},
    dissipation=K1 * r * e1**2 - v_r * e2 * sp.sin(alpha) + 4 * K3 / K2 * sp.sin(z_half) ** 2,
    requires={v_r: "nonnegative"},  # forward references: W >= 0 needs v_r >= 0
    converges_if={v_r: "positive"},  # W vanishes only at e = 0 while v_r > 0
    domains={K1: "positive", K2: "positive", K3: "positive", K4: "positive", gamma1: "positive", gamma2: "positive"},
    outputs={"errors": (("e1", "e2", "e3"), e)},
    equations={"errors": "eq. 34", "tau": "eqs. 13, 52", "theta_hat_dot": "eqs. 15, 54-55",
               "p_hat_dot": "eqs. 16, 53", "a": "eq. 40"},
    units={**ERROR_UNITS, **REF_UNITS},
)


# ---- a fourth controller, adaptive: the paper's law on straight references, backstepping on curves ----
# Gain scheduling on the reference's turn rate. A filter state of the reference, sigma in [0, 1),
# follows w_r^2 / (w_r^2 + omega_0^2) at the rate k_sigma; the virtual heading error of the curved law above is scaled by
# it, alpha = -2 atan(K4 sigma e2), and the heading term of V1 is the paper's (1 - cos z)/K2 with
# z = e3 - alpha. Where sigma = 0 (a straight reference, w_r = 0 since the start) every term below is
# the paper's: v_f, w_f of eq. (35), nu_c of (41), the laws (46)-(47) and V1 of (44). Where sigma > 0
# the cross term e2 v_r sin e3 is cancelled exactly, as in the curved law (Jiang & Nijmeijer 1997),
# using sin e3 = sin z cos alpha + sin alpha - sin alpha tan(z/2) sin z (defined while |z| < pi):
#
#   w_f = w_r - alpha_e2 v_r sin e3 - alpha_sigma sigma_dot + K2 v_r e2 (cos alpha - sin alpha tan(z/2)) + K3 sin z
#   A   = v_r cos e3 + (sin z / K2) alpha_e2 w_f,   v_f = A + K1 e1 / (1 + K5 sigma),   nu_c = eq. (41) with v_f, w_f
#   a1_hat_dot = gamma1 e1 v_f,   a2_hat_dot = gamma2 (1 - alpha_e2 e1) w_f sin z / K2 + f   (f: eq. 47)
#
# along the kinematic loop V1_dot = -W, W = K1 e1^2/(1 + K5 sigma) + 2 K4 sigma v_r e2^2/(1 + K4^2 sigma^2 e2^2)
# + (K3/K2) sin^2 z >= 0 whenever v_r >= 0 (the projection adds eq. 48's non-positive term). So e -> 0 when
# v_r >= v_min > 0 with bounded derivatives and w_r either tends to zero (then sigma -> 0 and Theorem
# IV.1's argument applies) or stays away from zero (then W holds e2 as in the curved law). The forward
# gain is lowered on curves (K5) so that a1_hat learns at the rate the turn needs (README, "Beyond
# Remark IV.1"). A scenario starts sigma at its rest value for the reference at t = 0,
# w_r(0)^2 / (w_r(0)^2 + omega_0^2): 0 for the paper's reference.
K5, k_sigma, omega_0 = sp.symbols("K5 k_sigma omega_0")
sigma = sp.Symbol("sigma")
sigma_dot = k_sigma * (w_r**2 / (w_r**2 + omega_0**2) - sigma)
u_s = K4 * sigma * e2
alpha_s = -2 * sp.atan(u_s)
alpha_e2 = -2 * K4 * sigma / (1 + u_s**2)  # d alpha / d e2
alpha_sigma = -2 * K4 * e2 / (1 + u_s**2)  # d alpha / d sigma
z_s = e3 - alpha_s
z_s_half = e3 / 2 + sp.atan(u_s)
w_fs = (w_r - alpha_e2 * v_r * sp.sin(e3) - alpha_sigma * sigma_dot
        + K2 * v_r * e2 * (sp.cos(alpha_s) - sp.sin(alpha_s) * sp.sin(z_s_half) / sp.cos(z_s_half)) + K3 * sp.sin(z_s))
v_fs = v_r * sp.cos(e3) + sp.sin(z_s) / K2 * alpha_e2 * w_fs + K1 * e1 / (1 + K5 * sigma)
f0_s = gamma2 * (1 - alpha_e2 * e1) * w_fs * sp.sin(z_s) / K2

scheduled = KinematicController(
    name="scheduled",
    description="The paper's law on straight references, heading backstepping on curved ones (scheduled on the "
                "reference's turn rate): converges on curves with r and b unknown.",
    pose=(x_r, y_r, phi_r),
    q_r=(x_r, y_r, phi_r, sigma),
    q_r_dot=sp.Matrix.vstack(q_r_dot, sp.Matrix([sigma_dot])),  # eq. (33) and the filter
    u_r=(v_r, w_r),
    a_hat=(a1_hat, a2_hat),
    a=(a1, a2),
    nu_c=sp.Matrix([[a1_hat, a2_hat], [a1_hat, -a2_hat]]) * sp.Matrix([v_fs, w_fs]),  # eq. (41)
    T=sp.Matrix([gamma1 * e1 * v_fs, f0_s + projection(f0_s)]),  # eqs. (46)-(47) where sigma = 0
    V1=(e1**2 + e2**2) / 2 + (1 - sp.cos(z_s)) / K2  # eqs. (37), (44) where sigma = 0
    + (a1_hat - a1) ** 2 / (2 * gamma1 * a1) + (a2_hat - a2) ** 2 / (2 * gamma2 * a2),
    gains={K1: 5.0, K2: 5.0, K3: 5.0, K4: 4.0, K5: 3.0, k_sigma: 1.0, omega_0: 0.05, k_d: 5.0, gamma1: 5.0,
           gamma2: 5.0, gamma: 5.0, lambda_: 5.0, delta: 0.5},
    dissipation=K1 * e1**2 / (1 + K5 * sigma) - v_r * e2 * sp.sin(alpha_s) + K3 * sp.sin(z_s) ** 2 / K2,
    projections=a2_projection,  # as for the paper's law, eqs. (47), (51)
    requires={v_r: "nonnegative"},  # forward references: W >= 0 needs v_r >= 0
    converges_if={v_r: "positive"},  # and w_r tending to zero or staying away from it (see above)
    domains={K1: "positive", K2: "positive", K3: "positive", K4: "positive", K5: "nonnegative", k_sigma: "positive",
             omega_0: "positive", gamma1: "positive", gamma2: "positive", delta: "positive",
             sigma: (0.0, 1.0)},  # the filter keeps sigma in [0, 1] from a start there; W >= 0 needs it
    outputs={"errors": (("e1", "e2", "e3"), e)},
    equations={"projection_bounds": "eqs. 47, 51", "errors": "eq. 34", "nu_c": "eq. 41",
               "a_hat_dot": "eqs. 46-47 where sigma = 0", "V1": "eq. 44 where sigma = 0",
               "tau": "eqs. 13, 52", "theta_hat_dot": "eqs. 15, 54-55", "p_hat_dot": "eqs. 16, 53", "a": "eq. 40"},
    units={**ERROR_UNITS, **REF_UNITS, "sigma": "1", "k_sigma": "1/s", "omega_0": "rad/s"},
)

controllers = [controller, kanayama, curved, scheduled]
