"""The sampled-data loop's edges, found by a hostile tester: a controller that fails at the very first
sample, control rates no machine can run, and the --dt override reaching the model plant."""

import json

import pytest
from conftest import ROOT

from nhcodegen.cli import main

NOISY = (ROOT / "nhcodegen" / "scenarios" / "fukao2000_noisy.toml").read_text()


def _scenario(tmp_path, text, name="s.toml"):
    p = tmp_path / name
    p.write_text(text)
    return p


def one_line(capsys, rc):
    err = capsys.readouterr().err.strip()
    assert rc == 2 and len(err.splitlines()) == 1 and "Traceback" not in err, err
    return err


@pytest.mark.parametrize("backend", ["c", "python"])
def test_a_controller_failing_at_the_first_sample_is_one_line(backend, tmp_path, capsys):
    p = _scenario(tmp_path, NOISY.replace("noise = { x = 1e-3, y = 1e-3, phi = 1e-3 }", "noise = { x = 1e300 }"))
    out = tmp_path / "o"
    err = one_line(capsys, main(["simulate", str(p), "--backend", backend, "--no-figures", "--out", str(out)]))
    assert "at t = 0 s" in err and "the run stopped at its first sample" in err
    assert not out.exists()


@pytest.mark.parametrize(("rate", "message"), [
    ("1e7", "1.2e+09 control periods of 1e-07 s over 120 s, the plant at 1e-07 s) needs 1.2e+09 steps, more than "
            "the budget of 2e+08 (lower control.rate"),
    ("1e5", "GiB, more than the budget of 4 GiB (lower control.rate"),
])
def test_a_control_rate_over_the_budget_is_refused_before_the_run(rate, message, tmp_path, capsys):
    p = _scenario(tmp_path, NOISY.replace("rate = 50.0 ", f"rate = {rate} "))
    out = tmp_path / "o"
    err = one_line(capsys, main(["simulate", str(p), "--no-figures", "--out", str(out)]))
    assert message in err
    assert not out.exists()


def test_dt_on_the_command_line_is_the_model_plants_step(tmp_path):
    p = _scenario(tmp_path, NOISY.replace("t_end = 120.0", "t_end = 2.0"))
    steps = {}
    for dt in ("0.001", "0.005", "0.05"):  # 0.05: longer than the 20 ms period, which then bounds the step
        out = tmp_path / f"o{dt}"
        assert main(["simulate", str(p), "--dt", dt, "--no-figures", "--out", str(out)]) == 0
        steps[dt] = json.loads((out / "metrics.json").read_text())["plant_diagnostics"]["timestep"]
    assert steps == {"0.001": 0.001, "0.005": 0.005, "0.05": 0.02}


def test_adaptation_off_with_robust_laws_is_refused(tmp_path, capsys):
    p = _scenario(tmp_path, NOISY.replace("[adaptation]\n", "[adaptation]\nenabled = false\n"))
    err = one_line(capsys, main(["simulate", str(p), "--no-figures", "--out", str(tmp_path / "o")]))
    assert "key 'adaptation.leakage' modifies the update laws, which adaptation.enabled = false turns off" in err


def test_a_fine_plant_step_is_charged_for_the_rows_a_sampled_run_stores():
    """One row per control period, not per plant step: the continuous run's memory estimate (a row per
    step) refused a 2 us model-plant step (a reviewer); here a budget between the two."""
    import nhcodegen
    from nhcodegen.runtime.simulation.budget import Budget
    from nhcodegen.runtime.simulation.scenario_schema import load_scenario

    sc = load_scenario(ROOT / "nhcodegen" / "scenarios" / "fukao2000_noisy.toml")
    res = nhcodegen.simulate(sc, backend="c", t_end=2.0, dt=1e-4, budget=Budget(max_memory_bytes=2_000_000))
    assert res.metrics["completed"] and res.t.size == 101
