"""What a controller asks of its reference (runtime/simulation/conditions.py): a reference outside
REFERENCE_REQUIRES is refused, on both backends, from the API, the command line and sweeps, with one
line naming the input, the time and the value; a reference that breaks REFERENCE_CONVERGES_IF at the
end of the run gets a note in metrics.json and in the summary."""

from __future__ import annotations

import json

import numpy as np
import pytest

import nhcodegen
from nhcodegen.cli import main
from nhcodegen.errors import ScenarioError
from nhcodegen.runtime.simulation.reference_conditions import satisfied
from nhcodegen.runtime.simulation.scenario_files import shipped_scenarios
from nhcodegen.runtime.simulation.sweep import sweep

CIRCLE = shipped_scenarios()["curved_circle"].read_text()
CONSTANT = CIRCLE[CIRCLE.index('kind = "constant"'):CIRCLE.index("w_r = 0.2") + len("w_r = 0.2")]


def curved(reference: str, t_end: float = 8.0, where=None) -> str:
    """curved_circle with its reference inputs replaced and a shorter horizon."""
    assert CONSTANT in CIRCLE
    text = CIRCLE.replace(CONSTANT, reference + "\n#", 1).replace("t_end = 60.0", f"t_end = {t_end}", 1)
    return text.replace("segments = [30.0]", "segments = [4.0]", 1)


@pytest.mark.parametrize(("rule", "values", "expected"), [
    ("positive", [1.0, 1e-12, 0.0, -1.0], [True, False, False, False]),
    ("nonnegative", [1.0, 0.0, -1e-17, -1e-3], [True, True, True, False]),
    ("nonzero", [2.0, -2.0, 1e-12], [True, True, False]),
    ("zero", [0.0, 1e-12, 1e-3], [True, True, False]),
    ("[-1.0, 2.0]", [-1.0, 2.0, 2.1, -1.5], [True, True, False, False]),
])
def test_rules_with_a_tolerance(rule, values, expected):
    assert satisfied(np.array(values), rule).tolist() == expected


@pytest.mark.parametrize("backend", ["python", "c"])
def test_a_reverse_reference_is_refused_before_the_run(tmp_path, backend):
    path = tmp_path / "reverse.toml"
    path.write_text(curved('kind = "constant"\nv_r = -0.4\nw_r = 0.2'))
    with pytest.raises(ScenarioError, match=r"reverse.toml: controller 'curved' requires v_r nonnegative \(its "
                                            r"Lyapunov claim V1_dot <= 0 holds only there\), but the reference has "
                                            r"v_r = -0.4 at t = 0 s"):
        nhcodegen.simulate(path, backend=backend)


def test_a_reference_that_turns_back_midway_is_refused_at_the_first_sample_outside(tmp_path, capsys):
    path = tmp_path / "back.toml"
    path.write_text(curved('kind = "expression"\nv_r = "0.4 - 0.1 * t"\nw_r = "0.2"'))
    out = tmp_path / "out"
    assert main(["simulate", str(path), "--out", str(out), "--no-figures"]) == 2
    err = capsys.readouterr().err.strip()
    assert err.count("\n") == 0 and "requires v_r nonnegative" in err and "v_r = -5e-05 at t = 4.0005 s" in err, err
    assert not out.exists()


def test_a_sweep_refuses_it_too(tmp_path):
    path = tmp_path / "reverse.toml"
    path.write_text(curved('kind = "constant"\nv_r = -0.1\nw_r = 0.2'))
    with pytest.raises(ScenarioError, match="requires v_r nonnegative"):
        sweep(path, samples=2, workers=1)


def test_the_bounds_themselves_are_admitted(tmp_path):
    """v_r = 0 (the reference waits, as the paper's does at t = 0, 25 and 35 s) is inside v_r >= 0."""
    path = tmp_path / "waits.toml"
    path.write_text(curved('kind = "expression"\nv_r = "0.25 * (1 - cos(pi * t / 4))"\nw_r = "0.1"', t_end=8.0))
    res = nhcodegen.simulate(path, backend="c")
    assert res.metrics["reference_conditions"]["requires"] == {"v_r": "nonnegative"}


def test_convergence_notes():
    """The paper's design on the circle (w_r = 0.2, Remark IV.1) is told its convergence needs w_r -> 0;
    on the paper's own reference, and the curved design on the circle, no note."""
    circle = nhcodegen.simulate("fukao2000_circle", backend="c", t_end=12.0)
    rc = circle.metrics["reference_conditions"]
    assert rc["converges_if"] == {"w_r": "zero", "v_r": "positive"} and rc["converges_if_met"] is False
    assert rc["notes"] == ["controller 'fukao' makes the errors converge when, eventually, w_r is zero; the reference "
                           "ends with w_r = 0.2 at t = 12 s, so the errors need not vanish"]
    for name in ("fukao2000", "curved_circle"):
        rc = nhcodegen.simulate(name, backend="c", t_end=12.0).metrics["reference_conditions"]
        assert rc["converges_if_met"] is True and rc["notes"] == []
    assert "reference_conditions" not in nhcodegen.simulate("kanayama_fukao2000", backend="c", t_end=1.0).metrics


def paper(reference: str, t_end: float) -> str:
    """fukao2000 with its reference replaced (the paper's law: converges_if w_r zero, v_r positive)."""
    text = shipped_scenarios()["fukao2000"].read_text()
    start = text.index("[reference]")
    end = text.index("\n[", start + 1) if "\n[" in text[start + 1:] else len(text)
    return (text[:start] + "[reference]\n" + reference + "\n" + text[end:]).replace("t_end = 60.0", f"t_end = {t_end}", 1)


def test_eventually_is_judged_against_the_inputs_own_scale(tmp_path):
    """A w_r that decays to zero is "eventually zero" (no note) although it is 1e-7 at the end; a v_r that
    decays to zero is not "eventually positive" although it stays above zero."""
    decays = tmp_path / "decays.toml"
    decays.write_text(paper('kind = "expression"\nv_r = "0.5"\nw_r = "0.5 * exp(-t / 2)"', 40.0))
    assert nhcodegen.simulate(decays, backend="c").metrics["reference_conditions"]["notes"] == []
    fades = tmp_path / "fades.toml"
    fades.write_text(paper('kind = "expression"\nv_r = "0.5 * exp(-t)"\nw_r = "0"', 20.0))
    notes = nhcodegen.simulate(fades, backend="c").metrics["reference_conditions"]["notes"]
    assert len(notes) == 1 and notes[0].startswith("controller 'fukao' makes the errors converge when, eventually, v_r "
                                                   "is positive; the reference has its smallest value over the last "
                                                   "quarter of the run, v_r = 1.031e-09 at t = 20 s")


def test_requires_is_checked_between_the_samples(tmp_path):
    """A short excursion between two output samples (here 0.5 s apart) is found at the RK4 half steps."""
    path = tmp_path / "blip.toml"
    path.write_text(curved('kind = "expression"\nv_r = "piecewise(t < 2.1, 0.4, t < 2.2, -0.1, 0.4)"\nw_r = "0.2"'))
    with pytest.raises(ScenarioError, match=r"requires v_r nonnegative .* v_r = -0.1 at t = 2.1 s"):
        nhcodegen.simulate(path, backend="c", sample=0.5)


def test_a_sweep_reports_the_notes(tmp_path, capsys):
    out = tmp_path / "sw"
    assert main(["sweep", "fukao2000_circle", "--samples", "2", "--workers", "1", "--out", str(out)]) == 0
    assert "note: controller 'fukao' makes the errors converge when, eventually, w_r is zero" in capsys.readouterr().out
    summary = json.loads((out / "summary.json").read_text())
    assert summary["reference_conditions"]["converges_if_met"] is False


def test_output_into_a_closed_pipe_ends_quietly(tmp_path):
    """`nhcodegen simulate ... | head -1`: no BrokenPipeError traceback."""
    import subprocess
    import sys

    proc = subprocess.run(f"{sys.executable} -m nhcodegen.cli simulate fukao2000_circle --t-end 2 --no-figures "
                          f"--out {tmp_path / 'o'} | head -1", shell=True, capture_output=True, text=True, cwd=tmp_path)
    assert proc.stdout.startswith("fukao2000_circle: 2 s simulated") and "Traceback" not in proc.stderr, proc.stderr


def test_a_reference_that_stops_gets_a_note_on_the_command_line(tmp_path, capsys):
    path = tmp_path / "stops.toml"
    path.write_text(curved('kind = "expression"\nv_r = "0.4 if t < 5 else 0.0"\nw_r = "0.2 if t < 5 else 0.0"'))
    out = tmp_path / "out"
    assert main(["simulate", str(path), "--out", str(out), "--no-figures"]) == 0
    text = capsys.readouterr().out
    assert ("note: controller 'curved' makes the errors converge when, eventually, v_r is positive; the reference "
            "has its smallest value over the last quarter of the run, v_r = 0 at t = 6 s") in text
    metrics = json.loads((out / "metrics.json").read_text())
    assert metrics["reference_conditions"]["converges_if_met"] is False
