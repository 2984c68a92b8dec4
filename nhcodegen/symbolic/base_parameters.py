"""Base parameters of the regressor (Property 2'', eq. 8): a p that no motion can make smaller.

``linear_form`` groups the parameter parts of M_bar nu_dot + V_bar nu + G_bar that are linearly
dependent as polynomials of the parameters. That is not enough once a known parameter multiplies an
unknown one: m_t r^2/4 and m_t r^2/(4 b^2) are distinct monomials, yet their columns of Y may differ
by a known factor (h^2/b^2, say), so no motion tells them apart. As Gautier & Khalil do for the base
parameters of manipulators, the columns of Y are grouped by linear dependence as functions of
(q, q_dot, nu, nu_dot):

1. the columns are sampled at random points (q_dot free, the known parameters at their values) and
   taken greedily in order: a column in the span of the ones kept before it is a candidate;
2. each candidate is confirmed exactly: its entries and the kept ones are written as polynomials in
   the signals (sin, cos of the coordinates, those of sums of angles expanded; see ``simplify``) with coefficients
   in the known parameters, and Y_k = sum_j c_j Y_j is solved for constants c_j over the rational
   functions of the known parameters; a column for which no exact solution exists is kept;
3. every confirmed column k is dropped and its parameter folded into the kept ones:
   p_j <- p_j + c_j p_k, since Y_k p_k = sum_j Y_j c_j p_k.

The kept columns of Y are unchanged, so Y stays the same expression and Y_c p of Theorem III.1 (q_dot
measured, nu -> nu_c) is exact. Afterwards :func:`rank_along_motions` stacks Y at random points of the
motions the robot can make (q_dot = S(q) nu, every parameter at its value) and returns the numerical
rank, which ``derive`` requires to equal len(p).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
import sympy as sp

from nhcodegen.symbolic.linear import ring_terms
from nhcodegen.symbolic.simplify import trig_normal

SEED = 8
N_POINTS = 48
#: a column whose least-squares residual against the kept ones is below this (relative) is dependent
REL_TOL = 1e-9


@dataclass(frozen=True)
class BaseParameters:
    """The kept columns of Y (indices into the original columns) and each dropped column's exact
    coefficients in the kept ones (dropped index -> {position in kept: coefficient})."""

    kept: tuple[int, ...]
    folded: dict[int, dict[int, sp.Expr]]


def _numeric_columns(robot, Y: sp.Matrix, n_points: int, seed: int) -> np.ndarray:
    """Y stacked at random (q, q_dot, nu, nu_dot), q_dot free, the known parameters at their values."""
    r = robot
    known = {k: sp.Float(r.parameters[k]) for k in r.known}
    args = [*r.q.q, *r.q.dq, *r.nu, *r.nu_dot]
    f = sp.lambdify([args], Y.xreplace(known), "numpy")
    rng = np.random.default_rng(seed)
    rows = []
    for _ in range(n_points):
        x = np.concatenate([rng.uniform(-np.pi, np.pi, len(r.q.q)), rng.uniform(-2, 2, len(r.q.dq)),
                            rng.uniform(-2, 2, len(r.nu)), rng.uniform(-2, 2, len(r.nu_dot))])
        rows.append(np.broadcast_to(np.asarray(f(x), dtype=float), Y.shape))
    return np.vstack(rows)


def _in_span(W: np.ndarray, kept: Sequence[int], k: int) -> bool:
    col = W[:, k]
    norm = np.linalg.norm(col)
    if norm == 0:
        return True
    if not kept:
        return False
    B = W[:, list(kept)]
    x, *_ = np.linalg.lstsq(B, col, rcond=None)
    return bool(np.linalg.norm(B @ x - col) <= REL_TOL * norm)


def _polynomial(e: sp.Expr, known: set) -> dict | None:
    """e as {monomial of the signals: coefficient in the known parameters}; None where e is not a
    Laurent polynomial in its symbols with sin/cos atoms (the caller keeps the column then). Sines and
    cosines of sums of angles (a trailer's heading phi + hitch, kept as opaque atoms by the trig normal
    form) are expanded and brought to the normal form first, else no dependence through them confirms."""
    trig = e.atoms(sp.sin, sp.cos)
    if any(f.args[0].is_Add for f in trig):
        angles = sorted(set().union(*(f.args[0].free_symbols for f in trig)), key=sp.default_sort_key)
        e = trig_normal(sp.expand_trig(e), angles)
    e = sp.expand(e)
    if e == 0:
        return {}
    return ring_terms(e, known) if e.free_symbols else {sp.S.One: e}


def _exact_combination(robot, Y: sp.Matrix, kept: Sequence[int], k: int) -> dict[int, sp.Expr] | None:
    """Constants c (rational functions of the known parameters) with Y_k = sum_j c_j Y_kept[j]
    identically, or None if there are none."""
    known = set(robot.known)
    cs = sp.symbols(f"c0:{len(kept)}", cls=sp.Dummy)
    equations: dict[tuple[int, sp.Expr], sp.Expr] = {}
    for i in range(Y.rows):
        for col, factor in [(k, sp.S.One), *((kj, -c) for kj, c in zip(kept, cs, strict=True))]:
            poly = _polynomial(Y[i, col], known)
            if poly is None:
                return None
            for mono, coeff in poly.items():
                key = (i, mono)
                equations[key] = equations.get(key, sp.S.Zero) + factor * coeff
    system = [e for e in equations.values() if e != 0]
    if not system:
        return {}
    sol = sp.linsolve(system, cs)
    if not sol:
        return None
    (values,) = sol
    if any(v.free_symbols & set(cs) for v in values):  # not unique: the kept columns are dependent
        return None
    out = {j: sp.factor_terms(sp.cancel(v)) for j, v in enumerate(values) if v != 0}
    # the identity itself, once more entry by entry in the normal form
    for i in range(Y.rows):
        rest = Y[i, k] - sp.Add(*[c * Y[i, kept[j]] for j, c in out.items()])
        poly = _polynomial(rest, known)
        if poly is None or any(sp.cancel(v) != 0 for v in poly.values()):
            return None
    return out


def base_parameters(robot, Y: sp.Matrix, p: Sequence[sp.Expr], *, n_points: int = N_POINTS,
                    seed: int = SEED) -> tuple[sp.Matrix, tuple[sp.Expr, ...], BaseParameters]:
    """Y and p with the columns that no motion tells apart folded together (see the module doc)."""
    if Y.cols == 0:
        return Y, tuple(p), BaseParameters(kept=(), folded={})
    W = _numeric_columns(robot, Y, max(n_points, 2 * Y.cols), seed)
    kept, folded = _greedy(robot, Y, W, range(Y.cols))
    if any(_has_known_denominator(c, robot) for comb in folded.values() for c in comb.values()):
        # e.g. Y_k = Y_j / h^2: keep the column with the known factors in its denominators first, so
        # that the folded p stays defined where a known parameter is zero (Y_j = h^2 Y_k)
        order = sorted(range(Y.cols), key=lambda k: _known_degree(robot, Y[:, k]))
        kept2, folded2 = _greedy(robot, Y, W, order)
        if not any(_has_known_denominator(c, robot) for comb in folded2.values() for c in comb.values()):
            kept, folded = kept2, folded2
    order_kept = sorted(kept)
    where = {k: order_kept.index(k) for k in kept}
    folded = {k: {where[kept[j]]: c for j, c in comb.items()} for k, comb in sorted(folded.items())}
    kept = order_kept
    if not folded:
        return Y, tuple(p), BaseParameters(kept=tuple(kept), folded={})
    new_p = [p[k] for k in kept]
    for k, comb in folded.items():
        for j, c in comb.items():
            new_p[j] = new_p[j] + c * p[k]
    new_p = [sp.factor_terms(sp.together(sp.expand(e))) for e in new_p]
    Y_new = sp.Matrix.hstack(*[Y[:, k] for k in kept])
    return Y_new, tuple(new_p), BaseParameters(kept=tuple(kept), folded=folded)


def _greedy(robot, Y: sp.Matrix, W: np.ndarray, order) -> tuple[list[int], dict[int, dict[int, sp.Expr]]]:
    """Columns in ``order``: kept when outside the span of the kept ones, else folded with its exact
    coefficients (positions in the kept list); a column with no exact combination is kept."""
    kept: list[int] = []
    folded: dict[int, dict[int, sp.Expr]] = {}
    for k in order:
        if _in_span(W, kept, k):
            comb = _exact_combination(robot, Y, kept, k)
            if comb is not None:
                folded[k] = comb
                continue
        kept.append(k)
    return kept, folded


def _has_known_denominator(c: sp.Expr, robot) -> bool:
    return bool(sp.fraction(sp.together(c))[1].free_symbols & set(robot.known))


def _known_degree(robot, col: sp.Matrix) -> int:
    """The lowest degree (numerator minus denominator) in the known parameters of a column's coefficients."""
    known = list(robot.known)
    degrees = []
    for e in col:
        for coeff in (_polynomial(e, set(known)) or {}).values():
            num, den = sp.fraction(sp.together(coeff))
            dn = sp.Poly(num, *known).total_degree() if known and num.free_symbols & set(known) else 0
            dd = sp.Poly(den, *known).total_degree() if known and den.free_symbols & set(known) else 0
            degrees.append(dn - dd)
    return min(degrees) if degrees else 0


def motion_samples(robot, S: sp.Matrix, n_points: int, seed: int) -> list[np.ndarray]:
    """Random points (q, q_dot = S(q) nu, nu, nu_dot), every parameter at its value."""
    r = robot
    values = {k: sp.Float(v) for k, v in r.parameters.items()}
    S_f = sp.lambdify([list(r.q.q)], S.xreplace(values), "numpy")
    return _motions(robot, lambda q: np.asarray(S_f(q), dtype=float), n_points, seed)


def _motions(robot, S_of_q, n_points: int, seed: int) -> list[np.ndarray]:
    r = robot
    rng = np.random.default_rng(seed)
    out = []
    for _ in range(n_points):
        q = rng.uniform(-np.pi, np.pi, len(r.q.q))
        nu = rng.uniform(-2, 2, len(r.nu))
        nu_dot = rng.uniform(-2, 2, len(r.nu))
        q_dot = np.asarray(S_of_q(q), dtype=float).reshape(len(r.q.q), len(r.nu)) @ nu
        out.append(np.concatenate([q, q_dot, nu, nu_dot]))
    return out


def rank_along_motions(robot, S: sp.Matrix, Y: sp.Matrix, *, n_points: int = N_POINTS,
                       seed: int = SEED + 1, values=None) -> tuple[int, list[int]]:
    """The numerical rank of Y stacked along motions (q_dot = S nu) and the columns (0-based) that
    are in the span of earlier ones there; rank == Y.cols when p is identifiable from motions. The
    parameters take their values in the description (or ``values``, a mapping of them)."""
    if Y.cols == 0:
        return 0, []
    r = robot
    values = {k: sp.Float(v) for k, v in (r.parameters if values is None else values).items()}
    S_f = sp.lambdify([list(r.q.q)], S.xreplace(values), "numpy")
    f = sp.lambdify([[*r.q.q, *r.q.dq, *r.nu, *r.nu_dot]], Y.xreplace(values), "numpy")
    return rank_of_samples(robot, lambda q: np.asarray(S_f(q), dtype=float), f, Y.shape, n_points=n_points,
                           seed=seed)


def rank_of_samples(robot, S_of_q, Y_of_x, shape: tuple[int, int], *, n_points: int = N_POINTS,
                    seed: int = SEED + 1) -> tuple[int, list[int]]:
    """rank_along_motions with S(q) and Y(q, q_dot, nu, nu_dot) given as numeric functions."""
    pts = _motions(robot, S_of_q, max(n_points, 2 * shape[1]), seed)
    W = np.vstack([np.broadcast_to(np.asarray(Y_of_x(x), dtype=float), shape) for x in pts])
    kept: list[int] = []
    dependent = []
    for k in range(W.shape[1]):
        if _in_span(W, kept, k):
            dependent.append(k)
        else:
            kept.append(k)
    return len(kept), dependent
