"""sin(a ± b) and cos(a ± b) from the sines and cosines of a and b that a function computes anyway.

A tracking law evaluates cos(phi), sin(phi) (the kinematics), cos(phi_r), sin(phi_r) (the reference's
kinematics) and cos(phi_r - phi), sin(phi_r - phi) (the heading error): three sine-cosine pairs.
With the angle-sum identities

    sin(a ± b) = sin(a) cos(b) ± cos(a) sin(b),    cos(a ± b) = cos(a) cos(b) ∓ sin(a) sin(b)

the third pair costs four multiplications and two additions: about an eighth of the closed loop's
time in the C loop (benchmarks/run.py, section 3). The rewrite is tried only where the function's
expressions hold both sin and cos of both angles, and kept only where the function's CasADi graph
(what every backend computes, after CSE) then has fewer sin and cos operations than before: an angle
whose sine appears only inside a total derivative, or in a binding nothing reads, does not count.
The identity is exact; in floating point its absolute error is a few units in the last place of 1
whatever the angles' size, where sin(a - b) carries the rounding of a - b (larger for large angles).
"""

from __future__ import annotations

import dataclasses

import casadi as ca
import sympy as sp

from nhcodegen.spec.module_spec import Binding, FunctionSpec, Solve, TotalDerivative
from nhcodegen.spec.to_casadi import casadi_function


def _expressions(f: FunctionSpec) -> list[sp.Basic]:
    out: list[sp.Basic] = [f.output]
    for b in f.bindings:
        v = b.value
        if isinstance(v, Solve):
            out += [v.A, v.b]
        elif isinstance(v, TotalDerivative):
            out += [v.expr, v.rates]
        else:
            out.append(sp.Matrix(v))
    return out


def _signed(term: sp.Expr) -> tuple[int, sp.Expr]:
    """term as (sign, angle): -x gives (-1, x), anything else (1, term)."""
    if term.is_Mul and len(term.args) == 2 and term.args[0] == -1:
        return -1, term.args[1]
    return 1, term


def _trig_atoms(exprs: list[sp.Basic]) -> set[sp.Expr]:
    """The sin and cos nodes of ``exprs``, each shared subexpression visited once (``atoms`` walks the
    tree, which for the bicycle's factored forms visits the same subtrees many times over)."""
    seen: set[sp.Basic] = set()
    out: set[sp.Expr] = set()
    stack = list(exprs)
    while stack:
        e = stack.pop()
        if isinstance(e, sp.MatrixBase):
            stack.extend(e)
            continue
        if e in seen:
            continue
        seen.add(e)
        if e.func is sp.sin or e.func is sp.cos:
            out.add(e)
        stack.extend(e.args)
    return out


def angle_sum_rule(exprs: list[sp.Basic]) -> dict[sp.Expr, sp.Expr]:
    """The replacements sin(±a ± b) -> products, for every two-term argument whose angles a and b both
    have their sin and cos among the atoms of ``exprs``."""
    atoms = _trig_atoms(exprs)
    sines = {a.args[0] for a in atoms if a.func is sp.sin}
    cosines = {a.args[0] for a in atoms if a.func is sp.cos}
    full = sines & cosines  # the angles whose sine and cosine are both computed anyway
    rule: dict[sp.Expr, sp.Expr] = {}
    for atom in atoms:
        arg = atom.args[0]
        if not arg.is_Add or len(arg.args) != 2:
            continue
        (su, u), (sv, v) = (_signed(t) for t in arg.args)
        if u not in full or v not in full or u == v:
            continue
        sin_u, cos_u, sin_v, cos_v = su * sp.sin(u), sp.cos(u), sv * sp.sin(v), sp.cos(v)
        if atom.func is sp.sin:
            rule[atom] = sin_u * cos_v + cos_u * sin_v
        else:
            rule[atom] = cos_u * cos_v - sin_u * sin_v
    return rule


def _replace(v, rule):
    if isinstance(v, Solve):
        return dataclasses.replace(v, A=v.A.xreplace(rule), b=v.b.xreplace(rule))
    if isinstance(v, TotalDerivative):
        return dataclasses.replace(v, expr=v.expr.xreplace(rule), rates=v.rates.xreplace(rule))
    return v.xreplace(rule)


def trig_operations(f: FunctionSpec) -> int:
    """The sin and cos operations of ``f``'s CasADi graph (after CSE: what the generated code computes)."""
    g = casadi_function(f)
    return sum(1 for k in range(g.n_instructions()) if g.instruction_id(k) in (ca.OP_SIN, ca.OP_COS))


def share_angle_sums(f: FunctionSpec) -> FunctionSpec:
    """``f`` with sin/cos of a sum or difference of two angles written through the angles' own sin and
    cos (angle_sum_rule), where that leaves fewer sin and cos operations to compute; ``f`` itself
    otherwise."""
    rule = angle_sum_rule(_expressions(f))
    if not rule:
        return f
    bindings = tuple(Binding(b.symbols, _replace(b.value, rule)) for b in f.bindings)
    shared = dataclasses.replace(f, output=f.output.xreplace(rule), bindings=bindings)
    return shared if trig_operations(shared) < trig_operations(f) else f
