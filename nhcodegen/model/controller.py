"""The user's adaptive kinematic controller (Assumption III.1, eqs. 10-12).

It states the reference robot (its state q_r, inputs u_r and kinematics q_r_dot = f(q_r, u_r), e.g.
eq. 33), the estimates a_hat with the true values a they estimate, the control nu_c(q, q_r, a_hat, u_r)
(eq. 10), the update laws a_hat_dot = T(q, q_r, a_hat, u_r) (eq. 11), the Lyapunov function
V1(q, q_r, a_tilde) (eq. 12), its design gains, and named extra outputs (e.g. the errors of eq. 34).

``gains`` holds every design parameter in the order of the generated PARAM_NAMES, including those of
Theorem III.1: ``k_d`` (K_d = k_d I in eq. 13), ``gamma`` (Gamma = gamma I, eq. 16) and ``lambda_``
(Lambda_i = lambda I, eq. 15; named ``lambda`` in the generated code).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field

import sympy as sp


@dataclass
class KinematicController:
    q_r: Sequence[sp.Symbol]
    q_r_dot: sp.Matrix
    u_r: Sequence[sp.Symbol]
    a_hat: Sequence[sp.Symbol]
    a: Sequence[sp.Expr]
    nu_c: sp.Matrix
    T: sp.Matrix
    V1: sp.Expr
    gains: Mapping[sp.Symbol, float]
    outputs: Mapping[str, tuple[Sequence[str], sp.Matrix]] = field(default_factory=dict)
    equations: Mapping[str, str] = field(default_factory=dict)
    units: Mapping[str, str] = field(default_factory=dict)

    def __post_init__(self) -> None:
        self.q_r = tuple(self.q_r)
        self.u_r = tuple(self.u_r)
        self.a_hat = tuple(self.a_hat)
        self.a = tuple(sp.sympify(x) for x in self.a)
        self.q_r_dot = sp.Matrix(self.q_r_dot)
        self.nu_c = sp.Matrix(self.nu_c)
        self.T = sp.Matrix(self.T)
        self.V1 = sp.sympify(self.V1)
        self.gains = {sp.Symbol(str(k)): float(v) for k, v in dict(self.gains).items()}

    @property
    def u_r_dot(self) -> tuple[sp.Symbol, ...]:
        return tuple(sp.Symbol(f"{u}_dot") for u in self.u_r)
