"""The two-wheeled robot of Section IV on a plane inclined by a known angle alpha (G_bar != 0).

The plane rises along the world x axis; gravity g and the slope alpha are known, every other
parameter is unknown. The kinematic controller is the paper's (Section IV-B), so Theorem III.1 adds
the gravity terms to the regressor and adapts their coefficients.
"""

import sympy as sp
from diffdrive import A, B, T, c, d, m_c, m_w, phi, q, x
from diffdrive import controller as flat_controller
from diffdrive import robot as flat

from nhcodegen.model import Robot

g, alpha = sp.symbols("g alpha")

# heights above the plane's base line: body centre of mass and the two wheel centres
U = g * sp.sin(alpha) * (m_c * (x + d * c) + 2 * m_w * x)

robot = Robot(
    name="diffdrive_incline",
    description="Two-wheeled robot of Fukao et al. (2000) on a plane inclined by a known angle alpha.",
    q=q,
    pose=flat.pose,
    domains={**flat.domains, g: "nonnegative", alpha: (-1.5, 1.5)},
    A=A,
    T=T,
    U=U,
    B=B,
    parameters={**flat.parameters, g: 9.81, alpha: 0.1},
    unknown=flat.unknown,
    independent_velocities=flat.independent_velocities,
    input_names=flat.input_names,
    units={**flat.units, "g": "m/s^2", "alpha": "rad"},
)

assert phi in q.q  # the same coordinates as the flat robot

# the paper's kinematic controller, unchanged: Theorem III.1 adds the gravity columns to Y
controller = flat_controller
