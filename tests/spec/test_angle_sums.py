"""share_angle_sums (nhcodegen/spec/angle_sums.py): sin/cos of a sum or difference of two angles written
through the angles' own sin and cos, only where the function computes both anyway."""

from __future__ import annotations

import numpy as np
import sympy as sp

from nhcodegen.spec.angle_sums import angle_sum_rule, share_angle_sums
from nhcodegen.spec.module_spec import Binding, FunctionSpec, Group, Solve, TotalDerivative
from nhcodegen.spec.to_casadi import casadi_function

a, b, c, v = sp.symbols("a b c v")


def _spec(out, bindings=()):
    return FunctionSpec("f", (Group("x", (a, b, c, v)),), sp.Matrix(out), "test", bindings=bindings)


def _trig_calls(spec) -> int:
    import casadi as ca

    f = casadi_function(spec)
    return sum(1 for k in range(f.n_instructions()) if f.instruction_id(k) in (ca.OP_SIN, ca.OP_COS))


def test_a_tracking_law_loses_its_third_sine_cosine_pair_and_keeps_its_values():
    # the shape of every heading-error law: the robot's and the reference's kinematics, then e3 = b - a
    out = [v * sp.cos(a), v * sp.sin(a), v * sp.cos(b), v * sp.sin(b), sp.sin(b - a) * sp.cos(a - b) + c * sp.cos(b - a)]
    before = _spec(out)
    after = share_angle_sums(before)
    assert not [t for t in after.output.atoms(sp.sin, sp.cos) if t.args[0].is_Add]
    import casadi as ca

    assert _trig_calls(after) == 4 < _trig_calls(before) == 6
    rng = np.random.default_rng(0)
    f0, f1 = casadi_function(before), casadi_function(after)
    for x in rng.uniform(-50, 50, (200, 4)):  # large angles too (phi after many turns)
        np.testing.assert_allclose(np.array(f1(ca.DM(x))).ravel(), np.array(f0(ca.DM(x))).ravel(), rtol=0, atol=1e-12)


def test_nothing_changes_where_an_angle_has_no_sine_or_cosine_of_its_own():
    # sin(b) is missing: the rewrite would add a call, so there is none
    out = [sp.cos(a), sp.sin(a), sp.cos(b), sp.sin(a - b), sp.cos(a - b)]
    assert share_angle_sums(_spec(out)) == _spec(out)
    # three-term sums and sums of an angle with itself are left alone
    out = [sp.cos(a), sp.sin(a), sp.cos(b), sp.sin(b), sp.cos(c), sp.sin(c), sp.sin(a + b + c), sp.sin(2 * a)]
    assert angle_sum_rule([sp.Matrix(out)]) == {}


def test_signs_of_both_angles_follow_the_identities():
    full = [sp.cos(a), sp.sin(a), sp.cos(b), sp.sin(b)]
    for arg in (a + b, a - b, -a + b, -a - b):
        rule = angle_sum_rule([sp.Matrix([*full, sp.sin(arg), sp.cos(arg)])])
        for atom, value in rule.items():
            for x in np.random.default_rng(1).uniform(-7, 7, (20, 2)):
                s = {a: x[0], b: x[1]}
                assert abs(float(atom.subs(s)) - float(value.subs(s))) < 1e-14, (atom, value)
        assert len(rule) == 2


def test_bindings_are_rewritten_with_the_output():
    """Angles used in a binding (an expression, a linear solve, a total derivative) count, and are rewritten."""
    y, z, w = sp.symbols("y z w")
    spec = _spec([y + z + w],
                 bindings=(Binding((y,), sp.Matrix([sp.cos(a) + sp.sin(a) + sp.cos(b) + sp.sin(b)])),
                           Binding((z,), Solve(sp.Matrix([[2 + sp.cos(a - b)]]), sp.Matrix([1]))),
                           Binding((w,), TotalDerivative(sp.Matrix([sp.sin(a - b)]), (a,), sp.Matrix([v])))))
    out = share_angle_sums(spec)
    exprs = [out.bindings[1].value.A, out.bindings[2].value.expr]
    assert not [t for e in exprs for t in e.atoms(sp.sin, sp.cos) if t.args[0].is_Add]
    import casadi as ca

    x = ca.DM([0.3, -1.2, 0.0, 0.7])
    assert abs(float(casadi_function(out)(x)) - float(casadi_function(spec)(x))) < 1e-14


def test_the_shipped_closed_loop_computes_two_sine_cosine_pairs(diffdrive):
    """The paper's closed loop (Section IV): sin/cos of phi and phi_r only, e3 = phi_r - phi through them."""
    rhs = diffdrive.spec.function("closed_loop_rhs")
    atoms = rhs.output.atoms(sp.sin, sp.cos)
    for bnd in rhs.bindings:
        val = bnd.value
        atoms |= (sp.Matrix(val) if isinstance(val, sp.MatrixBase) else sp.Matrix([0])).atoms(sp.sin, sp.cos)
    assert {str(t.args[0]) for t in atoms} == {"phi", "phi_r"}


def test_a_rewrite_that_would_add_operations_is_not_kept():
    """Sines that the expressions hold but the graph does not compute do not count: inside a total
    derivative only the derivative is evaluated (cos a + cos b gives sin a, sin b), and a binding that
    nothing reads is dropped. Rewriting sin(a - b) would then add cos a and cos b: it is not kept."""
    from nhcodegen.spec.angle_sums import trig_operations

    w, unused = sp.symbols("w unused")
    total = _spec([w, sp.sin(a), sp.sin(b), sp.sin(a - b)],
                  bindings=(Binding((w,), TotalDerivative(sp.Matrix([sp.cos(a) + sp.cos(b)]), (a, b),
                                                          sp.Matrix([v, v]))),))
    dead = _spec([sp.sin(a), sp.sin(b), sp.sin(a - b)],
                 bindings=(Binding((unused,), sp.Matrix([sp.cos(a) * sp.cos(b)])),))
    for spec in (total, dead):
        assert angle_sum_rule([spec.output, *(x for bb in spec.bindings for x in (
            [bb.value.expr] if isinstance(bb.value, TotalDerivative) else [sp.Matrix(bb.value)]))])  # it is tried
        assert share_angle_sums(spec) is spec
        assert trig_operations(spec) == 3
