"""The check of a controller's error chain (model/controller.py, ErrorChain) before nu_c_dot uses it.

A chain claims these identities: nu_c = g(z(q, q_r), ...), T likewise where the chain gives T, and
z_dot = (d z / d q) q_dot + (d z / d q_r) q_r_dot for any q_dot. The generated nu_c_dot (Theorem
III.1's exact total derivative of nu_c) and the closed loop rely on them, so ``make derive`` evaluates
each side at random points (seeded, so derive stays deterministic): rates that differ anywhere by more
than rounding are refused; a chain whose nu_c or T is no longer the law's (a law changed after its
chain was written) is not used for them.
"""

from __future__ import annotations

import dataclasses
import random

import sympy as sp

from nhcodegen.errors import ControllerError
from nhcodegen.model.controller import ErrorChain, KinematicController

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
    goes through the expressions, as without a chain), its T dropped where T is not the law's. Raise a
    ControllerError naming the entry where the rates are not the chain rule of the values (a wrong
    claim about the robot's motion, whatever the law), or where a symbol clashes or is undeclared."""
    chain = K.chain
    if chain is None:
        return None
    where = f"controller '{K.name}': the error chain"
    z = set(chain.symbols)
    clash = sorted(str(s) for s in z & (allowed | set(robot.q.dq)))
    if clash:
        raise ControllerError(robot.name, f"{where} names {', '.join(clash)}, already a name of the robot or the law")
    for name, m, extra in (("values", chain.values, set()), ("nu_c", chain.nu_c, z), ("T", chain.T, z),
                           ("rates", chain.rates, z | set(robot.q.dq))):
        bad = set() if m is None else sp.Matrix(m).free_symbols - allowed - extra
        if bad:
            raise ControllerError(robot.name, f"{where}'s {name} use undeclared symbol(s) "
                                              f"{', '.join(sorted(map(str, bad)))}")
    values = dict(zip(chain.symbols, chain.values, strict=True))
    q, q_r = list(robot.q.q), list(K.q_r)
    chain_rule = chain.values.jacobian(q) * sp.Matrix(robot.q.dq) + chain.values.jacobian(q_r) * K.q_r_dot
    rng = random.Random(0)
    free = sorted((allowed | set(robot.q.dq)) - z, key=str)
    points = [{s: sp.Float(rng.uniform(0.2, 1.3), 30) for s in free} for _ in range(POINTS)]
    for point in points:
        for i, (a, b) in enumerate(zip(chain.rates.xreplace(values), chain_rule, strict=True)):
            found = _differs(a, b, point)
            if found:
                raise ControllerError(robot.name, f"{where}'s rates[{i}] is {found[0]:.6g} where the chain rule "
                                                  f"gives {found[1]:.6g}")

    def holds(mine: sp.Matrix | None, law: sp.Matrix) -> bool:
        if mine is None or mine.shape != law.shape:
            return False
        return not any(_differs(a, b, pt) for pt in points for a, b in zip(mine.xreplace(values), law, strict=True))

    if not holds(chain.nu_c, K.nu_c):
        return None
    return chain if holds(chain.T, K.T) else dataclasses.replace(chain, T=None)
