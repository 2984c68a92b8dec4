"""The symbolic derivation of a robot: eqs. (1)-(8), each step checked.

``derive(robot)`` returns a :class:`Derivation`, a plain data object holding every derived
expression; ``to_json`` and ``to_markdown`` print it deterministically.
"""

from __future__ import annotations

import dataclasses
import functools
import json
import threading
from collections.abc import Sequence
from dataclasses import dataclass

import sympy as sp
from sympy.printing.str import StrPrinter

from nhcodegen.errors import ModelError
from nhcodegen.model.robot import Robot
from nhcodegen.symbolic import checks, factored
from nhcodegen.symbolic.base_parameters import rank_along_motions, rank_of_samples
from nhcodegen.symbolic.dynamics import coriolis_christoffel, gravity_vector, mass_matrix
from nhcodegen.symbolic.parameterize import KinematicParameters, Regressor, kinematic_parameters, regressor
from nhcodegen.symbolic.reduction import ReducedDynamics, null_space_S, reduce_dynamics
from nhcodegen.symbolic.simplify import trig_normal_matrix
from nhcodegen.symbolic.stages import Stages


@dataclass(frozen=True)
class Derivation:
    robot: Robot
    M: sp.Matrix
    V: sp.Matrix
    G: sp.Matrix
    S: sp.Matrix
    reduced: ReducedDynamics
    regressor: Regressor
    kinematic: KinematicParameters
    #: None for the expanded derivation; else the definitions M_bar, V_bar and Y are written in
    factored: factored.Factored | None = None

    @property
    def definitions(self) -> tuple:
        return self.factored.definitions if self.factored is not None else ()

    def explicit(self, m: sp.Matrix) -> sp.Matrix:
        """``m`` with the definitions substituted (time derivatives expanded): for checks on small models."""
        out: dict = {}
        for b in self.definitions:
            v = b.value
            if isinstance(v, factored.TotalDerivative):
                vals = [sum((sp.diff(e.xreplace(out), s) * rt for s, rt in zip(v.wrt, v.rates, strict=True)),
                            sp.S.Zero) for e in v.expr]
            else:
                vals = [e.xreplace(out) for e in v]
            out.update(zip(b.symbols, vals, strict=True))
        return sp.Matrix(m).xreplace(out) if out else sp.Matrix(m)

    # convenience accessors named as in the paper
    @property
    def M_bar(self) -> sp.Matrix:
        """M_bar = S^T M S (eq. 5)."""
        return self.reduced.M_bar

    @property
    def V_bar(self) -> sp.Matrix:
        """V_bar = S^T (M S_dot + V S) (eq. 5)."""
        return self.reduced.V_bar

    @property
    def G_bar(self) -> sp.Matrix:
        """G_bar = S^T G (eq. 5)."""
        return self.reduced.G_bar

    @property
    def B_bar(self) -> sp.Matrix:
        """B_bar = S^T B (eq. 5)."""
        return self.reduced.B_bar

    @property
    def Y(self) -> sp.Matrix:
        """The regressor Y of M_bar nu_dot + V_bar nu + G_bar = Y p (eq. 8)."""
        return self.regressor.Y

    @property
    def p(self) -> dict[str, sp.Expr]:
        """The minimal parameter vector p of eq. (8), name -> expression of the physical parameters."""
        return dict(zip(self.regressor.names, self.regressor.p, strict=True))

    @property
    def theta(self) -> dict[str, sp.Expr]:
        """The kinematic parameters theta_ij of eq. (7), name -> expression of the physical parameters."""
        return {
            n: t
            for names, th in zip(self.kinematic.names, self.kinematic.theta, strict=True)
            for n, t in zip(names, th, strict=True)
        }


def derive(robot: Robot, factor: bool | None = None, stage_budget: float | None = None) -> Derivation:
    """Run eqs. (1)-(8) for ``robot``; raises :class:`ModelError` naming what is wrong.

    ``factor``: True for the factored derivation (:mod:`nhcodegen.symbolic.factored`), False for the
    expanded one, None (default) to choose by the size of S; a model the factored path does not
    handle is derived expanded. Each step is a stage (:mod:`nhcodegen.symbolic.stages`): timed,
    printed on a terminal, bounded by ``stage_budget`` seconds (or NHCODEGEN_STAGE_BUDGET).
    """
    st = Stages(robot.name, stage_budget)
    q, dq = robot.q.q, robot.q.dq
    with st.stage("constraints"):
        checks.check_constraints(robot)
    rec = None
    with st.stage("S") as box:
        if robot.S is not None:
            S = trig_normal_matrix(robot.S, q, "S")
            checks.check_explicit_S(robot, S)
        else:
            idx = [q.index(c) for c in robot.independent_velocities or ()]
            if factor is not False:
                taken = {str(s) for s in (*robot.q.q, *robot.q.dq, *robot.nu, *robot.nu_dot, *robot.parameters)}
                try:
                    rec = (taken, factored.recursive_S(robot.A, q, idx, robot.unknown, robot.name, taken))
                except factored.Unsupported:
                    rec = None
                if rec is not None and factor is None and not factored.use_factored(rec[1]):
                    rec = None
            S = rec[1].S_sym if rec is not None else null_space_S(robot.A, q, idx, robot.name)
        box["out"] = (S, *(b.value for b in rec[1].S_defs)) if rec is not None else S
    if robot.T is not None:
        with st.stage("M") as box:
            M = box["out"] = mass_matrix(robot.T, dq, q)
            rates = sorted({str(s) for s in M.free_symbols & set(dq)})
            if rates:  # M(q) = d^2 T / d q_dot^2 must not depend on the rates (eq. 3)
                raise ModelError(robot.name, f"T is not quadratic in the rates: its mass matrix depends on {', '.join(rates)} "
                                             "(T = q_dot^T M(q) q_dot / 2)")
        with st.stage("V") as box:
            V = box["out"] = coriolis_christoffel(M, q, dq)
        with st.stage("G") as box:
            G = box["out"] = gravity_vector(robot.U, q)
    else:
        with st.stage("M, V, G") as box:
            M = trig_normal_matrix(robot.M, q, "M")
            V = trig_normal_matrix(robot.V, q, "V") if robot.V is not None else coriolis_christoffel(M, q, dq)
            G = trig_normal_matrix(robot.G, q, "G") if robot.G is not None else sp.zeros(robot.n, 1)
            box["out"] = (M, V, G)
    if G.shape != (robot.n, 1):
        raise ModelError(robot.name, f"G(q) has shape {G.shape}, expected ({robot.n}, 1)")
    if V.shape != (robot.n, robot.n):
        raise ModelError(robot.name, f"V(q, q_dot) has shape {V.shape}, expected ({robot.n}, {robot.n})")
    with st.stage("M check"):
        checks.check_mass_matrix(robot, M)
    if rec is not None:
        try:
            with st.stage("reduction and regressor (factored)", passthrough=(factored.Unsupported,)) as box:
                out = _derive_factored(robot, rec, M, V, G)
                box["out"] = (out.M_bar, out.V_bar, out.Y)
            return out
        except factored.Unsupported:  # derived expanded: S written out
            S = null_space_S(robot.A, q, [q.index(c) for c in robot.independent_velocities or ()], robot.name)
    with st.stage("reduction") as box:
        reduced = reduce_dynamics(S, M, V, G, robot.B, q, dq)
        checks.check_input_matrix(robot, reduced.B_bar)
        box["out"] = (reduced.M_bar, reduced.V_bar)
    with st.stage("regressor") as box:
        reg = regressor(robot, reduced.M_bar, reduced.V_bar, reduced.G_bar)
        reg = _checked_rank(robot, S, reg)
        kin = kinematic_parameters(robot, S)
        box["out"] = reg.Y
    return Derivation(robot, M, V, G, S, reduced, reg, kin)


def _checked_rank(robot: Robot, S: sp.Matrix, reg: Regressor, rank_of=None) -> Regressor:
    """The regressor with its rank along motions (q_dot = S nu) recorded; a p that motions cannot
    determine entry by entry is refused, naming the entries (see base_parameters)."""
    rank, dependent = rank_of() if rank_of is not None else rank_along_motions(robot, S, reg.Y)
    if rank != len(reg.p):
        names = ", ".join(reg.names[k] for k in dependent)
        raise ModelError(robot.name, f"the regressor has rank {rank} along motions (q_dot = S nu) for {len(reg.p)} "
                                     f"parameters: {names} cannot be told apart from the others by any motion"
                                     + _zero_known_hint(robot, S, reg))
    return dataclasses.replace(reg, rank=rank)


def _zero_known_hint(robot: Robot, S: sp.Matrix, reg: Regressor) -> str:
    """The known parameters at value 0 that make a full-rank p lose rank, as a clause of the rank error:
    p is folded for every value of the known parameters, and a known 0 can remove the one term that
    tells two entries apart (a point mass at a known offset h = 0 is a mass on the axle)."""
    unknown = set(robot.unknown)
    zero = [k for k, v in robot.parameters.items() if k not in unknown and float(v) == 0.0]
    if not zero:
        return ""
    def restores(keys) -> bool:
        moved = {**robot.parameters, **{k: 0.5 + 0.1 * i for i, k in enumerate(keys)}}
        return rank_along_motions(robot, S, reg.Y, values=moved)[0] == len(reg.p)

    alone = [k for k in zero if restores([k])]  # each that is enough by itself, else all of them together
    zero = alone or (zero if restores(zero) else [])
    if not zero:
        return ""
    said = ", ".join(f"{k} = 0" for k in zero)
    return (f", at the known value(s) {said} (at other values every entry is told apart): write the description with "
            f"{'that term' if len(zero) == 1 else 'those terms'} left out (substitute {said} in it) instead of a known 0")


def _checked_rank_factored(robot: Robot, S_sym: sp.Matrix, defs, reg: Regressor) -> Regressor:
    """_checked_rank for a factored derivation: S and Y evaluated through their definitions (CasADi)."""
    import casadi as ca
    import numpy as np

    from nhcodegen.spec.to_casadi import Converter, bind

    r = robot
    groups = [r.q.q, r.q.dq, r.nu, r.nu_dot, tuple(r.parameters)]
    ins = [ca.SX.sym(f"g{i}", len(g)) for i, g in enumerate(groups)]
    conv = Converter({s: x[k] for g, x in zip(groups, ins, strict=True) for k, s in enumerate(g)})
    for b in defs:
        bind(conv, b)
    f_S = ca.Function("S", ins, [conv.matrix(S_sym)])
    f_Y = ca.Function("Y", ins, [conv.matrix(reg.Y)])
    P = np.array([float(v) for v in r.parameters.values()])
    n, k = len(r.q.q), len(r.nu)
    zq, zk = np.zeros(n), np.zeros(k)

    def S_of_q(q):
        return np.array(f_S(q, zq, zk, zk, P))

    def Y_of_x(x):
        return np.array(f_Y(x[:n], x[n:2 * n], x[2 * n:2 * n + k], x[2 * n + k:], P))

    rank, _ = rank_of_samples(r, S_of_q, Y_of_x, reg.Y.shape)
    if rank != len(reg.p):
        # the factored split folds only rational combinations; one with known coefficients (L^2 m_t
        # against I_t) is left: the expanded path finds it exactly (base_parameters)
        raise factored.Unsupported(f"p has {len(reg.p)} entries, rank {rank} along motions")
    return dataclasses.replace(reg, rank=rank)


def _derive_factored(robot: Robot, rec, M, V, G) -> Derivation:
    """Eqs. (4), (5), (8) with products kept as products (see :mod:`nhcodegen.symbolic.factored`).

    S, M_bar, V_bar, G_bar, Y and the sigma of theta are written in the definitions."""
    taken, R = rec
    q, dq = robot.q.q, robot.q.dq
    S = R.S_sym
    Sd_defs, S_dot = factored.S_dot_definitions(S, q, dq, taken, (s for b in R.S_defs for s in b.symbols))
    M_bar, V_bar = factored.reduced_matrices(S, S_dot, M, V)
    B_bar = S.T * robot.B
    if B_bar.free_symbols & {s for b in R.S_defs for s in b.symbols}:
        B_bar = B_bar.xreplace(factored.explicit_map(R.S_defs, q))
    reduced = ReducedDynamics(M_bar=M_bar, V_bar=V_bar, G_bar=factored._product(S, G),
                              B_bar=trig_normal_matrix(B_bar, q, "B_bar"))
    checks.check_input_matrix(robot, reduced.B_bar)
    if robot.unknown:
        fr = factored.regressor(robot, R, M, V, G, taken)
    else:  # a plant with every parameter known: no regressor (Y has no columns, p is empty)
        fr = factored.FactoredRegressor(Y=sp.zeros(len(robot.nu), 0), p=(), definitions=())
    p = tuple(sp.factor_terms(sp.together(pj)) for pj in fr.p)
    reg = Regressor(Y=fr.Y, p=p, names=tuple(f"p{j + 1}" for j in range(len(p))))
    reg = _checked_rank_factored(robot, S, (*R.S_defs, *Sd_defs, *fr.definitions), reg)
    kin = factored.kinematic_parameters(R)
    F = factored.Factored(definitions=(*R.S_defs, *Sd_defs, *fr.definitions), S_sym=S, S_dot_sym=S_dot)
    return Derivation(robot, M, V, G, S, reduced, reg, kin, F)


# --------------------------------------------------------------------------------------------
# printing


def _definition_strings(d: Derivation) -> dict[str, str]:
    """The printed definitions of a factored derivation, by symbol."""
    out = {}
    for b in d.definitions:
        v = b.value
        if isinstance(v, factored.TotalDerivative):
            for s, e in zip(b.symbols, v.expr, strict=True):
                out[str(s)] = f"d/dt({_printed(e)})"
        else:
            for s, e in zip(b.symbols, v, strict=True):
                out[str(s)] = _printed(e)
    return out


#: an expression of more nodes than this is not printed into derivation.json / .md (the bicycle's V
#: alone would be megabytes): its entry says so, and the generated functions evaluate it
PRINT_BUDGET = 2000


def too_big(e) -> bool:
    """Whether ``e`` has more than PRINT_BUDGET nodes (counted as a tree, stopping at the budget);
    memoized, as expr_string is: derivation.json and derivation.md ask it of the same entries."""
    if not isinstance(e, sp.Basic):
        return False
    try:
        return _too_big(e)
    except TypeError:  # unhashable
        return _too_big.__wrapped__(e)


@functools.lru_cache(maxsize=8192)
def _too_big(e: sp.Basic) -> bool:
    for k, _ in enumerate(sp.preorder_traversal(e)):
        if k >= PRINT_BUDGET:
            return True
    return False


def expr_string(e) -> str:
    """The printed form (sympy's str, terms in lex order); a sympy expression's is memoized, since a
    derivation is printed more than once (its digest, derivation.json, derivation.md). Anything else
    (a number, a tuple: equal to others that print differently, True == 1 == 1.0) is printed afresh."""
    if not isinstance(e, sp.Basic):
        return sp.sstr(e, order="lex")
    try:
        return _sstr(e)
    except TypeError:  # unhashable
        return sp.sstr(e, order="lex")


class _LexPrinter(StrPrinter):
    """sympy's str printer (terms in lex order) that prints each subexpression once: a derivation's
    matrices share most of their subexpressions (M_bar, V_bar, Y, the controller's terms), and sorting
    the terms of each into lex order is most of the printing's time. The text is sympy's own: a
    subexpression prints alike wherever it stands below the top (only a Float at the top prints
    differently, its trailing zeros kept, and the top is never looked up). Only sympy objects are
    remembered, by type and value (sympy's hash of a Float includes its precision)."""

    MEMO_SIZE = 200_000  # subexpressions kept; past it the memo starts again

    def __init__(self) -> None:
        super().__init__({"order": "lex"})
        self._memo: dict = {}

    def _print(self, expr, **kwargs) -> str:
        if kwargs or self._print_level == 0 or not isinstance(expr, sp.Basic):
            return super()._print(expr, **kwargs)
        key = (type(expr), expr)
        try:
            return self._memo[key]
        except KeyError:
            pass
        except TypeError:  # unhashable
            return super()._print(expr)
        text = super()._print(expr)
        if len(self._memo) >= self.MEMO_SIZE:
            self._memo.clear()
        self._memo[key] = text
        return text


_LEX = _LexPrinter()
_LEX_LOCK = threading.Lock()  # one printer, with its memo and its depth, for every thread


@functools.lru_cache(maxsize=8192, typed=True)
def _sstr(e) -> str:
    with _LEX_LOCK:
        return _LEX.doprint(e)


def _printed(e) -> str:
    """expr_string of a derived expression, or past PRINT_BUDGET nodes a note saying it is not printed."""
    if too_big(e):
        return f"<not printed: more than {PRINT_BUDGET} operations; the generated functions evaluate it>"
    return expr_string(e)


def matrix_strings(m: sp.Matrix, budget: bool = False) -> list[list[str]]:
    """A matrix as nested lists of expr_string, row by row (with ``budget``: entries past
    PRINT_BUDGET nodes as a note)."""
    show = _printed if budget else expr_string
    return [[show(m[i, j]) for j in range(m.cols)] for i in range(m.rows)]


def to_dict(d: Derivation) -> dict:
    """The derivation as plain data: the robot, M, V, G, S, M_bar, V_bar, G_bar, B_bar, Y, p, sigma and theta."""
    r = d.robot
    k = d.kinematic
    return {
        "model": r.name,
        "description": r.description,
        "q": [str(s) for s in r.q.q],
        "q_dot": [str(s) for s in r.q.dq],
        "nu": [str(s) for s in r.nu],
        "nu_dot": [str(s) for s in r.nu_dot],
        "tau": list(r.input_names),
        "parameters": {str(p): v for p, v in r.parameters.items()},
        "unknown": [str(u) for u in r.unknown],
        "A": matrix_strings(r.A),
        "B": matrix_strings(r.B),
        "M": matrix_strings(d.M, budget=True),
        "V": matrix_strings(d.V, budget=True),
        "G": matrix_strings(d.G, budget=True),
        "S": matrix_strings(d.S, budget=True),
        "M_bar": matrix_strings(d.M_bar, budget=True),
        "V_bar": matrix_strings(d.V_bar, budget=True),
        "G_bar": matrix_strings(d.G_bar, budget=True),
        "B_bar": matrix_strings(d.B_bar, budget=True),
        "Y": matrix_strings(d.Y, budget=True),
        "p": {n: expr_string(e) for n, e in d.p.items()},
        "rank": d.regressor.rank,
        **({"Y0": matrix_strings(d.regressor.Y0)} if d.regressor.Y0 is not None else {}),
        "theta": {n: expr_string(e) for n, e in d.theta.items()},
        "sigma": {
            f"sigma{i + 1}{j}": [expr_string(x) for x in col]
            for i in range(len(k.sigma0))
            for j, col in enumerate((k.sigma0[i], *k.sigma[i]))
        },
        **({"definitions": _definition_strings(d)} if d.definitions else {}),
    }


def to_json(d: Derivation, extra: dict | None = None) -> str:
    """derivation.json: to_dict (updated with ``extra``) as indented JSON."""
    data = to_dict(d)
    if extra:
        data.update(extra)
    return json.dumps(data, indent=2, sort_keys=False, ensure_ascii=True) + "\n"


def _dot_names(r) -> dict:
    """q_dot and nu_dot print as dotted symbols (\\dot{\\phi}, \\dot{\\nu}_{1})."""
    out = {}
    for q, qd in zip(r.q.q, r.q.dq, strict=True):
        out[qd] = r"\dot{" + sp.latex(q) + "}"
    for n, nd in zip(r.nu, r.nu_dot, strict=True):
        out[nd] = r"\dot{" + sp.latex(n) + "}"
    return out


def to_markdown(d: Derivation, extra_sections: Sequence[tuple[str, list[tuple[str, sp.Expr] | str]]] = ()) -> str:
    """The derivation as Markdown; an item of an extra section is (symbol, expression) or a line of text."""
    r = d.robot
    names = _dot_names(r)

    def _tex(e) -> str:
        return sp.latex(e, order="lex", symbol_names=names)

    lines = [
        f"# Derivation of `{r.name}`",
        "",
        r.description or "",
        "",
        "Generated by `make derive`; do not edit. Equation numbers refer to Fukao, Nakagawa & Adachi (2000).",
        "",
        f"- q = $({', '.join(_tex(s) for s in r.q.q)})$",
        f"- ν = $({', '.join(_tex(s) for s in r.nu)})$",
        f"- unknown parameters: {', '.join(f'${_tex(u)}$' for u in r.unknown) or 'none'}",
        f"- known parameters: {', '.join(f'${_tex(u)}$' for u in r.known) or 'none'}",
        "",
    ]

    def block(title: str, sym: str, e, plain: str = "") -> None:
        if any(too_big(x) for x in e):
            rows = [f"    [{', '.join(_printed(x) for x in e.row(i))}]" for i in range(e.rows)]
            lines.extend([f"## {title}", "", f"{plain or sym}, by rows (past the print budget):", "", *rows, ""])
            return
        if plain and e.free_symbols & defined:
            # written in the definitions (factored): the printed form of derivation.json, row by row
            rows = [f"    [{', '.join(expr_string(x) for x in e.row(i))}]" for i in range(e.rows)]
            lines.extend([f"## {title}", "", f"{plain} (in the definitions above), by rows:", "", *rows, ""])
            return
        lines.extend([f"## {title}", "", "$$", f"{sym} = {_tex(e)}", "$$", ""])

    defined = {s for b in d.definitions for s in b.symbols}

    if d.definitions:
        lines.extend(["## Definitions (factored derivation)", "",
                      "M_bar, V_bar and Y below are written in these; d/dt along q_dot.", ""])
        lines.extend(f"- `{n} = {e}`" for n, e in _definition_strings(d).items())
        lines.append("")
    block("Constraints (eq. 24)", "A(q)", r.A)
    block("Inertia (eq. 1, Property 1)", "M(q)", d.M)
    block("Coriolis, Christoffel form (Property 3)", "V(q, \\dot q)", d.V)
    block("Gravity", "G(q)", d.G)
    block("Null space of A (eq. 4)", "S(q)", d.S)
    block("Reduced inertia (eq. 5)", "\\bar M", d.M_bar, "M_bar")
    block("Reduced Coriolis (eq. 5)", "\\bar V", d.V_bar, "V_bar")
    block("Reduced gravity (eq. 5)", "\\bar G", d.G_bar, "G_bar")
    block("Reduced input matrix (eq. 5)", "\\bar B", d.B_bar)
    block("Regressor (Property 2'', eq. 8)", "Y", d.Y, "Y")
    if d.regressor.Y0 is not None:
        block("Known dynamics, feedforward (eq. 8: Y p + Y0)", "Y_0", d.regressor.Y0, "Y0")
    lines.extend(["## Parameters p (eq. 8)", ""])
    for n, e in d.p.items():
        lines.extend([f"- ${_tex(sp.Symbol(n))} = {_tex(e)}$"])
    reg = d.regressor
    lines.extend(["", f"rank of Y stacked along motions (q_dot = S nu, random points): {reg.rank} = len(p) "
                      f"= {len(reg.p)}" + (f"; {len(reg.folded)} column(s) folded into others as base parameters"
                                           if reg.folded else "")])
    lines.extend(["", "## Kinematic parameters θ (Assumption II.1, eq. 7)", ""])
    k = d.kinematic
    for i in range(len(k.sigma0)):
        lines.append(f"- column {i + 1}: $\\sigma_{{{i + 1}0}} = {_tex(k.sigma0[i].T)}^T$")
        for name, th, sg in zip(k.names[i], k.theta[i], k.sigma[i], strict=True):
            lines.append(f"  - ${_tex(sp.Symbol(name))} = {_tex(th)}$, $\\sigma = {_tex(sg.T)}^T$")
    lines.append("")
    for title, items in extra_sections:
        lines.extend([f"## {title}", ""])
        for item in items:
            if isinstance(item, str):  # a line of text
                lines.append(item)
                continue
            sym, e = item
            lines.extend(["$$", f"{sym} = {_tex(e)}", "$$", ""])
    return "\n".join(lines).rstrip() + "\n"
