"""A car-like robot (rear-wheel drive, front-wheel steering) in (x, y, phi, psi) with an unknown
wheelbase L: an explicit S with a kinematic unknown (theta = 1/L, through tan(psi)) and a
constraint on a sum of angles (the front wheel's heading phi + psi). Plant only, no controller."""

import sympy as sp

from nhcodegen.model import Coordinates, Robot

q = Coordinates("x y phi psi")
x, y, phi, psi = q.q
x_dot, y_dot, phi_dot, psi_dot = q.dq
m, I, I_s, L = sp.symbols("m I I_s L")

# no side slip at the rear axle (x, y) and at the front axle, a distance L ahead, steered by psi
A = sp.Matrix([
    [sp.sin(phi), -sp.cos(phi), 0, 0],
    [sp.sin(phi + psi), -sp.cos(phi + psi), -L * sp.cos(psi), 0],
])
# nu = (v, omega_s): the rear axle's speed and the steering rate
S = sp.Matrix([[sp.cos(phi), 0], [sp.sin(phi), 0], [sp.tan(psi) / L, 0], [0, 1]])

robot = Robot(
    name="carlike",
    description="Car-like robot: rear-wheel drive, front steering, unknown wheelbase L.",
    q=q,
    pose=(x, y, phi),
    A=A,
    T=m / 2 * (x_dot**2 + y_dot**2) + I / 2 * phi_dot**2 + I_s / 2 * psi_dot**2,
    U=0,
    B=sp.Matrix([[sp.cos(phi), 0], [sp.sin(phi), 0], [0, 0], [0, 1]]),  # drive force along the heading, steering torque
    parameters={m: 800.0, I: 1200.0, I_s: 1.0, L: 2.5},
    unknown=[m, I, I_s, L],
    S=S,
    domains={m: "positive", I: "positive", I_s: "positive", L: "positive"},
    nu_names=("v", "omega_s"),
    input_names=("F", "T_s"),
    units={"x": "m", "y": "m", "phi": "rad", "psi": "rad", "v": "m/s", "omega_s": "rad/s", "m": "kg",
           "I": "kg m^2", "I_s": "kg m^2", "L": "m", "F": "N", "T_s": "N m"},
)
