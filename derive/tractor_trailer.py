"""The two-wheeled robot of Section IV towing one on-axle trailer: mass and inertia unknown, geometry known.

q = (x, y, phi, theta_r, theta_l, phi_1). The trailer is hitched a known distance h behind the axle
midpoint P0 (h = 0: at P0); its axle centre P1 lies a known distance L behind the hitch, carries the
trailer's centre of mass, and has no lateral velocity (a fourth row of A). The trailer angle is a
dependent coordinate: phi_1_dot = (v sin(phi - phi_1) - h w cos(phi - phi_1)) / L, stable while the
tractor moves forward. The kinematic controller is the paper's (Section IV-B), acting on the tractor's
(x, y, phi); Theorem III.1 adapts the tractor's and the trailer's dynamic parameters (p) and r, b (theta).
"""

import sympy as sp
from diffdrive import B as _B_tractor
from diffdrive import I_c, I_m, I_w, b, c, d, m_c, m_w, r, s, speed2
from diffdrive import controller as flat_controller
from diffdrive import robot as flat

from nhcodegen.model import Coordinates, Robot

q = Coordinates("x y phi theta_r theta_l phi_1")
x, y, phi, theta_r, theta_l, phi_1 = q.q
x_dot, y_dot, phi_dot, theta_r_dot, theta_l_dot, phi_1_dot = q.dq
m_t, I_t, h, L = sp.symbols("m_t I_t h L")
c1, s1 = sp.cos(phi_1), sp.sin(phi_1)

# trailer axle centre P1 = P0 - h e_x(phi) - L e_x(phi_1), and its velocity
P1_dot = sp.Matrix([x_dot + h * s * phi_dot + L * s1 * phi_1_dot, y_dot - h * c * phi_dot - L * c1 * phi_1_dot])

# eq. (25) for the tractor, and no side slip of P1: -sin(phi_1) x1_dot + cos(phi_1) y1_dot = 0
no_slip = (-s1 * P1_dot[0] + c1 * P1_dot[1]).expand()
A = sp.Matrix([
    [s, -c, 0, 0, 0, 0],
    [c, s, b, -r, 0, 0],
    [c, s, -b, 0, -r, 0],
    [no_slip.coeff(v) for v in q.dq],
])

T = (
    m_c / 2 * speed2(x_dot - d * s * phi_dot, y_dot + d * c * phi_dot)
    + I_c / 2 * phi_dot**2
    + m_w / 2 * speed2(x_dot + b * c * phi_dot, y_dot + b * s * phi_dot)  # right wheel
    + m_w / 2 * speed2(x_dot - b * c * phi_dot, y_dot - b * s * phi_dot)  # left wheel
    + I_m * phi_dot**2
    + I_w / 2 * (theta_r_dot**2 + theta_l_dot**2)
    + m_t / 2 * speed2(P1_dot[0], P1_dot[1])  # trailer, centre of mass on its axle
    + I_t / 2 * phi_1_dot**2
)

B = _B_tractor.col_join(sp.zeros(1, 2))  # the motors act on the wheel angles only

robot = Robot(
    name="tractor_trailer",
    description="Two-wheeled robot of Fukao et al. (2000) towing one on-axle trailer of unknown mass and inertia.",
    q=q,
    pose=(x, y, phi),
    A=A,
    T=T,
    U=0,
    B=B,
    parameters={**flat.parameters, m_t: 10.0, I_t: 2.0, h: 0.2, L: 1.0},
    unknown=[*flat.unknown, m_t, I_t],
    domains={**flat.domains, m_t: "positive", I_t: "positive", h: "nonnegative", L: "positive"},
    independent_velocities=[theta_r, theta_l],
    input_names=flat.input_names,
    units={**flat.units, "phi_1": "rad", "m_t": "kg", "I_t": "kg m^2", "h": "m", "L": "m"},
    # the tractor as in Fig. 1; the trailer's axle L behind the hitch, h behind P0, its wheels 0.5 m out
    drawing={**flat.drawing, "trailers": [{"angle": "phi_1", "hitch": "h", "length": "L", "body": (1.0, 1.0),
                                           "wheels": [(0.0, -0.5, 0.2), (0.0, 0.5, 0.2)]}]},
)

# the paper's adaptive kinematic controller, acting on the tractor's pose
controller = flat_controller
