"""Potential fields of Ge & Cui (2000), derived symbolically and emitted like any other module.

For a point robot q = (x, y) in the plane:

    U_att  = 1/2 xi rho_g^m,  m = 1 or 2                                   (eq. 1)
    U_rep  = 1/2 eta (1/rho_o - 1/rho0)^2            if rho_o <= rho0, else 0   (eq. 3, classic)
    U_new  = 1/2 eta (1/rho_o - 1/rho0)^2 rho_g^n    if rho_o <= rho0, else 0   (the new potential, n > 0)

rho_g = |q - q_goal|; rho_o is the distance to the obstacle's *surface*: |q - c| - R for a circle of
centre c and radius R (a point is a circle of radius 0), and the distance to the closest point of
a segment for a wall. Forces F = -grad U are derived symbolically, never by finite differences.
Several obstacles add up (the runtime sums the per-obstacle functions, or the C ``_sum`` entry points).
"""

from __future__ import annotations

import sympy as sp

from nhcodegen.spec.digests import digest
from nhcodegen.spec.module_spec import FunctionSpec, Group, ModuleSpec

x, y = sp.symbols("x y")
gx, gy = sp.symbols("x_goal y_goal")
cx, cy, R = sp.symbols("c_x c_y R")
ax, ay, bx, by = sp.symbols("a_x a_y b_x b_y")
xi = sp.Symbol("xi")
eta, rho0, n = sp.symbols("eta rho0 n")

Q = Group("q", (x, y), "robot position", ("m", "m"))
GOAL = Group("goal", (gx, gy), "goal position", ("m", "m"))
CIRCLE = Group("circle", (cx, cy, R), "circular obstacle: centre and radius (0 for a point)", ("m", "m", "m"))
WALL = Group("wall", (ax, ay, bx, by), "wall: the segment from a to b", ("m", "m", "m", "m"))
ATT = Group("att", (xi,), "attractive scaling factor xi")
REP = Group("rep", (eta, rho0), "repulsive scaling factor eta and influence distance rho0", ("", "m"))
REP_N = Group("rep_n", (eta, rho0, n), "eta, rho0 and the exponent n > 0 of the new potential", ("", "m", ""))


def rho_goal() -> sp.Expr:
    """rho(q, q_goal), the distance from the point to the goal (Ge & Cui eq. 1)."""
    return sp.sqrt((x - gx) ** 2 + (y - gy) ** 2)


def rho_circle() -> sp.Expr:
    """Distance from q to the surface of the circle (negative inside)."""
    return sp.sqrt((x - cx) ** 2 + (y - cy) ** 2) - R


def rho_wall() -> sp.Expr:
    """Distance from q to the segment a-b: to the projection, clamped to the end points."""
    dx, dy = bx - ax, by - ay
    s = ((x - ax) * dx + (y - ay) * dy) / (dx**2 + dy**2)
    s = sp.Piecewise((0, s < 0), (1, s > 1), (s, True))
    px, py = ax + s * dx, ay + s * dy
    return sp.sqrt((x - px) ** 2 + (y - py) ** 2)


def U_att(m: int) -> sp.Expr:
    """The attractive potential 1/2 xi rho_goal^m, m = 1 or 2 (Ge & Cui eq. 1)."""
    return xi * rho_goal() ** m / 2


def U_classic(rho: sp.Expr) -> sp.Expr:
    """The classic repulsive potential of distance ``rho`` to the obstacle (Ge & Cui eq. 3)."""
    return sp.Piecewise((eta * (1 / rho - 1 / rho0) ** 2 / 2, rho <= rho0), (0, True))


def U_new(rho: sp.Expr) -> sp.Expr:
    """The new repulsive potential 1/2 eta (1/rho - 1/rho0)^2 rho_goal^n inside rho0, 0 outside (Ge & Cui Sec. III)."""
    rg = sp.Pow((x - gx) ** 2 + (y - gy) ** 2, n / 2)  # rho_g^n
    return sp.Piecewise((eta * (1 / rho - 1 / rho0) ** 2 * rg / 2, rho <= rho0), (0, True))


def force(U: sp.Expr) -> sp.Matrix:
    """F = -grad U in (x, y)."""
    return sp.Matrix([-sp.diff(U, x), -sp.diff(U, y)])


def potential_module() -> ModuleSpec:
    """The module specification of generated/potentials/: distances, potentials and their forces -grad U
    for circles and walls, and kappa."""
    fns: list[FunctionSpec] = [
        FunctionSpec("rho_circle", (Q, CIRCLE), sp.Matrix([rho_circle()]), "distance to a circle's surface"),
        FunctionSpec("rho_wall", (Q, WALL), sp.Matrix([rho_wall()]), "distance to a wall segment"),
    ]
    for m in (1, 2):
        U = U_att(m)
        fns.append(FunctionSpec(f"U_att{m}", (Q, GOAL, ATT), sp.Matrix([U]), f"attractive potential, m = {m}",
                                "Ge & Cui eq. 1"))
        fns.append(FunctionSpec(f"F_att{m}", (Q, GOAL, ATT), force(U), f"attractive force -grad U_att, m = {m}",
                                "Ge & Cui eq. 2"))
    for kind, rho, group in (("circle", rho_circle(), CIRCLE), ("wall", rho_wall(), WALL)):
        Uc, Un = U_classic(rho), U_new(rho)
        fns += [
            FunctionSpec(f"U_rep_{kind}", (Q, group, REP), sp.Matrix([Uc]),
                         f"classic repulsive potential of one {kind}", "Ge & Cui eq. 3"),
            FunctionSpec(f"F_rep_{kind}", (Q, group, REP), force(Uc),
                         f"classic repulsive force of one {kind}", "-grad of Ge & Cui eq. 3"),
            FunctionSpec(f"U_new_{kind}", (Q, GOAL, group, REP_N), sp.Matrix([Un]),
                         f"new repulsive potential of one {kind} (vanishes at the goal)", "Ge & Cui Sec. III"),
            FunctionSpec(f"F_new_{kind}", (Q, GOAL, group, REP_N), force(Un),
                         f"new repulsive force of one {kind}", "Ge & Cui Sec. III"),
        ]
    from nhcodegen.potentials.kappa_condition import kappa_function

    fns.append(kappa_function())
    return ModuleSpec(
        robot="potentials",
        description="Potential fields for path planning (Ge & Cui 2000): attractive, classic and new repulsive.",
        functions=fns,
        constants={"Q_NAMES": Q.names, "GOAL_NAMES": GOAL.names, "CIRCLE_NAMES": CIRCLE.names,
                   "WALL_NAMES": WALL.names},
        units={"x": "m", "y": "m", "x_goal": "m", "y_goal": "m", "c_x": "m", "c_y": "m", "R": "m", "rho0": "m"},
        inputs_digest=digest(*(sp.srepr(f.output) for f in fns)),
    )
