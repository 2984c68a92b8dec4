"""The separate controller and plant objects equal the fused closed loop, and run a sampled-data loop."""

import numpy as np
import pytest

import nhcodegen
from nhcodegen.errors import InputError
from nhcodegen.runtime.simulation.controller_object import AdaptiveController, Plant
from nhcodegen.runtime.simulation.scenario_schema import load_scenario


def _objects(backend):
    sc = load_scenario("fukao2000")
    m = nhcodegen.load("diffdrive", backend)
    ctrl = AdaptiveController("diffdrive", sc.design(), [sc.initial[n] for n in ("x_r", "y_r", "phi_r")],
                              {n: sc.initial[n] for n in m.ESTIMATE_NAMES}, backend=backend)
    plant = Plant("diffdrive", sc.robot_params, backend=backend)
    return sc, m, ctrl, plant


@pytest.mark.parametrize("backend", ["python", "c"])
def test_controller_plus_plant_is_the_closed_loop(backend):
    sc, m, ctrl, plant = _objects(backend)
    rng = np.random.default_rng(4)
    for _ in range(30):
        z = sc.x0() + rng.normal(scale=0.3, size=19)
        u = rng.normal(size=4)
        ctrl.state = z[7:]
        q_dot = plant.q_dot(z[:7])
        tau = ctrl.torque(z[:5], q_dot, u[:2], u[2:])
        joint = np.concatenate([plant.rhs(z[:7], tau), *ctrl.rates(z[:5], q_dot, u[:2], u[2:])])
        np.testing.assert_allclose(joint, m.closed_loop_rhs(z, u, sc.params()), rtol=1e-12, atol=1e-12)


def test_sampled_data_loop_tracks():
    """A 1 kHz loop: measure, compute tau, hold it while the plant moves (RK4), update the estimates."""
    sc, m, ctrl, plant = _objects("c")
    ref = load_scenario("fukao2000").reference
    s = np.concatenate([[sc.initial[n] for n in m.Q_NAMES], [0.0, 0.0]])
    dt = 1e-3
    for k in range(20000):
        t = k * dt
        u = ref(t)
        q_dot = plant.q_dot(s)
        tau = ctrl.torque(s[:5], q_dot, u[:2], u[2:])
        k1 = plant.rhs(s, tau)
        k2 = plant.rhs(s + dt / 2 * k1, tau)
        k3 = plant.rhs(s + dt / 2 * k2, tau)
        k4 = plant.rhs(s + dt * k3, tau)
        ctrl.step(dt, s[:5], q_dot, u[:2], u[2:])
        s = s + dt / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
    e = m.errors(s[:5], ctrl.q_r, ctrl.design)
    assert np.all(np.abs(e) < 0.05), e  # started 0.5 m off the reference


def test_bad_measurement_is_named():
    _, _, ctrl, _ = _objects("c")
    with pytest.raises(InputError, match="q contains NaN or inf at index 2"):
        ctrl.torque([0, 0, np.nan, 0, 0], np.zeros(5), [0.1, 0], [0, 0])
