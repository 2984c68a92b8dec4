"""The reduction of eqs. (4)-(5): q_dot = S(q) nu and M_bar nu_dot + V_bar nu + G_bar = B_bar tau."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import sympy as sp

from nhcodegen.errors import ModelError
from nhcodegen.symbolic.differentiate import Differentiator
from nhcodegen.symbolic.dynamics import time_derivative
from nhcodegen.symbolic.simplify import entry_label, trig_normal_entry, trig_normal_matrix


def null_space_S(A: sp.Matrix, q: Sequence[sp.Symbol], independent: Sequence[int], model: str) -> sp.Matrix:
    """S(q) spanning the null space of A(q), with q_dot[independent] = nu (eq. 4).

    A q_dot = A_d q_dot_d + A_i nu = 0 gives q_dot_d = -A_d^-1 A_i nu, computed as
    -adj(A_d) A_i / det(A_d) so that only polynomial operations precede the normal form.
    """
    n = A.cols
    dep = [k for k in range(n) if k not in independent]
    A_d = A.extract(list(range(A.rows)), dep)
    A_i = A.extract(list(range(A.rows)), list(independent))
    det = trig_normal_entry(A_d.det(method="berkowitz"), q, "det(A_d)")
    if det == 0:
        names = ", ".join(str(q[k]) for k in independent)
        raise ModelError(
            model,
            f"with independent velocities ({names}) the remaining columns of A(q) are singular; "
            "choose other independent velocities",
        )
    sol = -(A_d.adjugate(method="berkowitz") * A_i)
    S = sp.zeros(n, len(independent))
    for r, k in enumerate(dep):
        for c in range(len(independent)):
            S[k, c] = trig_normal_entry(sol[r, c] / det, q, entry_label("S", k, c))
    for c, k in enumerate(independent):
        S[k, c] = sp.S.One
    return S


def S_dot(S: sp.Matrix, q: Sequence[sp.Symbol], dq: Sequence[sp.Symbol]) -> sp.Matrix:
    """S_dot = sum_k dS/dq_k q_dot_k, with q_dot kept as a measured signal (as in eq. 29)."""
    d = Differentiator()
    return S.applyfunc(lambda e: time_derivative(e, q, dq, d))


@dataclass(frozen=True)
class ReducedDynamics:
    """M_bar = S^T M S, V_bar = S^T (M S_dot + V S), G_bar = S^T G, B_bar = S^T B (eq. 5)."""

    M_bar: sp.Matrix
    V_bar: sp.Matrix
    G_bar: sp.Matrix
    B_bar: sp.Matrix


def reduce_dynamics(S, M, V, G, B, q, dq) -> ReducedDynamics:
    """M_bar, V_bar, G_bar, B_bar of eq. (5) from S, M, V, G, B of eqs. (1), (4), in trig normal form."""
    St = S.T
    return ReducedDynamics(
        M_bar=trig_normal_matrix(St * M * S, q, "M_bar"),
        V_bar=trig_normal_matrix(St * (M * S_dot(S, q, dq) + V * S), q, "V_bar"),
        G_bar=trig_normal_matrix(St * G, q, "G_bar"),
        B_bar=trig_normal_matrix(St * B, q, "B_bar"),
    )
