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
from fractions import Fraction

import sympy as sp

from nhcodegen.errors import ModelError


@dataclass(frozen=True)
class LinearForm:
    """E = Y p + E0 with p a list of expressions of the unknown parameters."""

    Y: sp.Matrix
    p: tuple[sp.Expr, ...]
    E0: sp.Matrix


class _GreedyBasis:
    """Vectors (dicts monomial -> Fraction) added in order; the independent ones are kept (``chosen``),
    and each added vector is returned as its coordinates {j: c} in the kept ones. Echelon rows carry
    their expression in the kept vectors, so no matrix is ever refactored."""

    def __init__(self) -> None:
        self.rows: list[tuple[sp.Expr, dict, dict]] = []  # (pivot, row, row as a combination of chosen)
        self.chosen: list[int] = []
        self.count = 0

    def add(self, d: dict) -> dict:
        index = self.count
        self.count += 1
        r = {m: Fraction(int(c.p), int(c.q)) for m, c in d.items()}
        used: dict[int, Fraction] = {}
        for piv, row, comb in self.rows:
            f = r.get(piv)
            if not f:
                continue
            f = f / row[piv]
            for m, c in row.items():
                v = r.get(m, 0) - f * c
                if v:
                    r[m] = v
                else:
                    r.pop(m, None)
            for j, c in comb.items():
                used[j] = used.get(j, 0) + f * c
        used = {j: c for j, c in used.items() if c}
        if not r:
            return used
        J = len(self.chosen)
        self.chosen.append(index)
        comb = {j: -c for j, c in used.items()}
        comb[J] = Fraction(1)
        self.rows.append((next(iter(r)), r, comb))
        return {J: Fraction(1)}


def param_monomials(g: sp.Expr) -> dict[sp.Expr, sp.Rational]:
    out: dict[sp.Expr, sp.Rational] = {}
    for t in sp.Add.make_args(sp.expand(g)):
        c, mono = t.as_coeff_Mul()
        out[mono] = out.get(mono, 0) + c
    return {k: v for k, v in out.items() if v != 0}


def ring_terms(e: sp.Expr, unknowns: set) -> dict | None:
    """The terms of e as {known part: parameter part}, computed in a sparse polynomial ring.

    e must be a Laurent polynomial in its symbols once sin/cos/other function atoms that contain no
    unknown are treated as symbols; None otherwise (the caller then takes the slow, general path)."""
    atoms = {a: sp.Dummy() for a in e.atoms(sp.Function) if not a.free_symbols & unknowns}
    e = e.xreplace(atoms) if atoms else e
    inv: dict = {}
    for p in e.atoms(sp.Pow):
        if p.exp.is_negative:
            if not (p.exp.is_Integer and p.base.is_Symbol):
                return None
            inv.setdefault(p.base, sp.Dummy())
    e2 = e.xreplace({p: inv[p.base] ** (-p.exp) for p in e.atoms(sp.Pow) if p.exp.is_negative}) if inv else e
    gens = sorted(e2.free_symbols, key=str)
    if not gens:
        return None
    try:
        R, *_ = sp.ring(gens, sp.QQ)
        poly = R(e2)
    except (sp.polys.polyerrors.CoercionFailed, sp.polys.polyerrors.GeneratorsError, TypeError, ValueError):
        return None
    back_inv = {v: 1 / k for k, v in inv.items()}  # inverse symbols, then function atoms (two passes:
    back_atoms = {v: k for k, v in atoms.items()}  # an inverse may stand for 1 / cos(psi))
    param_pos = [k for k, g in enumerate(gens) if g in unknowns or back_inv.get(g, sp.S.One).free_symbols & unknowns]
    acc: dict = {}
    for monom, coeff in poly.terms():
        known = sp.Mul(*[gens[k] ** m for k, m in enumerate(monom) if m and k not in param_pos])
        par = sp.Mul(*[gens[k] ** m for k, m in enumerate(monom) if m and k in param_pos])
        c = sp.Rational(coeff.numerator, coeff.denominator)
        known = known.xreplace(back_inv).xreplace(back_atoms)
        par = par.xreplace(back_inv).xreplace(back_atoms)
        acc[known] = acc.get(known, 0) + c * par
    return acc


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
        fast = ring_terms(E[i], unknown_set) if E[i] != 0 else {}
        if fast is not None:
            acc: dict[sp.Expr, sp.Expr] = {}
            for known, dep in fast.items():
                if dep.free_symbols & unknown_set:
                    acc[known] = acc.get(known, 0) + dep
                else:
                    E0[i] += known * dep
            for key in sorted(acc, key=order):
                g = sp.expand(acc[key])
                if g != 0:
                    groups.append((i, key, g))
            continue
        acc = {}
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
    # greedy basis over the monomials of the parameters, by exact sparse elimination
    vecs = [param_monomials(g) for _, _, g in groups]
    basis = _GreedyBasis()
    coords = [basis.add(d) for d in vecs]
    p = [groups[k][2] for k in basis.chosen]
    signs = [1] * len(p)
    if normalize_sign:
        for j, pj in enumerate(p):
            if pj.could_extract_minus_sign():
                p[j], signs[j] = -pj, -1
    terms: dict[tuple[int, int], list] = {}
    for (i, key, _), c in zip(groups, coords, strict=True):
        for j, cj in c.items():
            terms.setdefault((i, j), []).append(key * sp.Rational(cj.numerator, cj.denominator) * signs[j])
    Y = sp.zeros(E.rows, len(p))
    for (i, j), ts in terms.items():
        Y[i, j] = sp.Add(*ts)  # one Add per entry: += in a loop is quadratic in the number of terms
    return LinearForm(Y=Y, p=tuple(p), E0=E0)
