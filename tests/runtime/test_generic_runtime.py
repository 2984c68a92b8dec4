"""The runtime is robot-generic: no robot name, scenario name or robot-specific signal name of the
shipped robots appears in the code of nhcodegen/runtime or templates/ (docstrings and comments may
give examples); everything specific reaches the runtime through the generated module's declarations
and the scenario files. And every shipped scenario runs, with figures, on both backends."""

import functools
import io
import json
import tokenize

import numpy as np
import pytest
from conftest import MODULES, ROBOTS, ROOT

import nhcodegen
from nhcodegen.cli import main
from nhcodegen.runtime.planner.plan_scenario import is_plan_scenario
from nhcodegen.runtime.simulation.scenario_files import shipped_scenarios
from nhcodegen.runtime.simulation.scenario_schema import load_scenario

# Theorem III.1's gains and V2 (eq. 17), a kinematic model's name, matplotlib's alpha
GENERIC = {"k_d", "gamma", "lambda", "lambda_", "V2", "unicycle", "alpha"}


def _forbidden() -> set[str]:
    names = set(ROBOTS) | set(MODULES) | set(shipped_scenarios()) | {"fukao", "fukao2000"}
    for mod in MODULES:
        m = nhcodegen.load(mod)
        for key in ("STATE_NAMES", "REF_NAMES", "OUTPUT_NAMES", "PARAM_NAMES"):
            names |= {n for n in getattr(m, key, ()) if len(n) >= 3 or any(ch.isdigit() or ch == "_" for ch in n)}
    return names - GENERIC


def _code_tokens(text: str):
    """NAME tokens and the words of STRING tokens, docstrings and comments left out."""
    start = True
    for tok in tokenize.generate_tokens(io.StringIO(text).readline):
        if tok.type in (tokenize.NEWLINE, tokenize.NL, tokenize.INDENT, tokenize.DEDENT):
            start = tok.type != tokenize.INDENT or start
            if tok.type in (tokenize.NEWLINE, tokenize.NL):
                start = True
            continue
        if tok.type == tokenize.COMMENT:
            continue
        if tok.type == tokenize.STRING and start:
            start = False
            continue  # a docstring or a string statement
        start = False
        if tok.type == tokenize.NAME:
            yield tok.string, tok.start[0]
        elif tok.type in (tokenize.STRING, getattr(tokenize, "FSTRING_MIDDLE", -1)):
            for w in "".join(ch if ch.isalnum() or ch == "_" else " " for ch in tok.string).split():
                yield w, tok.start[0]


def test_no_robot_specific_name_in_shared_runtime_code():
    bad = _forbidden()
    assert {"e1", "v_r", "a2_hat", "diffdrive", "fukao2000", "theta_r"} <= bad  # the check can fail
    hits = []
    for p in sorted([*(ROOT / "nhcodegen" / "runtime").rglob("*.py")]):
        for word, line in _code_tokens(p.read_text()):
            if word in bad:
                hits.append(f"{p.relative_to(ROOT)}:{line}: {word}")
    for p in sorted((ROOT / "templates").rglob("*.j2")):
        words = "".join(ch if ch.isalnum() or ch == "_" else " " for ch in p.read_text()).split()
        hits += [f"{p.relative_to(ROOT)}: {w}" for w in words if w in bad]
    assert hits == []


def test_the_name_check_sees_a_planted_name():
    planted = 'def f(res):\n    """e1 in a docstring is fine."""\n    return res.output("e1")  # comment e2\n'
    assert [w for w, _ in _code_tokens(planted) if w in _forbidden()] == ["e1"]


SIM = sorted(n for n, p in shipped_scenarios().items() if not is_plan_scenario(p))


def test_shipped_scenarios_cover_the_designs():
    pairs = {(load_scenario(n).robot, load_scenario(n).module().CONTROLLER) for n in SIM}
    closed = {p for p in pairs if p[1]}
    assert any(not p[1] for p in pairs)  # a plant-only scenario
    assert len(closed) >= 5  # at least five distinct robot/controller pairs


# the whole horizon of these runs is a test of its own, which checks more of it than that it completes
WHOLE_RUN_ELSEWHERE = {"fukao2000_mujoco": "sampled/test_mujoco_paper_run.py",
                       "fukao2000_noisy": "sampled/test_sampled_runs.py"}


def test_the_whole_runs_left_to_other_tests_are_there():
    for name, where in WHOLE_RUN_ELSEWHERE.items():
        assert name in SIM and f'"{name}"' in (ROOT / "tests" / "runtime" / where).read_text(), (name, where)


def _figure_kind(name: str) -> tuple:
    """What the figures of a run are drawn from, beside its numbers: the generated module (its declared
    outputs and estimates), whether it adapts, whether it is sampled, and on which plant."""
    sc = load_scenario(name)
    return sc.module_name, sc.adaptation, sc.control is not None, (sc.plant or {}).get("kind", "model")


@functools.cache
def drawn() -> frozenset[str]:
    """The first scenario (in SIM's order) of each kind of figures: those draw them (the others' figures
    are the same code on other numbers; a figure takes a fifth of a second, and 18 scenarios drew 158).
    Computed when a test first asks, not at collection."""
    return frozenset({_figure_kind(n): n for n in reversed(SIM)}.values())


def test_the_figures_are_drawn_for_every_kind_of_run():
    assert {_figure_kind(n) for n in drawn()} == {_figure_kind(n) for n in SIM}
    assert {"fukao2000", "fukao2000_mujoco", "fukao2000_noisy", "tractor_trailer", "carlike_open_loop"} <= drawn()
    assert len(drawn()) < len(SIM)


@pytest.mark.parametrize("name", SIM)
def test_every_shipped_scenario_runs_on_both_backends_with_figures(name, tmp_path):
    """Both backends on every shipped scenario; the C run draws the figures where its kind of run
    (_figure_kind) first appears."""
    sc = load_scenario(name)
    t_end = min(sc.t_end, 4.0)  # the Python backend on a shorter horizon; the C one on the whole run below
    out = {}
    for backend in ("python", "c"):  # figures draw the result, whichever backend computed it
        folder = tmp_path / backend
        drawn_here = backend == "c" and name in drawn()
        figures = [] if drawn_here else ["--no-figures"]
        assert main(["simulate", name, "--backend", backend, "--t-end", str(t_end), "--out", str(folder), *figures]) == 0
        figs = {p.name for p in folder.glob("*.png")}
        assert len(figs) >= 4 if drawn_here else not figs, figs
        m = json.loads((folder / "metrics.json").read_text())
        out[backend] = np.genfromtxt(folder / "trajectory.csv", delimiter=",", skip_header=1)
        if sc.control is not None:  # sampled, measured, late: V2 <= 0 is not claimed; the run completes
            assert m["plant"] and m["completed"] and m["diverged"] is None
        elif sc.closed_loop:
            assert m["V2"]["max_increase_between_samples"] <= 1e-8 * max(1.0, m["V2"]["initial"])
    np.testing.assert_allclose(out["python"], out["c"], rtol=1e-9, atol=1e-9)
    if name not in WHOLE_RUN_ELSEWHERE:
        full = nhcodegen.simulate(name, backend="c")
        assert np.all(np.isfinite(full.states)) and full.t[-1] == pytest.approx(sc.t_end)
