"""The unconstrained dynamics M(q) q_ddot + V(q, q_dot) q_dot + G(q) of eq. (1) from the energies."""

from __future__ import annotations

from collections.abc import Sequence

import sympy as sp

from nhcodegen.symbolic.differentiate import Differentiator
from nhcodegen.symbolic.simplify import ops_exceed, trig_normal_matrix

#: past this many operations in T (or in M for V), M and V are differentiated without expanding and
#: kept out of the normal form: large intermediates stay products (the factored path multiplies them
#: with S in the generated graph; the bicycle's expanded M alone would be some 50 000 operations)
SIZE_BUDGET = 1500


def _hessian_unexpanded(T: sp.Expr, dq) -> sp.Matrix:
    """M = d^2 T / d q_dot^2 without expanding T, symmetric by construction."""
    n = len(dq)
    d = Differentiator()
    first = [d(T, v) for v in dq]
    M = sp.zeros(n, n)
    for i in range(n):
        for j in range(i, n):
            M[i, j] = M[j, i] = d(first[i], dq[j])
    return M


def mass_matrix(T: sp.Expr, dq: Sequence[sp.Symbol], angles: Sequence[sp.Symbol]) -> sp.Matrix:
    """M(q) as the Hessian of the kinetic energy T in q_dot (Property 1).

    T is a quadratic form in q_dot: its expanded terms are read off directly (c q_dot_i q_dot_j gives
    c to M_ij and M_ji, c q_dot_i**2 gives 2c to M_ii), which is the Hessian without differentiating
    every term n**2 times; a T that is not a quadratic form is differentiated."""
    dq = list(dq)
    if ops_exceed(T, SIZE_BUDGET):
        return _hessian_unexpanded(T, dq)
    T = sp.expand(T)
    index = {v: k for k, v in enumerate(dq)}
    acc: dict[tuple[int, int], list] = {}
    for term in sp.Add.make_args(T):
        rates = [(index[v], e) for v, e in term.as_powers_dict().items() if v in index]
        rest = term / sp.Mul(*[dq[k] ** e for k, e in rates])
        if (sorted(e for _, e in rates) not in ([2], [1, 1])) or rest.free_symbols & set(dq):
            return trig_normal_matrix(sp.hessian(T, dq), angles, "M")
        if len(rates) == 1:
            k = rates[0][0]
            acc.setdefault((k, k), []).append(2 * rest)
        else:
            (i, _), (j, _) = sorted(rates)
            acc.setdefault((i, j), []).append(rest)
    n = len(dq)
    M = sp.zeros(n, n)
    for (i, j), ts in acc.items():
        M[i, j] = M[j, i] = sp.Add(*ts)
    return trig_normal_matrix(M, angles, "M")


def coriolis_christoffel(M: sp.Matrix, q: Sequence[sp.Symbol], dq: Sequence[sp.Symbol]) -> sp.Matrix:
    """V(q, q_dot) in Christoffel form, V_kj = sum_i c_ijk q_dot_i, so that M_dot - 2V is skew (Property 3).

    c_ijk = (dM_kj/dq_i + dM_ki/dq_j - dM_ij/dq_k) / 2.
    """
    n = len(q)
    d = Differentiator()  # the entries of M share their subexpressions: each is differentiated once
    dM = [d.matrix(M, qi) for qi in q]
    if ops_exceed(M, SIZE_BUDGET * n):  # past the budget: sums of derivatives, unexpanded
        return sp.Matrix(n, n, lambda k, j: sp.Add(*[(dM[i][k, j] + dM[j][k, i] - dM[k][i, j]) * dq[i]
                                                      for i in range(n)]) / 2)
    V = sp.zeros(n, n)
    for k in range(n):
        for j in range(n):
            V[k, j] = sp.expand(
                sum((dM[i][k, j] + dM[j][k, i] - dM[k][i, j]) * dq[i] for i in range(n)) / 2
            )
    return trig_normal_matrix(V, q, "V")


def gravity_vector(U: sp.Expr, q: Sequence[sp.Symbol]) -> sp.Matrix:
    """G(q) = dU/dq of eq. (1)."""
    d = Differentiator()
    G = sp.Matrix([d(U, qi) for qi in q])
    return G if ops_exceed(U, SIZE_BUDGET) else trig_normal_matrix(G, q, "G")


def time_derivative(expr, q: Sequence[sp.Symbol], dq: Sequence[sp.Symbol], d: Differentiator | None = None):
    """d/dt of an expression of q with q_dot kept as measured signals: sum_k d(expr)/dq_k q_dot_k
    (``d``: a Differentiator shared by the expressions of one task)."""
    d = d or Differentiator()
    out = 0
    for qk, dqk in zip(q, dq, strict=True):
        out = out + d(expr, qk) * dqk
    return out
