"""Python backend against C backend against a direct CasADi evaluation, every function of every robot."""

import numpy as np
import pytest
from conftest import MODULES

import nhcodegen
from nhcodegen.errors import InputError
from nhcodegen.spec.to_casadi import casadi_function


@pytest.fixture(scope="module")
def specs(results):
    from nhcodegen.potentials.potential_module import potential_module

    return {**{k: r.spec for k, r in results.items()}, "potentials": potential_module()}


@pytest.mark.parametrize("name", [*MODULES, "potentials"])
def test_python_c_casadi_agree(specs, name):
    spec = specs[name]
    py, c = nhcodegen.load(name, "python"), nhcodegen.load(name, "c")
    rng = np.random.default_rng(3)
    assert set(py.FUNCTIONS) == {f.name for f in spec.functions} == set(c.FUNCTIONS)
    for f in spec.functions:
        cf = casadi_function(f)
        for _ in range(20):
            args = [rng.uniform(0.2, 2.0, g.size) for g in f.inputs]
            want = np.array(cf(*args)).ravel()
            a = np.asarray(getattr(py, f.name)(*args)).ravel()
            b = np.asarray(getattr(c, f.name)(*args)).ravel()
            scale = np.maximum(np.abs(want), 1.0)
            same_nan = np.isnan(want)
            assert np.array_equal(np.isnan(a), same_nan) and np.array_equal(np.isnan(b), same_nan), (f.name, a, b, want)
            assert np.all(np.abs(a - want)[~same_nan] <= 1e-12 * scale[~same_nan]), (f.name, a, want)
            assert np.all(np.abs(b - want)[~same_nan] <= 1e-12 * scale[~same_nan]), (f.name, b, want)
        # the batch entry points agree with the scalar ones
        batch = [rng.uniform(0.2, 2.0, (7, g.size)) for g in f.inputs]
        sc = np.array([getattr(py, f.name)(*[b[k] for b in batch]) for k in range(7)])
        with np.errstate(all="ignore"):
            pb, cb = getattr(py, f.name)(*batch), getattr(c, f.name)(*batch)
        np.testing.assert_allclose(pb, sc, rtol=1e-13, atol=1e-300)  # numpy vs math: last-bit differences
        np.testing.assert_allclose(cb, sc, rtol=1e-12, atol=1e-14)


def test_contract_names():
    for backend in ("python", "c"):
        g = nhcodegen.load("diffdrive", backend)
        assert g.STATE_NAMES == ("x", "y", "phi", "theta_r", "theta_l", "nu1", "nu2", "x_r", "y_r", "phi_r",
                                 "a1_hat", "a2_hat", "theta11_hat", "theta12_hat", "theta21_hat", "theta22_hat",
                                 "p1_hat", "p2_hat", "p3_hat")
        assert g.REF_NAMES == ("v_r", "w_r", "v_r_dot", "w_r_dot")
        assert g.PARAM_NAMES == ("b", "d", "r", "m_c", "m_w", "I_c", "I_w", "I_m", "K1", "K2", "K3", "k_d",
                                 "gamma1", "gamma2", "gamma", "lambda", "delta")
        for fn in ("S", "M_bar", "V_bar", "G_bar", "B_bar", "regressor", "nu_c", "nu_c_dot", "dV1_dq", "tau",
                   "a_hat_dot", "theta_hat_dot", "p_hat_dot", "closed_loop_rhs"):
            assert callable(getattr(g, fn))


def test_python_module_imports_only_numpy_and_math():
    import ast
    from pathlib import Path

    import generated.diffdrive as mod

    tree = ast.parse(Path(mod.__file__).read_text())
    optional = {n.module for t in ast.walk(tree) if isinstance(t, ast.Try)
                if any(h.type is not None and getattr(h.type, "id", "") == "ImportError" for h in t.handlers)
                for n in t.body if isinstance(n, ast.ImportFrom)}
    assert optional == {"nhcodegen.errors"}  # InputError, defined in the module where nhcodegen is absent
    imported = {a.name.split(".")[0] for n in ast.walk(tree) if isinstance(n, ast.Import) for a in n.names}
    imported |= {n.module.split(".")[0] for n in ast.walk(tree) if isinstance(n, ast.ImportFrom)
                 and n.module not in optional}
    assert imported == {"math", "numpy", "struct"}  # struct: the standard library's


def test_docstrings_give_equation_and_argument_order():
    import generated.diffdrive as g

    assert "(eqs. 13, 52)" in g.tau.__doc__
    assert "q (5): generalized coordinates (eq. 20) [x, y, phi, theta_r, theta_l]" in g.tau.__doc__
    assert "(eqs. 46-47)" in g.a_hat_dot.__doc__


def test_bad_shapes_are_named():
    g = nhcodegen.load("diffdrive")
    want = r"expected real numbers of shape \(19,\) or \(N, 19\)"
    with pytest.raises(InputError, match=r"closed_loop_rhs: argument 'x' has shape \(3,\), " + want):
        g.closed_loop_rhs([1.0, 2.0, 3.0], np.zeros(4), np.ones(17))
    c = nhcodegen.load("diffdrive", "c")
    with pytest.raises(InputError, match=r"closed_loop_rhs: argument 'ref' has shape \(3,\), expected"):
        c.closed_loop_rhs(np.zeros(19), np.zeros(3), np.ones(17))
    with pytest.raises(InputError, match="closed_loop_rhs: argument 'ref' has 5 rows, expected 4"):
        c.closed_loop_rhs(np.zeros((4, 19)), np.zeros((5, 4)), np.ones(17))
    assert c.call_interface == "extension"
    ct = c._ctypes["closed_loop_rhs"]  # the ctypes fallback names the same problems
    with pytest.raises(InputError, match="argument 'ref' has shape \\(3,\\)"):
        ct(np.zeros(19), np.zeros(3), np.ones(17))


def test_list_fast_path_equals_the_array_call():
    g = nhcodegen.load("diffdrive")
    rng = np.random.default_rng(8)
    x, ref, p = rng.uniform(0.2, 2, 19), rng.uniform(-1, 1, 4), rng.uniform(0.5, 2, 17)
    assert g.closed_loop_rhs.lists(x.tolist(), ref.tolist(), p.tolist()) == g.closed_loop_rhs(x, ref, p).tolist()
    S = g.S.lists(x[:5].tolist(), p[:8].tolist())
    assert S == g.S(x[:5], p[:8]).ravel().tolist()  # row-major
