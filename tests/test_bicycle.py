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
