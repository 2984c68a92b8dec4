"""Issue 19's first criterion: the paper's run (Section IV-D) on the MuJoCo plant as a robot runs it —
the shipped fukao2000_mujoco: the generated controller at 100 Hz from 4096-count wheel encoders (rates
by differences), motors limited to 3 N m, the chassis on MuJoCo's contact. Its final errors stay
within an order of magnitude of the continuous run on the model plant (e = 0.0026 m, 1.8e-4 m,
-1.0e-4 rad, the paper's scenario), and metrics.json names the plant and reports the wheels' slip.

One 60 s run on the C backend (the whole horizon: the claim is about the final errors), about 20 s
on an idle core; the every-scenario test runs the same scenario again (its shorter horizon on both
backends, then the whole run for finiteness, and draws its figures)."""

from __future__ import annotations

import json

import numpy as np

from nhcodegen.cli import main

MODEL_PLANT_FINAL = {"e1": 0.0026, "e2": 1.8e-4, "e3": 1.0e-4}  # fukao2000, continuous, model plant


def test_paper_run_on_mujoco_tracks_within_ten_times_the_model_plant(tmp_path):
    assert main(["simulate", "fukao2000_mujoco", "--backend", "c", "--no-figures", "--out", str(tmp_path)]) == 0
    m = json.loads((tmp_path / "metrics.json").read_text())
    assert m["plant"] == "mujoco" and m["completed"] and m["diverged"] is None
    assert m["control"]["rate"] == 100.0 and m["control"]["torque_limit"] == [3.0, 3.0]
    assert m["sensors"]["encoder_counts"] == 4096
    for e, bound in MODEL_PLANT_FINAL.items():
        assert abs(m["final"][e]) < 10 * bound, (e, m["final"][e])
    diag = m["plant_diagnostics"]
    assert diag["plant"] == "mujoco" and set(diag["slip"]) == {"wheel_r", "wheel_l"}
    for wheel in diag["slip"].values():
        assert set(wheel) == {"longitudinal_max", "longitudinal_rms", "lateral_max", "lateral_rms"}
        assert all(np.isfinite(v) and 0 <= v < 1e-2 for v in wheel.values())  # m/s: the wheels rolled
    assert diag["slip_samples"] > 1000
