"""The shipped Whipple bicycle against the benchmark of Meijaard, Papadopoulos, Ruina & Schwab (2007).

The oracle is the paper's linearized lean-steer equations M q_ddot + v C1 q_dot + (g K0 + v^2 K2) q = f,
q = (phi, delta), with M, C1, K0, K2 as published for the benchmark bicycle (Table 2 of the paper,
14 digits; the same matrices reproduce the paper's eigenvalues at 5 m/s: -0.7753 +- 4.4649i, -0.3229,
-14.0784, and sympy's test_kane3 A matrix). The bicycle is derived by nhcodegen from its description
(derive/bicycle.py: energies, rolling and the holonomic front contact), the plant linearized by AD in
its minimal coordinates (nhcodegen.runtime.linearization).
"""

from __future__ import annotations

import numpy as np
import pytest
from scipy.optimize import brentq

from nhcodegen.runtime.linearization import steady_linearization

M = np.array([[80.81722, 2.31941332208709], [2.31941332208709, 0.29784188199686]])
C1 = np.array([[0.0, 33.86641391492494], [-0.85035641456978, 1.68540397397560]])
K0 = np.array([[-80.95, -2.59951685249872], [-2.59951685249872, -0.80329488458618]])
K2 = np.array([[0.0, 76.59734589573222], [0.0, 2.65431523794604]])
G = 9.81
R_R = 0.3
WEAVE, CAPSIZE = 4.29238253634111, 6.02426201538837  # the paper's speeds (m/s)


def paper_eigenvalues(v: float) -> np.ndarray:
    A = np.block([[np.zeros((2, 2)), np.eye(2)],
                  [-np.linalg.solve(M, G * K0 + v * v * K2), -np.linalg.solve(M, v * C1)]])
    ev = np.linalg.eigvals(A)
    return ev[np.lexsort((ev.imag, ev.real))]


def bicycle_linearization(v: float):
    x0 = np.zeros(11)
    x0[8 + 2] = -v / R_R  # theta_R_rate: rolling forward at speed v
    return steady_linearization("bicycle", x0)


def bicycle_eigenvalues(v: float) -> np.ndarray:
    return bicycle_linearization(v).eigenvalues


def test_minimal_coordinates_are_the_lean_steer_system():
    lin = bicycle_linearization(5.0)
    assert lin.states == ("phi", "delta", "phi_rate", "delta_rate")
    assert lin.dropped == {"x": "ignorable", "y": "ignorable", "psi": "ignorable", "theta_R": "ignorable",
                           "theta_F": "ignorable", "theta": "holonomic (written in phi, delta)",
                           "theta_R_rate": "conserved velocity"}
    assert lin.rate[0] == pytest.approx(5.0, rel=1e-12)  # x_dot = v


@pytest.mark.parametrize("v", [float(v) for v in range(11)])
def test_lean_steer_eigenvalues_equal_the_papers(v):
    got, want = bicycle_eigenvalues(v), paper_eigenvalues(v)
    assert np.abs(got - want).max() < 1e-9, (v, got, want)


def _weave_real(v, eig):
    ev = eig(v)
    return max(e.real for e in ev if abs(e.imag) > 1e-6)


def _capsize_real(v, eig):
    ev = eig(v)
    real = [e.real for e in ev if abs(e.imag) <= 1e-9]
    return max(real)


def test_at_the_critical_speeds_no_mode_is_lost():
    # at the capsize speed an eigenvalue passes through zero: still the four lean-steer modes
    for v in (WEAVE, CAPSIZE):
        got, want = bicycle_eigenvalues(v), paper_eigenvalues(v)
        assert got.shape == (4,) and np.abs(got - want).max() < 1e-9


def test_weave_and_capsize_speeds():
    weave = brentq(_weave_real, 4.0, 4.6, args=(bicycle_eigenvalues,), xtol=1e-13)
    capsize = brentq(_capsize_real, 5.5, 6.5, args=(bicycle_eigenvalues,), xtol=1e-13)
    assert weave == pytest.approx(WEAVE, abs=1e-6)
    assert capsize == pytest.approx(CAPSIZE, abs=1e-6)
    # and the paper's matrices give the same speeds
    assert brentq(_weave_real, 4.0, 4.6, args=(paper_eigenvalues,), xtol=1e-13) == pytest.approx(WEAVE, abs=1e-9)
    assert brentq(_capsize_real, 5.5, 6.5, args=(paper_eigenvalues,), xtol=1e-13) == pytest.approx(CAPSIZE, abs=1e-9)


def test_not_a_steady_motion_is_refused():
    from nhcodegen.errors import InputError

    x0 = np.zeros(11)
    x0[3] = 0.2  # leaned while upright speed is zero: it falls
    with pytest.raises(InputError, match="not a steady motion"):
        steady_linearization("bicycle", x0)


# ------------------------------------------------------------------ the holonomic front contact at run time


def test_a_start_is_made_consistent_by_solving_for_the_pitch():
    import nhcodegen
    from nhcodegen.runtime.holonomic import drift, make_consistent, solved_coordinates

    m = nhcodegen.load("bicycle")
    q0 = np.zeros(8)
    q0[3], q0[5] = 0.1, 0.4  # leaned and steered: the front wheel would leave the ground at zero pitch
    assert drift(m, q0)[0] > 1e-4
    assert solved_coordinates(m, q0) == ("theta",)
    q = make_consistent(m, q0)
    assert drift(m, q)[0] < 1e-12
    changed = np.flatnonzero(q != q0)
    assert list(changed) == [4] and abs(q[4]) > 1e-4  # only the pitch moved


def test_an_impossible_start_is_refused_in_one_line():
    import nhcodegen
    from nhcodegen.errors import InputError
    from nhcodegen.runtime.holonomic import make_consistent

    m = nhcodegen.load("bicycle")
    q0 = np.zeros(8)
    q0[5] = 0.4
    with pytest.raises(InputError, match=r"^bicycle: the initial state violates holonomic constraint\(s\) f\(q0\) = 0 "
                                         r"and no x near the given one satisfies them"):
        make_consistent(m, q0, solve_for=["x"])  # f does not depend on x


def test_the_drift_of_a_run_is_reported_and_shrinks_with_the_step():
    import nhcodegen
    from nhcodegen.runtime.holonomic import drift, make_consistent, project

    m = nhcodegen.load("bicycle")
    p = np.array(list(m.PHYSICAL_DEFAULTS.values()))
    q0 = np.zeros(8)
    q0[3], q0[5] = 0.05, 0.1
    x0 = np.concatenate([make_consistent(m, q0), [0.3, -0.2, -5.0 / R_R]])

    def run(h, t_end=0.4):
        x = x0.copy()
        for _ in range(round(t_end / h)):
            k1 = m.plant_rhs(x, np.zeros(3), p)
            k2 = m.plant_rhs(x + h / 2 * k1, np.zeros(3), p)
            k3 = m.plant_rhs(x + h / 2 * k2, np.zeros(3), p)
            k4 = m.plant_rhs(x + h * k3, np.zeros(3), p)
            x = x + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
        return x

    coarse, fine = drift(m, run(0.02)[:8])[0], drift(m, run(0.01)[:8])[0]
    assert 0 < fine < coarse < 1e-5  # the integrator's error only: gradients keep f constant
    assert coarse / fine > 8  # RK4: about 2**4
    assert drift(m, project(m, run(0.02)[:8]))[0] < 1e-12


# ------------------------------------------------------------------ the holonomic row given as a velocity constraint


@pytest.fixture(scope="module")
def bicycle_rows(tmp_path_factory):
    """The same bicycle with the front contact's height derivative written as a fifth row of A (no
    ``holonomic=``), derived into a folder of the test's own."""
    import importlib.util

    import sympy as sp
    from conftest import ROOT

    from nhcodegen.model import Robot
    from nhcodegen.pipeline import run, write_atomic
    from nhcodegen.runtime.loader import add_generated_path

    spec = importlib.util.spec_from_file_location("_bicycle_desc", ROOT / "derive" / "bicycle.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    r = mod.robot
    height_rate = sp.Matrix([[sp.diff(mod.front_on_ground, qk) for qk in r.q.q]])
    robot = Robot(name="bicycle_rows", q=r.q, A=sp.Matrix.vstack(mod.A, height_rate), T=r.T, U=r.U, B=r.B,
                  parameters=r.parameters, unknown=(), independent_velocities=r.independent_velocities,
                  nu_names=r.nu_names, input_names=r.input_names)
    out = tmp_path_factory.mktemp("generated")
    res = run(robot)
    write_atomic(out / "bicycle_rows", res.files)
    add_generated_path(out)
    return "bicycle_rows"


def test_the_velocity_row_form_gives_the_same_eigenvalues(bicycle_rows):
    for v in (0.0, 3.0, 5.0, 8.0):
        x0 = np.zeros(11)
        x0[10] = -v / R_R
        lin = steady_linearization(bicycle_rows, x0)
        assert lin.states == ("phi", "delta", "phi_rate", "delta_rate")
        assert lin.dropped["theta"].startswith("integral of a velocity constraint")
        assert np.abs(lin.eigenvalues - paper_eigenvalues(v)).max() < 1e-9
