"""The unconstrained dynamics M(q) q_ddot + V(q, q_dot) q_dot + G(q) of eq. (1) from the energies."""

from __future__ import annotations

from collections.abc import Sequence

import sympy as sp

from nhcodegen.symbolic.simplify import trig_normal, trig_normal_matrix


def mass_matrix(T: sp.Expr, dq: Sequence[sp.Symbol], angles: Sequence[sp.Symbol]) -> sp.Matrix:
    """M(q) as the Hessian of the kinetic energy T in q_dot (Property 1)."""
    return trig_normal_matrix(sp.hessian(sp.expand(T), list(dq)), angles)


def coriolis_christoffel(M: sp.Matrix, q: Sequence[sp.Symbol], dq: Sequence[sp.Symbol]) -> sp.Matrix:
    """V(q, q_dot) in Christoffel form, V_kj = sum_i c_ijk q_dot_i, so that M_dot - 2V is skew (Property 3).

    c_ijk = (dM_kj/dq_i + dM_ki/dq_j - dM_ij/dq_k) / 2.
    """
    n = len(q)
    dM = [M.diff(qi) for qi in q]
    V = sp.zeros(n, n)
    for k in range(n):
        for j in range(n):
            V[k, j] = sp.expand(
                sum((dM[i][k, j] + dM[j][k, i] - dM[k][i, j]) * dq[i] for i in range(n)) / 2
            )
    return trig_normal_matrix(V, q)


def gravity_vector(U: sp.Expr, q: Sequence[sp.Symbol]) -> sp.Matrix:
    """G(q) = dU/dq of eq. (1)."""
    return sp.Matrix([trig_normal(sp.diff(U, qi), q) for qi in q])


def time_derivative(expr, q: Sequence[sp.Symbol], dq: Sequence[sp.Symbol]):
    """d/dt of an expression of q with q_dot kept as measured signals: sum_k d(expr)/dq_k q_dot_k."""
    out = 0
    for qk, dqk in zip(q, dq, strict=True):
        out = out + sp.diff(expr, qk) * dqk
    return out
