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


def _pbh_rank_deficit(A, B) -> int:
    """Uncontrollable modes by the Popov-Belevitch-Hautus test: rank [A - lambda I, B] < n, at every
    eigenvalue lambda (an independent form of the staircase test linearize uses)."""
    n = A.shape[0]
    deficit = 0
    for lam in np.unique(np.round(np.linalg.eigvals(A), 9)):
        s = np.linalg.svd(np.hstack([A - lam * np.eye(n), B]), compute_uv=False)
        deficit = max(deficit, n - int((s > 1e-9 * max(1.0, s.max())).sum()))
    return deficit


def test_the_bicycle_at_5_m_s_is_controllable_and_not_warned(python_control):
    """At 5 m/s the Krylov matrix [B, AB, ..., A^7 B] of the bicycle's 8 minimal states has singular values
    from 4.7e8 down to 0.03: a rank threshold relative to the largest counted three real directions as
    missing. PBH says controllable, and so must the warning."""
    import warnings

    x0 = np.zeros(11)
    x0[10] = -5 / 0.3  # rear wheel rate for 5 m/s (rR = 0.3 m)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        lin = linearize("bicycle", x0, np.zeros(3), minimal=True)
    assert lin.A.shape == (8, 8) and _pbh_rank_deficit(lin.A, lin.B) == 0
    _K, _, E = python_control.lqr(lin, np.eye(8), np.eye(3))
    assert np.all(np.real(E) < 0)


def test_the_warning_counts_what_pbh_counts_and_says_at_rest_only_at_rest():
    from nhcodegen.runtime.linearization import uncontrollable_directions

    with pytest.warns(UserWarning):
        full = linearize("diffdrive", X0, [0.0, 0.0])
    assert uncontrollable_directions(full.A, full.B).shape[0] == _pbh_rank_deficit(full.A, full.B) == 2
    with pytest.warns(UserWarning) as got:
        linearize("diffdrive", X0, [0.0, 0.0], minimal=True, keep=("theta_l",))
    assert "at rest" not in str(got[0].message) and "at this point" in str(got[0].message)
    rest = X0.copy()
    rest[5:] = 0.0
    with pytest.warns(UserWarning, match="at rest a nonholonomic robot"):
        linearize("diffdrive", rest, [0.0, 0.0], minimal=True)


@pytest.mark.parametrize(("kwargs", "message"), [
    ({"x0": [0.3, -0.2, np.nan, 0, 0, 1, 1]}, "x0 entry 'phi' is not a finite number"),
    ({"u0": [np.nan, 0.0]}, "u0 entry 'tau_r' is not a finite number"),
    ({"physical": {"m_c": np.nan}}, "physical parameter 'm_c' is not a finite number"),
    ({"physical": {"m_c": -30.0}}, "physical parameter 'm_c' = -30 must be positive"),
    ({"physical": {"r": 0.0}}, "physical parameter 'r' = 0 must be positive"),
    ({"physical": {"m_c": "abc"}}, "physical parameter 'm_c' must be a number, got 'abc'"),
    ({"physical": {"mc": 3.0}}, "no physical parameter 'mc' \\(did you mean 'm_c'\\?\\)"),
    ({"minimal": True, "keep": ["nosuch"]}, "keep names 'nosuch', not a coordinate"),
    ({"keep": ["theta_l"]}, "keep= names the coordinates minimal=True must not drop"),
])
def test_bad_points_and_parameters_are_named(kwargs, message):
    from nhcodegen.errors import NhcodegenError

    args = {"x0": X0, "u0": [0.0, 0.0], **kwargs}
    with pytest.raises(NhcodegenError, match=message):
        linearize("diffdrive", args.pop("x0"), args.pop("u0"), **args)


def test_physical_takes_what_float_takes():
    """sympy and numpy numbers, a (1, n) row, "0.75": what float() reads is read (as before the checks)."""
    import sympy as sp

    from nhcodegen.runtime.loader import load
    from nhcodegen.runtime.scenario_values import physical_values

    m = load("diffdrive", "python")
    row = np.array([[m.PHYSICAL_DEFAULTS[n] for n in m.PHYSICAL_NAMES]])
    assert physical_values(m, "diffdrive", row) == dict(m.PHYSICAL_DEFAULTS)
    got = physical_values(m, "diffdrive", {"b": sp.Float(0.75), "m_c": np.float32(30.0), "r": "0.15"})
    assert (got["b"], got["m_c"], got["r"]) == (0.75, 30.0, 0.15)


def test_plant_system_checks_its_parameters(python_control):
    from nhcodegen.errors import NhcodegenError
    from nhcodegen.interop.control import plant_system

    with pytest.raises(NhcodegenError, match="physical parameter 'm_c' = -30 must be positive"):
        plant_system("diffdrive", physical={"m_c": -30.0})
    with pytest.raises(NhcodegenError, match="physical has 2 entries"):
        plant_system("diffdrive", physical=[1.0, 2.0])


@pytest.mark.parametrize(("A", "B"), [
    ([[0.0, 1.0], [0.0, 0.0]], [[0.0], [1e10]]),   # a large input gain
    ([[0.0, 1e6], [0.0, 0.0]], [[0.0], [1e-4]]),   # a small input gain, a stiff coupling
])
def test_the_staircase_tests_b_and_a_each_at_its_own_scale(A, B):
    """Both pairs are controllable (det [B, AB] = -1e20 and -1e4, not 0); one threshold for B's and A's steps
    took a direction as missing."""
    from nhcodegen.runtime.linearization import uncontrollable_directions

    A, B = np.array(A), np.array(B)
    assert np.linalg.det(np.hstack([B, A @ B])) != 0.0
    assert uncontrollable_directions(A, B).shape[0] == 0
