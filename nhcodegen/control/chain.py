"""The check of a controller's error chain (model/controller.py, ErrorChain) before nu_c_dot uses it.

A chain claims these identities: nu_c = g(z(q, q_r), ...), T and V1 likewise where the chain gives them, and
z_dot = (d z / d q) q_dot + (d z / d q_r) q_r_dot for any q_dot. The generated nu_c_dot (Theorem
III.1's exact total derivative of nu_c) and the closed loop rely on them, so ``make derive`` evaluates
each side at random points (seeded, so derive stays deterministic): rates that differ anywhere by more
than rounding are refused; a chain whose nu_c, T or V1 is no longer the law's (a law changed after its
chain was written) is not used for them.
"""

from __future__ import annotations

import dataclasses
import random

import sympy as sp

from nhcodegen.errors import ControllerError
from nhcodegen.model.controller import ErrorChain, KinematicController
from nhcodegen.symbolic.simplify import trig_normal

POINTS = 4  # random points per identity
TOLERANCE = 1e-9  # relative to the size of the two sides


def _value(e: sp.Expr, point: dict) -> float:
    return float(sp.N(sp.sympify(e).xreplace(point), 30))


def _differs(a: sp.Expr, b: sp.Expr, point: dict) -> tuple[float, float] | None:
    va, vb = _value(a, point), _value(b, point)
    return (va, vb) if abs(va - vb) > TOLERANCE * max(1.0, abs(va), abs(vb)) else None


def check_chain(robot, K: KinematicController, allowed: set) -> ErrorChain | None:
    """The part of ``K.chain`` that holds for ``K``: None where the chain's nu_c is not the law's (a
    controller changed after the chain was written, e.g. by dataclasses.replace: the chain rule then
    goes through the expressions, as without a chain), its T or V1 dropped where it is not the law's. Raise a
    ControllerError naming the entry where the rates are not the chain rule of the values (a wrong
    claim about the robot's motion, whatever the law), or where a symbol clashes or is undeclared."""
    chain = K.chain
    if chain is None:
        return None
    where = f"controller '{K.name}': the error chain"
    z, u = set(chain.symbols), set(chain.velocity)
    clash = sorted(str(s) for s in (z | u) & (allowed | set(robot.q.dq)))
    if clash:
        raise ControllerError(robot.name, f"{where} names {', '.join(clash)}, already a name of the robot or the law")
    V1 = sp.Matrix([chain.V1]) if chain.V1 is not None else None
    for name, m, extra in (("values", chain.values, set()), ("nu_c", chain.nu_c, z), ("T", chain.T, z),
                           ("rates", chain.rates, z | u | set(robot.q.dq)), ("V1", V1, z | set(robot.parameters)),
                           ("velocity_values", chain.velocity_values, set(robot.q.dq))):
        bad = set() if m is None else sp.Matrix(m).free_symbols - allowed - extra
        if bad:
            raise ControllerError(robot.name, f"{where}'s {name} use undeclared symbol(s) "
                                              f"{', '.join(sorted(map(str, bad)))}")
    values = dict(zip(chain.symbols, chain.values, strict=True))
    q, q_r = list(robot.q.q), list(K.q_r)
    chain_rule = chain.values.jacobian(q) * sp.Matrix(robot.q.dq) + chain.values.jacobian(q_r) * K.q_r_dot
    rng = random.Random(0)
    free = sorted((allowed | set(robot.q.dq) | set(robot.parameters)) - z, key=str)  # V1 has the true a
    points = [{s: sp.Float(rng.uniform(0.2, 1.3), 30) for s in free} for _ in range(POINTS)]
    rates = chain.full_rates().xreplace(values)
    for point in points:
        for i, (a, b) in enumerate(zip(rates, chain_rule, strict=True)):
            found = _differs(a, b, point)
            if found:
                raise ControllerError(robot.name, f"{where}'s rates[{i}] is {found[0]:.6g} where the chain rule "
                                                  f"gives {found[1]:.6g}")

    def holds(mine: sp.Matrix | None, law: sp.Matrix) -> bool:
        if mine is None or mine.shape != law.shape:
            return False
        pairs = list(zip(mine.xreplace(values), law, strict=True))
        return not any(_differs(a, b, pt) for pt in points for a, b in pairs)

    if not holds(chain.nu_c, K.nu_c):
        return None
    if not holds(chain.T, K.T):
        chain = dataclasses.replace(chain, T=None)
    return chain if holds(V1, sp.Matrix([K.V1])) else dataclasses.replace(chain, V1=None)


def on_the_loop(chain: ErrorChain, robot, S: sp.Matrix, nu) -> sp.Matrix:
    """The velocity symbols' values along q_dot = S nu (the closed loop's plant), in the trig normal form
    with common factors taken out (a unicycle's pose: v = r (nu1 + nu2) / 2, the sideways rate 0)."""
    assert chain.velocity_values is not None
    moved = dict(zip(robot.q.dq, S * sp.Matrix(nu), strict=True))
    angles = tuple(robot.q.q)
    return chain.velocity_values.applyfunc(lambda e: sp.factor_terms(trig_normal(sp.expand(e.xreplace(moved)), angles)))


def along(chain: ErrorChain, robot, w: sp.Matrix) -> sp.Expr:
    """dV1/dq w in the chain's z, for a column w(q, ...) of q's size (a column of S_hat, or sigma_i of
    eq. 15): the sum over z_k of dV1/dz_k (dz_k/dq w), where dz_k/dq w is z_k's rate with q_dot = w and
    the reference at rest (the rates are linear in q_dot), put in the trig normal form (for the library's
    laws cos^2 + sin^2 = 1 makes v of w = S_hat's first column theta11_hat), plus V1's own dependence
    on q at fixed z. Exact where the chain's V1 and rates hold (check_chain)."""
    assert chain.V1 is not None
    q, dq = list(robot.q.q), list(robot.q.dq)
    angles = tuple(q)
    rest = {s: 0 for s in dq}
    moved = dict(zip(dq, w, strict=True))
    out = sp.S.Zero
    for z, rate in zip(chain.symbols, chain.full_rates(), strict=True):
        dz = sp.diff(chain.V1, z)
        if dz != 0:
            out += dz * trig_normal(sp.expand(rate.xreplace(moved) - rate.xreplace(rest)), angles)
    out += sum((sp.diff(chain.V1, qi) * wi for qi, wi in zip(q, w, strict=True)), sp.S.Zero)
    return sp.factor_terms(sp.expand(out))
