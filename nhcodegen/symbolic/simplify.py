"""A fast canonical form for the expressions of the derivation.

Mechanical expressions are rational functions of the parameters and polynomials in sin/cos of the
coordinates. ``sympy.simplify`` is far too slow for the derivation's budget (well under a second), so
we use a normal form: sin(a), cos(a) of each coordinate a become symbols s_a, c_a, the numerator and
denominator are expanded and reduced modulo s_a**2 + c_a**2 - 1 (s_a**2 -> 1 - c_a**2), and the
quotient is cancelled. Two expressions equal as functions have the same normal form whenever their
difference lies in that ideal, which is what Lagrangian mechanics of rigid bodies produces.
"""

from __future__ import annotations

from collections.abc import Iterable

import sympy as sp


def _trig_symbols(expr: sp.Expr, angles: Iterable[sp.Symbol]):
    fwd: dict[sp.Expr, sp.Symbol] = {}
    pairs: list[tuple[sp.Symbol, sp.Symbol]] = []
    for a in angles:
        if expr.has(sp.sin(a)) or expr.has(sp.cos(a)):
            s, c = sp.Dummy(f"s_{a}"), sp.Dummy(f"c_{a}")
            fwd[sp.sin(a)] = s
            fwd[sp.cos(a)] = c
            pairs.append((s, c))
    return fwd, pairs


def _reduce_poly(num: sp.Expr, pairs) -> sp.Expr:
    num = sp.expand(num)
    for s, c in pairs:
        terms = []
        changed = False
        for t in sp.Add.make_args(num):
            k = sp.degree(t, s) if t.has(s) else 0
            if k >= 2:
                changed = True
                t = sp.expand(t / s**k * s ** (k % 2) * (1 - c**2) ** (k // 2))
            terms.append(t)
        if changed:
            num = sp.expand(sp.Add(*terms))
    return num


def _ring_normal(e: sp.Expr, pairs) -> sp.Expr | None:
    """The fast path in sympy's sparse polynomial rings: e must be a Laurent polynomial (negative
    integer powers of symbols only) in the trig symbols and the others; None if it is not."""
    trig = [v for pair in pairs for v in pair]
    inv: dict[sp.Expr, sp.Expr] = {}
    back: dict[sp.Symbol, sp.Expr] = {}
    for p in e.atoms(sp.Pow):
        if p.exp.is_negative:
            if not (p.exp.is_Integer and p.base.is_Symbol) or p.base in trig:
                return None
            ib = back_key = sp.Dummy(f"inv_{p.base}")
            for k, v in back.items():  # one inverse symbol per base
                if v == 1 / p.base:
                    ib = back_key = k
                    break
            back[back_key] = 1 / p.base
            inv[p] = ib ** (-p.exp)
    e2 = e.xreplace(inv) if inv else e
    others = sorted(e2.free_symbols - set(trig), key=lambda x: str(x))
    try:
        R, *_ = sp.ring([*trig, *others], sp.QQ)
        poly = R(e2)
    except (sp.polys.polyerrors.CoercionFailed, sp.polys.polyerrors.GeneratorsError, TypeError, ValueError):
        return None
    if pairs:
        poly = poly.rem([R(s**2 + c**2 - 1) for s, c in pairs])
    out = poly.as_expr()
    return out.xreplace(back) if back else out


def trig_normal(expr: sp.Expr, angles: Iterable[sp.Symbol]) -> sp.Expr:
    """Normal form of ``expr`` modulo sin(a)**2 + cos(a)**2 = 1 for each angle a (see module doc)."""
    expr = sp.sympify(expr)
    if expr.is_number or not expr.free_symbols:
        return sp.nsimplify(expr) if expr.is_Float else expr
    fwd, pairs = _trig_symbols(expr, angles)
    e = expr.xreplace(fwd) if fwd else expr
    # any other function application (sin of a sum, atan, ...) is an opaque atom of the normal form
    opaque = {a: sp.Dummy(f"f{i}") for i, a in enumerate(sorted(e.atoms(sp.Function), key=sp.default_sort_key))}
    if opaque:
        e = e.xreplace(opaque)
        fwd = {**fwd, **{a.xreplace({v: k for k, v in fwd.items()}): d for a, d in opaque.items()}}
    trig = {v for pair in pairs for v in pair}
    fast = _ring_normal(e, pairs)
    if fast is not None:
        return fast.xreplace({v: k for k, v in fwd.items()}) if fwd else fast
    if not any(p.exp.is_negative and p.base.free_symbols & trig for p in e.atoms(sp.Pow)):
        # fast path: no trigonometric function in a denominator, so the expanded sum is reduced term
        # by term; terms equal up to their (parameter) coefficients are then merged by expand
        out = _reduce_poly(e, pairs)
        out = sp.expand(out)
        return out.xreplace({v: k for k, v in fwd.items()}) if fwd else out
    num, den = sp.fraction(sp.together(e))
    num = _reduce_poly(num, pairs)
    den = _reduce_poly(den, pairs)
    if num == 0:
        return sp.S.Zero
    out = sp.cancel(num / den) if den != 1 else num
    if fwd:
        out = out.xreplace({v: k for k, v in fwd.items()})
    return out


def trig_normal_matrix(m: sp.Matrix, angles: Iterable[sp.Symbol]) -> sp.Matrix:
    """trig_normal of every entry of ``m``."""
    angles = tuple(angles)
    return m.applyfunc(lambda e: trig_normal(e, angles))

