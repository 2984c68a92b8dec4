"""The kinematic controller's Lyapunov claim, checked before Theorem III.1 is applied.

Theorem III.1 takes as its hypothesis that V1 decreases along the *kinematic* closed loop (eq. 12):
nu = nu_c (eq. 10), q_dot = S(q, theta) nu_c with the true theta, q_r_dot the reference kinematics and
a_hat_dot = T (eq. 11). :func:`check_lyapunov` computes

    V1_dot = dV1/dq S(q, theta) nu_c + dV1/dq_r q_r_dot + dV1/da_hat T

symbolically and then

- exactly, when the controller declares ``dissipation`` W (the claim V1_dot = -W): V1_dot + W must
  vanish identically, region by region of any Piecewise (a projection). It is evaluated in exact
  rational arithmetic at random points (sin and cos of a basis of the angles, half angles and atan
  terms included, as points (s, c) of the unit circle; a randomized identity test), and, where it is
  small enough, put in a normal form (s, c as symbols with s^2 + c^2 = 1), which proves it; W >= 0
  is asked of sympy's sign rules with the gains and parameters positive and the declared domains;
- always, at random admissible points (a seeded generator, so the outcome is deterministic): q and q_r
  in [-pi, pi], u_r in [-1, 1], each estimate in [0.1, 4] times its true value at the nominal
  parameters (the initial estimates the paper allows), or from its projection's bound up (a declared
  ``projections`` entry, e.g. eq. 51); u_r only where the controller ``requires`` it (e.g. v_r >= 0),
  and anything as the controller's ``admissible`` says where it says otherwise; the
  unknown parameters within +-30 % of their nominal values and the gains at theirs.
  Each region of a Piecewise gets at least ``min_per_region`` points.

A point with V1_dot > 0 stops the derivation with one line naming the controller and the point. What
this proves: the identity V1_dot = -W where "exact" is reported, W >= 0 where "proved" is; what it
does not: nothing is proved where only sampling is reported, and no sampling is exhaustive.
"""

from __future__ import annotations

import math
import random
from dataclasses import dataclass, field

import numpy as np
import sympy as sp

from nhcodegen.domains import describe, interval
from nhcodegen.errors import ControllerError
from nhcodegen.model.controller import KinematicController
from nhcodegen.symbolic.derivation import Derivation
from nhcodegen.symbolic.differentiate import Differentiator

N_POINTS = 2000
RANDOM_POINTS = 3
NORMAL_FORM_OPS = 20000
MIN_PER_REGION = 200
SEED = 0
PARAM_SPREAD = 0.3


# what each robust or sampled-data setting keeps of Theorem III.1 (docs/guide.md, section 7)
ROBUST_CLAIMS: tuple[tuple[str, str], ...] = (
    ("the paper's laws", "V̇2 ≤ −W ≤ 0 and the errors' convergence (Theorem III.1) hold in continuous time with the "
     "exact q, q̇ and the unsaturated τ; a sampled, measured, delayed or saturated run is outside the theorem: measured only"),
    ("leakage σ (σ-modification towards a prior θ0)", "V̇2 ≤ −W − (σ/2)|θ̃|²_Γ⁻¹ + (σ/2)|θ − θ0|²_Γ⁻¹: V2 decreases "
     "while the estimates' error exceeds the prior's distance from the truth, so the estimates are ultimately "
     "bounded (Ioannou & Kokotović); convergence of the errors is no longer claimed (an offset remains)"),
    ("dead zone e0", "for |e| ≥ e0 the laws are the paper's (V̇2 ≤ −W); inside, the estimates are held: they stay "
     "bounded; the errors' ultimate bound is not proved here"),
    ("bounds (projection onto a box)", "with diagonal gains, clipping each estimate into a box that contains its true "
     "value never increases |θ̃|_Γ⁻¹, so V̇2 ≤ −W is kept and the estimates stay in the box (domain_bounds: "
     "the side of 0 that the declared domains imply for each true value, ESTIMATE_SIGNS, which contains it)"),
    ("anti-windup, delay compensation, the sampled loop itself", "no proof: measured (the README's robustness table)"),
)


@dataclass
class Region:
    condition: str  # "everywhere" or the condition of the region (a Piecewise's branch)
    exact: bool | None  # V1_dot + W vanishes identically (None: no W declared)
    latex: str = ""
    method: str = ""  # how: "normal form" (a proof) or "randomized" (exact arithmetic at random points)
    points: int = 0
    max_V1_dot: float = -math.inf


@dataclass
class LyapunovReport:
    controller: str
    V1_dot: sp.Expr
    W: sp.Expr | None
    W_nonnegative: bool | None
    regions: list[Region] = field(default_factory=list)
    points: int = 0
    max_V1_dot: float = -math.inf
    domains: dict[str, tuple[float, float]] = field(default_factory=dict)
    requires: dict[str, str] = field(default_factory=dict)
    converges_if: dict[str, str] = field(default_factory=dict)

    @property
    def exact(self) -> bool:
        return bool(self.W_nonnegative) and all(r.exact for r in self.regions)

    def summary(self) -> str:
        if self.exact and any(r.method == "randomized" for r in self.regions):
            how = ("V1_dot = -W shown by an exact randomized identity test (Schwartz-Zippel), W >= 0 proved")
        elif self.exact:
            how = "proved exactly (V1_dot = -W, W >= 0)"
        elif self.W is not None and any(r.exact for r in self.regions):
            how = "proved exactly where " + ", ".join(r.condition for r in self.regions if r.exact) + "; sampled elsewhere"
        else:
            how = "sampled only"
        return f"{how}; {self.points} random points, max V1_dot = {_fmt(self.max_V1_dot)}"

    def to_dict(self) -> dict:
        return {
            "summary": self.summary(),
            "W": None if self.W is None else sp.sstr(self.W, order="lex"),
            "W_nonnegative": self.W_nonnegative,
            "points": self.points,
            "max_V1_dot": _fmt(self.max_V1_dot),
            "regions": [{"where": r.condition, "exact": r.exact, "method": r.method, "points": r.points,
                         "max_V1_dot": _fmt(r.max_V1_dot)}
                        for r in self.regions],
            "domains": {k: list(v) for k, v in self.domains.items()},
            "requires": dict(self.requires),
            "converges_if": dict(self.converges_if),
            "robust_adaptation": dict(ROBUST_CLAIMS),
        }

    def markdown_lines(self) -> list[str]:
        """The check and its outcome, for derivation.md."""
        out = [
            "V̇1 along the kinematic closed loop (ν = ν_c, q̇ = S(q, θ) ν_c with the true θ, the reference",
            "kinematics, the estimate laws â̇ = T; eq. 12), computed symbolically by nhcodegen/control/lyapunov.py.",
            "",
        ]
        if self.W is None:
            out.append("- no dissipation W declared: no exact proof attempted.")
        else:
            out.append(f"- declared W = ${sp.latex(self.W)}$")
            out.append("- W ≥ 0: " + ("proved (sign rules; positive gains and parameters, the domains below)"
                                      if self.W_nonnegative else "not proved symbolically (sampled)"))
        for r in self.regions:
            where = "everywhere" if r.condition == "everywhere" else f"where ${r.latex}$"
            if r.exact is None:
                ex = "sampled only"
            elif r.exact and r.method == "randomized":
                ex = (f"V̇1 = −W identically, by exact rational arithmetic at {RANDOM_POINTS} random points (too large "
                      "for the normal form; a false identity passes with probability below 1e-27)")
            elif r.exact:
                ex = "V̇1 = −W identically (proved)"
            elif r.method == "undecided":
                ex = (f"V̇1 = −W could not be decided symbolically; |V̇1 + W| ≤ {RESIDUAL_TOL:g} (relative) at every "
                      "sampled point, V̇1 ≤ 0 is sampled only")
            else:
                ex = "V̇1 + W does not vanish identically (e.g. a projection term acts); V̇1 ≤ 0 there is sampled only"
            out.append(f"- {where}: {ex}; {r.points} points, max V̇1 = {_fmt(r.max_V1_dot)}")
        dom = ", ".join(f"{k} ∈ [{lo:g}, {hi:g}]" for k, (lo, hi) in self.domains.items())
        out.append(f"- sampled: {self.points} points (seed {SEED}): {dom}; the unknown parameters within "
                   f"±{PARAM_SPREAD:.0%} of their nominal values, the gains at theirs.")
        if self.requires:
            out.append(f"- the claim holds while {_conditions(self.requires)} (`requires`): the check "
                       "samples there, and a run whose reference leaves it is refused.")
        if self.converges_if:
            out.append(f"- the errors converge when, eventually, {_conditions(self.converges_if)} (`converges_if`): "
                       "each run checks it near its end (a zero rule at the last sample, the others over the last quarter) "
                       "and notes where it does not hold.")
        out.append(f"- outcome: {self.summary()}.")
        out += ["", "What is proved with each setting of a sampled-data run (scenario [control], [adaptation]; "
                "θ̃ = θ̂ − θ over every estimate, Γ its gains, V2 of eq. 17):", ""]
        out += [f"- {setting}: {claim}" for setting, claim in ROBUST_CLAIMS]
        return out


def _conditions(rules: dict[str, str]) -> str:
    return " and ".join(f"{k} is {describe(v)}" for k, v in rules.items())


def _fmt(x: float) -> str:
    return f"{x:.2e}" if math.isfinite(x) else str(x)


# --------------------------------------------------------------------------------------------
# the symbolic V1_dot


def v1_dot(D: Derivation, K: KinematicController) -> sp.Expr:
    """V1_dot along the kinematic closed loop with the true parameters (eq. 12)."""
    r = D.robot
    q_dot = D.S * K.nu_c
    d = Differentiator()
    terms = [d(K.V1, qi) * qdi for qi, qdi in zip(r.q.q, q_dot, strict=True)]
    terms += [d(K.V1, s) * sd for s, sd in zip(K.q_r, K.q_r_dot, strict=True)]
    terms += [d(K.V1, s) * sd for s, sd in zip(K.a_hat, K.T, strict=True)]
    terms += [d(K.V1, s) * sd for s, sd in zip(K.u_r, K.u_r_dot, strict=True)]
    return sp.Add(*terms)


# --------------------------------------------------------------------------------------------
# exact: a normal form modulo sin^2 + cos^2 = 1


def _trig_bases(expr: sp.Expr):
    """Each sin/cos argument as a rational combination of bases (symbols or other function terms);
    None when an argument is not of that form."""
    combos: dict[sp.Expr, dict[sp.Expr, sp.Rational]] = {}
    for f in expr.atoms(sp.sin, sp.cos):
        arg = f.args[0]
        if arg in combos:
            continue
        comb: dict = {}
        for term, coeff in arg.as_coefficients_dict().items():
            if not coeff.is_Rational or term == 1 or not (term.is_Symbol or isinstance(term, sp.Function)):
                return None
            comb[term] = comb.get(term, 0) + coeff
        combos[arg] = comb
    return combos


def _angle_lattice(combos: dict) -> tuple[list, dict]:
    """A basis of the lattice the trig arguments span (integer row echelon form of their coefficient
    vectors over the atoms), and each argument's integer coordinates in it: sin/cos of the arguments
    are then polynomials of low degree in the basis angles' sin and cos."""
    atoms = sorted({a for comb in combos.values() for a in comb}, key=sp.default_sort_key)
    scale = math.lcm(*[int(c.q) for comb in combos.values() for c in comb.values()], 1)
    args = sorted(combos, key=sp.default_sort_key)
    rows = [[int(combos[a].get(t, 0) * scale) for t in atoms] for a in args]
    basis: list[list[int]] = []
    work = [r[:] for r in rows if any(r)]
    for col in range(len(atoms)):  # integer Gaussian elimination (Euclid on each column)
        while True:
            live = [r for r in work if r[col]]
            if len(live) <= 1:
                break
            live.sort(key=lambda r: abs(r[col]))
            piv = live[0]
            for r in live[1:]:
                k = r[col] // piv[col]
                for j in range(len(atoms)):
                    r[j] -= k * piv[j]
            work = [r for r in work if any(r)]
        live = [r for r in work if r[col]]
        if live:
            piv = live[0] if live[0][col] > 0 else [-x for x in live[0]]
            basis.append(piv)
            work = [r for r in work if r is not live[0]]
    coords = {}
    for a, row in zip(args, rows, strict=True):
        rest, x = row[:], []
        for b in basis:
            col = next(j for j, v in enumerate(b) if v)
            k, m = divmod(rest[col], b[col])
            if m:  # not in the lattice: cannot happen for an echelon basis of these rows
                raise ArithmeticError("argument outside its lattice")
            x.append(k)
            rest = [u - k * v for u, v in zip(rest, b, strict=True)]
        coords[a] = x
    return basis, coords


def _identity(expr: sp.Expr) -> str | None:
    """How ``expr`` was shown to vanish identically: "normal form" (a proof), "randomized" (exact
    rational arithmetic at random points, see :func:`_vanishes_at_random_points`), or None (it does
    not, or neither method applies: inconclusive, not a counterexample).

    Both treat opaque atoms (atan(u), sqrt(b), ...) as free symbols, which is sound: an identity in
    the free symbols is one in the true ones. The sin and cos of every argument are written in a basis
    of the lattice the arguments span (s_i^2 + c_i^2 = 1 for each basis angle)."""
    expr = sp.sympify(expr)
    combos = _trig_bases(expr)
    if combos is None:
        return None
    basis, coords = _angle_lattice(combos)
    U = [sp.Dummy(f"u{i}") for i in range(len(basis))]
    S = {u: sp.Dummy(f"s{i}") for i, u in enumerate(U)}
    C = {u: sp.Dummy(f"c{i}") for i, u in enumerate(U)}
    to_sc = {**{sp.sin(u): S[u] for u in U}, **{sp.cos(u): C[u] for u in U}}
    rep = {}
    for f in expr.atoms(sp.sin, sp.cos):
        arg = sp.Add(*[k * u for k, u in zip(coords[f.args[0]], U, strict=True)])
        rep[f] = sp.expand(sp.expand_trig(f.func(arg))).xreplace(to_sc)
    e = expr.xreplace(rep)
    opaque = {a: sp.Dummy(f"o{i}") for i, a in enumerate(sorted(e.atoms(sp.Function), key=sp.default_sort_key))}
    e = e.xreplace(opaque)
    for p in sorted(e.atoms(sp.Pow), key=sp.default_sort_key):
        if not p.exp.is_Integer:
            e = e.xreplace({p: sp.Dummy("p")})
    circles = [(S[u], C[u]) for u in U]
    if not _vanishes_at_random_points(e, circles):
        return None
    if sp.count_ops(e) <= NORMAL_FORM_OPS and _normal_form_zero(e, U, S, C):
        return "normal form"
    return "randomized"


def _vanishes_at_random_points(e: sp.Expr, circles: list[tuple[sp.Symbol, sp.Symbol]]) -> bool:
    """``e`` evaluated in exact rational arithmetic at RANDOM_POINTS seeded random points: each (s, c)
    on its unit circle (s, c) = (2t, 1 - t^2)/(1 + t^2), every other symbol a random rational. A rational
    function that is not identically zero on that set vanishes at such a point with probability at
    most its degree over the range of the draws (Schwartz-Zippel; below 1e-9 a point here), so a
    false identity passes all points with probability below 1e-27."""
    rnd = random.Random(SEED)
    on_circle = {x for pair in circles for x in pair}
    free = sorted(e.free_symbols - on_circle, key=sp.default_sort_key)
    for _ in range(RANDOM_POINTS):
        val: dict = {}
        for s_, c_ in circles:
            t = sp.Rational(rnd.randint(-2**40, 2**40), rnd.randint(1, 2**20))
            val[s_], val[c_] = 2 * t / (1 + t**2), (1 - t**2) / (1 + t**2)
        for x in free:
            val[x] = sp.Rational(rnd.randint(-2**40, 2**40), rnd.randint(1, 2**20))
        try:
            v = e.xreplace(val)
        except ZeroDivisionError:
            return False
        if not (v.is_Rational and v == 0):
            return False
    return True


def _normal_form_zero(e: sp.Expr, U: list, S: dict, C: dict) -> bool:
    """The normal form of ``e`` (trig already written as the s_i, c_i of the basis angles U) modulo
    s_i^2 + c_i^2 = 1 and b (1/b) = 1 for each symbol b is zero."""
    # 1/D for each denominator D becomes a symbol of its own: a Laurent polynomial then (sound; an
    # identity that needs D * (1/D) = 1 across different terms is reported as not proved)
    # a symbol b's inverse gets the relation b * (1/b) = 1 (leading monomials pairwise coprime with the
    # circles', so the remainder is a normal form)
    inv: dict[sp.Expr, sp.Dummy] = {}
    for p in sorted(e.atoms(sp.Pow), key=sp.default_sort_key):
        if p.exp.is_Integer and p.exp < 0:
            d = inv.setdefault(p.base, sp.Dummy("i"))
            e = e.xreplace({p: d ** (-p.exp)})
    gens = sorted(e.free_symbols | {b for b in inv if b.is_Symbol} | set(S.values()) | set(C.values()),
                  key=sp.default_sort_key)
    if not gens:
        return sp.simplify(e) == 0
    try:
        R, *_ = sp.ring(gens, sp.QQ)
        num = R(e)
    except (sp.polys.polyerrors.CoercionFailed, sp.polys.polyerrors.GeneratorsError, TypeError, ValueError):
        return False
    pos = {g: k for k, g in enumerate(gens)}
    terms: dict[tuple, object] = dict(num.items())
    for b, d in inv.items():  # Laurent monomials: b^j (1/b)^k -> b^(j-k)
        if b.is_Symbol:
            terms = _merge_inverse(terms, pos[b], pos[d])
    for u in U:  # c^2 -> 1 - s^2
        terms = _reduce_circle(terms, pos[S[u]], pos[C[u]])
    return not any(terms.values())


def _add(out: dict, m: tuple, c) -> None:
    v = out.get(m, 0) + c
    if v:
        out[m] = v
    else:
        out.pop(m, None)


def _merge_inverse(terms: dict, ib: int, ii: int) -> dict:
    out: dict = {}
    for m, c in terms.items():
        if m[ii]:
            m = list(m)
            m[ib] -= m[ii]
            m[ii] = 0
            m = tuple(m)
        _add(out, m, c)
    return out


def _reduce_circle(terms: dict, i_s: int, i_c: int) -> dict:
    out: dict = {}
    for m, c in terms.items():
        k = m[i_c]
        if k < 2:
            _add(out, m, c)
            continue
        half = k // 2
        base = list(m)
        base[i_c] = k % 2
        for j in range(half + 1):  # (1 - s^2)^half
            mm = list(base)
            mm[i_s] += 2 * j
            _add(out, tuple(mm), c * math.comb(half, j) * (-1) ** j)
    return out


def _nonnegative(W: sp.Expr, K: KinematicController, D: Derivation, domains: dict) -> bool:
    """W >= 0 by sympy's sign rules: gains and physical parameters positive (as declared), the domains'
    bounds, every other symbol real."""
    r = D.robot
    sub = {}
    for s in W.free_symbols:
        val = {**r.parameters, **K.gains}.get(s)
        lo, hi = domains.get(str(s), (-math.inf, math.inf))
        if (val is not None and val > 0) or lo > 0:
            sub[s] = sp.Dummy(str(s), positive=True)
        elif lo >= 0:
            sub[s] = sp.Dummy(str(s), nonnegative=True)
        elif hi <= 0:
            sub[s] = sp.Dummy(str(s), nonpositive=True)
        else:
            sub[s] = sp.Dummy(str(s), real=True)
    w = W.xreplace(sub)
    u = sp.Wild("u")
    double_atan = w.replace(sp.sin(2 * sp.atan(u)), 2 * u / (1 + u**2)).replace(
        sp.cos(2 * sp.atan(u)), (1 - u**2) / (1 + u**2))
    for form in (w, double_atan):
        if form.is_nonnegative or all(t.is_nonnegative for t in sp.Add.make_args(form)):
            return True
    return False


# --------------------------------------------------------------------------------------------
# sampling


def _domains(D: Derivation, K: KinematicController) -> dict[str, tuple[float, float]]:
    r = D.robot
    nominal = {**r.parameters, **K.gains}
    out: dict[str, tuple[float, float]] = {}
    for s in (*r.q.q, *K.q_r):
        out[str(s)] = (-math.pi, math.pi)
    for s in (*K.u_r, *K.u_r_dot):
        out[str(s)] = (-1.0, 1.0)
    for s, a in zip(K.a_hat, K.a, strict=True):
        v = float(sp.sympify(a).xreplace(nominal))
        out[str(s)] = (min(0.1 * v, 4.0 * v), max(0.1 * v, 4.0 * v)) if v != 0 else (-1.0, 1.0)
        if s in K.projections:  # kept above its bound (e.g. eq. 51): sample the whole projection set
            bound = float(sp.sympify(K.projections[s][1]).xreplace(nominal))
            out[str(s)] = (bound, max(4.0 * v, bound + 1.0))
    for name, rule in K.requires.items():  # the claim holds there (e.g. v_r >= 0): sample there
        out[name] = _within(str(rule), out[name])
    states = {str(v) for v in (*K.q_r, *K.a_hat)} - {str(v) for v in K.projections}
    for name, rule in K.domains.items():  # a state's declared domain (e.g. a filter in [0, 1]): sample there
        if name in states:
            out[name] = _within(str(rule), out[name])
    for s, (lo, hi) in K.admissible.items():
        if str(s) not in out:
            raise ControllerError(D.robot.name, f"controller '{K.name}': admissible names '{s}', which is not an entry "
                                                "of q, q_r, u_r or a_hat")
        if not lo < hi:
            raise ControllerError(D.robot.name, f"controller '{K.name}': admissible range of '{s}' needs low < high")
        out[str(s)] = (lo, hi)
    return out


def _within(rule: str, default: tuple[float, float]) -> tuple[float, float]:
    """The sampling range a rule ("positive", "nonnegative", "nonzero", "zero", "[lo, hi]") leaves of
    ``default``."""
    if rule in ("positive", "nonnegative"):
        return (0.0, default[1])
    if rule == "zero":
        return (0.0, 0.0)
    if rule.startswith("["):
        return interval(rule)
    return default


def _draw(rng, syms, domains, params, n):
    cols = {}
    for s in syms:
        name = str(s)
        if name in domains:
            lo, hi = domains[name]
            cols[s] = rng.uniform(lo, hi, n)
        elif s in params["unknown"]:
            v = params["nominal"][s]
            cols[s] = v * rng.uniform(1 - PARAM_SPREAD, 1 + PARAM_SPREAD, n)
        else:
            cols[s] = np.full(n, float(params["nominal"][s]))
    return cols


def _point_text(syms, cols, i) -> str:
    return ", ".join(f"{s}={cols[s][i]:.4g}" for s in syms)


RESIDUAL_TOL = 1e-7  # |V1_dot + W| above this (relative) at a sampled point disproves V1_dot = -W


def _refuse_disproved(robot: str, controller: str, regions, vals, wv, reg, syms, cols) -> None:
    """Where no projection acts (no Piecewise: the one region "everywhere"), a declared W claims V1_dot = -W:
    a sampled point with |V1_dot + W| above RESIDUAL_TOL disproves it (ControllerError naming the point);
    where neither identity method decided and every point agrees, the region is marked "undecided"
    (derive passes with that note). In the regions of a Piecewise (a projection) V1_dot + W may differ
    from zero: there V1_dot <= 0 is sampled and the report says so."""
    res = vals + wv
    scale = RESIDUAL_TOL * (1.0 + np.maximum(np.abs(vals), np.abs(wv)))
    for k, (_, region) in enumerate(regions):
        if region.condition != "everywhere" or region.exact is not False:
            continue
        bad = np.flatnonzero((reg == k) & ~(np.abs(res) <= scale))
        if bad.size:
            i = int(bad[np.argmax(np.abs(res[bad]))])
            raise ControllerError(robot, f"controller '{controller}': the declared dissipation W is disproved: "
                                         f"V1_dot + W = {res[i]:.3g} != 0 at {_point_text(syms, cols, i)} (the claim "
                                         "V1_dot = -W; fix W or leave it out)")
        region.method = "undecided"


def check_lyapunov(D: Derivation, K: KinematicController, n: int = N_POINTS, seed: int = SEED,
                   min_per_region: int = MIN_PER_REGION) -> LyapunovReport:
    """Check V1_dot <= 0 along the kinematic closed loop (see the module docstring); raise
    ControllerError naming the controller and a point where V1_dot > 0."""
    r = D.robot
    Vd = v1_dot(D, K).xreplace(K.assumes)
    W = K.dissipation.xreplace(K.assumes) if K.dissipation is not None else None
    domains = _domains(D, K)
    params = {"nominal": {**r.parameters, **K.gains}, "unknown": set(r.unknown)}

    # regions of the Piecewise terms (a projection), first true condition wins, as in Piecewise
    pw = sorted(Vd.atoms(sp.Piecewise), key=sp.default_sort_key)
    conds = []
    for p in pw:
        for _, c in p.args:
            if c not in (sp.true, True) and c not in conds:
                conds.append(c)
    residual = sp.piecewise_fold(Vd + W) if W is not None else None
    regions: list[tuple[sp.Basic, Region]] = []
    if residual is not None and isinstance(residual, sp.Piecewise):
        pieces = [(c, e) for e, c in residual.args]
    elif residual is not None:
        pieces = [(sp.true, residual)]
    else:
        pieces = [(c, None) for c in conds] + [(sp.true, None)]
    before: list = []
    for cond_i, expr_i in pieces:
        where = sp.And(cond_i, *[sp.Not(c) for c in before])
        before.append(cond_i)
        label = "everywhere" if where in (sp.true, True) else sp.sstr(where)
        how = None if expr_i is None else _identity(expr_i)
        regions.append((cond_i, Region(label, None if expr_i is None else how is not None, sp.latex(where),
                                       method=how or "")))

    free = Vd.free_symbols | (W.free_symbols if W is not None else set())
    syms = sorted(free.union(*(c.free_symbols for c, _ in regions)), key=sp.default_sort_key)
    # one numpy function for V1_dot, W and the regions' conditions (lambdify's set-up is the cost)
    conds_i = [k for k, (c, _) in enumerate(regions) if c not in (sp.true, True)]
    fn = sp.lambdify(syms, [Vd, W if W is not None else sp.S.Zero, *[regions[k][0] for k in conds_i]],
                     modules="numpy", cse=True)
    rng = np.random.default_rng(seed)

    def evaluate(cols):
        args = [cols[s] for s in syms]
        n_pts = len(args[0])
        try:
            out = [np.broadcast_to(np.asarray(v, dtype=float), (n_pts,)) for v in fn(*args)]
        except (TypeError, NameError, ValueError, AttributeError) as exc:  # a function numpy cannot evaluate
            raise ControllerError(r.name, f"controller '{K.name}': V1_dot cannot be evaluated at sampled points "
                                          f"({type(exc).__name__}: {str(exc).splitlines()[0] if str(exc) else ''}); "
                                          "use functions numpy and CasADi know") from None
        idx = np.full(n_pts, -1)
        hits = dict(zip(conds_i, out[2:], strict=True))
        for k in range(len(regions)):
            hit = hits[k].astype(bool) if k in hits else np.ones(n_pts, dtype=bool)
            idx = np.where((idx < 0) & hit, k, idx)
        return out[0], out[1], idx

    def which(cols):
        return evaluate(cols)[2]

    batches = [_draw(rng, syms, domains, params, n)]
    counts = np.bincount(which(batches[0]), minlength=len(regions))
    tries = 0
    while len(regions) > 1 and counts.min() < min_per_region and tries < 50:
        extra = _draw(rng, syms, domains, params, n)
        w = which(extra)
        keep = np.isin(w, np.flatnonzero(counts < min_per_region))
        if keep.any():
            batches.append({s: v[keep] for s, v in extra.items()})
            counts += np.bincount(w[keep], minlength=len(regions))
        tries += 1
    cols = {s: np.concatenate([b[s] for b in batches]) for s in syms}
    vals, wv, reg = evaluate(cols)
    tol = 1e-9 * (1.0 + float(np.max(np.abs(vals))))
    worst = int(np.argmax(vals))
    if not np.all(np.isfinite(vals)):
        bad = int(np.flatnonzero(~np.isfinite(vals))[0])
        raise ControllerError(r.name, f"controller '{K.name}': V1_dot is not finite at {_point_text(syms, cols, bad)}")
    if vals[worst] > tol:
        raise ControllerError(
            r.name,
            f"controller '{K.name}': V1_dot = {vals[worst]:.3g} > 0 along the kinematic closed loop at "
            f"{_point_text(syms, cols, worst)} (Assumption III.1, eq. 12)",
        )
    used = {str(s) for s in syms}
    report = LyapunovReport(K.name, Vd, W, _nonnegative(W, K, D, domains) if W is not None else None,
                            points=int(vals.size), max_V1_dot=float(vals.max()),
                            domains={k: v for k, v in domains.items() if k in used},
                            requires=dict(K.requires), converges_if=dict(K.converges_if))
    for k, (_, region) in enumerate(regions):
        sel = reg == k
        region.points = int(sel.sum())
        region.max_V1_dot = float(vals[sel].max()) if sel.any() else -math.inf
        report.regions.append(region)
    if W is not None:
        _refuse_disproved(r.name, K.name, regions, vals, wv, reg, syms, cols)
        if np.min(wv) < -tol:
            i = int(np.argmin(wv))
            raise ControllerError(r.name, f"controller '{K.name}': the declared dissipation W = {wv[i]:.3g} < 0 at "
                                          f"{_point_text(syms, cols, i)}")
    return report
