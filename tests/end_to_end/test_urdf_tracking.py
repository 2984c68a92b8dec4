"""A robot derived from its URDF (derive/cart.py) tracks a figure-eight with library controllers,
Kanayama's and the paper's, on both backends; V2 never increases."""

from __future__ import annotations

import numpy as np
import pytest

import nhcodegen


@pytest.mark.parametrize(("scenario", "final"), [("cart_figure8", 1e-3), ("cart_figure8_paper", 2e-2)])
def test_figure_eight_on_both_backends(scenario, final):
    c = nhcodegen.simulate(scenario, backend="c")
    m = c.metrics
    assert m["V2"]["max_increase_between_samples"] <= 1e-9 * m["V2"]["initial"]  # V2 never increases (Thm. III.1)
    assert m["V2"]["final"] < m["V2"]["initial"]
    assert max(abs(v) for v in m["final"].values()) < final  # e after two laps, from 0.2 m off
    laps = list(m["segments"].values())
    assert laps[1]["rms"]["e2"] < laps[0]["rms"]["e2"] / 4  # the second lap is tracked closer
    if "projections" in m:  # the paper's law: a2_hat stays above the bound of eq. (51)
        assert all(p["holds"] for p in m["projections"].values())
    py = nhcodegen.simulate(scenario, backend="python", t_end=3.0)
    np.testing.assert_allclose(py.states, c.states[: len(py.states)], rtol=1e-9, atol=1e-9)


@pytest.mark.parametrize("scenario", ["cart_figure8", "cart_figure8_paper"])
def test_the_true_robot_is_the_urdfs(scenario):
    """The scenarios' [robot_params] say they are cart.urdf's values: the derived module's defaults (read
    from the URDF at derive time), so that a change of the file reaches the runs."""
    from nhcodegen.runtime.simulation.scenario_schema import load_scenario

    sc = load_scenario(scenario)
    m = nhcodegen.load(sc.module_name)
    assert sc.robot_params == pytest.approx(dict(m.PHYSICAL_DEFAULTS), rel=1e-12)
