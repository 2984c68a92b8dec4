"""The Whipple bicycle of the benchmark of Meijaard, Papadopoulos, Ruina & Schwab (2007): plant only.

Four rigid bodies (rear wheel R, rear frame with rider B, front frame H, front wheel F), two knife-edge
wheels rolling without slip on level ground, gravity. The axes are the paper's: x forward, y to the
right, z down. q = (x, y, psi, phi, theta, delta, theta_R, theta_F): the rear contact point P, yaw,
lean (roll), rear-frame pitch, steer, and the wheels' angles relative to their frames. Rolling gives
four rows of A (the horizontal velocity of each wheel's material contact point vanishes); the front
contact staying on the ground is a holonomic constraint f(phi, theta, delta) = 0 whose gradient joins
A (Robot(holonomic=...)). The front contact direction is normalized by sqrt(1 - (n_z . h_y)**2): an
algebraic function of q that the normal form keeps as an atom with its relation.

nu = (phi_dot, delta_dot, theta_R_dot), B_bar = I: a lean torque, a steer torque and the rear wheel's
torque. The parameters are the benchmark's (Table 1 of the paper); the upright straight run at speed v
(theta_R_dot = -v / r_R) is a steady motion, and `nhcodegen.symbolic`'s linearization in minimal
coordinates gives its lean-steer eigenvalues (examples/bicycle_eigenvalues.py, tests/test_bicycle.py).
"""

import math

import sympy as sp
from sympy.physics.vector import ReferenceFrame, dynamicsymbols

from nhcodegen.model import Coordinates, Robot

q = Coordinates("x y psi phi theta delta theta_R theta_F")
names = [str(s) for s in q.q]

# Table 1 of Meijaard et al. (2007)
w, c, lam, g = sp.symbols("w c lam g")
r_R, m_R, I_Rxx, I_Ryy = sp.symbols("r_R m_R I_Rxx I_Ryy")
x_B, z_B, m_B, I_Bxx, I_Byy, I_Bzz, I_Bxz = sp.symbols("x_B z_B m_B I_Bxx I_Byy I_Bzz I_Bxz")
x_H, z_H, m_H, I_Hxx, I_Hyy, I_Hzz, I_Hxz = sp.symbols("x_H z_H m_H I_Hxx I_Hyy I_Hzz I_Hxz")
r_F, m_F, I_Fxx, I_Fyy = sp.symbols("r_F m_F I_Fxx I_Fyy")
parameters = {
    w: 1.02, c: 0.08, lam: math.pi / 10, g: 9.81,
    r_R: 0.3, m_R: 2.0, I_Rxx: 0.0603, I_Ryy: 0.12,
    x_B: 0.3, z_B: -0.9, m_B: 85.0, I_Bxx: 9.2, I_Byy: 11.0, I_Bzz: 2.8, I_Bxz: 2.4,
    x_H: 0.9, z_H: -0.7, m_H: 4.0, I_Hxx: 0.05892, I_Hyy: 0.06, I_Hzz: 0.00708, I_Hxz: -0.00756,
    r_F: 0.35, m_F: 3.0, I_Fxx: 0.1405, I_Fyy: 0.28,
}

# the kinematics with functions of time, then written in q and q_dot
t = dynamicsymbols._t
qt = dynamicsymbols(" ".join(names))
x_t, y_t, psi_t, phi_t, theta_t, delta_t, thR_t, thF_t = qt
N = ReferenceFrame("N")
Yaw = N.orientnew("Yaw", "Axis", [psi_t, N.z])
L = Yaw.orientnew("L", "Axis", [phi_t, Yaw.x])  # leaned: the rear wheel's plane is L's x-z plane
Bf = L.orientnew("Bf", "Axis", [theta_t, L.y])  # rear frame
E = Bf.orientnew("E", "Axis", [lam, Bf.y])  # E.z along the steer axis, pointing down
H = E.orientnew("H", "Axis", [delta_t, E.z])  # front frame
Hb = H.orientnew("Hb", "Axis", [-lam, H.y])  # fixed in H, equal to Bf when delta = 0 (Table 1's axes)

P = x_t * N.x + y_t * N.y  # rear contact point
W_R = P - r_R * L.z  # rear wheel centre
G_B = W_R + x_B * Bf.x + (z_B + r_R) * Bf.z
Q = W_R + (w + c) * Bf.x + r_R * Bf.z  # where the steer axis meets the ground in the reference state
W_F = Q - c * Hb.x - r_F * Hb.z  # front wheel centre
G_H = Q + (x_H - w - c) * Hb.x + z_H * Hb.z
down = N.z - (N.z & H.y) * H.y  # in the front wheel's plane, towards the ground
C_F = W_F + r_F * down / sp.sqrt(down & down)  # front contact point

rates = {sp.Derivative(v, t): sp.Symbol(f"{n}_dot") for v, n in zip(qt, names, strict=True)}
plain = {v: sp.Symbol(n) for v, n in zip(qt, names, strict=True)}


def _q(e):
    """An expression of the functions of time in q and q_dot."""
    return sp.sympify(e).xreplace(rates).xreplace(plain)


def _velocity(point):
    return point.to_matrix(N).diff(t)


def _omega(frame, extra=0):
    return (frame.ang_vel_in(N) + extra).to_matrix(frame)


def inertia(ixx, iyy, izz, ixz=0):
    """An inertia matrix in a body's axes (x-z symmetric, as Table 1's)."""
    return sp.Matrix([[ixx, 0, ixz], [0, iyy, 0], [ixz, 0, izz]])


def _energy(point, mass, frame, I_mat, extra=0):
    """T of a rigid body: its mass at ``point``, ``I_mat`` in ``frame``'s axes, angular velocity that of
    ``frame`` plus ``extra`` (a wheel's spin)."""
    v = _velocity(point)
    om = _omega(frame, extra)
    return mass / 2 * (v.T * v)[0] + (om.T * I_mat * om)[0] / 2


T = _q(
    _energy(W_R, m_R, Bf, inertia(I_Rxx, I_Ryy, I_Rxx), thR_t.diff(t) * Bf.y)
    + _energy(G_B, m_B, Bf, inertia(I_Bxx, I_Byy, I_Bzz, I_Bxz))
    + _energy(G_H, m_H, Hb, inertia(I_Hxx, I_Hyy, I_Hzz, I_Hxz))
    + _energy(W_F, m_F, Hb, inertia(I_Fxx, I_Fyy, I_Fxx), thF_t.diff(t) * H.y)
)
U = _q(-g * sum(m * (pt & N.z) for m, pt in ((m_R, W_R), (m_B, G_B), (m_H, G_H), (m_F, W_F))))

# rolling: the material contact points of both wheels have no horizontal velocity
v_PR = W_R.to_matrix(N).diff(t) + (Bf.ang_vel_in(N) + thR_t.diff(t) * Bf.y).cross(P - W_R).to_matrix(N)
v_CF = W_F.to_matrix(N).diff(t) + (H.ang_vel_in(N) + thF_t.diff(t) * H.y).cross(C_F - W_F).to_matrix(N)
rolling = [_q(v_PR[0]), _q(v_PR[1]), _q(v_CF[0]), _q(v_CF[1])]
A = sp.Matrix([[sp.diff(row, qd) for qd in q.dq] for row in rolling])
front_on_ground = _q(C_F & N.z)  # f(phi, theta, delta) = 0

# torques on lean, steer and the rear wheel
B = sp.zeros(8, 3)
for col, k in enumerate((names.index("phi"), names.index("delta"), names.index("theta_R"))):
    B[k, col] = 1

robot = Robot(
    name="bicycle",
    description="Whipple bicycle, the benchmark of Meijaard et al. (2007): plant only, Table 1's parameters.",
    q=q,
    pose=(q.q[0], q.q[1], q.q[2]),
    A=A,
    holonomic=[front_on_ground],
    T=T,
    U=U,
    B=B,
    parameters=parameters,
    unknown=(),
    independent_velocities=[q.q[3], q.q[5], q.q[6]],
    nu_names=("phi_rate", "delta_rate", "theta_R_rate"),
    input_names=("T_phi", "T_delta", "T_R"),
    units={"x": "m", "y": "m", "psi": "rad", "phi": "rad", "theta": "rad", "delta": "rad", "theta_R": "rad",
           "theta_F": "rad", "phi_rate": "rad/s", "delta_rate": "rad/s", "theta_R_rate": "rad/s",
           "T_phi": "N m", "T_delta": "N m", "T_R": "N m"},
)
