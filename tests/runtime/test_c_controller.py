"""The C controller object (<robot>_controller_init / _step) against a reference loop in numpy that
steps the generated Python functions with the same explicit Euler (measurement held over the
period): torques and controller states to 1e-12 over a closed loop run on the model plant; the
torque limit, leakage (sigma-modification) and adaptation off; bad arguments."""

from __future__ import annotations

import numpy as np
import pytest

import nhcodegen
from nhcodegen.errors import InputError

ROBOTS = ["diffdrive", "tractor_trailer", "diffdrive_kanayama"]
DT = 0.01


def _setup(robot):
    py = nhcodegen.load(robot, "python")
    phys = np.array(list(py.PHYSICAL_DEFAULTS.values()))
    values = {**py.PHYSICAL_DEFAULTS, **py.DESIGN_DEFAULTS}  # known physical parameters are design inputs
    design = np.array([values[n] for n in py.DESIGN_NAMES])
    est0 = np.concatenate([np.ravel(py.a_true(phys)), np.ravel(py.theta_true(phys)), np.ravel(py.p_true(phys))])
    est0 = est0 * np.linspace(0.4, 1.6, est0.size) + 0.01
    n_qr = dict(py.FUNCTIONS["reference_rhs"][0])["q_r"]
    x0 = np.concatenate([np.zeros(n_qr), est0])
    state = np.zeros(len(py.PLANT_STATE_NAMES))
    state[1] = -0.3
    return py, phys, design, x0, state


def _reference(t):
    v = 0.25 * (1 - np.cos(np.pi * t / 5)) if t < 5 else 0.5
    vd = 0.25 * np.pi / 5 * np.sin(np.pi * t / 5) if t < 5 else 0.0
    return np.array([v, 0.1 * np.sin(0.3 * t)]), np.array([vd, 0.03 * np.cos(0.3 * t)])


def _plant_step(py, phys, state, tau, dt):
    """RK4 of the model plant (eqs. 4-5) with the torque held over the period."""
    f = lambda s: np.asarray(py.plant_rhs(s, tau, phys))  # noqa: E731
    k1 = f(state)
    k2 = f(state + dt / 2 * k1)
    k3 = f(state + dt / 2 * k2)
    k4 = f(state + dt * k3)
    return state + dt / 6 * (k1 + 2 * k2 + 2 * k3 + k4)


def _measure(py, phys, state):
    nq = len(py.Q_NAMES)
    q = state[:nq]
    return q, np.asarray(py.S(q, phys)) @ state[nq:]


def _reference_step(py, design, ctl, est0, q, q_dot, u_r, u_r_dot, dt, sigma=0.0, adaptation=True):
    """The numpy reference: tau, then rates of q_r and the estimates, then one Euler step."""
    n_qr = dict(py.FUNCTIONS["reference_rhs"][0])["q_r"]
    na, nt = len(py.A_NAMES), len(py.THETA_NAMES)
    q_r, a, th, p = ctl[:n_qr], ctl[n_qr:n_qr + na], ctl[n_qr + na:n_qr + na + nt], ctl[n_qr + na + nt:]
    nu = q_dot[list(py.NU_INDEX)]
    tau = np.asarray(py.tau(q, q_dot, nu, q_r, a, th, p, u_r, u_r_dot, design))
    rates = [np.asarray(py.reference_rhs(q_r, u_r, design))]
    if adaptation:
        est_rate = np.concatenate([py.a_hat_dot(q, q_r, a, u_r, design), py.theta_hat_dot(q, nu, q_r, a, u_r, design),
                                   py.p_hat_dot(q, q_dot, nu, q_r, a, u_r, u_r_dot, design)])
        est_rate = est_rate - sigma * (ctl[n_qr:] - est0)
    else:
        est_rate = np.zeros(ctl.size - n_qr)
    return tau, ctl + dt * np.concatenate([*rates, est_rate])


@pytest.mark.parametrize("robot", ROBOTS)
@pytest.mark.parametrize("sigma", [0.0, 0.3])
def test_c_controller_equals_numpy_euler_loop(robot, sigma):
    py, phys, design, x0, state = _setup(robot)
    c = nhcodegen.load(robot, "c").controller(design, x0, leakage=sigma)
    n_qr = dict(py.FUNCTIONS["reference_rhs"][0])["q_r"]
    ref_state = x0.copy()
    worst = 0.0
    for k in range(400):
        u_r, u_r_dot = _reference(k * DT)
        q, q_dot = _measure(py, phys, state)
        tau_c = c.step(q, q_dot, u_r, u_r_dot, DT)
        tau_ref, ref_state = _reference_step(py, design, ref_state, x0[n_qr:], q, q_dot, u_r, u_r_dot, DT, sigma)
        np.testing.assert_allclose(tau_c, tau_ref, rtol=1e-12, atol=1e-12)
        np.testing.assert_allclose(c.state, ref_state, rtol=1e-12, atol=1e-12)
        worst = max(worst, float(np.max(np.abs(c.state - x0))))
        state = _plant_step(py, phys, state, tau_c, DT)
    assert worst > 1e-3  # the controller's state really moved
    assert np.all(np.isfinite(state))


def test_leakage_pulls_the_estimates_towards_their_initial_values():
    py, phys, design, x0, state = _setup("diffdrive")
    m = nhcodegen.load("diffdrive", "c")
    drift = {}
    for sigma in (0.0, 5.0):
        c = m.controller(design, x0, leakage=sigma)
        s = state.copy()
        for k in range(300):
            u_r, u_r_dot = _reference(k * DT)
            q, q_dot = _measure(py, phys, s)
            s = _plant_step(py, phys, s, c.step(q, q_dot, u_r, u_r_dot, DT), DT)
        drift[sigma] = float(np.linalg.norm(c.state[3:] - x0[3:]))
    assert drift[5.0] < 0.7 * drift[0.0]


def test_torque_limit_clamps_and_adaptation_off_holds_the_estimates():
    py, phys, design, x0, state = _setup("diffdrive")
    m = nhcodegen.load("diffdrive", "c")
    free, limited = m.controller(design, x0), m.controller(design, x0, tau_limit=[0.05, 0.0])
    held = m.controller(design, x0, adaptation=False)
    clamped = 0
    for k in range(100):
        u_r, u_r_dot = _reference(k * DT)
        q, q_dot = _measure(py, phys, state)
        t_free, t_lim = free.step(q, q_dot, u_r, u_r_dot, DT), limited.step(q, q_dot, u_r, u_r_dot, DT)
        held.step(q, q_dot, u_r, u_r_dot, DT)
        assert t_lim[0] == np.clip(t_free[0], -0.05, 0.05) and t_lim[1] == t_free[1]  # 0: no limit on input 1
        clamped += abs(t_free[0]) > 0.05
        np.testing.assert_array_equal(limited.state, free.state)  # the update laws do not read tau
        state = _plant_step(py, phys, state, t_free, DT)
    assert clamped > 10
    np.testing.assert_array_equal(held.state[3:], x0[3:])
    assert np.any(held.state[:3] != x0[:3])  # q_r still moves


def test_bad_arguments_are_one_line_errors():
    _py, _phys, design, x0, _state = _setup("diffdrive")
    m = nhcodegen.load("diffdrive", "c")
    with pytest.raises(InputError, match=r"x0 \(q_r, a_hat, theta_hat, p_hat\) has 11 entries, expected 12"):
        m.controller(design, x0[:-1])
    with pytest.raises(InputError, match="design contains NaN or inf at index 2"):
        m.controller(np.where(np.arange(design.size) == 2, np.nan, design), x0)
    with pytest.raises(InputError, match="leakage"):
        m.controller(design, x0, leakage=-1.0)
    c = m.controller(design, x0)
    with pytest.raises(InputError, match="q_dot has 4 entries, expected 5"):
        c.step(np.zeros(5), np.zeros(4), [0.1, 0.0], [0.0, 0.0], DT)
    with pytest.raises(InputError, match="has no C controller object"):
        nhcodegen.load("carlike", "c").controller([], [])
    with pytest.raises(InputError, match=r"tau_limit has 3 entries, expected 1 or 2"):
        m.controller(design, x0, tau_limit=[1.0, 2.0, 3.0])
    for dt in (0.0, -DT, float("nan"), float("inf")):
        before = c.state
        with pytest.raises(InputError, match="dt must be a finite number of seconds > 0"):
            c.step(np.zeros(5), np.zeros(5), [0.1, 0.0], [0.0, 0.0], dt)
        np.testing.assert_array_equal(c.state, before)  # refused before the C step: nothing advanced


def test_the_design_may_be_given_by_name():
    """design as the mapping a scenario gives (Scenario.design()), in any order; names missing or
    unknown are named."""
    _py, _phys, design, x0, _state = _setup("diffdrive")
    m = nhcodegen.load("diffdrive", "c")
    names = m.DESIGN_NAMES
    by_name = dict(reversed(list(zip(names, design, strict=True))))
    a, b = m.controller(design, x0), m.controller(by_name, x0)
    q, q_dot = np.zeros(5), np.array([0.2, 0.0, 0.0, 1.0, 1.0])
    np.testing.assert_array_equal(a.step(q, q_dot, [0.3, 0.1], [0.0, 0.0], DT), b.step(q, q_dot, [0.3, 0.1], [0.0, 0.0], DT))
    np.testing.assert_array_equal(a.state, b.state)
    with pytest.raises(InputError, match=f"design lacks '{names[0]}'; has unknown K9"):
        m.controller({**{k: v for k, v in by_name.items() if k != names[0]}, "K9": 1.0}, x0)


def test_each_step_returns_its_own_torque_and_state():
    """The step's arguments and result go through buffers the object keeps: what it returns is a copy,
    so a torque kept from one step is not changed by the next, nor by the caller's arrays."""
    _py, _phys, design, x0, _state = _setup("diffdrive")
    c = nhcodegen.load("diffdrive", "c").controller(design, x0)
    q, q_dot = np.zeros(5), np.array([0.2, 0.0, 0.0, 1.0, 1.0])
    tau1 = c.step(q, q_dot, [0.3, 0.1], [0.0, 0.0], DT)
    s1 = c.state
    keep, state_kept = tau1.copy(), s1.copy()
    q_dot[:] = 5.0  # the caller's array after the call
    tau2 = c.step(q + 0.01, q_dot, [0.3, 0.1], [0.0, 0.0], DT)
    assert tau2 is not tau1 and np.array_equal(tau1, keep) and not np.array_equal(tau1, tau2)
    assert np.array_equal(s1, state_kept) and not np.array_equal(c.state, s1)
