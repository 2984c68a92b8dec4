"""Property-based checks (hypothesis) of the generated two-wheeled robot over random states and robots."""

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

import nhcodegen

PY = nhcodegen.load("diffdrive", "python")
C = nhcodegen.load("diffdrive", "c")
NOMINAL = np.array([PY.PHYSICAL_DEFAULTS[k] for k in PY.PHYSICAL_NAMES])
GAINS = np.array([PY.DESIGN_DEFAULTS[k] for k in PY.DESIGN_NAMES])

finite = st.floats(-3.0, 3.0, allow_nan=False)
scale = st.floats(0.7, 1.3, allow_nan=False)


@settings(max_examples=60, deadline=None)
@given(st.lists(finite, min_size=19, max_size=19), st.lists(finite, min_size=4, max_size=4),
       st.lists(scale, min_size=8, max_size=8))
def test_backends_agree_on_random_closed_loops(x, ref, s):
    params = np.concatenate([NOMINAL * np.array(s), GAINS])
    x = np.array(x)
    a, b = PY.closed_loop_rhs(x, np.array(ref), params), C.closed_loop_rhs(x, np.array(ref), params)
    np.testing.assert_allclose(a, b, rtol=1e-12, atol=1e-12)


@settings(max_examples=60, deadline=None)
@given(st.lists(finite, min_size=5, max_size=5), st.lists(finite, min_size=5, max_size=5),
       st.lists(scale, min_size=8, max_size=8), st.lists(finite, min_size=2, max_size=2))
def test_reduced_dynamics_properties(q, q_dot, s, v):
    """M_bar symmetric positive-definite; x^T V_bar x = 0 here since M_bar is constant (Property 3')."""
    phys = NOMINAL * np.array(s)
    M = PY.M_bar(np.array(q), phys)
    assert np.allclose(M, M.T) and np.linalg.eigvalsh(M).min() > 0
    V = PY.V_bar(np.array(q), np.array(q_dot), phys)
    v = np.array(v)
    assert abs(v @ V @ v) <= 1e-12 * (1 + np.abs(V).max() * (v @ v))
    # the regressor reproduces the dynamics with the true p
    nu, nu_dot = v, v[::-1]
    lhs = M @ nu_dot + V @ nu + PY.G_bar(np.array(q), phys)
    rhs = PY.regressor(np.array(q), np.array(q_dot), nu, nu_dot, GAINS) @ PY.p_true(phys)
    np.testing.assert_allclose(lhs, rhs, rtol=1e-12, atol=1e-12)
