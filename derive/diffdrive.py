"""The mobile robot with two actuated wheels of Section IV (Fig. 1), eqs. (20)-(55)."""

import sympy as sp

from nhcodegen.control import library
from nhcodegen.model import Coordinates, Robot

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

# ---- the kinematic controllers, from the library (nhcodegen/control/library.py) ----
controller = library.paper(robot)  # Section IV-B: the adaptive (modified Kanayama) law, eqs. (34)-(51)
kanayama = library.kanayama(robot)  # Kanayama et al. (1990), r and b given to the law as r_n, b_n
curved = library.curved(robot)  # adaptive heading backstepping: converges on curves (issue 12)
scheduled = library.scheduled(robot)  # the paper's law until the reference turns (issue 12)

controllers = [controller, kanayama, curved, scheduled]
