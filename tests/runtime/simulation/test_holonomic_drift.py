"""A run's drift of the holonomic constraints in its metrics (issue 25): a plant-only point on a ring,
x**2 + y**2 = L**2 given as ``holonomic=``, driven open loop; metrics.json's ``holonomic_drift`` against
|x**2 + y**2 - L**2| computed here from the run's own samples, on both backends."""

from __future__ import annotations

import json

import numpy as np
import pytest
import sympy as sp

from nhcodegen.model import Coordinates, Robot
from nhcodegen.pipeline import run, write_atomic
from nhcodegen.runtime.loader import add_generated_path
from nhcodegen.runtime.simulation.simulate import simulate

L = 1.0

SCENARIO = f"""
name = "ring_drift_push"
robot = "ring_drift"
description = "a point on a ring pushed along it, open loop"
t_end = 1.0
dt = 0.05

[robot_params]
L = {L}
m = 2.0

[initial]
x = 0.0
y = {L}
nu1 = 0.4

[inputs]
kind = "expression"
F = "0.2 * sin(2 * t)"
"""


@pytest.fixture(scope="module")
def ring(tmp_path_factory):
    """The ring written fresh: q = (x, y), no rolling rows, one holonomic constraint, x_dot independent."""
    q = Coordinates("x y")
    x, y = q.q
    Lr, m = sp.symbols("L m")
    robot = Robot(name="ring_drift", q=q, A=sp.zeros(0, 2), holonomic=[x**2 + y**2 - Lr**2],
                  T=m / 2 * (q.dq[0] ** 2 + q.dq[1] ** 2), U=0, B=sp.Matrix([[1], [0]]),
                  parameters={Lr: L, m: 2.0}, unknown=(), independent_velocities=[x], input_names=["F"])
    out = tmp_path_factory.mktemp("generated")
    write_atomic(out / "ring_drift", run(robot).files)
    add_generated_path(out)
    scenario = out / "ring_drift_push.toml"
    scenario.write_text(SCENARIO)
    return scenario


@pytest.mark.parametrize("backend", ["python", "c"])
def test_a_run_reports_its_holonomic_drift(ring, backend):
    res = simulate(str(ring), backend=backend, sample=0.05)
    x, y = res.state("x"), res.state("y")
    by_hand = np.abs(x**2 + y**2 - L**2)
    d = res.metrics["holonomic_drift"]
    assert d["max"] == pytest.approx(by_hand.max(), rel=1e-9, abs=1e-15)
    assert d["final"] == pytest.approx(by_hand[-1], rel=1e-9, abs=1e-15)
    assert d["max_at_t"] == pytest.approx(res.t[int(np.argmax(by_hand))])
    assert 0 < d["max"] < 1e-3  # RK4 keeps f constant up to its error, which is not zero at dt = 50 ms
    assert x[-1] > 0.3  # it moved along the ring: the drift was measured on a real run
    json.dumps(res.metrics)  # what metrics.json holds


def test_the_drift_shrinks_with_the_step(ring):
    coarse = simulate(str(ring), dt=0.05, sample=0.05).metrics["holonomic_drift"]["max"]
    fine = simulate(str(ring), dt=0.025, sample=0.05).metrics["holonomic_drift"]["max"]
    assert fine < coarse / 8  # RK4's error: about 2**4 smaller at half the step


def test_a_robot_without_holonomic_constraints_reports_none():
    res = simulate("unicycle_circle", t_end=0.2)
    assert "holonomic_drift" not in res.metrics


def test_the_command_writes_the_drift_to_metrics_json(ring, tmp_path):
    from nhcodegen.cli import main

    assert main(["simulate", str(ring), "--out", str(tmp_path / "run"), "--sample", "0.05", "--no-figures"]) == 0
    metrics = json.loads((tmp_path / "run" / "metrics.json").read_text())
    assert set(metrics["holonomic_drift"]) == {"max", "max_at_t", "final"}
    assert metrics["holonomic_drift"]["max"] > 0
