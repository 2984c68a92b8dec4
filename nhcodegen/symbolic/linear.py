"""Writing a vector expression linearly in functions of unknown parameters: E = Y p + E0.

Shared by the regressor of Property 2'' (E = M_bar nu_dot + V_bar nu + G_bar) and the kinematic
parameters of Assumption II.1 (E = a column of S). Every additive term of every entry of E is split
into a known part (signals and known constants) and a part that depends on the unknowns only. The
parameter parts found against each distinct known part form a set of functions g of the
parameters; p is a basis of their span over the rationals, chosen greedily in a fixed order so that
the result is deterministic and minimal: linearly dependent groupings are merged.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass

import sympy as sp

from nhcodegen.errors import ModelError


@dataclass(frozen=True)
class LinearForm:
    """E = Y p + E0 with p a list of expressions of the unknown parameters."""

    Y: sp.Matrix
    p: tuple[sp.Expr, ...]
    E0: sp.Matrix


def _param_monomials(g: sp.Expr) -> dict[sp.Expr, sp.Rational]:
    out: dict[sp.Expr, sp.Rational] = {}
    for t in sp.Add.make_args(sp.expand(g)):
        c, mono = t.as_coeff_Mul()
        out[mono] = out.get(mono, 0) + c
    return {k: v for k, v in out.items() if v != 0}


def linear_form(
    E: sp.Matrix,
    unknowns: Sequence[sp.Symbol],
    signals: set[sp.Symbol],
    *,
    model: str,
    what: str,
    key_order: Callable[[sp.Expr], tuple] | None = None,
    normalize_sign: bool = False,
) -> LinearForm:
    """Find Y, p, E0 with E = Y p + E0; see the module docstring.

    ``what`` names E in error messages; ``key_order`` sorts the known parts within an entry (the
    first parameter function met becomes the first entry of p); with ``normalize_sign`` each p_j is
    chosen without a leading minus sign (its column of Y takes the sign).
    """
    unknown_set = set(unknowns)
    order = key_order or sp.default_sort_key
    E0 = sp.zeros(E.rows, 1)
    # (row, known part) -> parameter function
    groups: list[tuple[int, sp.Expr, sp.Expr]] = []
    for i in range(E.rows):
        acc: dict[sp.Expr, sp.Expr] = {}
        for term in sp.Add.make_args(sp.expand(E[i])):
            if not term.free_symbols & unknown_set:
                E0[i] += term
                continue
            known, dep = term.as_independent(*unknowns, as_Add=False)
            entangled = dep.free_symbols & signals
            if entangled or known.free_symbols & unknown_set:
                bad = sorted(str(s) for s in dep.free_symbols & unknown_set)
                raise ModelError(
                    model,
                    f"parameter '{bad[0]}' enters {what} non-linearly (row {i + 1}, term {sp.sstr(term)}), "
                    "so no linear parameterization exists",
                )
            c, known = known.as_coeff_Mul()
            acc[known] = acc.get(known, 0) + c * dep
        for key in sorted(acc, key=order):
            g = sp.expand(acc[key])
            if g != 0:
                groups.append((i, key, g))
    # greedy basis over the monomials of the parameters
    monos: list[sp.Expr] = []
    vecs: list[dict[sp.Expr, sp.Rational]] = []
    for _, _, g in groups:
        d = _param_monomials(g)
        vecs.append(d)
        for mo in d:
            if mo not in monos:
                monos.append(mo)
    basis_idx: list[int] = []
    basis = sp.zeros(len(monos), 0)

    def as_vec(d):
        return sp.Matrix([d.get(mo, 0) for mo in monos])

    for gi, d in enumerate(vecs):
        v = as_vec(d)
        if basis.cols:
            cand = basis.row_join(v)
            if cand.rank() == basis.cols:
                continue
            basis = cand
        else:
            basis = v
        basis_idx.append(gi)
    p = [groups[k][2] for k in basis_idx]
    signs = [1] * len(p)
    if normalize_sign:
        for j, pj in enumerate(p):
            if pj.could_extract_minus_sign():
                p[j], signs[j] = -pj, -1
    # coordinates of every group in the basis
    Y = sp.zeros(E.rows, len(p))
    if basis.cols:
        pinv_solver = basis.T * basis
        for (i, key, _), d in zip(groups, vecs, strict=True):
            c = pinv_solver.LUsolve(basis.T * as_vec(d))
            for j in range(len(p)):
                if c[j] != 0:
                    Y[i, j] += key * c[j] * signs[j]
    return LinearForm(Y=Y, p=tuple(p), E0=E0)
