"""The factored derivation of eqs. (4), (5), (7) and (8) for chained models: products kept as products.

Expanded, S^T M S of a chain of bodies is exponential in their number (for a tractor with N trailers,
products of sin/cos of N + 1 angles), while the physics is not: each dependent velocity follows from
a few earlier ones. This module keeps that structure, and the generated graph holds the products:

- S (eq. 4) by block-triangular elimination of A_d q_dot_d = -A_i nu (a perfect matching and the
  strongly connected components of the pattern of A_d): an entry is a short expression inline, or a
  *definition*, a short expression of earlier entries; nothing is multiplied out;
- the split S = sum_mu mu Sigma_mu (mu monomials of the unknowns, Sigma_mu known) follows the same
  recursion where a block and its coupling to earlier blocks are free of the unknowns (and is taken
  from the explicit entries of the block otherwise); it gives theta and sigma (eq. 7);
- M_bar = S^T M S and V_bar = S^T (M S_dot + V S) (eq. 5) as products of the definitions, S_dot by
  forward-mode AD in the graph (a TotalDerivative);
- the regressor (eq. 8): with M = sum_pi pi M_pi (likewise V, G), E = M_bar nu_dot + V_bar nu + G_bar
  = sum_mu mu W_mu, W_mu = sum Sigma_a^T (M_pi (Sigma_b nu_dot + Sigma_b_dot nu) + V_pi Sigma_b nu)
  + Sigma_a^T G_pi over theta_a theta_b pi = mu. The minimal p is found as base-parameter
  identification does it: the columns W_mu are sampled at random points, the independent ones kept
  greedily in a fixed order (Y), each other one written in the kept ones with rational coefficients
  (so p_j = mu_j + sum_d k_dj mu_d); those coefficients are then confirmed exactly: the dependent
  column minus its combination vanishes at random rational points of the circles
  (sin, cos) = (2t, 1 - t^2) / (1 + t^2), in exact arithmetic with forward-mode derivatives.

Definitions are :class:`~nhcodegen.spec.module_spec.Binding` objects, so the code generators bind them
like any other local value; ``Derivation.explicit`` substitutes them back (for small models).
"""

from __future__ import annotations

from collections.abc import Iterable, Sequence
from dataclasses import dataclass
from fractions import Fraction

import numpy as np
import sympy as sp
from sympy.matrices.utilities import dotprodsimp

from nhcodegen.errors import ModelError
from nhcodegen.spec.module_spec import Binding, TotalDerivative
from nhcodegen.symbolic.differentiate import Differentiator
from nhcodegen.symbolic.linear import param_monomials, ring_terms
from nhcodegen.symbolic.simplify import entry_label, is_zero, ops_exceed, trig_normal_entry

_SEED = 20000
_TOL = 1e-9


#: past this many operations in a block of A (or an entry of S), the factored path stops simplifying:
#: the block's determinant becomes a definition and its inverse a product (module doc)
SIZE_BUDGET = 400




def _sampled_nonzero(e: sp.Expr, seed: int = _SEED) -> bool:
    """Whether ``e`` is nonzero at a random point of all its symbols (an expression past the size
    budget is not put in normal form; a nonzero value decides that it is not identically zero)."""
    syms = sorted(e.free_symbols, key=str)
    rng = np.random.default_rng(seed)
    vals = {s: sp.Float(v) for s, v in zip(syms, rng.uniform(0.2, 1.2, len(syms)), strict=True)}
    return abs(complex(e.xreplace(vals).evalf())) > 1e-12


class Unsupported(Exception):
    """The model is outside what the factored path handles; the expanded path is used instead."""


@dataclass(frozen=True)
class Factored:
    """The definitions the factored matrices are written in, in order of evaluation.

    ``S_sym`` is S with each dependent entry a definition symbol; ``S_dot_sym`` the same for S_dot.
    """

    definitions: tuple[Binding, ...]
    S_sym: sp.Matrix
    S_dot_sym: sp.Matrix


def use_factored(rec: RecursiveS) -> bool:
    """The factored path pays off once an entry of S is defined through another one (a chain of bodies:
    expanded, the products multiply out); models without such a chain are derived expanded."""
    defined = {s for b in rec.S_defs for s in b.symbols}
    return any(b.value.free_symbols & defined for b in rec.S_defs)  # type: ignore[union-attr]  # S's definitions are matrices


# ------------------------------------------------------------------------------------- S (eq. 4)


def _matching(pattern: list[set[int]], n: int) -> list[int]:
    """A perfect matching row -> column of a square 0/1 pattern (augmenting paths); -1 if none."""
    col_of_row = [-1] * n
    row_of_col = [-1] * n

    def augment(i: int, seen: set[int]) -> bool:
        for j in sorted(pattern[i]):
            if j in seen:
                continue
            seen.add(j)
            if row_of_col[j] < 0 or augment(row_of_col[j], seen):
                col_of_row[i], row_of_col[j] = j, i
                return True
        return False

    for i in range(n):
        if not augment(i, set()):
            return []
    return col_of_row


def _components(edges: list[list[int]]) -> list[list[int]]:
    """Strongly connected components (Tarjan), each after every component it has an edge to."""
    n = len(edges)
    index, low, on, stack, out = {}, {}, set(), [], []
    counter = [0]

    def visit(v: int) -> None:
        index[v] = low[v] = counter[0]
        counter[0] += 1
        stack.append(v)
        on.add(v)
        for w in edges[v]:
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            comp = []
            while True:
                w = stack.pop()
                on.discard(w)
                comp.append(w)
                if w == v:
                    break
            out.append(sorted(comp))

    for v in range(n):
        if v not in index:
            visit(v)
    return out


def _symbol(name: str, taken: set[str]) -> sp.Symbol:
    if name in taken:
        raise Unsupported(f"symbol {name} is taken")
    return sp.Symbol(name)


@dataclass
class _Entries:
    """Entries of a matrix being built: a short expression inline, else a definition symbol."""

    prefix: str
    taken: set[str]
    q: Sequence[sp.Symbol]
    defined: set = None  # type: ignore[assignment]  # symbols of all definitions made so far (shared between matrices)
    same: dict = None  # type: ignore[assignment]  # value -> its symbol: an entry equal to an earlier one reuses it

    def value(self, k: int, j: int, x: sp.Expr, syms: list, vals: list) -> sp.Expr:
        if x == 0:
            return sp.S.Zero
        if not x.free_symbols & self.defined and not ops_exceed(x, SIZE_BUDGET):
            # from inline entries only: short, put in normal form
            x = trig_normal_entry(x, self.q, entry_label(self.prefix or "S", k, j))
            if len(sp.Add.make_args(x)) <= 1:
                return x
        elif not x.is_Add and len(x.atoms(sp.Symbol) & self.defined) <= 1 and not ops_exceed(x, 4):
            return x
        if x in self.same:
            return self.same[x]
        s = _symbol(f"{self.prefix}_{k + 1}_{j + 1}", self.taken)
        self.same[x] = s
        self.defined.add(s)
        syms.append(s)
        vals.append(x)
        return s


@dataclass(frozen=True)
class RecursiveS:
    """S of eq. (4) and its split S = sum_mu mu Sigma_mu, both as definitions (module doc)."""

    S_sym: sp.Matrix
    S_defs: tuple[Binding, ...]
    Sig: dict  # monomial of the unknowns -> Sigma_mu (entries inline or definition symbols)
    Sig_defs: tuple[Binding, ...]


def recursive_S(A: sp.Matrix, q: Sequence[sp.Symbol], independent: Sequence[int], unknowns: Sequence[sp.Symbol],
                model: str, taken: set[str]) -> RecursiveS:
    """S of eq. (4) by block-triangular elimination of A_d q_dot_d = -A_i nu, block by block.

    Within a block (a strongly connected component of the pattern of A_d under a perfect matching)
    the entries are inv(block) times the right-hand side, inv = adj / det in normal form; the earlier
    blocks enter through their definition symbols. Sigma_mu follows the same recursion where the
    block and its coupling to earlier blocks are free of the unknowns (so the split commutes with it).
    """
    n = A.cols
    unknown_set = set(unknowns)
    dep = [k for k in range(n) if k not in independent]
    m = len(dep)
    if A.rows != m:
        raise Unsupported("A is not square in the dependent velocities")
    A = sp.Matrix(A.rows, A.cols, lambda i, j: A[i, j] if ops_exceed(A[i, j], SIZE_BUDGET)
                  else trig_normal_entry(A[i, j], q, entry_label("A", i, j)))
    A_d = A.extract(list(range(m)), dep)
    A_i = A.extract(list(range(m)), list(independent))
    pattern = [{j for j in range(m) if A_d[i, j] != 0} for i in range(m)]
    match = _matching(pattern, m)
    if not match:
        names = ", ".join(str(q[k]) for k in independent)
        raise ModelError(model, f"with independent velocities ({names}) the remaining columns of A(q) are "
                                "singular; choose other independent velocities")
    row_of_col = {c: r for r, c in enumerate(match)}
    edges = [sorted(row_of_col[j] for j in pattern[i] if j != match[i]) for i in range(m)]
    n_nu = len(independent)
    defined: set = set()
    S_ent = _Entries("S", taken, q, defined, {})
    Sig_ent = _Entries("", taken, q, defined, {})
    S_sym = sp.zeros(n, n_nu)
    for c, k in enumerate(independent):
        S_sym[k, c] = sp.S.One
    Ai_split = {(r, j): split(sp.Matrix([A_i[r, j]]), unknowns) for r in range(m) for j in range(n_nu)}
    Sig: dict = {sp.S.One: sp.zeros(n, n_nu)}
    index: dict = {sp.S.One: 0}
    for c, k in enumerate(independent):
        Sig[sp.S.One][k, c] = sp.S.One
    S_defs: list[Binding] = []
    Sig_defs: list[Binding] = []
    for rows in _components(edges):
        cols = sorted(match[r] for r in rows)
        Bm = A_d.extract(rows, cols)
        big = ops_exceed(Bm, SIZE_BUDGET)
        if big:
            with dotprodsimp(False):  # sympy's intermediate simplification is what a big block cannot afford
                det = Bm.det(method="berkowitz")
                adj = Bm.adjugate(method="berkowitz") if len(rows) > 1 else sp.eye(1)
        else:
            det = Bm.det(method="berkowitz")
        if big and not _sampled_nonzero(det):
            raise ModelError(model, "the constraint matrix A(q) is singular in the dependent velocities "
                                    "(its determinant vanishes at a sampled point)")
        if big:
            # past the size budget: det a definition, inv = adj / det kept as a product (no normal form)
            d_sym = _symbol(f"S_det_{dep[cols[0]] + 1}", taken)
            defined.add(d_sym)
            S_defs.append(Binding((d_sym,), sp.Matrix([det])))
            inv = adj / d_sym
        else:
            det = trig_normal_entry(det, q, f"det of the block of A in {', '.join(str(q[dep[c]]) for c in cols)}")
            if is_zero(det, q):
                raise ModelError(model, "the constraint matrix A(q) is singular in the dependent velocities")
            adj = Bm.adjugate(method="berkowitz") if len(rows) > 1 else sp.eye(1)
            inv = sp.Matrix(adj.rows, adj.cols, lambda i, j, adj=adj, det=det, cols=cols: trig_normal_entry(
                adj[i, j] / det, q, f"inverse of the block of A in {', '.join(str(q[dep[c]]) for c in cols)}"
                                    f"{entry_label('', i, j)}"))
        coupling = [(r, c) for r in rows for c in sorted(pattern[r]) if c not in cols]
        syms: list = []
        vals: list = []
        for j in range(n_nu):
            rhs = sp.Matrix([-(A_i[r, j] + sp.Add(*[A_d[r, c] * S_sym[dep[c], j] for c in sorted(pattern[r])
                                                    if c not in cols])) for r in rows])
            for c, xv in zip(cols, inv * rhs, strict=True):
                S_sym[dep[c], j] = S_ent.value(dep[c], j, xv, syms, vals)
        if syms:
            S_defs.append(Binding(tuple(syms), sp.Matrix(vals)))
        if not unknown_set:
            continue  # no unknowns: S is its own split (Sigma_1 = S)
        # the split: recursively where it commutes with the block's solve, else from explicit entries
        if (inv.free_symbols | sp.Add(*[A_d[r, c] for r, c in coupling]).free_symbols) & unknown_set:
            emap = explicit_map(S_defs, q)
            parts: dict = {}
            for j in range(n_nu):
                for c in cols:
                    ex = trig_normal_entry(S_sym[dep[c], j].xreplace(emap), q, entry_label("S", dep[c], j))
                    for mu, val in split(sp.Matrix([ex]), unknowns).items():
                        parts.setdefault(mu, []).append((dep[c], j, val[0]))
        else:
            parts = {}
            monos = set(Sig) | {mu for r in rows for j in range(n_nu) for mu in Ai_split[(r, j)]}
            for mu in sorted(monos, key=sp.default_sort_key):
                Smu = Sig.get(mu, sp.zeros(n, n_nu))
                for j in range(n_nu):
                    rhs = sp.Matrix([-(Ai_split[(r, j)][mu][0] if mu in Ai_split[(r, j)] else 0)
                                     - sp.Add(*[A_d[r, c] * Smu[dep[c], j] for c in sorted(pattern[r])
                                                if c not in cols]) for r in rows])
                    for c, xv in zip(cols, inv * rhs, strict=True):
                        parts.setdefault(mu, []).append((dep[c], j, xv))
        for mu in sorted(parts, key=sp.default_sort_key):
            if mu not in index:
                index[mu] = len(index) + 1
            Smu = Sig.setdefault(mu, sp.zeros(n, n_nu))
            Sig_ent.prefix = f"Sig{index[mu]}"
            syms, vals = [], []
            for k, j, xv in parts[mu]:
                Smu[k, j] = Sig_ent.value(k, j, xv, syms, vals)
            if syms:
                Sig_defs.append(Binding(tuple(syms), sp.Matrix(vals)))
    if not unknown_set:
        Sig = {sp.S.One: S_sym}
    Sig = {mu: M for mu, M in Sig.items() if any(x != 0 for x in M)}
    return RecursiveS(S_sym, tuple(S_defs), Sig, tuple(Sig_defs))


def explicit_map(defs: Sequence[Binding], q) -> dict:
    """Definition symbols -> explicit normal forms (exponential for long chains: small models only)."""
    out: dict = {}
    for b in defs:
        if isinstance(b.value, TotalDerivative):
            raise Unsupported("explicit form of a derivative definition")
        for s, x in zip(b.symbols, b.value, strict=True):  # type: ignore[arg-type]  # a matrix here
            out[s] = trig_normal_entry(x.xreplace(out), q, str(s))
    return out


def S_dot_definitions(S_sym: sp.Matrix, q, dq, taken: set[str],
                      defined: Iterable[sp.Symbol] = ()) -> tuple[list[Binding], sp.Matrix]:
    """S_dot = d/dt S along q_dot (q_dot measured), by forward-mode AD through the definitions.

    ``defined``: the symbols of S's definitions (functions of q). An entry that contains one, alone
    or in a product such as -S_5_1 r_R cos(psi), is differentiated through its definition; only an
    entry of q and parameters alone is differentiated here, term by term."""
    defined = set(defined)
    d = Differentiator()
    Sd = sp.zeros(*S_sym.shape)
    syms: list = []
    exprs: list = []
    for k in range(S_sym.rows):
        for j in range(S_sym.cols):
            e = S_sym[k, j]
            if e.free_symbols & defined:
                if e in exprs:  # an entry equal to an earlier one (S_sym reuses its symbol)
                    Sd[k, j] = syms[exprs.index(e)]
                    continue
                s = _symbol(f"Sd_{k + 1}_{j + 1}", taken)
                syms.append(s)
                exprs.append(e)
                Sd[k, j] = s
            elif e.free_symbols & set(q):
                # a monomial of q kept explicit: its derivative is short
                Sd[k, j] = sp.Add(*[d(e, qk) * dqk for qk, dqk in zip(q, dq, strict=True)])
    if not syms:
        return [], Sd
    return [Binding(tuple(syms), TotalDerivative(sp.Matrix(exprs), tuple(q), sp.Matrix(list(dq))))], Sd


def _product(At: sp.Matrix, B: sp.Matrix) -> sp.Matrix:
    """A^T B as sums of products, zeros skipped, nothing expanded."""
    out = sp.zeros(At.cols, B.cols)
    for i in range(At.cols):
        for j in range(B.cols):
            out[i, j] = sp.Add(*[At[k, i] * B[k, j] for k in range(At.rows) if At[k, i] != 0 and B[k, j] != 0])
    return out


def _mat_vec(M: sp.Matrix, v: sp.Matrix) -> sp.Matrix:
    return sp.Matrix([sp.Add(*[M[i, k] * v[k] for k in range(M.cols) if M[i, k] != 0 and v[k] != 0])
                      for i in range(M.rows)])


def reduced_matrices(S_sym: sp.Matrix, S_dot: sp.Matrix, M: sp.Matrix, V: sp.Matrix):
    """M_bar = S^T M S and V_bar = S^T (M S_dot + V S) of eq. (5), as products of the definitions."""
    MS = sp.Matrix([[sp.Add(*[M[i, k] * S_sym[k, j] for k in range(M.cols) if M[i, k] != 0 and S_sym[k, j] != 0])
                     for j in range(S_sym.cols)] for i in range(M.rows)])
    inner = sp.Matrix([[sp.Add(*[M[i, k] * S_dot[k, j] for k in range(M.cols) if M[i, k] != 0 and S_dot[k, j] != 0],
                               *[V[i, k] * S_sym[k, j] for k in range(V.cols) if V[i, k] != 0 and S_sym[k, j] != 0])
                        for j in range(S_sym.cols)] for i in range(M.rows)])
    M_bar = _product(S_sym, MS)
    # symmetric by construction; write the lower triangle as the upper one so that M_bar == M_bar.T
    for i in range(M_bar.rows):
        for j in range(i):
            M_bar[i, j] = M_bar[j, i]
    return M_bar, _product(S_sym, inner)


# ----------------------------------------------------------------------------- regressor (eq. 8)


def split(m: sp.Matrix, unknowns: Sequence[sp.Symbol]) -> dict[sp.Expr, sp.Matrix]:
    """m = sum_mu mu m_mu with mu monomials of the unknowns and m_mu free of them."""
    unknown_set = set(unknowns)
    acc: dict[sp.Expr, dict[int, list]] = {}
    for idx in range(len(m)):
        e = m[idx]
        if e == 0:
            continue
        terms = ring_terms(e, unknown_set) if e.free_symbols & unknown_set else {e: sp.S.One}
        if terms is None:
            raise Unsupported("an entry is not a Laurent polynomial in the unknowns")
        for known, par in terms.items():
            for mono, c in param_monomials(par).items():
                acc.setdefault(mono, {}).setdefault(idx, []).append(c * known)
    out: dict[sp.Expr, sp.Matrix] = {}
    for mono, entries in acc.items():
        mat = sp.zeros(*m.shape)
        for idx, ts in entries.items():
            mat[idx] = sp.Add(*ts)
        if any(x != 0 for x in mat):
            out[mono] = mat
    return out


@dataclass(frozen=True)
class FactoredRegressor:
    Y: sp.Matrix
    p: tuple[sp.Expr, ...]
    definitions: tuple[Binding, ...]


def regressor(robot, rec: RecursiveS, M: sp.Matrix, V: sp.Matrix, G: sp.Matrix, taken: set[str]) -> FactoredRegressor:
    """Y and a minimal p with M_bar nu_dot + V_bar nu + G_bar = Y p (Property 2''), see the module doc."""
    q, dq = list(robot.q.q), list(robot.q.dq)
    nu, nu_dot = sp.Matrix(robot.nu), sp.Matrix(robot.nu_dot)
    unknowns = list(robot.unknown)
    Ms, Vs, Gs = split(M, unknowns), split(V, unknowns), split(G, unknowns)
    sig_sym = rec.Sig
    order = sorted(sig_sym, key=sp.default_sort_key)
    defs: list[Binding] = list(rec.Sig_defs)
    z_sym: dict = {}
    u_sym: dict = {}
    w_sym: dict = {}
    sig_defined = {s for b in defs for s in b.symbols}
    for a, mono in enumerate(order):
        Ssym = sig_sym[mono]
        values = {}
        for name, vec, store in (("z", nu, z_sym), ("u", nu_dot, u_sym)):
            val = _mat_vec(Ssym, vec)
            out = sp.zeros(val.rows, 1)
            syms, vals = [], []
            for k in range(val.rows):
                v = val[k]
                if v == 0:
                    continue
                if not v.is_Add:
                    out[k] = v  # one term: inline
                else:
                    out[k] = _symbol(f"{name}{a + 1}_{k + 1}", taken)
                    syms.append(out[k])
                    vals.append(v)
            if syms:
                defs.append(Binding(tuple(syms), sp.Matrix(vals)))
            store[mono] = out
            values[name] = val
        # w = Sigma_dot nu = d/dt (Sigma nu) along q_dot, nu held: zero where Sigma nu is free of q
        w = sp.zeros(values["z"].rows, 1)
        syms, exprs = [], []
        for k in range(w.rows):
            v = values["z"][k]
            if v == 0 or not v.free_symbols & (set(q) | sig_defined):
                continue
            w[k] = _symbol(f"w{a + 1}_{k + 1}", taken)
            syms.append(w[k])
            exprs.append(z_sym[mono][k])
        if syms:
            defs.append(Binding(tuple(syms), TotalDerivative(sp.Matrix(exprs), tuple(q), sp.Matrix(dq))))
        w_sym[mono] = w
    # W_mu for every monomial mu = theta_a theta_b pi
    W: dict[sp.Expr, list] = {}
    for ta in order:
        Sa = sig_sym[ta]
        for tb in order:
            inner_by_pi = {}
            for pi, Mp in Ms.items():
                vec = _mat_vec(Mp, u_sym[tb] + w_sym[tb])
                if pi in Vs:
                    vec = vec + _mat_vec(Vs[pi], z_sym[tb])
                inner_by_pi[pi] = vec
            for pi, Vp in Vs.items():
                if pi not in Ms:
                    inner_by_pi[pi] = _mat_vec(Vp, z_sym[tb])
            for pi, vec in inner_by_pi.items():
                col = _product(Sa, vec)
                if any(x != 0 for x in col):
                    W.setdefault(sp.Mul(ta, tb, pi), []).append(col)
        for pi, Gp in Gs.items():
            col = _product(Sa, Gp)
            if any(x != 0 for x in col):
                W.setdefault(sp.Mul(ta, pi), []).append(col)
    if sp.S.One in W:
        raise ModelError(robot.name, "M_bar nu_dot + V_bar nu + G_bar has a part free of unknown parameters; "
                                     "declare a parameter in it unknown")
    mus = sorted(W, key=sp.default_sort_key)
    cols = [sp.Matrix([sp.Add(*[c[i] for c in W[mu]]) for i in range(nu.rows)]) for mu in mus]
    chosen, comb = _base_parameters(robot, defs, cols)
    _confirm(robot, defs, cols, chosen, comb)
    Y = sp.Matrix.hstack(*[cols[k] for k in chosen])
    p = []
    for j, k in enumerate(chosen):
        p.append(mus[k] + sp.Add(*[sp.Rational(c.numerator, c.denominator) * mus[d]
                                   for d, cj in comb.items() for jj, c in cj.items() if jj == j]))
    return FactoredRegressor(Y=Y, p=tuple(p), definitions=tuple(defs))


def _sample_function(robot, defs: Sequence[Binding], cols: Sequence[sp.Matrix]):
    import casadi as ca

    from nhcodegen.spec.to_casadi import Converter, bind

    r = robot
    groups = [r.q.q, r.q.dq, r.nu, r.nu_dot, r.known]
    ins = [ca.SX.sym(f"g{i}", len(g)) for i, g in enumerate(groups)]
    env = {s: x[k] for g, x in zip(groups, ins, strict=True) for k, s in enumerate(g)}
    conv = Converter(env)
    for b in defs:
        bind(conv, b)
    out = ca.horzcat(*[conv.matrix(c) for c in cols])
    return ca.Function("W", ins, [out]), groups


def _samples(robot, n_points: int, rng) -> list[list[np.ndarray]]:
    r = robot
    known = np.array([float(r.parameters[k]) for k in r.known])
    pts = []
    for _ in range(n_points):
        pts.append([rng.uniform(-np.pi, np.pi, len(r.q.q)), rng.uniform(-2, 2, len(r.q.dq)),
                    rng.uniform(-2, 2, len(r.nu)), rng.uniform(-2, 2, len(r.nu_dot)),
                    known * rng.uniform(0.5, 1.5, len(known))])
    return pts


def _base_parameters(robot, defs, cols) -> tuple[list[int], dict[int, dict[int, Fraction]]]:
    """Independent sampled columns, greedily in order; each other column as rationals in the kept ones."""
    f, _ = _sample_function(robot, defs, cols)
    rng = np.random.default_rng(_SEED)
    n_points = max(8, 2 * len(cols) // max(1, len(robot.nu)) + 4)
    W = np.vstack([np.array(f(*pt)) for pt in _samples(robot, n_points, rng)])
    norms = np.linalg.norm(W, axis=0)
    scale = norms.max() if norms.size else 1.0
    chosen: list[int] = []
    Q = np.zeros((W.shape[0], 0))
    for k in range(W.shape[1]):
        if norms[k] <= _TOL * scale:
            continue
        v = W[:, k] / norms[k]
        for _ in range(2):
            v = v - Q @ (Q.T @ v)
        if np.linalg.norm(v) > 1e-7:
            chosen.append(k)
            Q = np.column_stack([Q, v / np.linalg.norm(v)])
    comb: dict[int, dict[int, Fraction]] = {}
    B = W[:, chosen]
    for k in range(W.shape[1]):
        if k in chosen:
            continue
        if norms[k] <= _TOL * scale:
            comb[k] = {}
            continue
        x, *_ = np.linalg.lstsq(B, W[:, k], rcond=None)
        fr = {j: Fraction(float(c)).limit_denominator(10**6) for j, c in enumerate(x)}
        comb[k] = {j: c for j, c in fr.items() if c != 0}
        back = B @ np.array([float(fr[j]) for j in range(len(chosen))]) if chosen else 0 * W[:, k]
        if np.linalg.norm(back - W[:, k]) > 1e-8 * norms[k]:
            raise Unsupported(f"column {k + 1} is not a rational combination of the kept ones")
    return chosen, comb


# ------------------------------------------------------------------------ exact confirmation


def _rational_point(robot, rng):
    """Exact values: angles on rational points of the circle, the rest rational."""
    vals: dict = {}
    for qk in robot.q.q:
        t = Fraction(int(rng.integers(1, 97)), int(rng.integers(1, 89)))
        vals[("s", qk)] = 2 * t / (1 + t * t)
        vals[("c", qk)] = (1 - t * t) / (1 + t * t)
    zero = Fraction(0)
    for s in (*robot.q.dq, *robot.nu, *robot.nu_dot):
        vals[s] = (Fraction(int(rng.integers(-50, 51)), int(rng.integers(1, 23))), zero)
    for k in robot.known:
        vals[k] = (Fraction(int(rng.integers(1, 60)), int(rng.integers(1, 17))), zero)
    return vals


class _Exact:
    """Exact evaluation with forward-mode derivative along q_dot: each expression gives (value, d/dt value).

    Coordinates may occur only inside sin and cos (d/dt sin q = cos q q_dot); the other signals and the
    known parameters are constants of the derivative, as in a TotalDerivative over q. A derivative of a
    value that is itself a derivative is not needed here and is None."""

    def __init__(self, robot, vals):
        self.vals = vals  # symbol -> (value, derivative)
        self.q = {qk: dqk for qk, dqk in zip(robot.q.q, robot.q.dq, strict=True)}
        self.memo: dict = {}

    def __call__(self, e) -> tuple[Fraction, Fraction]:
        hit = self.memo.get(e)
        if hit is None:
            hit = self._eval(e)
            self.memo[e] = hit
        return hit

    def _eval(self, e):
        zero = Fraction(0)
        if e.is_Rational:
            return Fraction(int(e.p), int(e.q)), zero
        if e.is_Symbol:
            if e in self.q:
                raise Unsupported("a coordinate outside sin/cos")
            return self.vals[e]
        if isinstance(e, (sp.sin, sp.cos)) and e.args[0] in self.q:
            a = e.args[0]
            s, c = self.vals[("s", a)], self.vals[("c", a)]
            rate = self.vals[self.q[a]][0]
            return (s, c * rate) if isinstance(e, sp.sin) else (c, -s * rate)
        if e.is_Add:
            v = d = zero
            for a in e.args:
                av, ad = self(a)
                v, d = v + av, (None if d is None or ad is None else d + ad)
            return v, d
        if e.is_Mul:
            v, d = Fraction(1), zero
            for a in e.args:
                av, ad = self(a)
                v, d = v * av, (None if d is None or ad is None else d * av + v * ad)
            return v, d
        if e.is_Pow and e.exp.is_Integer:
            bv, bd = self(e.base)
            k = int(e.exp)
            return bv**k, (None if bd is None else k * bv ** (k - 1) * bd)
        raise Unsupported(f"no exact evaluation of {e.func.__name__}")


def _confirm(robot, defs, cols, chosen, comb) -> None:
    """Each dependent column minus its combination is zero at random exact points (module doc)."""
    rng = np.random.default_rng(_SEED + 1)
    for _ in range(2):
        vals = _rational_point(robot, rng)
        ev = _Exact(robot, {k: v for k, v in vals.items() if not isinstance(k, tuple)})
        ev.vals.update({k: v for k, v in vals.items() if isinstance(k, tuple)})
        try:
            for b in defs:
                if isinstance(b.value, TotalDerivative):
                    for s, x in zip(b.symbols, b.value.expr, strict=True):
                        d = ev(x)[1]
                        if d is None:
                            raise Unsupported("a second derivative")
                        ev.vals[s] = (d, None)
                else:
                    for s, x in zip(b.symbols, b.value, strict=True):
                        ev.vals[s] = ev(x)
            ev_cols = [[ev(x)[0] for x in c] for c in cols]
        except Unsupported:
            return  # exact evaluation not available for this model: the sampled rank stands
        for k, cj in comb.items():
            for i in range(len(ev_cols[k])):
                got = sum((c * ev_cols[chosen[j]][i] for j, c in cj.items()), Fraction(0))
                if got != ev_cols[k][i]:
                    raise Unsupported(f"the sampled dependency of column {k + 1} is not confirmed exactly")


def kinematic_parameters(rec: RecursiveS):
    """theta_ij and sigma_ij of Assumption II.1 from the split of S: per column, theta are the monomials
    of the unknowns with a nonzero Sigma column (in the split's order), sigma those columns."""
    from nhcodegen.symbolic.parameterize import KinematicParameters

    order = sorted((mu for mu in rec.Sig if mu != 1), key=sp.default_sort_key)
    n_nu = rec.S_sym.cols
    zero = sp.zeros(rec.S_sym.rows, 1)
    sigma0, sigma, theta, names = [], [], [], []
    for i in range(n_nu):
        sigma0.append(rec.Sig[sp.S.One][:, i] if sp.S.One in rec.Sig else zero)
        used = [mu for mu in order if any(x != 0 for x in rec.Sig[mu][:, i])]
        sigma.append(tuple(rec.Sig[mu][:, i] for mu in used))
        theta.append(tuple(used))
        names.append(tuple(f"theta{i + 1}{j + 1}" for j in range(len(used))))
    return KinematicParameters(tuple(sigma0), tuple(sigma), tuple(theta), tuple(names))
