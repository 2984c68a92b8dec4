"""A unicycle in (x, y, phi) with an explicit S and nu = (v, w): no kinematic unknowns.

Kanayama's law written out by hand, as derive/unicycle.py had it before it called the controller
library: the hostile-input catalogue mutates the law's text, which the library call hides.

It exercises what the two-wheeled robot does not: an explicit S(q) (checked against A S = 0), a
constraint structure with one constraint, force and torque inputs, and a kinematic controller with
no estimates (Kanayama et al. 1990, with exact kinematics), so that Theorem III.1 adapts only p.
"""

import sympy as sp

from nhcodegen.model import Coordinates, KinematicController, Robot

q = Coordinates("x y phi")
x, y, phi = q.q
x_dot, y_dot, phi_dot = q.dq
m, I = sp.symbols("m I")
c, s = sp.cos(phi), sp.sin(phi)

S = sp.Matrix([[c, 0], [s, 0], [0, 1]])

robot = Robot(
    name="unicycle",
    description="Unicycle with a forward force and a yaw torque; mass and inertia unknown.",
    q=q,
    pose=(x, y, phi),
    A=sp.Matrix([[s, -c, 0]]),
    T=m / 2 * (x_dot**2 + y_dot**2) + I / 2 * phi_dot**2,
    U=0,
    B=S,
    parameters={m: 10.0, I: 2.0},
    unknown=[m, I],
    S=S,
    domains={m: "positive", I: "positive"},
    nu_names=("v", "w"),
    drawing={"body": (0.6, 0.4)},
    input_names=("F", "M_z"),
    units={"x": "m", "y": "m", "phi": "rad", "v": "m/s", "w": "rad/s", "m": "kg", "I": "kg m^2",
           "F": "N", "M_z": "N m"},
)

x_r, y_r, phi_r = sp.symbols("x_r y_r phi_r")
v_r, w_r = sp.symbols("v_r w_r")
K1, K2, K3, k_d, gamma, lambda_ = sp.symbols("K1 K2 K3 k_d gamma lambda_")
e = sp.Matrix([[c, s, 0], [-s, c, 0], [0, 0, 1]]) * sp.Matrix([x_r - x, y_r - y, phi_r - phi])
e1, e2, e3 = e

controller = KinematicController(
    name="kanayama",
    pose=(x_r, y_r, phi_r),
    q_r=(x_r, y_r, phi_r),
    q_r_dot=sp.Matrix([v_r * sp.cos(phi_r), v_r * sp.sin(phi_r), w_r]),
    u_r=(v_r, w_r),
    a_hat=(),
    a=(),
    nu_c=sp.Matrix([v_r * sp.cos(e3) + K1 * e1, w_r + v_r * K2 * e2 + K3 * sp.sin(e3)]),
    T=sp.zeros(0, 1),
    V1=(e1**2 + e2**2) / 2 + (1 - sp.cos(e3)) / K2,
    dissipation=K1 * e1**2 + K3 * sp.sin(e3) ** 2 / K2,
    gains={K1: 2.0, K2: 5.0, K3: 3.0, k_d: 5.0, gamma: 2.0, lambda_: 1.0},
    outputs={"errors": (("e1", "e2", "e3"), e)},
    domains={K1: "positive", K2: "positive", K3: "positive"},
    equations={"errors": "eq. 34", "nu_c": "eq. 35"},
    units={"e1": "m", "e2": "m", "e3": "rad", "x_r": "m", "y_r": "m", "phi_r": "rad", "v_r": "m/s", "w_r": "rad/s"},
)
