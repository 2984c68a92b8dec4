"""Sampled-data runs of the paper's scenario through the public path (scenario tables -> simulate), on
both backends, against what issues 19 and 24 measured and ask: the continuous run as the rate grows,
a 1 N m limit bounded with anti-windup and winding up without, 20 ms at 100 Hz holding with the delay
predictor and diverging without (on a robot whose true parameters are not the description's nominal
ones, which the predictor uses), the q_dot of differences differing from the true-parameter q_dot and
tracking, 4096-count encoders with a 3 N m limit, and noise with delay held by the robust settings."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

import nhcodegen
from nhcodegen.cli import main
from nhcodegen.errors import ScenarioError, SimulationError
from nhcodegen.runtime.sampled.digital_controller import DigitalController
from nhcodegen.runtime.simulation.budget import Budget
from nhcodegen.runtime.simulation.scenario_files import read_toml
from nhcodegen.runtime.simulation.scenario_schema import from_dict

BACKENDS = ("python", "c")
PERTURBED = {"m_c": 36.0, "I_c": 18.75, "d": 0.24}  # true robot != the description's nominal values


def paper(t_end: float | None = None, robot_params: dict | None = None, **tables):
    data, path = read_toml("fukao2000")
    data = dict(data)
    if t_end is not None:
        data["t_end"] = t_end
    if robot_params:
        data["robot_params"] = {**data["robot_params"], **robot_params}
    for key, table in tables.items():
        data[key] = {**data.get(key, {}), **table}
    return from_dict(data, src=path.name, base=path.parent)


def final(res) -> np.ndarray:
    return np.array(list(res.metrics["final"].values()))


def test_without_a_control_table_nothing_changes():
    res = nhcodegen.simulate(paper(t_end=2.0), backend="c")
    assert "plant" not in res.metrics and res.signals == {}


@pytest.mark.parametrize("backend", BACKENDS)
def test_converges_to_the_continuous_run_as_the_rate_grows(backend):
    """|x_sampled - x_continuous| at t = 8 s shrinks like the period (Euler and a held torque: first order)."""
    cont = nhcodegen.simulate(paper(t_end=8.0), backend="c", sample=0.01)
    gaps = []
    for rate in (50.0, 100.0, 200.0):
        res = nhcodegen.simulate(paper(t_end=8.0, control={"rate": rate}), backend=backend)
        assert res.metrics["plant"] == "model" and res.metrics["completed"]
        gaps.append(np.abs(res.states[-1] - cont.states[-1]).max())
    assert gaps[0] > 1.6 * gaps[1] > 2.56 * gaps[2], gaps
    assert gaps[2] < 0.02


@pytest.mark.parametrize("backend", BACKENDS)
def test_one_newton_metre_winds_up_without_anti_windup_and_holds_with_it(backend):
    """Issue 24: a 1 N m limit binds from the S-curve; the laws wind up (|p_hat| to 1e5) without the gate;
    with it the estimates stay bounded and the robot is back on the path at the end."""
    off = nhcodegen.simulate(paper(control={"rate": 100.0, "torque_limit": 1.0}), backend=backend)
    on = nhcodegen.simulate(paper(control={"rate": 100.0, "torque_limit": 1.0, "anti_windup": True}), backend=backend)
    assert max(off.metrics["estimates_max_abs"].values()) > 1e3
    assert np.abs(final(off)).max() > 0.3
    assert max(on.metrics["estimates_max_abs"].values()) < 20
    assert np.abs(final(on)).max() < 0.02
    for res in (off, on):
        assert all(0.1 < f < 0.9 for f in res.metrics["saturation"].values()), res.metrics["saturation"]
        assert np.abs(res.outputs[:, res.output_names.index("tau_r")]).max() <= 1.0


@pytest.mark.parametrize("backend", BACKENDS)
def test_20_ms_at_100_hz_holds_with_the_predictor_and_diverges_without(backend):
    base = {"rate": 100.0, "delay": 0.02}
    without = nhcodegen.simulate(paper(robot_params=PERTURBED, control=base), backend=backend)
    assert without.metrics["diverged"] and "at t = 2" in without.metrics["diverged"]
    assert not without.metrics["completed"] and without.t[-1] < 35
    held = nhcodegen.simulate(paper(robot_params=PERTURBED, control={**base, "compensate": True}), backend=backend)
    assert held.metrics["completed"] and held.metrics["diverged"] is None
    assert np.abs(final(held)).max() < 0.01


@pytest.mark.parametrize("integrator", ["euler", "rk4"])
@pytest.mark.parametrize("backend", BACKENDS)
def test_the_predictors_errors_are_taken_against_the_uncompensated_runs_reference(backend, integrator):
    """With compensate, q_r runs a delay ahead and the reported q_r(t) is integrated apart: by the
    controller's scheme (one step of its integrator per period), so that a vanishing delay reports the uncompensated
    run's errors (it reported e1 4.9e-3 against 2.6e-3 when that q_r was integrated at 1 ms)."""
    base = {"rate": 100.0, "integrator": integrator}
    plain = nhcodegen.simulate(paper(control=base), backend=backend)
    tiny = nhcodegen.simulate(paper(control={**base, "delay": 1e-13, "compensate": True}), backend=backend)
    np.testing.assert_allclose(final(tiny), final(plain), rtol=1e-9, atol=1e-12)
    i = plain.state_names.index("x_r")
    np.testing.assert_allclose(tiny.states[:, i], plain.states[:, i], rtol=1e-12)


def test_a_delay_as_long_as_the_run_is_refused():
    """No torque would reach the plant (and the predictor would integrate the whole delay every period)."""
    with pytest.raises(ScenarioError, match=r"control.delay \(2 s\) is not shorter than the run \(t_end = 2 s\): no "
                                            r"torque the controller sends would act on the plant"):
        nhcodegen.simulate(paper(t_end=2.0, control={"rate": 100.0, "delay": 2.0, "compensate": True}), backend="c")


def test_a_sampled_run_lasts_its_t_end_whatever_the_output_interval():
    """One sample per control period: t_end is not rounded down to --sample's grid. 1.02 s at 100 Hz runs
    1.02 s with sample 0.04 s; 1.015 s is not a whole number of periods and is refused, naming it."""
    res = nhcodegen.simulate(paper(t_end=1.02, control={"rate": 100.0}), backend="c", sample=0.04)
    assert res.t[-1] == pytest.approx(1.02) and res.t.size == 103
    with pytest.raises(ScenarioError, match=r"t_end \(1.015 s\) must be a whole number of control periods"):
        nhcodegen.simulate(paper(t_end=1.015, control={"rate": 100.0}), backend="c")


def test_the_wall_time_budget_stops_a_sampled_run():
    """Budget(max_wall_s=...) bounds the sampled-data loop too: a SimulationError naming the time reached."""
    slow = paper(t_end=20.0, control={"rate": 100.0, "delay": 0.5, "compensate": True})  # the predictor: seconds
    with pytest.raises(SimulationError, match=r"the run used its wall-time budget of 0.2 s at t = \d"):
        nhcodegen.simulate(slow, backend="python", budget=Budget(max_wall_s=0.2))


def test_differences_differ_from_the_true_kinematics_and_track(monkeypatch):
    """q_dot by differences of the measurement against q_dot = S(q, true physical) nu (what the fused loop
    uses): different runs, both tracking."""
    sc = paper(control={"rate": 100.0})
    measured = nhcodegen.simulate(sc, backend="c")
    m = nhcodegen.load("diffdrive", "c")
    phys = np.array([sc.robot_params[n] for n in m.PHYSICAL_NAMES])

    def true_q_dot(self, q, nu, theta_hat):
        return np.asarray(m.S(q, phys)).reshape(len(q), -1) @ nu

    monkeypatch.setattr(DigitalController, "measured_q_dot", true_q_dot)
    oracle = nhcodegen.simulate(sc, backend="c")
    assert np.abs(measured.states - oracle.states).max() > 1e-6
    for res in (measured, oracle):
        assert np.abs(final(res)).max() < 5e-3


def test_encoders_and_a_3_newton_metre_limit_track_like_the_continuous_run():
    """Issue 19's MuJoCo criterion on the model plant: 100 Hz, 3 N m, 4096 counts; final errors within an
    order of magnitude of the continuous run's."""
    cont = nhcodegen.simulate(paper(), backend="c")
    res = nhcodegen.simulate(paper(control={"rate": 100.0, "torque_limit": 3.0}, sensors={"encoder_counts": 4096}),
                             backend="c")
    for k, v in cont.metrics["final"].items():
        assert abs(res.metrics["final"][k]) < 10 * abs(v) + 1e-6, (k, res.metrics["final"][k], v)


def test_noise_and_delay_for_120_s_stay_below_5_cm_with_robust_settings(tmp_path):
    """50 Hz, 20 ms, 1 mm / 1 mrad pose noise, 120 s (the shipped fukao2000_noisy)."""
    res = nhcodegen.simulate("fukao2000_noisy", backend="c")
    assert res.metrics["completed"]
    assert np.abs(final(res)).max() < 0.05
    assert max(res.metrics["estimates_max_abs"].values()) < 20


def test_the_cli_writes_the_new_signals_and_figures(tmp_path):
    sc_path = tmp_path / "s.toml"
    text = (_toml_of("fukao2000") + '\n[control]\nrate = 100.0\ntorque_limit = 1.0\nanti_windup = true\n'
            '\n[sensors]\nencoder_counts = 1024\nnoise = { x = 1e-4 }\n')
    sc_path.write_text(text.replace("t_end = 60.0", "t_end = 30.0"))
    assert main(["simulate", str(sc_path), "--backend", "c", "--out", str(tmp_path / "out")]) == 0
    m = json.loads((tmp_path / "out" / "metrics.json").read_text())
    assert m["plant"] == "model" and set(m["saturation"]) == {"tau_r", "tau_l"}
    assert m["saturation"]["tau_r"] > 0.05 and m["sensors"]["encoder_counts"] == 1024
    figs = {p.name for p in (tmp_path / "out").glob("*.png")}
    assert {"saturation.png", "measured_x.png", "measured_theta_r.png"} <= figs, figs


def _toml_of(name: str) -> str:
    from nhcodegen.runtime.simulation.scenario_files import shipped_scenarios

    return shipped_scenarios()[name].read_text()


def test_a_diverged_run_is_written_and_exits_1(tmp_path, capsys):
    """A sampled run that blows up (20 ms at 100 Hz without the predictor, the perturbed robot) keeps what it
    ran, and the command says so on stderr with exit status 1, so that a script does not take it for a success."""
    sc_path = tmp_path / "s.toml"
    text = _toml_of("fukao2000").replace("t_end = 60.0", "t_end = 40.0")
    for line in ("d = 0.3 ", "m_c = 30.0 ", "I_c = 15.625 "):
        key = line.split()[0]
        assert line in text
        text = text.replace(line, f"{key} = {PERTURBED[key]!r} ", 1)
    sc_path.write_text(text + "\n[control]\nrate = 100.0\ndelay = 0.02\n")
    assert main(["simulate", str(sc_path), "--backend", "c", "--no-figures", "--out", str(tmp_path / "out")]) == 1
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("nhcodegen: error: scenario s.toml: ") and "at t = 2" in err[0], err
    m = json.loads((tmp_path / "out" / "metrics.json").read_text())
    assert m["diverged"] and not m["completed"]
    assert (tmp_path / "out" / "trajectory.csv").stat().st_size > 0


@pytest.mark.parametrize(("delay", "k_d_holds", "k_d_fails"), [(0.0, 68.0, 76.0), (0.01, 35.0, 40.0)])
def test_the_velocity_loop_check_draws_the_line_where_the_run_diverges(delay, k_d_holds, k_d_fails):
    """The check before a sampled run (runtime/sampled/stability.py): T M_bar^-1 k_d below 2 held, below 1 one
    period late. On the paper's robot at 100 Hz (lambda_min(M_bar) = 0.365) the line falls between k_d = 68
    (1.86) and 76 (2.08) without delay, between 35 (0.96) and 40 (1.09) with 10 ms: the first runs 5 s without
    a warning, the second gets one line naming the rate that would hold and diverges."""
    import warnings

    control = {"rate": 100.0, "delay": delay}
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        ok = nhcodegen.simulate(paper(t_end=5.0, gains={"k_d": k_d_holds}, control=control), backend="c")
    loop = ok.metrics["control"]["velocity_loop"]
    assert loop["holds"] and loop["delay_periods"] == (1 if delay else 0) and loop["with_estimates"]["holds"]
    assert 0.8 * loop["bound"] < loop["gain"] < loop["bound"] == pytest.approx(1.0 if delay else 2.0)
    assert ok.metrics["completed"] and np.abs(final(ok)).max() < 0.5
    with pytest.warns(UserWarning, match=r"at 100 Hz the torque law's velocity loop is unstable under the hold: its "
                                         r"gain T M_bar\^-1 B_bar dtau/dnu .* reaches [\d.]+ at the start, stable "
                                         r"below [\d.]+.*raise control.rate above [\d.]+ Hz"):
        bad = nhcodegen.simulate(paper(t_end=5.0, gains={"k_d": k_d_fails}, control=control), backend="c")
    loop = bad.metrics["control"]["velocity_loop"]
    assert not loop["holds"] and bad.metrics["diverged"]
    if not delay:
        assert loop["rate_needed"] == pytest.approx(k_d_fails / 0.365 / 2, rel=0.05)  # k_d / lambda_min(M_bar) / 2
    # the rate it names holds: 10 % above it the same run completes without a word
    faster = {**control, "rate": float(10 * math.ceil(1.1 * loop["rate_needed"] / 10))}
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        res = nhcodegen.simulate(paper(t_end=5.0, gains={"k_d": k_d_fails}, control=faster), backend="c")
    assert res.metrics["completed"] and res.metrics["control"]["velocity_loop"]["holds"]


def test_the_velocity_loop_check_models_a_late_torque_as_the_loop_applies_it():
    """A torque reaches the plant exactly `delay` after its sample (runtime/sampled/loop.py): 5 ms at 100 Hz
    is half a period, whose bound stays 2 (the whole-period count would say 1 and warn), and the run at
    T M_bar^-1 k_d = 1.92 completes; where the delay alone is too long for the gain (lambda D >= pi / 2) no
    rate mends it, and the warning says so instead of naming one."""
    import warnings

    with warnings.catch_warnings():
        warnings.simplefilter("error")
        half = nhcodegen.simulate(paper(t_end=5.0, gains={"k_d": 70.0}, control={"rate": 100.0, "delay": 0.005}),
                                  backend="c")
    loop = half.metrics["control"]["velocity_loop"]
    assert loop["holds"] and loop["delay_periods"] == pytest.approx(0.5) and loop["bound"] == pytest.approx(2.0)
    assert 1.9 < loop["gain"] < 2.0 and half.metrics["completed"]
    with pytest.warns(UserWarning, match=r"stable below 1 with the torque 1 period late; no rate mends it with this "
                                         r"delay: shorten the delay \(or set control.compensate\), or lower k_d"):
        late = nhcodegen.simulate(paper(t_end=5.0, gains={"k_d": 76.0}, control={"rate": 100.0, "delay": 0.01}),
                                  backend="c")
    assert late.metrics["control"]["velocity_loop"]["rate_needed"] is None and late.metrics["diverged"]


def test_the_stability_condition_itself():
    """holds(): the real bounds 2, 1 and 2 sin(pi / 10) for 0, 1 and 2 whole periods of delay, 2 for half a
    period; an eigenvalue that is zero (an input acting on fewer directions than nu has) neither fails nor
    passes the check; a complex pair is stable while |1 + T lam| < 1."""
    from nhcodegen.runtime.sampled.stability import _real_bound, holds

    T = 0.01
    for delay, bound in ((0.0, 2.0), (0.005, 2.0), (0.01, 1.0), (0.02, 2 * math.sin(math.pi / 10))):
        assert _real_bound(T, delay) == pytest.approx(bound, rel=1e-9), delay
        assert holds(np.array([0.99 * bound / T]), T, delay) and not holds(np.array([1.01 * bound / T]), T, delay)
    assert holds(np.array([0.0, 150.0]), T, 0.0)  # the zero eigenvalue is neutral
    assert not holds(np.array([0.0, 250.0]), T, 0.0)
    lam = np.array([50 + 60j, 50 - 60j])  # |1 - T lam|^2 = 0.25 + 0.36 < 1
    assert holds(lam, T, 0.0) and not holds(2.0 * lam, T, 0.0)  # 0 + 1.44 > 1
    assert not holds(np.array([np.nan]), T, 0.0)


def test_a_violent_start_is_caught_with_the_update_laws():
    """curved_circle's start (the curved law, p_hat moving at 2e4 per s at t = 0) passes the velocity loop's
    check at 1 kHz but not the second one, the velocity loop with the update laws under the controller's
    Euler step: the warning names the lightly damped mode and the rate it needs, and the run diverges within
    13 ms."""
    data, path = read_toml("curved_circle")
    data = {**data, "t_end": 0.05, "control": {"rate": 1000.0}}
    with pytest.warns(UserWarning, match=r"at 1000 Hz the held torque and the controller's Euler step cannot follow "
                                         r"the start: the velocity loop with the update laws has a mode at [\d.]+ "
                                         r"rad/s damped at [\d.]+/s, stable under the hold above [\d.e+]+ Hz"):
        res = nhcodegen.simulate(from_dict(data, src=path.name, base=path.parent), backend="c")
    loop = res.metrics["control"]["velocity_loop"]
    assert loop["holds"] and loop["with_estimates"]["holds"] is False
    assert loop["with_estimates"]["rate_needed"] > 2e4 and res.metrics["diverged"]
    re, im = loop["with_estimates"]["mode"]
    assert re < 0 and abs(im) > 100 * -re  # lightly damped


def test_the_velocity_loop_check_holds_for_every_shipped_sampled_scenario():
    """No shipped sampled-data scenario starts with an unstable velocity loop (a warning would be an error here)."""
    import warnings

    from nhcodegen.runtime.simulation.scenario_files import shipped_scenarios

    names = [n for n, p in shipped_scenarios().items() if "[control]" in p.read_text()]
    assert "fukao2000_mujoco" in names
    for name in names:
        with warnings.catch_warnings():
            warnings.simplefilter("error")
            res = nhcodegen.simulate(name, backend="c", t_end=1.0)
        assert res.metrics["control"]["velocity_loop"]["holds"], name
