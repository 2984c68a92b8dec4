"""Every generated function as a casadi.Function (nhcodegen.load(robot).casadi(name)): equal to the
generated Python and C at random points for every function of every robot, loaded without sympy,
with one-line errors; and the NMPC example (casadi.Opti on the generated plant) converges."""

from __future__ import annotations

import importlib.util
import json
import subprocess
import sys

import casadi as ca
import numpy as np
import pytest
from conftest import ROBOTS, ROOT

import nhcodegen
from nhcodegen.errors import NhcodegenError
from nhcodegen.runtime import casadi_functions as nc


@pytest.mark.parametrize("name", [*ROBOTS, "potentials"])
def test_every_function_equals_generated_code(name):
    py, c = nhcodegen.load(name, "python"), nhcodegen.load(name, "c")
    rng = np.random.default_rng(11)
    folder = ROOT / "generated" / name
    assert set(nc.names(folder, name)) == set(py.FUNCTIONS)
    for fname, (groups, shape, _eq) in py.FUNCTIONS.items():
        for model in (py, c):
            f = model.casadi(fname)
            assert f.name() == fname and f.n_in() == len(groups) and f.n_out() == 1
            assert [(f.name_in(k), f.size1_in(k)) for k in range(f.n_in())] == [tuple(g) for g in groups]
        rows, cols = shape
        assert (f.size1_out(0), f.size2_out(0)) == (rows, cols)
        for _ in range(20):
            args = [rng.uniform(0.2, 2.0, size) for _, size in groups]
            got = np.array(f(*args))
            want_py = np.asarray(getattr(py, fname)(*args)).reshape(rows, cols)
            want_c = np.asarray(getattr(c, fname)(*args)).reshape(rows, cols)
            nan = np.isnan(want_py)
            assert np.array_equal(np.isnan(got), nan), (fname, got, want_py)
            scale = np.maximum(np.abs(want_py), 1.0)[~nan]
            assert np.all(np.abs(got - want_py)[~nan] <= 1e-12 * scale), (fname, got, want_py)
            assert np.all(np.abs(got - want_c)[~nan] <= 1e-12 * scale), (fname, got, want_c)


def test_casadi_functions_differentiate_like_a_finite_difference(rng):
    """The functions are symbolic graphs (AD works), not opaque callbacks: the Jacobian of tau."""
    py = nhcodegen.load("diffdrive")
    f = py.casadi("tau")
    groups = py.FUNCTIONS["tau"][0]
    args = [rng.uniform(0.2, 2.0, size) for _, size in groups]
    syms = [ca.SX.sym(g, size) for g, size in groups]
    J = ca.Function("J", syms, [ca.jacobian(f(*syms), syms[0])])(*args)
    h = 1e-6
    fd = np.column_stack([(py.tau(*[args[0] + h * e, *args[1:]]) - py.tau(*[args[0] - h * e, *args[1:]])) / (2 * h)
                          for e in np.eye(groups[0][1])])
    np.testing.assert_allclose(np.array(J), fd, rtol=1e-6, atol=1e-6)


def test_runtime_loads_without_sympy():
    code = ("import sys, nhcodegen; f = nhcodegen.load('diffdrive').casadi('plant_rhs'); "
            "print(f.size1_out(0), 'sympy' in sys.modules)")
    out = subprocess.run([sys.executable, "-c", code], cwd=ROOT, capture_output=True, text=True, check=True).stdout
    assert out.split() == ["7", "False"]


def test_one_line_errors(tmp_path):
    with pytest.raises(NhcodegenError, match=r"^diffdrive: no generated function 'plant' \(functions: S, M_bar"):
        nhcodegen.load("diffdrive").casadi("plant")
    with pytest.raises(NhcodegenError, match=r"diffdrive_casadi.json is missing: run `make derive`"):
        nc.function(tmp_path, "diffdrive", "S")
    data = json.loads((ROOT / "generated" / "diffdrive" / "diffdrive_casadi.json").read_text())
    data["functions"]["S"]["serialized"] = data["functions"]["S"]["serialized"][:40]
    (tmp_path / "diffdrive_casadi.json").write_text(json.dumps(data))
    with pytest.raises(NhcodegenError, match=r"'S' was serialized by CasADi .* cannot be read .*: run `make derive`"):
        nc.function(tmp_path, "diffdrive", "S")


def _example(name):
    spec = importlib.util.spec_from_file_location(f"example_{name}", ROOT / "examples" / f"{name}.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def test_nmpc_example_converges():
    """examples/nmpc_casadi.py: from 0.5 m beside the paper's reference, the NMPC on the generated
    plant brings the tracking error below 2 cm in 10 s, and it keeps shrinking."""
    res = _example("nmpc_casadi").run(t_end=10.0)
    norm = np.linalg.norm(res["errors"], axis=1)
    t = res["t"]
    assert norm[0] == pytest.approx(0.5)
    assert norm[-1] < 0.02
    late = norm[t >= 5.0]
    assert np.all(np.diff(late) < 0)  # monotone once the robot has turned onto the reference
    assert np.all(np.abs(res["tau"]) <= 20.0 + 1e-6)  # the torque bounds hold
    # the robot really followed the reference forward (not just sat near it)
    assert res["states"][-1, 0] == pytest.approx(res["q_r"][-1, 0], abs=0.02) and res["q_r"][-1, 0] > 3.0
