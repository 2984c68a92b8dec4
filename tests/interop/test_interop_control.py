"""The plant in python-control: control.input_output_response of plant_system against a fixed-step
RK4 of the generated plant_rhs in open loop (both backends, parameters overridden by name), and
linearize against a central finite difference at a point of that trajectory."""

from __future__ import annotations

import itertools

import numpy as np
import pytest

import nhcodegen
from nhcodegen.errors import InputError, NhcodegenError
from nhcodegen.interop.control import linearize, plant_system

T = np.linspace(0.0, 3.0, 301)
U = np.vstack([2.0 * np.sin(2.0 * T), 1.5 * np.cos(3.0 * T) - 0.5])  # torques [N m], piecewise linear in T
X0 = np.array([0.2, -0.1, 0.3, 0.0, 0.0, 0.5, -0.2])


def rk4_open_loop(physical, substeps: int = 10) -> np.ndarray:
    """x(T) under the piecewise-linear torque U: RK4 of the generated Python plant_rhs."""
    m = nhcodegen.load("diffdrive", "python")

    def f(t, x):
        return m.plant_rhs(x, np.array([np.interp(t, T, U[0]), np.interp(t, T, U[1])]), physical)

    x, out = X0.copy(), [X0.copy()]
    for t0, t1 in itertools.pairwise(T):
        h = (t1 - t0) / substeps
        for k in range(substeps):
            t = t0 + k * h
            k1 = f(t, x)
            k2 = f(t + h / 2, x + h / 2 * k1)
            k3 = f(t + h / 2, x + h / 2 * k2)
            k4 = f(t + h, x + h * k3)
            x = x + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
        out.append(x)
    return np.array(out).T


@pytest.fixture(scope="module")
def defaults():
    return nhcodegen.load("diffdrive").PHYSICAL_DEFAULTS


@pytest.mark.parametrize("backend", ["python", "c"])
def test_input_output_response_equals_open_loop_rk4(python_control, backend, defaults):
    sys = plant_system("diffdrive", backend=backend)
    assert sys.ninputs == 2 and sys.nstates == 7 and sys.noutputs == 7
    assert sys.input_labels == ["tau_r", "tau_l"] and sys.state_labels[:3] == ["x", "y", "phi"]
    res = python_control.input_output_response(sys, T, U, X0, solve_ivp_method="DOP853",
                                        solve_ivp_kwargs={"rtol": 1e-12, "atol": 1e-14, "max_step": 0.01})
    want = rk4_open_loop(np.array(list(defaults.values())))
    assert np.max(np.abs(want - X0[:, None])) > 0.5  # the robot really moved
    np.testing.assert_allclose(res.states, want, rtol=0, atol=1e-7)
    np.testing.assert_allclose(res.outputs, res.states)


def test_parameters_by_name(python_control, defaults):
    """A physical parameter overridden in input_output_response (and at construction) reaches plant_rhs."""
    heavy = {**defaults, "m_c": 45.0, "I_c": 20.0}
    want = rk4_open_loop(np.array(list(heavy.values())))
    kw = {"solve_ivp_method": "DOP853", "solve_ivp_kwargs": {"rtol": 1e-12, "atol": 1e-14, "max_step": 0.01}}
    res = python_control.input_output_response(plant_system("diffdrive"), T, U, X0, params={"m_c": 45.0, "I_c": 20.0}, **kw)
    np.testing.assert_allclose(res.states, want, rtol=0, atol=1e-7)
    res2 = python_control.input_output_response(plant_system("diffdrive", physical={"m_c": 45.0, "I_c": 20.0}), T, U, X0, **kw)
    np.testing.assert_allclose(res2.states, want, rtol=0, atol=1e-7)
    assert np.max(np.abs(want - rk4_open_loop(np.array(list(defaults.values()))))) > 1e-3


def test_linearization_equals_finite_difference(python_control, defaults):
    """A, B at a point of the open-loop trajectory against central differences of plant_rhs."""
    m = nhcodegen.load("diffdrive", "python")
    p = np.array(list(defaults.values()))
    traj = rk4_open_loop(p)
    k = 150
    x0, u0 = traj[:, k], U[:, k]
    lin = linearize("diffdrive", x0, u0)
    assert isinstance(lin, python_control.StateSpace) and lin.state_labels == plant_system("diffdrive").state_labels
    h = 1e-6
    A = np.column_stack([(m.plant_rhs(x0 + h * e, u0, p) - m.plant_rhs(x0 - h * e, u0, p)) / (2 * h) for e in np.eye(7)])
    B = np.column_stack([(m.plant_rhs(x0, u0 + h * e, p) - m.plant_rhs(x0, u0 - h * e, p)) / (2 * h) for e in np.eye(2)])
    np.testing.assert_allclose(lin.A, A, rtol=1e-6, atol=1e-8)
    np.testing.assert_allclose(lin.B, B, rtol=1e-6, atol=1e-8)
    assert np.abs(A).max() > 0.1 and np.abs(B).max() > 0.1  # not a trivially zero comparison
    np.testing.assert_allclose(lin.rate, m.plant_rhs(x0, u0, p), rtol=1e-12, atol=1e-14)
    np.testing.assert_array_equal(lin.C, np.eye(7))
    np.testing.assert_array_equal(lin.D, np.zeros((7, 2)))


def test_bad_input_one_line():
    with pytest.raises(InputError, match=r"^diffdrive: no physical parameter 'mass' \(PHYSICAL_NAMES: b, d, r"):
        plant_system("diffdrive", physical={"mass": 1.0})
    with pytest.raises(InputError, match=r"^diffdrive: physical has 3 entries, expected 8"):
        plant_system("diffdrive", physical=[1, 2, 3])
    with pytest.raises(InputError, match=r"^diffdrive: x0 has 5 entries, expected 7"):
        linearize("diffdrive", np.zeros(5), np.zeros(2))
    with pytest.raises(NhcodegenError, match=r"^potentials: no generated plant_rhs"):
        plant_system("potentials")
