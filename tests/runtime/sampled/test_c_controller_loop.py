"""On the C backend the sampled-data loop runs the library's controller object
(<prefix>_controller_step: tau of eq. (13) and the Euler step of q_r and the estimates, the code a
firmware runs) wherever the settings are what it does, and that run equals the loop through the
Python backend's generated functions (numpy, the independent form) to 1e-12; settings it does not do
(the predictor, anti-windup, a dead zone, bounds, RK4, per-estimate leakage) take the generated
functions on both backends."""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
import pytest

import nhcodegen
from nhcodegen.runtime.c_controller import CController

sys.path.insert(0, str(Path(__file__).parent))
from test_sampled_runs import paper

SENSORS = {"encoder_counts": 4096}


def close(a, b, rtol=1e-12) -> None:
    assert np.all(np.abs(a - b) <= rtol * np.maximum(np.abs(b), 1.0)), np.abs(a - b).max()


@pytest.mark.parametrize("control, adaptation", [
    ({"rate": 100.0, "torque_limit": 3.0}, {}),
    ({"rate": 50.0, "torque_limit": [2.0, 1.0]}, {}),
    ({"rate": 100.0}, {"leakage": 0.1}),
], ids=["100Hz-3Nm", "50Hz-limits", "leakage"])
def test_the_c_backend_runs_the_controller_object_and_equals_the_generated_functions(control, adaptation,
                                                                                     monkeypatch):
    calls = []
    step = CController.step

    def counting(self, *args, **kwargs):
        calls.append(1)
        return step(self, *args, **kwargs)

    monkeypatch.setattr(CController, "step", counting)
    tables = {"control": control, "sensors": SENSORS, **({"adaptation": adaptation} if adaptation else {})}
    c = nhcodegen.simulate(paper(t_end=8.0, **tables), backend="c")
    n_c = len(calls)
    py = nhcodegen.simulate(paper(t_end=8.0, **tables), backend="python")
    assert c.metrics["control"]["runs_on"] == "c_controller_object"
    assert py.metrics["control"]["runs_on"] == "generated_functions"
    assert n_c == round(8.0 * control["rate"]) and len(calls) == n_c  # one C step a sample; none in Python
    assert c.metrics["completed"] and py.metrics["completed"]
    close(c.states, py.states)
    close(c.outputs, py.outputs)
    for name in c.signals:
        close(c.signals[name], py.signals[name])


@pytest.mark.parametrize("control, adaptation", [
    ({"rate": 100.0, "delay": 0.01, "compensate": True}, {}),
    ({"rate": 100.0, "torque_limit": 3.0, "anti_windup": True}, {}),
    ({"rate": 100.0, "integrator": "rk4"}, {}),
    ({"rate": 100.0}, {"dead_zone": 1e-3}),
    ({"rate": 100.0}, {"bounds": {"p1_hat": [0.0, 10.0]}}),
], ids=["predictor", "anti-windup", "rk4", "dead-zone", "bounds"])
def test_what_the_controller_object_does_not_do_runs_the_generated_functions(control, adaptation):
    tables = {"control": control, **({"adaptation": adaptation} if adaptation else {})}
    res = nhcodegen.simulate(paper(t_end=0.5, **tables), backend="c")
    assert res.metrics["control"]["runs_on"] == "generated_functions"
