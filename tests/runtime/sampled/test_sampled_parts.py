"""The parts of the sampled-data loop, each against an independent form: the model plant against scipy,
the encoders against floor and differences by hand, the noise's statistics, S_hat against S(q, theta)
of eq. (30) written in numpy, one controller step against AdaptiveController's Euler step and RK4 by hand,
the [control] / [sensors] / [adaptation] tables' one-line errors."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from nhcodegen.domains import interval
from nhcodegen.errors import ScenarioError
from nhcodegen.runtime.loader import load
from nhcodegen.runtime.plants import make_plant
from nhcodegen.runtime.sampled.digital_controller import DigitalController
from nhcodegen.runtime.sampled.sensors import Sensors
from nhcodegen.runtime.sampled.settings import (
    ControlSettings,
    RobustSettings,
    SensorSettings,
    control_settings,
    robust_settings,
    sensor_settings,
)
from nhcodegen.runtime.simulation.controller_object import AdaptiveController
from nhcodegen.runtime.simulation.scenario_schema import load_scenario

BACKENDS = ("python", "c")


@pytest.fixture(scope="module")
def paper():
    return load_scenario("fukao2000")


def _S_by_hand(q, theta):
    """S(q, theta) of the two-wheeled robot (eq. 30 with theta of eq. 7): columns for nu1, nu2."""
    phi = q[2]
    t11, t12, t21, t22 = theta
    return np.array([[t11 * math.cos(phi), t21 * math.cos(phi)], [t11 * math.sin(phi), t21 * math.sin(phi)],
                     [t12, -t22], [1.0, 0.0], [0.0, 1.0]])


@pytest.mark.parametrize("backend", BACKENDS)
def test_S_hat_is_eq_30_with_the_estimated_theta(backend, paper, rng):
    m = load("diffdrive", backend)
    phys = np.array([paper.robot_params[n] for n in m.PHYSICAL_NAMES])
    design = np.array([paper.design()[n] for n in m.DESIGN_NAMES])
    for _ in range(5):
        q, theta = rng.normal(size=5), rng.normal(size=4)
        np.testing.assert_allclose(np.asarray(m.S_hat(q, theta, design)).reshape(5, 2), _S_by_hand(q, theta), rtol=1e-13,
                                   atol=1e-15)
        # with the true theta it is the true S (eq. 7 reproduces eq. 4)
        np.testing.assert_allclose(np.asarray(m.S_hat(q, m.theta_true(phys), design)).reshape(5, 2),
                                   np.asarray(m.S(q, phys)).reshape(5, 2), rtol=1e-13, atol=1e-15)


@pytest.mark.parametrize("backend", BACKENDS)
def test_model_plant_against_solve_ivp(backend, paper):
    m = load("diffdrive", backend)
    plant = make_plant("diffdrive", {"kind": "model", "timestep": 1e-3}, backend=backend, base_dir=Path("."),
                       physical=paper.robot_params)
    q0, nu0 = np.array([0.1, -0.2, 0.3, 0.0, 0.0]), np.array([0.5, -0.2])
    plant.reset(q0, nu0)
    tau = np.array([0.4, -0.1])
    for _ in range(10):
        plant.advance(tau, 0.05)
    phys = np.array([paper.robot_params[n] for n in m.PHYSICAL_NAMES])
    sol = solve_ivp(lambda t, x: m.plant_rhs(x, tau, phys), (0, 0.5), np.r_[q0, nu0], rtol=1e-12, atol=1e-12)
    q, nu = plant.state()
    np.testing.assert_allclose(np.r_[q, nu], sol.y[:, -1], atol=1e-10)
    assert plant.t == pytest.approx(0.5)
    assert plant.diagnostics()["plant"] == "model"


def test_encoders_floor_and_differences():
    m = load("diffdrive", "python")
    sen = Sensors(SensorSettings(encoder_counts=100, encoders=("theta_r", "theta_l")), m, period=0.01)
    step = 2 * math.pi / 100
    q1 = np.array([1.0, 2.0, 0.3, 0.55, -0.31])
    q_m, nu_m = sen.measure(q1, np.array([7.0, 8.0]))
    assert q_m[3] == math.floor(0.55 / step) * step and q_m[4] == math.floor(-0.31 / step) * step
    np.testing.assert_array_equal(q_m[:3], q1[:3])  # no encoder on the pose
    np.testing.assert_array_equal(nu_m, [7.0, 8.0])  # the first sample reads the initial nu
    q2 = q1 + np.array([0, 0, 0, 0.2, 0.05])
    q_m2, nu_m2 = sen.measure(q2, np.array([99.0, 99.0]))
    np.testing.assert_allclose(nu_m2, (q_m2[3:] - q_m[3:]) / 0.01, rtol=1e-15)


def test_rate_filter_is_the_first_order_recursion():
    m = load("diffdrive", "python")
    T, tf = 0.01, 0.05
    sen = Sensors(SensorSettings(encoder_counts=4096, encoders=("theta_r", "theta_l"), rate_filter=tf), m, T)
    raw = Sensors(SensorSettings(encoder_counts=4096, encoders=("theta_r", "theta_l")), m, T)
    y = None
    for k in range(50):
        q = np.array([0, 0, 0, 0.3 * (k * T) ** 2, 2.0 * k * T])
        _, nu_f = sen.measure(q, np.zeros(2))
        _, nu_r = raw.measure(q, np.zeros(2))
        y = nu_r if y is None else y + T / (tf + T) * (nu_r - y)
        np.testing.assert_allclose(nu_f, y, rtol=1e-12, atol=1e-15)


def test_noise_has_the_declared_std_and_the_seed_repeats_it():
    m = load("diffdrive", "python")
    settings = SensorSettings(noise={"x": 1e-3, "phi": 2e-3}, seed=7)
    a, b = Sensors(settings, m, 0.01), Sensors(settings, m, 0.01)
    q = np.array([1.0, 2.0, 0.3, 0.0, 0.0])
    A = np.array([a.measure(q, np.zeros(2))[0] for _ in range(20000)])
    B = np.array([b.measure(q, np.zeros(2))[0] for _ in range(200)])
    np.testing.assert_array_equal(A[:200], B)
    assert np.std(A[:, 0]) == pytest.approx(1e-3, rel=0.03) and np.std(A[:, 2]) == pytest.approx(2e-3, rel=0.03)
    assert np.all(A[:, 1] == 2.0) and abs(np.mean(A[:, 0]) - 1.0) < 5e-5


def _controller(paper, backend, **control):
    m = load("diffdrive", backend)
    x0 = paper.x0()
    c = ControlSettings(**{"rate": 100.0, **control})
    return m, DigitalController(m, paper.design(), x0[7:], c, RobustSettings()), x0


@pytest.mark.parametrize("backend", BACKENDS)
def test_euler_step_is_adaptive_controllers_step(backend, paper, rng):
    """Without limit, delay or robust settings one step is AdaptiveController's: tau of eq. (13), then Euler."""
    m, ctl, x0 = _controller(paper, backend, q_dot="estimated")
    est0 = dict(zip(m.ESTIMATE_NAMES, x0[10:], strict=True))
    ref_ctl = AdaptiveController("diffdrive", paper.design(), x0[7:10], est0, backend=backend)
    u = np.array([0.4, 0.1, 0.02, -0.01])
    for _ in range(3):
        q, nu = rng.normal(size=5) * 0.1, rng.normal(size=2)
        q_dot = _S_by_hand(q, ctl.x_c[5:9]) @ nu
        tau = ctl.step(0.0, q, nu, lambda t: u)
        np.testing.assert_allclose(tau, ref_ctl.torque(q, q_dot, u[:2], u[2:]), rtol=1e-12, atol=1e-14)
        ref_ctl.step(0.01, q, q_dot, u[:2], u[2:])
        np.testing.assert_allclose(ctl.x_c, ref_ctl.state, rtol=1e-12, atol=1e-14)


def test_rk4_step_extrapolates_the_measurement(paper, rng):
    """integrator = "rk4": classical RK4 of the controller's rates with q = q_m + s q_dot and nu held."""
    _, ctl, _ = _controller(paper, "python", integrator="rk4", q_dot="estimated")
    u = lambda t: np.array([0.4 + t, 0.1, 1.0, 0.0])  # noqa: E731
    q, nu = rng.normal(size=5) * 0.1, rng.normal(size=2)
    x = ctl.x_c.copy()
    q_dot = _S_by_hand(q, x[5:9]) @ nu
    ctl.step(0.0, q, nu, u)
    T = 0.01

    def f(s, xs):
        return ctl.rates(xs, q + s * q_dot, q_dot, nu, u(s)[:2], u(s)[2:])

    k1 = f(0, x)
    k2 = f(T / 2, x + T / 2 * k1)
    k3 = f(T / 2, x + T / 2 * k2)
    k4 = f(T, x + T * k3)
    np.testing.assert_allclose(ctl.x_c, x + T / 6 * (k1 + 2 * k2 + 2 * k3 + k4), rtol=1e-12, atol=1e-14)


def test_update_laws_take_no_torque_and_anti_windup_freezes_the_estimates(paper, rng):
    """The laws (14)-(16) have no tau argument: they see neither torque. With anti_windup the estimates
    stop at a sample where an input saturates; q_r still moves."""
    m = load("diffdrive", "python")
    for law in ("a_hat_dot", "theta_hat_dot", "p_hat_dot"):
        assert "tau" not in [g for g, _ in m.FUNCTIONS[law][0]]
    _, free, _ = _controller(paper, "python", torque_limit=(1e-6, 1e-6))
    _, gated, _ = _controller(paper, "python", torque_limit=(1e-6, 1e-6), anti_windup=True)
    _, plain, _ = _controller(paper, "python")
    q, nu, u = rng.normal(size=5) * 0.1, rng.normal(size=2), np.array([0.4, 0.1, 0.0, 0.0])
    x_before = gated.x_c.copy()
    for c in (free, gated, plain):
        c.step(0.0, q, nu, lambda t: u)
    assert gated.saturated.all() and gated.frozen
    np.testing.assert_array_equal(gated.x_c[3:], x_before[3:])
    assert not np.array_equal(gated.x_c[:3], x_before[:3])
    np.testing.assert_array_equal(free.x_c, plain.x_c)  # without the gate saturation changes nothing in the laws
    np.testing.assert_array_equal(np.abs(free.tau_cmd) > 1e-6, free.saturated)


def test_leakage_and_bounds(paper, rng):
    m = load("diffdrive", "python")
    x0 = paper.x0()
    sigma = 0.7
    q, nu, u = rng.normal(size=5) * 0.1, rng.normal(size=2), np.array([0.4, 0.1, 0.0, 0.0])
    plain = DigitalController(m, paper.design(), x0[7:], ControlSettings(100.0))
    plain.x_c[3:] += 0.5  # away from the initial estimates, so leakage acts
    leaky = DigitalController(m, paper.design(), x0[7:], ControlSettings(100.0),
                              RobustSettings(leakage=(sigma,) * 9))
    leaky.x_c = plain.x_c.copy()
    x = plain.x_c.copy()
    plain.step(0.0, q, nu, lambda t: u)
    leaky.step(0.0, q, nu, lambda t: u)
    np.testing.assert_allclose(leaky.x_c[3:], plain.x_c[3:] - 0.01 * sigma * (x[3:] - x0[10:]), rtol=1e-12)
    boxed = DigitalController(m, paper.design(), x0[7:], ControlSettings(100.0),
                              RobustSettings(bounds={"p1_hat": (0.03, 0.0380)}))
    for _ in range(5):
        boxed.step(0.0, q, nu * 50, lambda t: u)
    assert 0.03 <= boxed.x_c[m.STATE_NAMES.index("p1_hat") - 7] <= 0.038


@pytest.mark.parametrize(("table", "section", "message"), [
    ({}, "control", "missing key 'control.rate'"),
    ({"rate": -1}, "control", "key 'control.rate' must be positive"),
    ({"rate": 100, "torque_limit": [1, 2, 3]}, "control", "must be one number or 2 (tau_r, tau_l), got 3"),
    ({"rate": 100, "integrator": "rk45"}, "control", "key 'control.integrator' must be one of euler, rk4"),
    ({"rate": 100, "compensate": True}, "control", "needs a delay"),
    ({"rate": 100, "anti_windup": True}, "control", "needs a torque limit"),
    ({"rate": 100, "dealy": 0.1}, "control", "unknown key 'control.dealy' (did you mean 'delay'?)"),
    ({"encoder_counts": 0.5}, "sensors", "key 'sensors.encoder_counts' must be an integer"),
    ({"noise": {"z": 1.0}}, "sensors", "unknown key 'sensors.noise.z'"),
    ({"noise": {"x": -1.0}}, "sensors", "must not be negative"),
    ({"encoders": ["wheel"]}, "sensors", "'wheel' is not a coordinate"),
    ({"seed": -2}, "sensors", "key 'sensors.seed' must be a non-negative integer"),
    ({"leakage": {"q_hat": 1.0}}, "adaptation", "unknown key 'adaptation.leakage.q_hat'"),
    ({"bounds": {"p1_hat": [1.0, 0.0]}}, "adaptation", "needs lo < hi"),
    ({"dead_zone": -1.0}, "adaptation", "key 'adaptation.dead_zone' must not be negative"),
    # contradictions that ran silently (a hostile tester): each names what would be ignored
    ({"rate": 100, "q_dot": "estimated", "q_dot_filter": 0.05}, "control", "it would be ignored: remove one"),
    ({"encoders": ["theta_r"]}, "sensors", "key 'sensors.encoders' needs sensors.encoder_counts"),
    ({"rate_filter": 0.05}, "sensors", "key 'sensors.rate_filter' filters the encoders' differenced rates"),
    ({"encoder_counts": 4096, "encoders": ["theta_r", "theta_r"]}, "sensors", "names theta_r twice"),
    ({"encoder_counts": 4096, "encoders": ["x"]}, "sensors", "'x' is in m, not an angle"),
    ({"encoder_counts": 1e300}, "sensors", "key 'sensors.encoder_counts' must be at most"),
])
def test_bad_tables_are_one_line_errors(table, section, message):
    m = load("diffdrive", "python")
    parse = {"control": control_settings, "sensors": sensor_settings, "adaptation": robust_settings}[section]
    with pytest.raises(ScenarioError, match=None) as exc:
        parse(table, m, "scenario t.toml")
    assert message in str(exc.value) and "\n" not in str(exc.value) and str(exc.value).startswith("scenario t.toml")


def test_bad_plant_tables(paper):
    with pytest.raises(ScenarioError, match=r"key 'plant\.kind' must be one of model, mujoco"):
        make_plant("diffdrive", {"kind": "gazebo"}, backend="python", base_dir=Path("."), physical=paper.robot_params)
    with pytest.raises(ScenarioError, match=r"unknown key 'plant.timstep' \(did you mean 'timestep'"):
        make_plant("diffdrive", {"timstep": 1e-3}, backend="python", base_dir=Path("."), physical=paper.robot_params)


def _domain_sample(mod, rng) -> np.ndarray:
    """Physical parameters drawn inside the declared domains (0.01 .. 10 for a sign, uniform in an interval)."""
    out = []
    for n in mod.PHYSICAL_NAMES:
        rule = mod.DOMAINS.get(n)
        if rule in ("positive", "nonnegative"):
            out.append(10 ** rng.uniform(-2, 1))
        elif isinstance(rule, str) and rule.startswith("["):
            out.append(rng.uniform(*interval(rule)))
        else:
            out.append(rng.uniform(-10, 10))
    return np.array(out)


@pytest.mark.parametrize("module", ["diffdrive", "diffdrive_kanayama", "diffdrive_offset", "tractor_trailer", "cart_fukao",
                                    "unicycle"])
def test_estimate_signs_hold_at_parameters_drawn_in_the_domains(module, rng):
    """ESTIMATE_SIGNS (derived from the domains by sympy's assumptions) against a, theta, p evaluated at
    500 parameter vectors drawn inside the declared domains; a sign that is declared must always hold."""
    mod = load(module, "python")
    assert mod.ESTIMATE_SIGNS, module
    names = list(mod.ESTIMATE_NAMES)
    for _ in range(500):
        phys = _domain_sample(mod, rng)
        truth = np.concatenate([np.asarray(mod.a_true(phys)).ravel() if mod.A_NAMES else np.zeros(0),
                                np.asarray(mod.theta_true(phys)).ravel(), np.asarray(mod.p_true(phys)).ravel()])
        for name, sign in mod.ESTIMATE_SIGNS.items():
            v = truth[names.index(name)]
            assert {"positive": v > 0, "nonnegative": v >= 0, "negative": v < 0, "nonpositive": v <= 0}[sign], \
                (name, sign, v)


def test_domain_bounds_project_an_estimate_onto_the_side_its_domains_imply(paper):
    """fukao2000 with p3_hat started at -0.05 (p3 = m_c d / 2 >= 0 for the declared domains): with
    domain_bounds the first sample puts it at 0 and it never goes below; without, it stays negative."""
    import nhcodegen
    from nhcodegen.runtime.simulation.scenario_files import read_toml
    from nhcodegen.runtime.simulation.scenario_schema import from_dict

    data, path = read_toml("fukao2000")
    runs = {}
    for on in (False, True):
        d = {**data, "t_end": 1.0, "initial": {**data["initial"], "p3_hat": -0.05},
             "control": {"rate": 100.0}, "adaptation": {"domain_bounds": on}}
        runs[on] = nhcodegen.simulate(from_dict(d, src=path.name, base=path.parent), backend="c")
    assert runs[True].metrics["robust_adaptation"]["bounds"]["p3_hat"] == [0.0, None]
    assert runs[True].metrics["robust_adaptation"]["bounds"]["p1_hat"] == [0.0, None]
    assert "p2_hat" not in runs[True].metrics["robust_adaptation"]["bounds"]  # p2's sign is not implied
    p3_on, p3_off = runs[True].state("p3_hat"), runs[False].state("p3_hat")
    assert p3_on[0] == -0.05 and np.all(p3_on[1:] >= 0.0)
    assert np.all(p3_off[: len(p3_off) // 2] < 0)


def test_a_box_given_by_hand_must_hold_the_estimates_start():
    """[adaptation] bounds = { p1_hat = [lo, hi] } with p1_hat starting outside: refused, naming both (the
    projection would move the estimate at the first sample); inside, accepted (domain_bounds' half-lines
    still correct a sign: test_domain_bounds_project_an_estimate_onto_the_side_its_domains_imply)."""
    from nhcodegen.runtime.simulation.scenario_files import read_toml
    from nhcodegen.runtime.simulation.scenario_schema import from_dict

    data, path = read_toml("fukao2000")
    p1 = data["initial"]["p1_hat"]
    for box, ok in (([p1 + 0.01, 0.5], False), ([p1 - 0.01, 0.5], True)):
        d = {**data, "control": {"rate": 100.0}, "adaptation": {"bounds": {"p1_hat": box}}}
        if ok:
            from_dict(d, src=path.name, base=path.parent)
            continue
        with pytest.raises(ScenarioError, match=rf"key 'initial.p1_hat' = {p1:g} is outside its \[adaptation\] "
                                                rf"bounds \[{box[0]:g}, 0.5\]"):
            from_dict(d, src=path.name, base=path.parent)


@pytest.mark.parametrize("value, message", [
    ("yes", "key 'adaptation.domain_bounds' must be true or false"),
])
def test_bad_domain_bounds(value, message):
    mod = load("diffdrive", "python")
    with pytest.raises(ScenarioError, match=message):
        robust_settings({"domain_bounds": value}, mod, "scenario x")


def test_a_box_that_leaves_out_the_true_value_is_said():
    """[adaptation] bounds = { p1_hat = [lo, hi] } below fukao2000's true p1 = 0.3795: accepted (the start is
    inside) with one warning naming the estimate, the box and the true value; a box holding it is quiet."""
    import warnings

    from nhcodegen.runtime.simulation.scenario_files import read_toml
    from nhcodegen.runtime.simulation.scenario_schema import from_dict

    data, path = read_toml("fukao2000")
    p1 = data["initial"]["p1_hat"]
    assert p1 < 0.3
    d = {**data, "control": {"rate": 100.0}, "adaptation": {"bounds": {"p1_hat": [p1 - 0.01, 0.3]}}}
    with pytest.warns(UserWarning, match=r"the \[adaptation\] bounds of p1_hat, \[.*, 0.3\], leave out its true value "
                                         r"0.3795"):
        from_dict(d, src=path.name, base=path.parent)
    d["adaptation"] = {"bounds": {"p1_hat": [p1 - 0.01, 0.5]}}
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        from_dict(d, src=path.name, base=path.parent)
