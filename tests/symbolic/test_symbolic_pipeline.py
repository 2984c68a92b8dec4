"""The symbolic pipeline's robustness (issue 25): algebraic functions of q in the normal form, stages that
print, a time budget per stage, one-line failures naming the stage, and holonomic constraints as input."""

from __future__ import annotations

import io
import time

import numpy as np
import pytest
import sympy as sp
from broken_robots import diffdrive, unicycle

from nhcodegen.errors import ModelError
from nhcodegen.model import Coordinates, Robot
from nhcodegen.symbolic import derivation, dynamics, simplify
from nhcodegen.symbolic.derivation import derive
from nhcodegen.symbolic.simplify import is_zero, trig_normal
from nhcodegen.symbolic.stages import Stages

a, b, k = sp.symbols("a b k")
X = 1 - sp.sin(a) ** 2 * sp.cos(b) ** 2
r = sp.sqrt(X)


# ------------------------------------------------------------------ roots in the normal form


def test_a_root_is_an_atom_with_its_relation():
    assert trig_normal(r**2 - X, [a, b]) == 0
    assert trig_normal(r * (r + 1) - X - r, [a, b]) == 0
    assert trig_normal(sp.expand((r + sp.cos(a)) ** 3) - sp.expand(r**3 + 3 * r**2 * sp.cos(a)
                       + 3 * r * sp.cos(a) ** 2 + sp.cos(a) ** 3), [a, b]) == 0
    # the cube of a cube root: x**(1/3) cubed is x
    assert trig_normal(sp.cbrt(1 + sp.cos(a) ** 2) ** 3 - 1 - sp.cos(a) ** 2, [a]) == 0


def test_a_root_keeps_its_value():
    e = trig_normal(k * r / sp.cos(a) + 1 / r + r**3, [a, b])
    pt = {a: 0.4, b: 1.1, k: 0.7}
    want = (k * r / sp.cos(a) + 1 / r + r**3).subs(pt)
    assert abs(complex(e.subs(pt)) - complex(want)) < 1e-12


def test_what_the_normal_form_cannot_decide_is_left_as_it_is():
    e = a**k + sp.cos(a) ** 2
    assert trig_normal(e, [a]) == e  # a symbolic exponent: not decided, no error


def test_is_zero_samples_what_the_normal_form_leaves():
    assert is_zero(r**2 - X, [a, b])
    assert not is_zero(r - 1, [a, b])
    # sqrt(x**2) - x is not reduced (the relation is r**2 = x**2); it vanishes on the sampled box
    assert is_zero(sp.sqrt(k**2 * (1 + sp.cos(a) ** 2)) - k * sp.sqrt(1 + sp.cos(a) ** 2), [a])


# ------------------------------------------------------------------ stages


def test_each_stage_prints_its_time_and_size():
    out = io.StringIO()
    st = Stages("uni", stream=out, verbose=True)
    with st.stage("M") as box:
        box["out"] = sp.Matrix([[a + b, 0], [0, a * b]])
    line = out.getvalue().strip()
    assert line.startswith("uni: M ") and line.endswith(" s, 5 nodes"), line


def test_a_stage_past_its_time_budget_stops_in_one_line():
    with pytest.raises(ModelError, match=r"^broken: stage '\w+' exceeded its time budget of 0.001 s"):
        st = Stages("broken", budget=0.001, verbose=False)
        with st.stage("M"):
            while True:
                sp.expand((a + b + k) ** 6)


def test_derive_stops_a_stage_past_its_budget(monkeypatch):
    slow = dynamics.mass_matrix

    def mass_matrix(*args):
        import time

        time.sleep(30)
        return slow(*args)

    monkeypatch.setattr(derivation, "mass_matrix", mass_matrix)
    # the unicycle: an explicit S, so the stages before M take a fraction of the budget (0.06 s measured)
    with pytest.raises(ModelError, match=r"^broken: stage 'M' exceeded its time budget of 1 s"):
        derive(unicycle(), stage_budget=1)


def test_a_failure_inside_a_stage_is_one_line_naming_it(monkeypatch):
    def broken(*args):
        raise sp.PolynomialError("sqrt(x) contains an element of the set of generators")

    monkeypatch.setattr(derivation, "coriolis_christoffel", broken)
    with pytest.raises(ModelError) as info:
        derive(diffdrive())
    assert str(info.value) == ("broken: stage 'V': PolynomialError: sqrt(x) contains an element of the set of "
                               "generators")


def test_a_stage_names_its_entry():
    st = Stages("broken", verbose=False)
    with pytest.raises(ModelError, match=r"^broken: stage 'S', entry \(2, 1\): ZeroDivisionError: boom$"):
        with st.stage("S"):
            st.entry = "(2, 1)"
            raise ZeroDivisionError("boom")


def _raise_where(monkeypatch, marker):
    """trig_normal raising for every expression that contains ``marker``, as a sympy failure would."""
    real = simplify.trig_normal

    def picky(expr, angles):
        if isinstance(expr, sp.Basic) and expr.has(marker):
            raise sp.PolynomialError("boom")
        return real(expr, angles)

    monkeypatch.setattr(simplify, "trig_normal", picky)


def test_a_failure_in_one_entry_of_V_names_the_entry(monkeypatch):
    phi_dot = diffdrive().q.dq[2]
    V = derive(diffdrive()).V  # unpatched: the first entry of V in phi_dot, row by row, is where it fails
    i, j = next((i, j) for i in range(V.rows) for j in range(V.cols) if V[i, j].has(phi_dot))
    _raise_where(monkeypatch, phi_dot)  # S and M have no rates: the first entry with phi_dot is V's
    with pytest.raises(ModelError) as info:
        derive(diffdrive())
    assert str(info.value) == f"broken: stage 'V', entry V[{i}, {j}]: PolynomialError: boom"


@pytest.mark.parametrize("M, G, entry", [
    (sp.Matrix([[1, 0], [0, k]]), sp.zeros(2, 1), "M_bar[1, 1]"),
    (sp.eye(2), sp.Matrix([0, k]), "G_bar[1]"),
])
def test_a_failure_in_one_entry_of_the_reduction_names_it(monkeypatch, M, G, entry):
    from nhcodegen.symbolic.reduction import reduce_dynamics

    q, dq = [a, b], sp.symbols("a_dot b_dot")
    _raise_where(monkeypatch, k)
    st = Stages("r", verbose=False)
    with pytest.raises(ModelError) as info:
        with st.stage("reduction"):
            reduce_dynamics(sp.eye(2), M, sp.zeros(2, 2), G, sp.eye(2), q, dq)
    assert str(info.value) == f"r: stage 'reduction', entry {entry}: PolynomialError: boom"


def test_a_stage_past_its_budget_names_the_entry_it_stopped_in(monkeypatch):
    st = Stages("r", budget=0.2, verbose=False)
    real = simplify.trig_normal

    def slow(expr, angles):
        if isinstance(expr, sp.Basic) and expr.has(k):
            time.sleep(5)
        return real(expr, angles)

    monkeypatch.setattr(simplify, "trig_normal", slow)
    with pytest.raises(ModelError) as info:
        with st.stage("M"):
            simplify.trig_normal_matrix(sp.Matrix([[1, 0], [k, 1]]), [a], "M")
    assert str(info.value).startswith("r: stage 'M' exceeded its time budget of 0.2 s, entry M[1, 0]")


# ------------------------------------------------------------------ holonomic constraints


def _pendulum_on_a_cart(**changes):
    """A point on the unit circle written in (x, y): x**2 + y**2 - L**2 = 0, no nonholonomic rows."""
    q = Coordinates("x y s")
    x, y, s = q.q
    L, m = sp.symbols("L m")
    kw = dict(name="ring", q=q, A=sp.zeros(0, 3), holonomic=[x**2 + y**2 - L**2],
              T=m / 2 * (q.dq[0] ** 2 + q.dq[1] ** 2 + q.dq[2] ** 2), U=0, B=sp.Matrix([[1, 0], [0, 0], [0, 1]]),
              parameters={L: 1.0, m: 1.0}, unknown=[m], independent_velocities=[x, s])
    kw.update(changes)
    return Robot(**kw)


def test_a_holonomic_gradient_joins_A():
    R = _pendulum_on_a_cart()
    x, y, _s = R.q.q
    assert R.m == 1
    assert R.A == sp.Matrix([[2 * x, 2 * y, 0]])
    assert R.holonomic == (x**2 + y**2 - sp.Symbol("L") ** 2,)


@pytest.mark.parametrize("bad, message", [
    (lambda q: [q.dq[0]], "holonomic constraint 1 must be an expression of q only (f(q) = 0)"),
    (lambda q: [q.q[0] - sp.Symbol("zz")], "holonomic constraint 1 contains undeclared symbol(s) zz"),
    (lambda q: [sp.Symbol("L") - 1], "holonomic constraint 1 does not depend on q"),
])
def test_bad_holonomic_constraints_are_refused_in_one_line(bad, message):
    q = Coordinates("x y s")
    with pytest.raises(ModelError) as info:
        _pendulum_on_a_cart(q=q, holonomic=bad(q))
    assert str(info.value) == f"ring: {message}"


def test_holonomic_rows_count_in_nu():
    with pytest.raises(ModelError, match="nu has 3 entries, expected n - m = 3 - 1 = 2"):
        q = Coordinates("x y s")
        _pendulum_on_a_cart(q=q, independent_velocities=list(q.q))


def test_a_derivation_with_a_holonomic_constraint_keeps_it_invariant():
    R = _pendulum_on_a_cart()
    D = derive(R)
    x, y, _s = R.q.q
    S = D.explicit(D.S)
    # d/dt f = grad f . S nu = 0 for every nu
    grad = sp.Matrix([[2 * x, 2 * y, 0]])
    assert trig_normal(sp.simplify((grad * S)[0]), R.q.q) == 0
    assert np.isfinite(float(S[1, 0].subs({x: 0.6, y: 0.8})))
