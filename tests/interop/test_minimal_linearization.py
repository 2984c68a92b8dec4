"""python-control's linearize in minimal coordinates (issue 21, item 7): at v = 0.5 m/s the 7-state
linearization of the paper's robot has controllability rank 5 (the wheel angles repeat x and phi) and
says so; minimal=True drops the wheel angles and is controllable, with the same A and B on the kept states."""

from __future__ import annotations

import numpy as np
import pytest

from nhcodegen.interop.control import linearize

R = 0.15  # the wheel radius of the shipped diffdrive
X0 = np.array([0.3, -0.2, 0.1, 0.0, 0.0, 0.5 / R, 0.5 / R])  # straight at 0.5 m/s


def test_full_linearization_warns_naming_the_uncontrollable_modes(python_control):
    with pytest.warns(UserWarning, match=r"diffdrive: the linearization has controllability rank 5 of 7: 2 "
                                         r"uncontrollable mode\(s\) in "):
        sys = linearize("diffdrive", X0, [0.0, 0.0])
    assert np.linalg.matrix_rank(python_control.ctrb(sys.A, sys.B)) == 5


def test_minimal_linearization_drops_the_wheel_angles_and_is_controllable(python_control):
    import warnings

    with warnings.catch_warnings():
        warnings.simplefilter("error")  # no warning: controllable
        small = linearize("diffdrive", X0, [0.0, 0.0], minimal=True)
    assert small.state_labels == ["x", "y", "phi", "nu1", "nu2"]
    assert small.dropped == ("theta_r", "theta_l")
    assert np.linalg.matrix_rank(python_control.ctrb(small.A, small.B)) == 5
    with pytest.warns(UserWarning):
        full = linearize("diffdrive", X0, [0.0, 0.0])
    idx = [0, 1, 2, 5, 6]
    np.testing.assert_array_equal(small.A, full.A[np.ix_(idx, idx)])
    np.testing.assert_array_equal(small.B, full.B[idx])
    # lqr on the minimal system: every closed-loop eigenvalue in the open left half-plane
    _K, _, E = python_control.lqr(small, np.eye(5), np.eye(2))
    assert np.all(np.real(E) < 0)


def test_keep_holds_a_coordinate():
    with pytest.warns(UserWarning, match="rank 5 of 6.*in the minimal coordinates") as got:
        sys = linearize("diffdrive", X0, [0.0, 0.0], minimal=True, keep=("x", "y", "phi", "theta_l"))
    assert "minimal=True) drops" not in str(got[0].message)  # it does not suggest the option in use
    assert "theta_l" in sys.state_labels and sys.dropped == ("theta_r",)
