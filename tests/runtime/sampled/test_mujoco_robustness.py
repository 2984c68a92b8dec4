"""Issue 24's run-level claims on the MuJoCo plant (test_sampled_runs.py has them on the model plant):
the paper's run (Section IV-D) at 100 Hz on MuJoCo's contact, the controller on the C backend.

- a 1 N m limit binds from the S-curve: without anti-windup the update laws wind up and the robot ends
  far off the path; with it the estimates stay bounded and the robot is back on the path at the end;
- a 20 ms delay diverges without the delay predictor (a one-line result naming the time, the run
  stopped there) and holds with it.

MuJoCo's model carries the description's nominal values (derive/diffdrive.xml), so the predictor's model
is exact here; the model-plant test also runs it against a robot 20 % off. Four runs of up to 60 s, two
of which stop at the divergence."""

from __future__ import annotations

import numpy as np

import nhcodegen
from nhcodegen.runtime.simulation.scenario_files import read_toml
from nhcodegen.runtime.simulation.scenario_schema import from_dict


def on_mujoco(**control):
    data, path = read_toml("fukao2000")
    data = {**data, "plant": {"kind": "mujoco"}, "control": {"rate": 100.0, **control}}
    return nhcodegen.simulate(from_dict(data, src=path.name, base=path.parent), backend="c")


def final(res) -> np.ndarray:
    return np.array(list(res.metrics["final"].values()))


def test_one_newton_metre_on_mujoco_winds_up_without_anti_windup_and_holds_with_it():
    off = on_mujoco(torque_limit=1.0)
    on = on_mujoco(torque_limit=1.0, anti_windup=True)
    for res in (off, on):
        assert res.metrics["plant"] == "mujoco"
        assert all(0.1 < f < 0.9 for f in res.metrics["saturation"].values()), res.metrics["saturation"]
        assert np.abs(res.outputs[:, res.output_names.index("tau_r")]).max() <= 1.0
    assert off.metrics["diverged"] is None  # it winds up without blowing up (measured: estimates to 2e5)
    assert max(off.metrics["estimates_max_abs"].values()) > 1e3
    assert np.abs(final(off)).max() > 0.3
    assert on.metrics["completed"] and on.metrics["diverged"] is None
    assert max(on.metrics["estimates_max_abs"].values()) < 20
    assert np.abs(final(on)).max() < 0.02


def test_20_ms_at_100_hz_on_mujoco_holds_with_the_predictor_and_diverges_without():
    without = on_mujoco(delay=0.02)
    assert without.metrics["diverged"] and "at t = " in without.metrics["diverged"]
    assert not without.metrics["completed"] and without.t[-1] < 50
    held = on_mujoco(delay=0.02, compensate=True)
    assert held.metrics["completed"] and held.metrics["diverged"] is None
    assert np.abs(final(held)).max() < 0.01
