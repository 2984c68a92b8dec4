"""The two-wheeled robot of Section IV with the body's centre of mass offset both ahead of (d_x) and
beside (d_y, to the left) the axle midpoint P0, both unknown.

The lateral offset couples the forward and the turning motion: in (v, w) the inertia matrix has the
off-diagonal entry -m_c d_y, so M_bar in the wheel rates is no longer of the paper's form
[[p1, p2], [p2, p1]] (its diagonal entries differ); V_bar (from d_x) is that of eq. (29). The kinematic
controller is the paper's (Section IV-B), unchanged.
"""

import sympy as sp
from diffdrive import A, B, I_c, I_m, I_w, b, c, m_c, m_w, phi_dot, q, r, s, speed2, theta_l_dot, theta_r_dot, x_dot, y_dot
from diffdrive import controller as flat_controller
from diffdrive import robot as flat

from nhcodegen.model import Robot

d_x, d_y = sp.symbols("d_x d_y")

# body centre of mass Pc = P0 + d_x e_x + d_y e_y (e_x ahead, e_y to the left), two wheels at -b and +b
T = (
    m_c / 2 * speed2(x_dot - (d_x * s + d_y * c) * phi_dot, y_dot + (d_x * c - d_y * s) * phi_dot)
    + I_c / 2 * phi_dot**2
    + m_w / 2 * speed2(x_dot + b * c * phi_dot, y_dot + b * s * phi_dot)  # right wheel
    + m_w / 2 * speed2(x_dot - b * c * phi_dot, y_dot - b * s * phi_dot)  # left wheel
    + I_m * phi_dot**2  # both wheels about a diameter
    + I_w / 2 * (theta_r_dot**2 + theta_l_dot**2)  # both wheels about the axle
)

parameters = {b: 0.75, d_x: 0.3, d_y: 0.1, r: 0.15, m_c: 30.0, m_w: 1.0, I_c: 15.625, I_w: 0.005, I_m: 0.0025}

robot = Robot(
    name="diffdrive_offset",
    description="Two-wheeled robot whose centre of mass is offset ahead of and beside the axle midpoint.",
    q=q,
    pose=flat.pose,
    A=A,
    T=T,
    U=0,
    B=B,
    parameters=parameters,
    unknown=list(parameters),
    domains={k: v for k, v in flat.domains.items() if k != "d"},  # d_x, d_y: either sign
    independent_velocities=flat.independent_velocities,
    input_names=flat.input_names,
    units={**{k: v for k, v in flat.units.items() if k != "d"}, "d_x": "m", "d_y": "m"},
)

# the paper's adaptive kinematic controller (Section IV-B): Theorem III.1 adapts the new p
controller = flat_controller
