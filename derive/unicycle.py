"""A unicycle in (x, y, phi) with an explicit S and nu = (v, w): no kinematic unknowns.

It exercises what the two-wheeled robot does not: an explicit S(q) (checked against A S = 0), a
constraint structure with one constraint, force and torque inputs, and a kinematic controller with
no estimates (Kanayama et al. 1990, with exact kinematics), so that Theorem III.1 adapts only p.
"""

import sympy as sp

from nhcodegen.control import library
from nhcodegen.model import Coordinates, Robot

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

# Kanayama et al. (1990) with exact kinematics (nu = (v, w) itself), from the library
controller = library.kanayama(robot, gains={"K1": 2.0, "K3": 3.0, "gamma": 2.0, "lambda": 1.0}, description="")
