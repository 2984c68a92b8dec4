"""The error chain of the library's laws (model/controller.py ErrorChain, control/library.py _Frame):
nu_c_dot through the error dynamics instead of through the errors' expressions.

- the chain's error dynamics against the chain rule, symbolically (trig_normal), for every law;
- error dynamics wrong anywhere (a sign) are refused by ``make derive``'s check (control/chain.py) with
  the entry named; a chain whose nu_c or T is no longer the law's is not used for them;
- the closed loop evaluated through the chain against the same closed loop without it (the chain rule
  through the expressions, as before the chain), at random points, and with fewer operations.
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
import sympy as sp
from conftest import ROOT

from nhcodegen.control import library
from nhcodegen.control.backstepping import backstepping
from nhcodegen.control.chain import check_chain
from nhcodegen.control.functions import module_spec
from nhcodegen.errors import ControllerError
from nhcodegen.model.description import load_controllers
from nhcodegen.spec.to_casadi import casadi_function
from nhcodegen.symbolic.derivation import derive
from nhcodegen.symbolic.simplify import trig_normal


def _robot(name):
    return load_controllers(ROOT / "derive" / f"{name}.py")[0]


def _allowed(robot, K) -> set:
    return set(robot.q.q) | set(K.q_r) | set(K.a_hat) | set(K.u_r) | set(K.gains) | set(robot.known)


@pytest.mark.parametrize("law", sorted(library.LAWS))
def test_each_law_has_the_error_dynamics_as_its_chain(law):
    robot = _robot("diffdrive")
    K = library.LAWS[law](robot)
    chain = K.chain
    assert chain is not None
    values = dict(zip(chain.symbols, chain.values, strict=True))
    q, q_r = list(robot.q.q), list(K.q_r)
    chain_rule = chain.values.jacobian(q) * sp.Matrix(robot.q.dq) + chain.values.jacobian(q_r) * K.q_r_dot
    angles = (*q, *q_r)

    def zero(e) -> bool:  # angle sums expanded, then sin^2 + cos^2 = 1
        return trig_normal(sp.expand(sp.expand_trig(e)), angles) == 0

    for i in range(len(chain.symbols)):
        assert zero(chain.full_rates()[i].xreplace(values) - chain_rule[i]), i
    for mine, law_form in ((chain.nu_c, K.nu_c), (chain.T, K.T)):
        assert all(zero(a - b) for a, b in zip(mine.xreplace(values), law_form, strict=True))
    check_chain(robot, K, _allowed(robot, K))  # and the derive-time check accepts it


def test_wrong_error_dynamics_are_refused_and_a_stale_chain_is_not_used():
    robot = _robot("diffdrive")
    K = library.paper(robot)
    chain, allowed = K.chain, _allowed(robot, K)
    assert check_chain(robot, K, allowed) == chain
    w = robot.q.dq[list(robot.q.q).index(robot.pose[2])]
    rates = chain.rates.copy()
    rates[0] = rates[0] - 2 * w * chain.symbols[1]  # w e2 with the wrong sign: -w e2
    with pytest.raises(ControllerError, match=r"the error chain's rates\[0\] is .* where the chain rule gives"):
        check_chain(robot, dataclasses.replace(K, chain=dataclasses.replace(chain, rates=rates)), allowed)
    # a law changed after its chain was written: the chain is not used for what no longer matches
    flipped_T = dataclasses.replace(K, T=sp.Matrix([K.T[0], -K.T[1]]))
    assert check_chain(robot, flipped_T, allowed) == dataclasses.replace(chain, T=None)
    assert check_chain(robot, dataclasses.replace(K, nu_c=2 * K.nu_c), allowed) is None
    named = dataclasses.replace(chain, symbols=(sp.Symbol("K1"), *chain.symbols[1:]))
    with pytest.raises(ControllerError, match="names K1"):
        check_chain(robot, dataclasses.replace(K, chain=named), allowed)


@pytest.mark.parametrize("law", sorted(library.LAWS))
def test_closed_loop_through_the_chain_equals_the_one_without(law):
    robot = _robot("diffdrive")
    K = library.LAWS[law](robot)
    D = derive(robot, factor=False)
    f = {}
    for tag, k in (("chain", K), ("plain", dataclasses.replace(K, chain=None))):
        spec = module_spec(D, backstepping(D, k), "")
        f[tag] = casadi_function(spec.function("closed_loop_rhs"))
    rng = np.random.default_rng(3)
    sizes = [f["chain"].numel_in(i) for i in range(f["chain"].n_in())]
    worst = 0.0
    for _ in range(50):
        args = [rng.uniform(0.2, 2.0, n) for n in sizes]
        a = np.array(f["chain"](*args)).ravel()
        b = np.array(f["plain"](*args)).ravel()
        assert np.isfinite(a).all()  # a NaN in both would pass the comparison below
        worst = max(worst, float(np.max(np.abs(a - b) / np.maximum(np.abs(b), 1.0))))
    assert worst < 1e-12, worst
    ops = {tag: g.n_instructions() for tag, g in f.items()}
    assert ops["chain"] < ops["plain"], ops


def test_a_chain_coordinate_bound_to_a_coordinate_itself():
    """z = phi (a chain symbol whose value is an input of the function): differentiated as a symbol of its
    own, not as phi twice, and the closed loop is the one without the chain."""
    robot = _robot("diffdrive")
    K = library.paper(robot)
    chain = K.chain
    phi, phi_dot = robot.pose[2], robot.q.dq[list(robot.q.q).index(robot.pose[2])]
    z = sp.Symbol("_phi")
    extra = dataclasses.replace(chain, symbols=(*chain.symbols, z), values=chain.values.col_join(sp.Matrix([phi])),
                                rates=chain.rates.col_join(sp.Matrix([phi_dot])),
                                nu_c=chain.nu_c + sp.Matrix([z - phi, 0]))
    D = derive(robot, factor=False)
    f = {tag: casadi_function(module_spec(D, backstepping(D, k), "").function("closed_loop_rhs"))
         for tag, k in (("z = phi", dataclasses.replace(K, chain=extra)), ("plain", dataclasses.replace(K, chain=None)))}
    rng = np.random.default_rng(5)
    for _ in range(10):
        args = [rng.uniform(0.2, 2.0, f["plain"].numel_in(i)) for i in range(f["plain"].n_in())]
        np.testing.assert_allclose(np.array(f["z = phi"](*args)).ravel(), np.array(f["plain"](*args)).ravel(),
                                   rtol=1e-12, atol=1e-12)
