"""The tractor with N on-axle trailers (benchmarks/trailers.py) against KanesMethod (tests/kane_trailers.py),
and the factored derivation against the expanded one.

N = 1 derives expanded, N = 2, 3 factored (a chain of definitions in S); the generated plant's nu_dot
must equal KanesMethod's at random states to 1e-10, for both paths where both are affordable.
"""

import sys

import numpy as np
import pytest
import sympy as sp
from conftest import ROOT
from kane_trailers import kane_trailers

from nhcodegen.control.functions import module_spec
from nhcodegen.errors import ControllerError
from nhcodegen.pipeline import render_all, run
from nhcodegen.spec.to_casadi import casadi_function
from nhcodegen.symbolic import factored
from nhcodegen.symbolic.derivation import derive
from nhcodegen.symbolic.simplify import trig_normal

sys.path.insert(0, str(ROOT / "benchmarks"))
from trailers import trailer_robot


def _module(files):
    ns: dict = {}
    exec(compile(files["__init__.py"], "trailers", "exec"), ns)
    return ns


def _check_against_kane(gen, N: int, seed: int = 7) -> None:
    f, n = kane_trailers(N)
    phys = np.array([gen["PHYSICAL_DEFAULTS"][k] for k in gen["PHYSICAL_NAMES"]])
    rng = np.random.default_rng(seed)
    for _ in range(20):
        q = rng.uniform(-np.pi, np.pi, n)
        nu = rng.uniform(-3, 3, 2)
        tau = rng.uniform(-2, 2, 2)
        u = gen["S"](q, phys) @ nu  # constraint-consistent speeds
        MM, F = f(*q, *u, *phys, *tau)
        sol = np.linalg.solve(np.array(MM, dtype=float), np.array(F, dtype=float).ravel())
        rhs = gen["plant_rhs"](np.concatenate([q, nu]), tau, phys)
        np.testing.assert_allclose(rhs[:n], u, rtol=1e-12, atol=1e-12)
        np.testing.assert_allclose(rhs[-2:], sol[n:n + 2], rtol=1e-10, atol=1e-10)


@pytest.mark.parametrize("N", [1, 2, 3])
def test_trailers_against_kane(N):
    res = run(trailer_robot(N))
    assert (res.derivation.factored is not None) == (N >= 2)
    _check_against_kane(_module(res.files), N)


def test_factored_path_forced_on_two_trailers_against_kane():
    D = derive(trailer_robot(2), factor=True)
    assert D.factored is not None
    _check_against_kane(_module(render_all(module_spec(D))), 2, seed=11)


def test_factored_path_on_one_trailer_falls_back_to_base_parameters():
    """One trailer: the factored split leaves L^2 m_t and I_t apart (known coefficients), which no motion
    separates; derive falls back to the expanded path, whose base parameters fold them (issue 20)."""
    D = derive(trailer_robot(1), factor=True)
    assert D.factored is None and len(D.p) == D.regressor.rank == 4


def _functions(D):
    return {f.name: casadi_function(f) for f in module_spec(D).functions}


@pytest.mark.parametrize("name, N", [("trailers", 2), ("diffdrive", None), ("diffdrive_incline", None)])
def test_factored_equals_expanded(name, N, results):
    """S, M_bar, V_bar, G_bar, Y p and the plant of both paths agree; p has as many entries (minimal)."""
    if N is None:  # a shipped robot: its expanded derivation is the run's shared one
        Dx = results[name].derivation
        robot = Dx.robot
    else:
        robot = trailer_robot(N)
        Dx = derive(robot, factor=False)
    Df = derive(robot, factor=True)
    assert Dx.factored is None and Df.factored is not None
    assert len(Df.p) == len(Dx.p)
    fx, ff = _functions(Dx), _functions(Df)
    n, k = len(robot.q.q), len(robot.nu)
    phys = np.array([float(v) for v in robot.parameters.values()])
    known = np.array([float(robot.parameters[s]) for s in robot.known])
    rng = np.random.default_rng(3)
    for _ in range(10):
        q, qd = rng.uniform(-3, 3, n), rng.uniform(-2, 2, n)
        nu, nud, tau = rng.uniform(-2, 2, k), rng.uniform(-2, 2, k), rng.uniform(-1, 1, k)
        for fn, args in [("S", (q, phys)), ("M_bar", (q, phys)), ("V_bar", (q, qd, phys)), ("G_bar", (q, phys)),
                         ("B_bar", (q, phys)), ("plant_rhs", (np.concatenate([q, nu]), tau, phys))]:
            np.testing.assert_allclose(np.array(ff[fn](*args)), np.array(fx[fn](*args)), rtol=1e-12, atol=1e-12,
                                       err_msg=fn)
        yp = [np.array(f["regressor"](q, qd, nu, nud, known)).reshape(k, -1) @ np.array(f["p_true"](phys)).ravel()
              for f in (fx, ff)]
        np.testing.assert_allclose(yp[1], yp[0], rtol=1e-12, atol=1e-12)


def test_factored_symbolic_forms_on_diffdrive(results):
    """The definitions substituted back, the factored forms equal the paper's (expanded) ones exactly."""
    Dx = results["diffdrive"].derivation
    Df = derive(Dx.robot, factor=True)
    q = Dx.robot.q.q
    for a, b in [(Df.S, Dx.S), (Df.M_bar, Dx.M_bar), (Df.V_bar, Dx.V_bar), (Df.B_bar, Dx.B_bar)]:
        assert (Df.explicit(a) - b).applyfunc(lambda e: trig_normal(e, q)) == sp.zeros(*b.shape)
    lhs = Df.explicit(Df.Y * sp.Matrix(list(Df.p.values())))
    rhs = Dx.M_bar * sp.Matrix(Dx.robot.nu_dot) + Dx.V_bar * sp.Matrix(Dx.robot.nu) + Dx.G_bar
    assert (lhs - rhs).applyfunc(lambda e: trig_normal(sp.together(e), q)) == sp.zeros(2, 1)
    assert not Df.Y.free_symbols & set(Dx.robot.unknown)


def test_exact_confirmation_rejects_a_wrong_dependency(monkeypatch):
    """The sampled base parameters are confirmed in exact arithmetic: a perturbed coefficient fails."""
    from fractions import Fraction

    seen = []
    confirm = factored._confirm

    def spy(robot, defs, cols, chosen, comb):
        confirm(robot, defs, cols, chosen, comb)
        seen.append((robot, defs, cols, chosen, comb))

    monkeypatch.setattr(factored, "_confirm", spy)
    derive(trailer_robot(2), factor=True)
    robot, defs, cols, chosen, comb = seen[0]
    assert comb, "trailers2 has dependent columns"
    k = next(iter(comb))
    bad = {kk: dict(v) for kk, v in comb.items()}
    bad[k][0] = bad[k].get(0, Fraction(0)) + Fraction(1, 10**6)
    with pytest.raises(factored.Unsupported, match="not confirmed"):
        confirm(robot, defs, cols, chosen, bad)


def test_block_triangular_order():
    """Tarjan's components come after the components they depend on (solve order)."""
    # row 0 needs row 1, rows 1 and 2 need each other, row 3 is alone
    comps = factored._components([[1], [2], [1], []])
    assert comps.index([1, 2]) < comps.index([0])
    assert sorted(map(tuple, comps)) == [(0,), (1, 2), (3,)]
    assert factored._matching([{0, 1}, {0}], 2) == [1, 0]
    assert factored._matching([{0}, {0}], 2) == []


def test_controller_design_refuses_a_factored_derivation(results):
    from nhcodegen.control.backstepping import backstepping

    K = results["diffdrive"].design.controller
    with pytest.raises(ControllerError, match="expanded derivation"):
        backstepping(derive(results["diffdrive"].derivation.robot, factor=True), K)


def test_factored_output_is_deterministic_across_hash_seeds():
    import os
    import subprocess

    code = ("import sys, hashlib; sys.path.insert(0, 'benchmarks'); from trailers import trailer_robot; "
            "from nhcodegen.pipeline import run; f = run(trailer_robot(2)).files; "
            "print(hashlib.sha256(''.join(k + v for k, v in sorted(f.items())).encode()).hexdigest())")
    out = [subprocess.run([sys.executable, "-c", code], cwd=ROOT, env={**os.environ, "PYTHONHASHSEED": s},
                          check=True, capture_output=True, text=True).stdout for s in ("0", "4242")]
    assert out[0] == out[1] and len(out[0].strip()) == 64


def test_mass_matrix_reads_the_quadratic_form_as_the_hessian(results):
    from nhcodegen.symbolic.dynamics import mass_matrix
    from nhcodegen.symbolic.simplify import trig_normal_matrix

    robots = {res.derivation.robot.name: res.derivation.robot for res in results.values()
              if res.derivation.robot.T is not None}
    rng = np.random.default_rng(8)
    for r in [*robots.values(), trailer_robot(2)]:
        got = mass_matrix(r.T, r.q.dq, r.q.q)
        # exactly in the normal form, unless T has sines of what is not a coordinate (the bicycle's
        # steer-axis angle lam, a parameter): those are opaque atoms of the normal form, where
        # sin(lam)**2 + cos(lam)**2 is not 1, so two forms of one expression need not normalize alike
        opaque = any(f.args[0] not in r.q.q for f in r.T.atoms(sp.sin, sp.cos))
        if not opaque:
            assert got == trig_normal_matrix(sp.hessian(sp.expand(r.T), list(r.q.dq)), r.q.q), r.name
        values = {k: sp.Float(v) for k, v in r.parameters.items()}
        f_got, f_want = (sp.lambdify([list(r.q.q)], m.xreplace(values), "numpy")
                         for m in (got, sp.hessian(r.T, list(r.q.dq))))
        for _ in range(5):
            qv = rng.uniform(-0.5, 0.5, len(r.q.q))
            np.testing.assert_allclose(np.asarray(f_got(qv), float), np.asarray(f_want(qv), float), rtol=1e-10,
                                       atol=1e-10, err_msg=r.name)
    x, y = sp.symbols("x y")
    xd, yd = sp.symbols("x_dot y_dot")
    T = xd**2 * yd**2 + sp.cos(x) * xd * yd  # not a quadratic form: differentiated
    assert mass_matrix(T, [xd, yd], [x, y]) == sp.hessian(sp.expand(T), [xd, yd])
