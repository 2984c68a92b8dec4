"""Eq. (18): along a closed-loop run V2 of (17) never increases while the projection (47) is inactive."""

import numpy as np
from v2_series import rk4_V2

import nhcodegen
from nhcodegen.runtime.simulation.reference import half_step_samples
from nhcodegen.runtime.simulation.scenario_schema import load_scenario


def _run(x0, t_end=12.0, dt=1e-3):
    c = nhcodegen.load("diffdrive", "c")
    params = np.array([c.PHYSICAL_DEFAULTS[k] for k in c.PHYSICAL_NAMES] + [c.DESIGN_DEFAULTS[k] for k in c.DESIGN_NAMES])
    n = round(t_end / dt)
    ref = half_step_samples(load_scenario("fukao2000").reference, 0.0, dt, n)
    X = c.simulate(x0, ref, params, dt, n, 1)
    V2 = c.V2(X, ref[::2], params)[:, 0]
    return X, V2, params


def test_V2_non_increasing_while_projection_inactive():
    x0 = np.zeros(19)
    x0[1] = -0.5
    x0[10:19] = [3.3333333333333335, 2.5, 0.15, 0.2, 0.15, 0.2, 0.037955, -0.0582, 0.27]
    X, V2, params = _run(x0)
    assert np.all(X[:, 11] > params[-1])  # a2_hat above delta throughout: f of (47) is zero
    dV = np.diff(V2)
    assert V2[-1] < 0.5 * V2[0]  # and it really decreases
    assert dV.max() <= 1e-10 * V2[0], dV.max()


def test_V2_check_fails_when_the_cancellation_is_broken(diffdrive):
    """Mutation: drop Y_c p_hat from tau (13); the same monotonicity check must then fail."""
    import dataclasses

    import sympy as sp

    from nhcodegen.control.functions import module_spec
    from nhcodegen.spec.to_casadi import casadi_function

    C = diffdrive.design
    c = nhcodegen.load("diffdrive")
    params = np.array([c.PHYSICAL_DEFAULTS[k] for k in c.PHYSICAL_NAMES] + [c.DESIGN_DEFAULTS[k] for k in c.DESIGN_NAMES])
    x0 = np.zeros(19)
    x0[1] = -0.5
    x0[10:19] = [3.3333333333333335, 2.5, 0.15, 0.2, 0.15, 0.2, 0.037955, -0.0582, 0.27]
    rises = []
    for design in (C, dataclasses.replace(C, tau_pre=C.tau_pre - C.Y_c * sp.Matrix(C.p_hat))):
        spec = module_spec(diffdrive.derivation, design)
        rhs = casadi_function(spec.function("closed_loop_rhs"))
        V2 = casadi_function(spec.function("V2"))
        rises.append(np.diff(rk4_V2(rhs, V2, x0, load_scenario("fukao2000").reference, params, t_end=4.0,
                                   dt=2e-3)).max())
    assert rises[0] <= 1e-10
    assert rises[1] > 1e-5
