"""`nhcodegen identify` (issue 20): p of eq. (8) from a log, by least squares on the regressor.

The logs are written here by integrating the generated plant (plant_rhs, RK4 with the torque held from
each sample to the next) under multi-sine torques; the recovered p is compared with p_true of the
physical parameters (eq. 8), an independent path from the regressor the fit uses."""

import csv
import json
import os
import subprocess
import sys

import numpy as np
import pytest

from nhcodegen.cli import main
from nhcodegen.errors import NhcodegenError
from nhcodegen.runtime.identification import identify, read_log
from nhcodegen.runtime.loader import load

DT, T_END = 0.004, 40.0


def multisine(t, amplitude=0.3):
    return np.column_stack([
        amplitude * (np.sin(2 * np.pi * 0.13 * t) + 0.6 * np.sin(2 * np.pi * 0.71 * t + 1) + 0.3 * np.sin(2 * np.pi * 1.9 * t)),
        amplitude * (np.sin(2 * np.pi * 0.17 * t + 2) + 0.6 * np.sin(2 * np.pi * 0.53 * t) + 0.3 * np.sin(2 * np.pi * 2.3 * t + .5)),  # noqa: E501
    ])


def plant_log(m, torque, x0=None):
    phys = np.array([m.PHYSICAL_DEFAULTS[n] for n in m.PHYSICAL_NAMES])
    n = round(T_END / DT)
    t = np.arange(n + 1) * DT
    U = torque(t)
    x = np.zeros(len(m.PLANT_STATE_NAMES)) if x0 is None else np.asarray(x0, dtype=float)
    X = [x]
    h = DT / 2

    def f(x, u):
        return np.asarray(m.plant_rhs(x, u, phys), float).ravel()

    for k in range(n):
        for _ in range(2):
            k1 = f(x, U[k])
            k2 = f(x + h / 2 * k1, U[k])
            k3 = f(x + h / 2 * k2, U[k])
            k4 = f(x + h * k3, U[k])
            x = x + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
        X.append(x)
    X = np.array(X)
    log = {"t": t, **{s: X[:, i] for i, s in enumerate(m.PLANT_STATE_NAMES)},
           **{s: U[:, i] for i, s in enumerate(m.TAU_NAMES)}}
    return log, np.asarray(m.p_true(phys), float).ravel()


@pytest.fixture(scope="module")
def diffdrive_log():
    m = load("diffdrive", "python")
    return m, *plant_log(m, multisine)


def _values(fit):
    return np.array([v["value"] for v in fit["result"]["p"].values()])


def test_noise_free_log_recovers_p(diffdrive_log):
    m, log, p_true = diffdrive_log
    fit = identify(m, log)
    assert np.max(np.abs(_values(fit) / p_true - 1)) < 1e-6
    r = fit["result"]
    assert r["rank"] == 3 and r["samples"] == len(log["t"]) - 1 and fit["warnings"] == []


def test_encoder_log_within_five_percent(diffdrive_log):
    """4096-count wheel encoders, the rates nu from differenced angles, a 5 Hz zero-phase low-pass."""
    m, log, p_true = diffdrive_log
    count = 2 * np.pi / 4096
    enc = dict(log)
    for th, nu in (("theta_r", "nu1"), ("theta_l", "nu2")):
        enc[th] = np.round(log[th] / count) * count
        enc[nu] = np.gradient(enc[th], log["t"])
    raw = identify(m, enc)  # the same log without the filter: noticeably worse
    fit = identify(m, enc, cutoff=5.0)
    err = np.max(np.abs(_values(fit) / p_true - 1))
    assert err < 0.05
    assert np.max(np.abs(_values(raw) / p_true - 1)) > err


def test_a_log_that_does_not_turn_names_what_cannot_be_told_apart():
    """Equal torques on both wheels: the robot drives straight, the turning entries are not excited."""
    m = load("diffdrive", "python")
    log, _ = plant_log(m, lambda t: np.column_stack([0.3 * np.sin(2 * np.pi * 0.2 * t)] * 2))
    fit = identify(m, log)
    assert len(fit["warnings"]) == 1 and "cannot be told apart" in fit["warnings"][0]
    assert "p3" in fit["warnings"][0] and "\n" not in fit["warnings"][0]


def test_a_steady_circle_determines_p3_and_leaves_p1_p2_undetermined(tmp_path, capsys):
    """On a steady circle nu is constant: M_bar's entries p1, p2 multiply nu_dot = 0 and only p3 (the
    Coriolis entry) is seen. p3 keeps its value and std; p1 and p2 are written as null (not a value
    p_from could start from), and a scenario that takes p_from must then give p1_hat and p2_hat."""
    m = load("diffdrive", "python")
    phys = np.array([m.PHYSICAL_DEFAULTS[n] for n in m.PHYSICAL_NAMES])
    x0 = np.array([0.0, 0.0, 0.0, 0.0, 0.0, 3.0, 2.0])

    def nu_dot(tau):
        return np.asarray(m.plant_rhs(x0, tau, phys), float).ravel()[5:]

    free = nu_dot(np.zeros(2))  # nu_dot is affine in tau: the torques that hold nu constant
    tau = np.linalg.solve(np.column_stack([nu_dot(e) - free for e in np.eye(2)]), -free)
    log, p_true = plant_log(m, lambda t: np.tile(tau, (len(t), 1)), x0)
    assert np.ptp(log["nu1"]) < 1e-9 and np.ptp(log["phi"]) > 1.0  # a steady circle
    _write(tmp_path / "circle.csv", log)
    assert main(["identify", "diffdrive", str(tmp_path / "circle.csv"), "--out", str(tmp_path / "id"),
                 "--no-figures"]) == 0
    out, err = capsys.readouterr()
    assert "p1, p2 cannot be told apart" in err and "p1 = (not identifiable" in out and "p3 = 0.135" in out
    d = json.loads((tmp_path / "id" / "identified.json").read_text())
    assert d["rank"] == 1 and d["p"]["p1"] == d["p"]["p2"] == {"value": None, "std": None}
    assert abs(d["p"]["p3"]["value"] / p_true[2] - 1) < 1e-4 and 0 < d["p"]["p3"]["std"] < 1e-3
    import tomllib

    from nhcodegen.errors import ScenarioError
    from nhcodegen.runtime.simulation.scenario_files import shipped_scenarios
    from nhcodegen.runtime.simulation.scenario_schema import from_dict

    data = tomllib.loads(shipped_scenarios()["fukao2000"].read_text())
    data["initial"] = {k: v for k, v in data["initial"].items() if not k.endswith("_hat") or not k.startswith("p")}
    data["initial"]["p_from"] = "id/identified.json"
    with pytest.raises(ScenarioError, match=r"leaves p1, p2 undetermined \(its log did not excite them\); set "
                                            r"initial.p1_hat, initial.p2_hat beside p_from"):
        from_dict({**data, "initial": dict(data["initial"])}, "t", tmp_path)
    sc = from_dict({**data, "initial": {**data["initial"], "p1_hat": 0.3, "p2_hat": 0.01}}, "t", tmp_path)
    assert [sc.initial[f"p{j}_hat"] for j in (1, 2, 3)] == [0.3, 0.01, d["p"]["p3"]["value"]]


def test_a_log_shorter_than_p_leaves_entries_undetermined():
    """Three samples of the tractor-trailer: 2 intervals x 2 rows, fewer than its 7 entries of p, so at
    least 3 of them are undetermined (the directions past the rows' span are looked at too)."""
    m = load("tractor_trailer", "python")
    log, _ = plant_log(m, multisine)
    short = {k: v[:3] for k, v in log.items()}
    r = identify(m, short)["result"]
    undetermined = [n for n, v in r["p"].items() if v["value"] is None]
    assert r["rank"] <= 4 and len(undetermined) >= len(m.P_NAMES) - r["rank"]
    assert all(v["std"] is None for v in r["p"].values() if v["value"] is None)


def test_a_log_that_excites_nothing_writes_strict_json(tmp_path, capsys):
    """No torque, no motion: rank 0; identified.json has null (not Infinity) for the stds and the
    condition number, and the command still ends with its one warning."""
    m = load("diffdrive", "python")
    log, _ = plant_log(m, lambda t: np.zeros((len(t), 2)))
    _write(tmp_path / "zero.csv", log)
    assert main(["identify", "diffdrive", str(tmp_path / "zero.csv"), "--out", str(tmp_path / "id"),
                 "--no-figures"]) == 0
    assert "cannot be told apart" in capsys.readouterr().err

    def no_constants(name):
        raise AssertionError(f"{name} in identified.json")

    d = json.loads((tmp_path / "id" / "identified.json").read_text(), parse_constant=no_constants)
    assert d["rank"] == 0 and d["condition_number"] is None
    assert all(v["std"] is None for v in d["p"].values())


def _write(path, log):
    keys = list(log)
    with path.open("w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(keys)
        for row in zip(*(log[k] for k in keys), strict=True):
            w.writerow([repr(float(v)) for v in row])


def test_cli_writes_identified_json_and_figure(tmp_path, diffdrive_log):
    _m, log, p_true = diffdrive_log
    _write(tmp_path / "log.csv", log)
    proc = subprocess.run([sys.executable, "-m", "nhcodegen.cli", "identify", "diffdrive", "log.csv", "--out", "id"],
                          capture_output=True, text=True, cwd=tmp_path, env=dict(os.environ))
    assert proc.returncode == 0, proc.stderr
    d = json.loads((tmp_path / "id" / "identified.json").read_text())
    assert set(d) >= {"p", "rank", "condition_number", "samples"} and set(d["p"]) == {"p1", "p2", "p3"}
    assert all(set(v) == {"value", "std"} for v in d["p"].values())
    assert abs(d["p"]["p1"]["value"] / p_true[0] - 1) < 1e-6
    assert (tmp_path / "id" / "identified.png").stat().st_size > 1000


def test_bad_logs_get_one_line_errors(tmp_path):
    (tmp_path / "a.csv").write_text("t,x\n0,1\n1,2\n2,3\n3,4\n")
    with pytest.raises(NhcodegenError, match="missing column"):
        read_log(tmp_path / "a.csv", ["x", "y"])
    (tmp_path / "b.csv").write_text("t,x\n0,1\n1,nan\n2,3\n3,4\n")
    with pytest.raises(NhcodegenError, match="non-finite"):
        read_log(tmp_path / "b.csv", ["x"])
    proc = subprocess.run([sys.executable, "-m", "nhcodegen.cli", "identify", "diffdrive", "a.csv"],
                          capture_output=True, text=True, cwd=tmp_path)
    assert proc.returncode == 2 and proc.stderr.count("\n") == 1 and "missing column" in proc.stderr


def test_p_from_starts_p_hat_at_the_identified_values(tmp_path):
    import tomllib

    from nhcodegen.errors import ScenarioError
    from nhcodegen.runtime.simulation.scenario_files import shipped_scenarios
    from nhcodegen.runtime.simulation.scenario_schema import from_dict

    ident = {"p": {"p1": {"value": 0.4, "std": 0.0}, "p2": {"value": -0.02, "std": 0.0}, "p3": {"value": 0.13, "std": 0.0}}}
    (tmp_path / "identified.json").write_text(json.dumps(ident))
    data = tomllib.loads(shipped_scenarios()["fukao2000"].read_text())
    data["initial"] = {k: v for k, v in data["initial"].items() if not k.endswith("_hat") or not k.startswith("p")}
    data["initial"]["p_from"] = "identified.json"
    sc = from_dict(data, "t", tmp_path)
    assert [sc.initial[f"p{j}_hat"] for j in (1, 2, 3)] == [0.4, -0.02, 0.13]
    ident["p"].pop("p3")
    (tmp_path / "identified.json").write_text(json.dumps(ident))
    with pytest.raises(ScenarioError, match="the module's p is p1, p2, p3"):
        from_dict(data, "t", tmp_path)


def test_design_excitation_writes_a_run_within_the_torque_limit_that_identifies_p(tmp_path):
    """--design-excitation: the best of the multi-sines tried (lowest cond(Y)) as a scenario; its run,
    simulated by `nhcodegen simulate`, stays within --tau-max and identifies p (torques sampled)."""
    import tomllib

    def cli(*a):
        return subprocess.run([sys.executable, "-m", "nhcodegen.cli", *a], capture_output=True, text=True, cwd=tmp_path)

    proc = cli("identify", "diffdrive", "--design-excitation", "--tau-max", "2", "--t-end", "20", "--candidates", "3",
               "--out", "exc")
    assert proc.returncode == 0, proc.stderr
    conds = [float(c) for c in proc.stdout.splitlines()[0].split("condition numbers ")[1].split(", ")]
    scenario = tomllib.loads((tmp_path / "exc" / "excitation.toml").read_text())
    assert f"condition number {min(conds):.3g}" in scenario["description"]
    assert scenario["reference"]["kind"] == "expression" and "sin(2 * pi" in scenario["reference"]["v_r"]
    assert "nhcodegen simulate exc/excitation.toml --sample 0.002" in proc.stdout.splitlines()[-1]
    proc = cli("simulate", "exc/excitation.toml", "--sample", "0.002", "--out", "run", "--no-figures")
    assert proc.returncode == 0, proc.stderr
    with (tmp_path / "run" / "trajectory.csv").open() as fh:
        rows = list(csv.DictReader(fh))
    t = np.array([float(r["t"]) for r in rows])
    tau = np.abs(np.array([[float(r[k]) for k in ("tau_r", "tau_l")] for r in rows])).max(axis=1)
    assert tau.max() <= 2.0
    # the reference is faded in from the robot's rest: the limit is used along the run, not by a catch-up
    # at the first instant (which left the rest of the run at a few % of it)
    from nhcodegen.runtime.simulation.scenario_schema import load_scenario

    assert np.all(np.asarray(load_scenario(tmp_path / "exc" / "excitation.toml").reference(0.0)) == 0.0)
    assert tau[t < 0.1].max() < 0.1 * tau.max()
    assert tau[t > 2.0].max() >= 0.8 * 2.0
    proc = cli("identify", "diffdrive", "run/trajectory.csv", "--torque", "sampled", "--out", "id", "--no-figures")
    assert proc.returncode == 0, proc.stderr
    d = json.loads((tmp_path / "id" / "identified.json").read_text())
    m = load("diffdrive", "python")
    p_true = np.ravel(m.p_true(np.array([m.PHYSICAL_DEFAULTS[n] for n in m.PHYSICAL_NAMES])))
    got = np.array([d["p"][n]["value"] for n in m.P_NAMES])
    assert np.max(np.abs(got / p_true - 1)) < 1e-3


def test_design_excitation_says_when_the_loop_is_too_stiff_for_its_step(tmp_path):
    """A closed loop that RK4 cannot follow at the design's step fails at every amplitude: the error
    quotes the failure and names --dt, instead of blaming the torque limit; a smaller --dt then works."""
    from nhcodegen.runtime.simulation.excitation import design_excitation

    with pytest.raises(NhcodegenError) as info:
        design_excitation("diffdrive", 2.0, t_end=20.0, candidates=1, dt=0.5)
    msg = str(info.value)
    assert msg.startswith("diffdrive: no candidate stays within --tau-max 2; 6 of the 6 runs at dt = 0.5 s failed")
    assert "give a smaller --dt" in msg and "the last with: the state became non-finite" in msg and "\n" not in msg
    scenario, scored = design_excitation("diffdrive", 2.0, t_end=4.0, candidates=1, dt=0.004)
    assert scenario["dt"] == 0.004 and len(scored) == 1 and scored[0].tau_peak <= 2.0


@pytest.mark.parametrize(("args", "message"), [
    (["--design-excitation", "--tau-max", "2", "--dt", "0"], "--dt 0: the designed run's step must be more than 0"),
    (["--design-excitation", "--tau-max", "2", "--t-end", "1", "--dt", "0.5"], "at most a tenth of --t-end (1 s)"),
    (["log.csv", "--dt", "0.01"], "--dt goes with --design-excitation"),
    (["--design-excitation", "--tau-max", "2", "--dt", "0.003"], "--t-end (40 s) must be a whole number of steps"),
])
def test_identify_refuses_a_bad_dt_in_one_line(args, message, capsys):
    assert main(["identify", "diffdrive", *args]) == 2
    err = capsys.readouterr().err.strip()
    assert message in err and len(err.splitlines()) == 1, err


def test_logs_the_fit_would_misread_are_refused(tmp_path, diffdrive_log, capsys):
    """Found by a hostile tester: a column given twice (the first was taken silently), --cutoff on a log
    of unequal steps (the filter assumes equal ones: p came out 20 % low with a confident std), --cutoff 0
    (taken as no filter while recorded as 0 Hz), and --out naming a file (a traceback)."""
    (tmp_path / "twice.csv").write_text("t,x,x\n0,1,5\n1,2,5\n2,3,5\n3,4,5\n")
    with pytest.raises(NhcodegenError, match="column 'x' appears 2 times"):
        read_log(tmp_path / "twice.csv", ["x"])
    m, log, _ = diffdrive_log
    keep = np.arange(len(log["t"])) % 3 != 2  # every third sample dropped: steps of DT and 2 DT
    uneven = {k: v[keep] for k, v in log.items()}
    with pytest.raises(NhcodegenError, match=r"--cutoff needs a log sampled at equal steps: the step before line 4 is "
                                             r"0.008 s, against the log's 0.004 s"):
        identify(m, uneven, 5.0)
    identify(m, uneven, None)  # without the filter unequal steps are fine
    with pytest.raises(NhcodegenError, match=r"--cutoff must lie in \(0, "):
        identify(m, log, 0.0)
    _write(tmp_path / "log.csv", log)
    (tmp_path / "afile").write_text("x")
    assert main(["identify", "diffdrive", str(tmp_path / "log.csv"), "--out", str(tmp_path / "afile"),
                 "--no-figures"]) == 2
    err = capsys.readouterr().err.strip()
    assert err.endswith("is an existing file, not a folder") and len(err.splitlines()) == 1
    assert main(["identify", "diffdrive", "--design-excitation", "--tau-max", "2", "--out",
                 str(tmp_path / "afile")]) == 2
    assert capsys.readouterr().err.strip().endswith("is an existing file, not a folder")


def test_noise_in_the_rates_is_not_reported_as_a_confident_fit(diffdrive_log):
    """White noise on nu (0.05 rad/s on wheel rates of a few rad/s, differenced at 4 ms): least squares is
    biased (errors in variables) and its std does not say so; the fit warns instead of printing confident
    wrong values, and with --cutoff it is both right and quiet."""
    m, log, p_true = diffdrive_log
    rng = np.random.default_rng(7)
    noisy = dict(log)
    for n in m.NU_NAMES:
        noisy[n] = log[n] + rng.normal(0.0, 0.05, log[n].shape)
    fit = identify(m, noisy)
    assert np.max(np.abs(_values(fit) / p_true - 1)) > 0.2  # the bias the warning is about
    assert any("unexplained" in w for w in fit["warnings"]), fit["warnings"]
    good = identify(m, noisy, cutoff=2.0)
    assert np.max(np.abs(_values(good) / p_true - 1)) < 0.05 and good["warnings"] == [], good["warnings"]


@pytest.mark.parametrize(("change", "worst"), [
    (lambda log: {**log, "phi": np.degrees(log["phi"])}, "phi"),     # an angle in degrees
    (lambda log: {**log, "t": 1000.0 * log["t"]}, None),              # t in ms
])
def test_a_log_in_other_units_is_reported(diffdrive_log, change, worst):
    m, log, _ = diffdrive_log
    fit = identify(m, change(log))
    kin = [w for w in fit["warnings"] if "q and nu disagree" in w]
    assert len(kin) == 1 and "check the units" in kin[0], fit["warnings"]
    if worst:
        assert worst in kin[0].split("the differences of ")[1].split(" depart")[0]


def test_kinematic_mismatch_is_round_off_on_a_clean_log(diffdrive_log):
    from nhcodegen.runtime.identification import kinematic_mismatch

    m, log, _ = diffdrive_log
    mismatch = kinematic_mismatch(m, log)
    assert set(mismatch) == set(m.Q_NAMES) and max(mismatch.values()) < 1e-4  # O(dt^2) midpoint differences


def test_a_sign_opposite_to_the_descriptions_is_reported(diffdrive_log):
    """p3 of the paper's robot is a positive inertia; a log whose torque columns are swapped turns the robot
    the other way than the torques say, and the fit gives p3 < 0."""
    m, log, _ = diffdrive_log
    swapped = {**log, "tau_r": log["tau_l"], "tau_l": log["tau_r"]}
    fit = identify(m, swapped)
    assert any("opposite in sign" in w and "p3 = " in w for w in fit["warnings"]), fit["warnings"]


def test_a_gap_in_the_log_is_reported(diffdrive_log):
    m, log, _ = diffdrive_log
    keep = np.r_[0:1000, 1500:len(log["t"])]
    fit = identify(m, {k: v[keep] for k, v in log.items()})
    assert any("the log has a gap: the step before line 1002 is 2.004 s" in w for w in fit["warnings"]), fit["warnings"]


def test_reading_a_log_names_the_line_skips_blank_lines_and_reads_a_byte_order_mark(tmp_path):
    names = ["a"]
    good = tmp_path / "good.csv"
    good.write_text("\ufefft,a\n0,1\n\n1,2\n2,3\n3,4\n", encoding="utf-8")
    log = read_log(good, names)
    assert log["t"].tolist() == [0, 1, 2, 3] and log["a"].tolist() == [1, 2, 3, 4]
    bad = tmp_path / "bad.csv"
    bad.write_text("t,a\n0,1\n\n1,x\n2,3\n3,4\n")
    with pytest.raises(NhcodegenError, match=r"column 'a' has an entry that is not a number \(line 4: 'x'\)"):
        read_log(bad, names)
    bad.write_text("t,a\n0,1\n1\n2,3\n3,4\n")
    with pytest.raises(NhcodegenError, match=r"\(line 3: no entry\)"):
        read_log(bad, names)


def test_cutoff_on_a_short_log_is_one_line(diffdrive_log):
    m, log, _ = diffdrive_log
    with pytest.raises(NhcodegenError, match=r"--cutoff needs a log of at least 16 samples .* the log has 8"):
        identify(m, {k: v[:8] for k, v in log.items()}, cutoff=2.0)


def test_angles_kept_mod_2_pi_are_unwrapped(diffdrive_log):
    """Encoder logs often store the wheel angles (and the heading) mod 2 pi: every wrap was a 2 pi / dt
    'rate' in the differences; the fit and the kinematic check unwrap angles (UNITS "rad") first."""
    m, log, p_true = diffdrive_log
    wrapped = dict(log)
    for n in ("phi", "theta_r", "theta_l"):
        wrapped[n] = np.mod(log[n] + np.pi, 2 * np.pi) - np.pi
    assert max(np.abs(np.diff(wrapped[n])).max() for n in ("theta_r", "theta_l")) > 6  # it does wrap
    fit = identify(m, wrapped)
    assert fit["warnings"] == [] and np.max(np.abs(_values(fit) / p_true - 1)) < 1e-6


def test_a_sign_within_noise_of_zero_is_not_reported():
    """An entry whose value is within three std of 0 may come out of either sign: no warning for it."""
    from nhcodegen.runtime.identification import _plausibility

    m = load("diffdrive", "python")
    nominal = np.asarray(m.p_true(np.array([m.PHYSICAL_DEFAULTS[n] for n in m.PHYSICAL_NAMES])), float).ravel()
    p = nominal.copy()
    p[2] = -0.01 * abs(nominal[2])
    log = {"t": np.arange(4.0), **{n: np.zeros(4) for n in (*m.Q_NAMES, *m.NU_NAMES)}}
    quiet = _plausibility(m, log, None, p, np.array([0.0, 0.0, abs(p[2])]), list(m.P_NAMES), 0.0, set())
    assert not [w for w in quiet if "opposite in sign" in w]
    loud = _plausibility(m, log, None, p, np.zeros(3), list(m.P_NAMES), 0.0, set())
    assert [w for w in loud if "opposite in sign" in w and "p3 = " in w]
