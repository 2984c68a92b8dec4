"""A fast canonical form for the expressions of the derivation.

Mechanical expressions are rational functions of the parameters and polynomials in sin/cos of the
coordinates. ``sympy.simplify`` is far too slow for the derivation's budget (well under a second), so
we use a normal form: sin(a), cos(a) of each coordinate a become symbols s_a, c_a, the numerator and
denominator are expanded and reduced modulo s_a**2 + c_a**2 - 1 (s_a**2 -> 1 - c_a**2), and the
quotient is cancelled. Two expressions equal as functions have the same normal form whenever their
difference lies in that ideal, which is what Lagrangian mechanics of rigid bodies produces.

Algebraic functions of q (a square root, any non-integer rational power X**(a/b)) are atoms r of the
normal form with their defining relation r**b = X, reduced like the circle relations (a rolling
disc's contact direction is normalized by sqrt(1 - (n_z . h_y)**2), which no choice of coordinates
removes). Whatever the normal form cannot decide (a power with a symbolic exponent, a failure of the
polynomial code) is left as it is: "not decided", never an error; a zero test then samples
(:func:`is_zero`).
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


def _root_atoms(e: sp.Expr):
    """X**(a/b) (b > 1) -> r**a with r a new atom standing for X**(1/b); the relations r**b - X.

    Returns (e with the roots replaced, {r: X**(1/b)}, [r**b - X]); roots of the same X share r."""
    sub: dict = {}
    back: dict = {}
    rels: list = []
    by_base: dict = {}
    for p in sorted(e.atoms(sp.Pow), key=sp.default_sort_key):
        x = p.exp
        if not x.is_Rational or x.is_Integer:
            continue
        b = int(x.q)
        key = (p.base, b)
        r = by_base.get(key)
        if r is None:
            r = by_base[key] = sp.Dummy(f"root{len(by_base)}")
            back[r] = p.base ** sp.Rational(1, b)
            rels.append(r**b - p.base)
        sub[p] = r ** int(x.p)
    return (e.xreplace(sub) if sub else e), back, rels


def _ring_normal(e: sp.Expr, pairs, rels=(), lead=()) -> sp.Expr | None:
    """The fast path in sympy's sparse polynomial rings: e must be a Laurent polynomial (negative
    integer powers of symbols only) in the trig symbols and the others; None if it is not. ``rels``
    are further relations (r**b - X of a root r, ``lead`` those r: first in the lex order, so that
    r**b is the leading term)."""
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
    lead = [r for r in lead if r in e2.free_symbols]
    others = sorted(e2.free_symbols - set(trig) - set(lead), key=lambda x: str(x))
    try:
        R, *_ = sp.ring([*lead, *trig, *others], sp.QQ)
        poly = R(e2)
    except (sp.polys.polyerrors.CoercionFailed, sp.polys.polyerrors.GeneratorsError, TypeError, ValueError):
        return None
    basis = []
    for rel in rels:
        if rel.free_symbols & set(lead):
            try:  # a root's relation, when X is a polynomial in the ring's symbols
                basis.append(R(rel.xreplace(inv) if inv else rel))
            except (sp.polys.polyerrors.CoercionFailed, sp.polys.polyerrors.GeneratorsError, TypeError, ValueError):
                pass
    basis += [R(s**2 + c**2 - 1) for s, c in pairs]
    if basis:
        poly = poly.rem(basis)
    out = poly.as_expr()
    return out.xreplace(back) if back else out


def trig_normal(expr: sp.Expr, angles: Iterable[sp.Symbol]) -> sp.Expr:
    """Normal form of ``expr`` modulo sin(a)**2 + cos(a)**2 = 1 for each angle a and the relations
    of its roots (see module doc); an expression it cannot decide is returned unchanged."""
    expr = sp.sympify(expr)
    if expr.is_number or not expr.free_symbols:
        return sp.nsimplify(expr) if expr.is_Float else expr
    try:
        return _trig_normal(expr, tuple(angles))
    except (sp.polys.polyerrors.PolynomialError, NotImplementedError):
        return expr  # not decided (module doc)


def _trig_normal(expr: sp.Expr, angles: tuple) -> sp.Expr:
    fwd, pairs = _trig_symbols(expr, angles)
    e = expr.xreplace(fwd) if fwd else expr
    # any other function application (sin of a sum, atan, ...) is an opaque atom of the normal form
    opaque = {a: sp.Dummy(f"f{i}") for i, a in enumerate(sorted(e.atoms(sp.Function), key=sp.default_sort_key))}
    if opaque:
        e = e.xreplace(opaque)
        fwd = {**fwd, **{a.xreplace({v: k for k, v in fwd.items()}): d for a, d in opaque.items()}}
    e, roots, rels = _root_atoms(e)
    if roots:
        fwd = {**fwd, **{v.xreplace({d: k for k, d in fwd.items()}): r for r, v in roots.items()}}
    trig = {v for pair in pairs for v in pair}
    fast = _ring_normal(e, pairs, rels, tuple(roots))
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


#: the attribute a failure carries to name the entry it came from (read by :mod:`~nhcodegen.symbolic.stages`)
ENTRY_ATTR = "nhcodegen_entry"


def entry_label(name: str, i: int, j: int | None = None) -> str:
    """``name[i, j]`` (or ``name[i]`` for a vector), indices from 0 as in ``sympy.Matrix``."""
    return f"{name}[{i}]" if j is None else f"{name}[{i}, {j}]"


def name_entry(exc: BaseException, label: str) -> None:
    """Record on ``exc`` the entry it came from; the innermost label (set first) is kept."""
    if not getattr(exc, ENTRY_ATTR, ""):
        try:
            setattr(exc, ENTRY_ATTR, label)
        except (AttributeError, TypeError):  # an exception type without attributes: left unnamed
            pass


def trig_normal_entry(expr: sp.Expr, angles: Iterable[sp.Symbol], label: str) -> sp.Expr:
    """trig_normal of one entry; a failure names the entry ``label`` (:func:`name_entry`)."""
    try:
        return trig_normal(expr, angles)
    except BaseException as exc:  # a stage's time budget too: it names the entry it stopped in
        name_entry(exc, label)
        raise


def trig_normal_matrix(m: sp.Matrix, angles: Iterable[sp.Symbol], name: str | None = None) -> sp.Matrix:
    """trig_normal of every entry of ``m``; with ``name``, a failure names its entry (``name[i, j]``,
    or ``name[i]`` for a column vector) for the stage's one-line error."""
    angles = tuple(angles)
    if name is None:
        return m.applyfunc(lambda e: trig_normal(e, angles))
    out = sp.zeros(m.rows, m.cols)
    vector = m.cols == 1
    for i in range(m.rows):
        for j in range(m.cols):
            try:
                out[i, j] = trig_normal(m[i, j], angles)
            except BaseException as exc:
                name_entry(exc, entry_label(name, i, None if vector else j))
                raise
    return out



def is_zero(expr: sp.Expr, angles: Iterable[sp.Symbol], samples: int = 6, seed: int = 25) -> bool:
    """Whether ``expr`` vanishes identically: its normal form is 0, or (where the normal form leaves it
    undecided, e.g. roots it cannot reduce) it is below 1e-12 of its scale at random points of every
    symbol in [0.3, 1.1] (inside the domain of the usual roots)."""
    e = trig_normal(expr, angles)
    if e == 0:
        return True
    syms = sorted(e.free_symbols, key=str)
    if not syms or not (e.atoms(sp.Pow) and any(not p.exp.is_Integer for p in e.atoms(sp.Pow))):
        return False  # decided: a nonzero normal form without roots
    import numpy as np

    f = sp.lambdify(syms, e, modules="numpy")
    rng = np.random.default_rng(seed)
    for _ in range(samples):
        pt = rng.uniform(0.3, 1.1, len(syms))
        v = complex(f(*pt))
        if not abs(v) <= 1e-12 * (1 + float(np.max(np.abs(pt)))):
            return False
    return True


def _tree_nodes_exceed(e: sp.Basic, cap: int) -> bool:
    """Whether ``e`` has more than ``cap`` nodes counted as a tree (stops at the cap: O(cap))."""
    for k, _ in enumerate(sp.preorder_traversal(e)):
        if k >= cap:
            return True
    return False


def ops_exceed(e, budget: int) -> bool:
    """``sp.count_ops(e) > budget`` without counting a huge expression: an expression of at most
    ``budget`` nodes has at most that many operations, and one of more than 10 * budget + 1 nodes has
    more than ``budget`` (an operation brings at most five nodes: -1/x is Mul(-1, Pow(x, -1)), two
    operations); only in between is count_ops called."""
    if isinstance(e, sp.MatrixBase):
        total = 0
        for x in e:
            if ops_exceed(x, budget - total):
                return True
            total += int(sp.count_ops(x))
        return total > budget
    e = sp.sympify(e)
    if budget < 0:
        return True
    if not _tree_nodes_exceed(e, budget):
        return False
    if _tree_nodes_exceed(e, 10 * budget + 1):
        return True
    return int(sp.count_ops(e)) > budget


def dag_nodes(obj) -> int:
    """The distinct subexpressions of an expression, a matrix or a sequence of them (the size a
    graph with shared subtrees has; cheap, unlike count_ops of the tree)."""
    seen: set = set()
    stack = list(obj) if isinstance(obj, sp.MatrixBase | list | tuple) else [obj]
    while stack:
        x = stack.pop()
        if isinstance(x, sp.MatrixBase | list | tuple):
            stack.extend(x)
            continue
        if not isinstance(x, sp.Basic) or x in seen:
            continue
        seen.add(x)
        stack.extend(x.args)
    return len(seen)
