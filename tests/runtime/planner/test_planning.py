"""Potential-field planning (Ge & Cui 2000): generated forces, GNRON outcomes, the parameter condition,
plan-then-track, and bad inputs."""

import dataclasses
import json

import numpy as np
import pytest
from conftest import ROOT

import nhcodegen
from nhcodegen.cli import main
from nhcodegen.runtime.planner.field import Obstacles
from nhcodegen.runtime.planner.plan_scenario import load_plan_scenario, run_plans
from nhcodegen.runtime.planner.planner import plan
from nhcodegen.runtime.simulation.scenario_files import shipped_scenarios

GNRON = ("gnron_circle", "gnron_wall")


def _random_points(rng, n=200):
    return rng.uniform(-3, 3, (n, 2))


KINDS = [
    ("att1", lambda q, rng: (q, np.array([0.3, -0.2]), np.array([1.7]))),
    ("att2", lambda q, rng: (q, np.array([0.3, -0.2]), np.array([1.7]))),
    ("rep_circle", lambda q, rng: (q, np.array([0.1, 0.2, 0.5]), np.array([0.8, 3.0]))),
    ("rep_wall", lambda q, rng: (q, np.array([-1.0, 0.5, 1.5, 0.1]), np.array([0.8, 3.0]))),
    ("new_circle", lambda q, rng: (q, np.array([0.3, -0.2]), np.array([0.1, 0.2, 0.5]), np.array([0.8, 3.0, 1.5]))),
    ("new_wall", lambda q, rng: (q, np.array([0.3, -0.2]), np.array([-1.0, 0.5, 1.5, 0.1]), np.array([0.8, 3.0, 0.7]))),
]


@pytest.mark.parametrize("kind, make", KINDS)
def test_forces_are_minus_the_gradient_and_backends_agree(kind, make):
    py, c = nhcodegen.load("potentials"), nhcodegen.load("potentials", "c")
    rng = np.random.default_rng(5)
    checked = 0
    for q in _random_points(rng):
        args = make(q, rng)
        U = getattr(py, f"U_{kind}")
        F = np.asarray(getattr(py, f"F_{kind}")(*args))
        h = 1e-6
        grad = np.array([(U(q + h * e, *args[1:])[0] - U(q - h * e, *args[1:])[0]) / (2 * h) for e in np.eye(2)])
        # skip points next to the cut-off rho = rho0, the obstacle surface or the goal (kinks)
        if not np.all(np.isfinite(grad)) or np.abs(grad).max() > 1e4:
            continue
        hh = 1e-3
        near_kink = any(abs(U(q + hh * e, *args[1:])[0] + U(q - hh * e, *args[1:])[0] - 2 * U(q, *args[1:])[0])
                        > 1e-2 * hh for e in np.eye(2)) and kind not in ("att1", "att2")
        if near_kink:
            continue
        np.testing.assert_allclose(-F, grad, rtol=1e-5, atol=1e-6)
        np.testing.assert_allclose(np.asarray(getattr(c, f"F_{kind}")(*args)), F, rtol=1e-12, atol=1e-12)
        np.testing.assert_allclose(np.asarray(getattr(c, f"U_{kind}")(*args)), U(*args), rtol=1e-12, atol=1e-12)
        checked += 1
    assert checked > 100


def test_repulsion_vanishes_outside_rho0_and_sums_over_obstacles():
    py, c = nhcodegen.load("potentials"), nhcodegen.load("potentials", "c")
    rep = np.array([1.0, 1.0])
    far = np.array([5.0, 5.0])
    assert np.all(py.F_rep_circle(far, np.array([0.0, 0.0, 1.0]), rep) == 0)
    rng = np.random.default_rng(1)
    circles = np.column_stack([rng.uniform(-5, 5, (100, 2)), rng.uniform(0, 0.3, 100)])
    q, goal, rep_n = np.array([0.05, 0.1]), np.array([2.0, 1.0]), np.array([1.0, 2.0, 2.0])
    total = sum(np.asarray(py.F_new_circle(q, goal, ci, rep_n)) for ci in circles)
    np.testing.assert_allclose(c.sum("F_new_circle", q, goal, circles, rep_n), total, rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(py.F_new_circle(q, goal, circles, rep_n).sum(axis=0), total, rtol=1e-12, atol=1e-12)


@pytest.mark.parametrize("name", [*GNRON, "plan_track"])
def test_new_total_potential_zero_at_goal_positive_elsewhere(name):
    sc = load_plan_scenario(name)
    X, Y = np.meshgrid(np.linspace(sc.goal[0] - 4, sc.goal[0] + 4, 161), np.linspace(sc.goal[1] - 4, sc.goal[1] + 4, 161))
    outside = np.array([sc.obstacles.clearance(p) > 1e-3 for p in np.column_stack([X.ravel(), Y.ravel()])])
    away = np.hypot(X.ravel() - sc.goal[0], Y.ravel() - sc.goal[1]) > 1e-9
    for n in sc.n:  # the grid and its points outside the obstacles are the same for every n
        pf = sc.field("new", n)
        assert pf.potential(sc.goal) == 0.0
        U = pf.potential_grid(X, Y)
        assert np.all(U.ravel()[outside & away] > 0)


@pytest.fixture(scope="module")
def gnron_results():
    return {name: run_plans(load_plan_scenario(name), "c") for name in GNRON}


@pytest.mark.parametrize("name", GNRON)
def test_gnron_classic_stalls_new_reaches(gnron_results, name):
    sc = load_plan_scenario(name)
    res = {r.label: r for r in gnron_results[name]}
    assert set(res) == {"classic", "new n=0.5", "new n=1", "new n=2"}
    assert res["classic"].outcome == "stalled" and res["classic"].final_distance > 10 * sc.tolerance
    assert res["classic"].stalled_at is not None
    for n in ("0.5", "1", "2"):
        assert res[f"new n={n}"].outcome == "reached"
        assert res[f"new n={n}"].final_distance <= sc.tolerance
    for r in gnron_results[name]:
        assert r.min_clearance > 0  # the path never enters an obstacle
        assert r.force_evaluations == r.iterations or r.outcome == "reached"


def test_python_and_c_plans_agree(gnron_results):
    py = run_plans(load_plan_scenario("gnron_circle"), "python")
    for a, b in zip(py, gnron_results["gnron_circle"], strict=True):
        assert a.outcome == b.outcome
        np.testing.assert_allclose(a.path, b.path, atol=1e-9)


def test_condition_predicts_the_spurious_equilibrium():
    """With eta = 1 (xi / eta = 1 < kappa(0.5, 2, 0.5) = 2.5) the n = 0.5 run stalls where U' = 0 on the
    line, while n = 2 (kappa = 0.0625) reaches the goal."""
    g = nhcodegen.load("potentials")
    sc = load_plan_scenario("gnron_circle")
    assert g.kappa([0.5, 2.0, 0.5])[0] == pytest.approx(2.5, rel=1e-2)
    assert g.kappa([0.5, 2.0, 2.0])[0] == pytest.approx(0.0625)
    strong = dataclasses.replace(sc, eta=1.0)  # xi / eta = 1 instead of 3.3
    for n, expect in ((0.5, "stalled"), (2.0, "reached")):
        r = plan(strong.field("new", n), sc.start, step=sc.step, tolerance=sc.tolerance, max_iterations=sc.max_iterations)
        assert r.outcome == expect
    # the stalled point is the predicted equilibrium: Phi(s) = 0 beyond the goal
    s = np.linspace(0.5 + 1e-6, 2.0, 200001)
    e, u = s - 0.5, 1 / s - 0.5
    phi = e**1.5 - u * e / s**2 + 0.25 * u**2
    # Phi < 0 on (s1, s2): s1 is a ridge of U along the line, s2 the spurious (stable) equilibrium
    s_eq = s[np.flatnonzero(phi < 0)[-1] + 1]
    r = plan(strong.field("new", 0.5), sc.start, step=sc.step, tolerance=sc.tolerance, max_iterations=sc.max_iterations)
    assert abs((r.stalled_at[1] - 6.0) - s_eq) < 0.02  # distance to the circle's surface (y = 6)


def test_condition_by_scanning():
    """Above kappa no sign change of U' is found on the line (a sufficient condition); the exact
    threshold found by scanning lies below kappa, and just under it a spurious equilibrium exists."""
    g = nhcodegen.load("potentials")
    rng = np.random.default_rng(0)
    for _ in range(200):
        rho0 = rng.uniform(0.5, 4)
        gg = rng.uniform(0.05, 0.95) * rho0
        n = rng.choice([0.5, 1.0, 1.5, 2.0, 3.0, 5.0])
        s = np.linspace(gg, rho0, 4001)[1:]
        e, u = s - gg, 1 / s - 1 / rho0
        exact = np.max((u * e / s**2 - n / 2 * u**2) * e ** (n - 2))
        kappa = g.kappa([gg, rho0, n])[0]
        assert exact <= kappa * (1 + 1e-9) + 1e-12
        ratio = kappa * 1.01
        phi = ratio * e ** (2 - n) + n / 2 * u**2 - u * e / s**2
        assert np.all(phi > 0)
        if exact > 0:
            ratio = exact * 0.99
            phi = ratio * e ** (2 - n) + n / 2 * u**2 - u * e / s**2
            assert np.any(phi < 0)
    data = json.loads((ROOT / "generated" / "potentials" / "condition.json").read_text())
    assert data["part_a_all_negative"] is True and data["amgm_identity_residual"] == "0"


def test_outcomes_oscillating_and_max_iterations():
    class Swirl:
        """A field that circles the goal for ever: no progress, wide spread."""

        goal = np.array([0.0, 0.0])
        obstacles = Obstacles()
        evaluations = 0

        def force(self, q):
            self.evaluations += 1
            return np.array([-q[1], q[0]])

    r = plan(Swirl(), [1.0, 0.0], step=0.05, tolerance=0.01, max_iterations=5000, window=300)
    assert r.outcome == "oscillating"
    # a limit shorter than the window still classes a run that has stopped improving
    short = plan(Swirl(), [1.0, 0.0], step=0.05, tolerance=0.01, max_iterations=120, window=300)
    assert short.outcome == "oscillating" and short.iterations == 120
    sc = load_plan_scenario("gnron_circle")
    strong = dataclasses.replace(sc, eta=1.0)  # the spurious equilibrium of test_condition_predicts_...
    full = plan(strong.field("new", 0.5), sc.start, step=sc.step, tolerance=sc.tolerance, max_iterations=sc.max_iterations)
    assert full.outcome == "stalled"  # by its window of 200 steps without progress
    cut = plan(strong.field("new", 0.5), sc.start, step=sc.step, tolerance=sc.tolerance, max_iterations=full.iterations,
               window=10**6)  # the same path, ended by the limit: stalled there too, at the same point
    assert cut.outcome == "stalled" and cut.stalled_at == full.stalled_at
    r = plan(sc.field("new", 2.0), sc.start, step=sc.step, tolerance=sc.tolerance, max_iterations=10)
    assert r.outcome == "max_iterations" and r.iterations == 10


def test_plan_then_track(tmp_path):
    from nhcodegen.runtime.planner.track import plan_and_track

    sc = load_plan_scenario("plan_track")
    pt = plan_and_track(sc)
    ref = pt.reference
    # the reference satisfies the reference robot (33): integrate it and compare with the curve's pose
    t = np.linspace(0, ref.duration, 100001)
    P, R = ref.pose(t), ref(t)
    from scipy.integrate import cumulative_trapezoid as ct

    x = P[0, 0] + ct(R[:, 0] * np.cos(P[:, 2]), t, initial=0)
    y = P[0, 1] + ct(R[:, 0] * np.sin(P[:, 2]), t, initial=0)
    phi = P[0, 2] + ct(R[:, 1], t, initial=0)
    assert max(np.abs(x - P[:, 0]).max(), np.abs(y - P[:, 1]).max(), np.abs(phi - P[:, 2]).max()) < 1e-6
    # derivatives consistent, limits respected
    np.testing.assert_allclose(np.gradient(R[:, 0], t)[1:-1], R[1:-1, 2], atol=1e-3)
    np.testing.assert_allclose(np.gradient(R[:, 1], t)[1:-1], R[1:-1, 3], atol=2e-3)
    lim = ref.summary()
    assert lim["max_v"] <= sc.track["v_max"] + 1e-12 and lim["max_acc"] <= sc.track["a_max"] + 1e-9
    assert lim["max_lateral_acc"] <= sc.track["a_lat_max"] + 1e-9
    assert min(sc.obstacles.clearance(p) for p in ref.curve) > 0  # the smoothed curve stays clear
    # the tracked robot ends within the stated tolerance of the goal
    assert pt.final_distance_to_goal <= sc.track["goal_tolerance"]
    assert min(sc.obstacles.clearance(p) for p in pt.simulation.states[:, :2]) > 0


def test_cli_plan_and_simulate(tmp_path):
    assert main(["plan", "gnron_circle", "--out", str(tmp_path / "p")]) == 0
    names = sorted(p.name for p in (tmp_path / "p").iterdir())
    assert names == [".nhcodegen-output", "field.png", "outcome.json", "path_classic.csv", "path_new_n0.5.csv",
                     "path_new_n1.csv", "path_new_n2.csv"]
    out = json.loads((tmp_path / "p" / "outcome.json").read_text())
    assert [r["outcome"] for r in out["runs"]] == ["stalled", "reached", "reached", "reached"]
    assert main(["simulate", "plan_track", "--no-figures", "--out", str(tmp_path / "s")]) == 0
    m = json.loads((tmp_path / "s" / "metrics.json").read_text())
    assert m["within_tolerance"] is True


BASE = shipped_scenarios()["gnron_circle"].read_text()
BAD = [
    (BASE.replace("start = [5.3, 12.0]", "start = [5.0, 5.2]"), "key 'start' [5.0, 5.2] is inside or on an obstacle"),
    (BASE.replace("goal = [5.0, 6.5]", "goal = [5.0, 5.5]"), "key 'goal' [5.0, 5.5] is inside or on an obstacle"),
    (BASE.replace("rho0 = 2.0", "rho0 = 0.0"), "key 'rho0' must be positive"),
    (BASE.replace("rho0 = 2.0", "rho0 = -1.0"), "key 'rho0' must be positive"),
    (BASE.replace("n = [0.5, 1.0, 2.0]", "n = [0.5, 0.0]"), "key 'n' must be positive"),
    (BASE.replace("n = [0.5, 1.0, 2.0]", "n = -1.0"), "key 'n' must be positive"),
    (BASE.replace("xi = 1.0", "xi = 0.0"), "key 'xi' must be positive"),
    (BASE.replace("eta = 0.3", "eta = -0.3"), "key 'eta' must be positive"),
    (BASE.replace('kind = "point"\nat = [8.5, 9.0]', 'kind = "wall"\nfrom = [8.5, 9.0]\nto = [8.5, 9.0]'),
     "obstacles[1]: a wall of zero length"),
    (BASE.replace("start = [5.3, 12.0]", "start = [nan, 12.0]"), "key 'start[0]' is not a finite number"),
    (BASE.replace("centre = [5.0, 5.0]", "centre = [5.0, inf]"), "key 'obstacles[0].centre[1]' is not a finite"),
    (BASE.replace("m = 2 ", "m = 3 "), "key 'm' must be 1 or 2"),
    (BASE.replace("radius = 1.0", "radius = -1.0"), "key 'obstacles[0].radius' must be positive"),
    (BASE.replace("step = 0.05", "stp = 0.05"), "unknown key 'stp' (did you mean 'step'?)"),
    # a tolerance or step as large as the trip: "reached" with no path, or a path bouncing 100 m for an 8 m trip
    (BASE.replace("tolerance = ", "tolerance = 100.0 #"), "key 'tolerance' = 100 m is not below the start's distance"),
    (BASE.replace("step = 0.05", "step = 1e6"), "key 'step' = 1e+06 m is longer than the start's distance to the goal"),
]


@pytest.mark.parametrize("text, message", BAD)
def test_bad_planning_input(tmp_path, capsys, text, message):
    p = tmp_path / "bad.toml"
    p.write_text(text)
    out = tmp_path / "out"
    assert main(["plan", str(p), "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert message in err, err
    assert len(err.strip().splitlines()) == 1
    assert not out.exists()


def test_plan_then_track_with_a_sampled_data_scenario(tmp_path):
    """A [track] scenario with [control] (fukao2000_noisy, 50 Hz): the tracking run lasts a whole number of
    control periods (it was refused: 't_end (36.61 s) must be a whole number of control periods', a time the
    user never set), and reports one segment over the run, not the tracking scenario's own labels."""
    from nhcodegen.runtime.planner.track import plan_and_track

    path = tmp_path / "pt.toml"
    text = (ROOT / "nhcodegen" / "scenarios" / "plan_track.toml").read_text()
    assert 'scenario = "fukao2000"' in text
    path.write_text(text.replace('scenario = "fukao2000"', 'scenario = "fukao2000_noisy"'))
    pt = plan_and_track(load_plan_scenario(str(path)))
    rate = pt.simulation.scenario.control.rate
    assert abs(pt.simulation.t[-1] * rate - round(pt.simulation.t[-1] * rate)) < 1e-6
    assert list(pt.simulation.metrics["segments"]) == [f"[0, {pt.simulation.t[-1]:g}]"]


def test_a_track_potential_that_was_not_planned_is_named(tmp_path):
    from nhcodegen.errors import ScenarioError
    from nhcodegen.runtime.planner.track import plan_and_track

    path = tmp_path / "pt.toml"
    text = (ROOT / "nhcodegen" / "scenarios" / "plan_track.toml").read_text()
    assert 'potentials = ["classic", "new"]' in text
    assert 'potential = "new"' in text
    path.write_text(text.replace('potentials = ["classic", "new"]', 'potentials = ["new"]').replace(
        'potential = "new"', 'potential = "classic"', 1))
    with pytest.raises(ScenarioError, match=r"key 'track.potential' = 'classic' is not among the planned potentials "
                                            r"\(new: key 'potentials'\)"):
        plan_and_track(load_plan_scenario(str(path)))


def test_a_scenario_of_the_other_kind_is_named(tmp_path, capsys):
    """`plan` on a simulation scenario said "unknown key 'robot'"; a planning file as [track] scenario said
    "unknown key 'kind'"."""
    assert main(["plan", "fukao2000", "--out", str(tmp_path / "p")]) == 2
    assert "a simulation scenario (it names a robot) where a planning one" in capsys.readouterr().err
    from nhcodegen.errors import ScenarioError
    from nhcodegen.runtime.simulation.scenario_schema import load_scenario

    with pytest.raises(ScenarioError, match=r"a planning scenario \(kind = \"plan\"\) where a simulation scenario"):
        load_scenario("gnron_circle")
