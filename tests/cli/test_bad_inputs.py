"""The catalogue of bad inputs: every one ends in one line naming what is wrong (exit status 2 on the
command line, an NhcodegenError from the API), never a traceback, a hang or a silent wrong result, and
no output is left behind. Classes: scenario files, command-line options, output folders, robot
descriptions, planning files, the Python API. (Bad values inside the generated functions themselves
are covered by the backend agreement tests.)"""

from __future__ import annotations

import textwrap
from pathlib import Path

import numpy as np
import pytest

import nhcodegen
from nhcodegen.cli import main
from nhcodegen.errors import NhcodegenError
from nhcodegen.runtime.simulation.scenario_files import shipped_scenarios

ROOT = Path(__file__).resolve().parents[2]
BASE = shipped_scenarios()["fukao2000"].read_text()
PLAN = shipped_scenarios()["gnron_circle"].read_text()
UNI = (ROOT / "derive" / "unicycle.py").read_text()


def sub(text: str, old: str, new: str) -> str:
    assert old in text, old
    return text.replace(old, new, 1)


def ref(table: str) -> str:
    """fukao2000 with its [reference] table replaced."""
    start = BASE.index("[reference]")
    end = BASE.index("\n[", start + 1) if "\n[" in BASE[start + 1:] else len(BASE)
    return BASE[:start] + table + "\n" + BASE[end:]


SCENARIOS = [
    ("missing name", sub(BASE, 'name = "fukao2000"', ""), "missing key 'name'"),
    ("missing t_end", sub(BASE, "t_end = 60.0", ""), "missing key 't_end'"),
    ("t_end zero", sub(BASE, "t_end = 60.0", "t_end = 0.0"), "key 't_end' must be positive"),
    ("t_end string", sub(BASE, "t_end = 60.0", 't_end = "60"'), "key 't_end' must be a number"),
    ("dt zero", sub(BASE, "dt = 0.001", "dt = 0.0"), "key 'dt' must be positive"),
    ("dt above t_end", sub(BASE, "dt = 0.001", "dt = 100.0"), "key 'dt' (100) is larger than t_end"),
    ("dt nan", sub(BASE, "dt = 0.001", "dt = nan"), "key 'dt' is not a finite number"),
    ("unknown top key", sub(BASE, 'name = "fukao2000"', 'name = "fukao2000"\ncolour = 3'), "unknown key 'colour'"),
    ("robot not a string", sub(BASE, 'robot = "diffdrive"', "robot = 5"), "key 'robot' must be a string"),
    ("robot unknown", sub(BASE, 'robot = "diffdrive"', 'robot = "tank"'), "no generated robot 'tank'"),
    ("controller unknown", sub(BASE, 'robot = "diffdrive"', 'robot = "diffdrive"\ncontroller = "nosuch"'),
     "has no controller 'nosuch'"),
    ("controller not a string", sub(BASE, 'robot = "diffdrive"', 'robot = "diffdrive"\ncontroller = 3'),
     "key 'controller' must be a string"),
    ("robot_params missing", sub(BASE, "b = 0.75 ", "#"), "missing key 'robot_params.b'"),
    ("robot_params extra", sub(BASE, "b = 0.75 ", "b = 0.75\nbb = 1.0 "), "unknown key 'robot_params.bb'"),
    ("r zero", sub(BASE, "r = 0.15 ", "r = 0.0 "), "key 'robot_params.r' = 0 must be positive"),
    ("b negative", sub(BASE, "b = 0.75 ", "b = -0.75 "),
     "key 'robot_params.b' = -0.75 must be positive (the domain diffdrive declares)"),
    ("body mass zero", sub(BASE, "m_c = 30.0", "m_c = 0.0"), "key 'robot_params.m_c' = 0 must be positive"),
    ("inertia negative", sub(BASE, "I_c = 15.625", "I_c = -1.0"), "key 'robot_params.I_c' = -1 must be positive"),
    ("offset negative", sub(BASE, "d = 0.3 ", "d = -0.3 "), "key 'robot_params.d' = -0.3 must be nonnegative"),
    ("K1 negative", sub(BASE, "K1 = 5.0 ", "K1 = -5.0 "),
     "key 'gains.K1' = -5 must be positive (the domain controller 'fukao' of diffdrive declares)"),
    ("K2 zero", sub(BASE, "K2 = 5.0 ", "K2 = 0.0 "), "key 'gains.K2' = 0 must be positive"),
    ("gamma negative", sub(BASE, "gamma = 5.0 ", "gamma = -1.0 "), "key 'gains.gamma' = -1 must be positive"),
    ("lambda zero", sub(BASE, "lambda = 5.0 ", "lambda = 0.0 "), "key 'gains.lambda' = 0 must be positive"),
    ("k_d negative", sub(BASE, "k_d = 5.0 ", "k_d = -5.0 "), "key 'gains.k_d' = -5 must be positive"),
    ("delta above the estimate", sub(BASE, "delta = 0.5 ", "delta = 50.0 "), "key 'initial.a2_hat' = 2.5 is below"),
    ("estimate below its projection", sub(BASE, "a2_hat = 2.5 ", "a2_hat = 0.1 "), "key 'initial.a2_hat' = 0.1 is below"),
    ("initial not a number", sub(BASE, "y = -0.5 ", 'y = "a" '), "key 'initial.y' must be a number"),
    ("initial missing", sub(BASE, "\nx = 0.0", "\n"), "missing key 'initial.x'"),
    ("initial extra", sub(BASE, "\nx = 0.0", "\nx = 0.0\nz = 1.0"), "unknown key 'initial.z'"),
    ("reference kind", ref('[reference]\nkind = "bogus"'), "key 'reference.kind' must be one of"),
    ("reference constant key", ref('[reference]\nkind = "constant"\nv = 0.3'), "unknown key 'reference.v'"),
    ("expression missing", ref('[reference]\nkind = "expression"\nv_r = "0.4"'), "missing key 'reference.w_r'"),
    ("expression syntax", ref('[reference]\nkind = "expression"\nv_r = "0.4 *"\nw_r = "0"'), "not a valid expression"),
    ("expression name", ref('[reference]\nkind = "expression"\nv_r = "0.4 * s"\nw_r = "0"'), "unknown name 's'"),
    ("expression function", ref('[reference]\nkind = "expression"\nv_r = "erf(t)"\nw_r = "0"'), "unknown function 'erf'"),
    ("expression attribute", ref('[reference]\nkind = "expression"\nv_r = "t.__class__"\nw_r = "0"'), "is not allowed"),
    ("expression import", ref('[reference]\nkind = "expression"\nv_r = "__import__(\'os\')"\nw_r = "0"'),
     "unknown function '__import__'"),
    ("expression string", ref('[reference]\nkind = "expression"\nv_r = "\'a\'"\nw_r = "0"'), "is not a number"),
    ("expression piecewise", ref('[reference]\nkind = "expression"\nv_r = "piecewise(t < 1, 0)"\nw_r = "0"'),
     "piecewise takes (condition, value, ..., default)"),
    ("expression arity", ref('[reference]\nkind = "expression"\nv_r = "sin(t, 2)"\nw_r = "0"'), "sin takes 1 argument"),
    ("expression not text", ref('[reference]\nkind = "expression"\nv_r = [1]\nw_r = "0"'), "must be an expression of t"),
    ("sampled missing file", ref('[reference]\nkind = "sampled"\nfile = "nosuch.csv"'), "no such file"),
    ("sampled ragged", ref('[reference]\nkind = "sampled"\nfile = "ragged.csv"'), "not a rectangular CSV"),
    ("sampled column", ref('[reference]\nkind = "sampled"\nfile = "nocol.csv"'), "lacks the column 'w_r'"),
    ("sampled short", ref('[reference]\nkind = "sampled"\nfile = "short.csv"'), "shorter than the run"),
    ("sampled order", ref('[reference]\nkind = "sampled"\nfile = "order.csv"'), "t must be strictly increasing"),
    ("paper radius", ref('[reference]\nkind = "paper"\nradius = -1.0'), "key 'reference.radius' must be positive"),
    ("reference not a table", BASE.replace("[reference]", "[reference_]") + "\n", "unknown key 'reference_'"),
    ("waypoints one point", ref('[reference]\nkind = "waypoints"\npoints = [[0.0, 0.0]]'),
     "key 'reference.points' must be a list of at least 2 points"),
    ("waypoints not points", ref('[reference]\nkind = "waypoints"\npoints = [1, 2, 3]'), "key 'reference.points'"),
    ("waypoints coincide", ref('[reference]\nkind = "waypoints"\npoints = [[0.0, 0.0], [0.0, 0.0], [0.0, 0.0]]'),
     "the path has no length"),
    ("segments decreasing", sub(BASE, "segments = [25.0, 35.0]", "segments = [35.0, 25.0]"), "must increase strictly"),
    ("segment labels", sub(BASE, 'labels = ["straight", "S-curve", "straight"]', 'labels = ["a"]'),
     "key 'metrics.labels' must be 3 strings"),
    ("metrics key", sub(BASE, "segments = [25.0, 35.0]", "segments = [25.0, 35.0]\nbins = 3"), "unknown key 'metrics.bins'"),
    ("figures shade", sub(BASE, "shade = [[25.0, 35.0]]", "shade = [25.0]"), "key 'figures.shade' must be a list"),
    ("adaptation", BASE + '\n[adaptation]\nenabled = "yes"\n', "[adaptation] takes enabled = true | false"),
    ("sweep relative", BASE + "\n[sweep]\nrelative = 2.0\n", "key 'sweep.relative' must be in [0, 1)"),
    ("sweep seed", BASE + "\n[sweep]\nseed = -1\n", "key 'sweep.seed' must be a non-negative integer"),
    ("sweep range name", BASE + "\n[sweep]\nranges = {bogus = [1.0, 2.0]}\n", "unknown key 'sweep.ranges.bogus'"),
    ("sweep range order", BASE + "\n[sweep]\nranges = {b = [2.0, 1.0]}\n", "key 'sweep.ranges.b' needs low < high"),
    ("not TOML", BASE + "\n[[[\n", "not valid TOML"),
    ("gains missing", BASE.replace("[gains]", "[gainz]"), "unknown key 'gainz'"),
    ("inputs with a controller", BASE + '\n[inputs]\nkind = "constant"\n', "key 'inputs'"),
]


def _write_refs(folder: Path) -> None:
    (folder / "ragged.csv").write_text("t,v_r,w_r\n0,0.1,0\n1,0.2\n2,0.3,0,9\n")
    (folder / "nocol.csv").write_text("t,v_r\n0,0.1\n100,0.2\n")
    (folder / "short.csv").write_text("t,v_r,w_r\n0,0.1,0\n10,0.2,0\n")
    (folder / "order.csv").write_text("t,v_r,w_r\n0,0.1,0\n5,0.2,0\n3,0.3,0\n100,0.3,0\n")


def _one_line(capsys, rc, message):
    err = capsys.readouterr().err
    assert rc == 2, err
    assert message in err, err
    assert len(err.strip().splitlines()) == 1, err
    assert "Traceback" not in err
    return err


@pytest.mark.parametrize("case, text, message", SCENARIOS, ids=[c[0] for c in SCENARIOS])
def test_bad_scenario_file(tmp_path, capsys, case, text, message):
    _write_refs(tmp_path)
    p = tmp_path / "bad.toml"
    p.write_text(text)
    out = tmp_path / "out"
    _one_line(capsys, main(["simulate", str(p), "--no-figures", "--out", str(out)]), message)
    assert not out.exists()


def test_binary_scenario_file(tmp_path, capsys):
    p = tmp_path / "bad.toml"
    p.write_bytes(b"\xff\xfe\x00garbage")
    _one_line(capsys, main(["simulate", str(p), "--out", str(tmp_path / "o")]), "cannot read the file")


CLI = [
    ("no such scenario", ["simulate", "nosuch"], "no such file, and no shipped scenario"),
    ("backend", ["simulate", "fukao2000", "--backend", "fortran"], "argument --backend: invalid choice"),
    ("method", ["simulate", "fukao2000", "--method", "euler"], "argument --method: invalid choice"),
    ("dt negative", ["simulate", "fukao2000", "--dt", "-1"], "dt (--dt) must be a positive finite number"),
    ("dt text", ["simulate", "fukao2000", "--dt", "abc"], "argument --dt: invalid float value"),
    ("t_end zero", ["simulate", "fukao2000", "--t-end", "0"], "t_end (--t-end) must be a positive finite number"),
    ("t_end nan", ["simulate", "fukao2000", "--t-end", "nan"], "t_end (--t-end) must be a positive finite number"),
    ("t_end below a step", ["simulate", "fukao2000", "--t-end", "0.0001"], "dt (0.001) is larger than t_end"),
    ("sample not a multiple", ["simulate", "fukao2000", "--sample", "0.0015"], "must be a multiple of dt"),
    ("dt above the sample", ["simulate", "fukao2000", "--dt", "0.5"], "dt (0.5 s) is larger than the output interval"),
    ("sample above the horizon", ["simulate", "fukao2000", "--t-end", "1", "--sample", "5"],
     "shorter than one output interval"),
    ("step budget", ["simulate", "fukao2000", "--t-end", "1e9"], "more than the budget"),
    ("memory budget", ["simulate", "fukao2000", "--t-end", "1e5", "--sample", "0.001"], "GiB, more than the budget"),
    ("memory budget of the samples", ["simulate", "fukao2000", "--backend", "python", "--t-end", "1e5", "--sample", "100"],
     "the reference at every half step"),
    ("compare a plant", ["simulate", "carlike_open_loop", "--compare", "--t-end", "1"], "--compare needs a controller"),
    ("plan no such", ["plan", "nosuch"], "no such file, and no shipped scenario"),
    ("plan a simulation scenario", ["plan", "fukao2000"], "a simulation scenario (it names a robot) where a planning one"),
    ("sweep a plant", ["sweep", "carlike_open_loop", "--samples", "2"], "has no controller"),
    ("sweep samples text", ["sweep", "fukao2000", "--samples", "x"], "argument --samples: invalid int value"),
    ("sweep no samples", ["sweep", "fukao2000"], "the following arguments are required: --samples"),
    ("unknown command", ["fly"], "argument COMMAND: invalid choice"),
    ("derive no such robot", ["derive", "nosuch"], "no description"),
]


@pytest.mark.parametrize("case, argv, message", CLI, ids=[c[0] for c in CLI])
def test_bad_command_line(tmp_path, capsys, case, argv, message):
    out = tmp_path / "out"
    extra = [] if argv[0] in ("fly",) else (["--out", str(out)] if argv[0] != "derive" else [])
    try:
        rc = main([*argv, *extra])
    except SystemExit as exc:  # argparse
        rc = exc.code
    _one_line(capsys, rc, message)
    assert not out.exists()


def _outs(tmp: Path):
    (tmp / "file.txt").write_text("x")
    (tmp / "foreign").mkdir()
    (tmp / "foreign" / "notes.txt").write_text("mine")
    return [
        ("empty", "", "--out is empty"),
        ("a file", str(tmp / "file.txt"), "is an existing file, not a folder"),
        ("under /proc", "/proc/nhcodegen-out/x", "cannot"),
        ("a foreign folder", str(tmp / "foreign"), "is not empty and was not written by nhcodegen"),
    ]


@pytest.mark.parametrize("k", range(4))
@pytest.mark.parametrize("command", ["simulate", "plan"])
def test_bad_output_folder(tmp_path, capsys, k, command):
    _case, out, message = _outs(tmp_path)[k]
    scenario = "fukao2000" if command == "simulate" else "gnron_circle"
    _one_line(capsys, main([command, scenario, "--no-figures", "--out", out]), message)
    assert (tmp_path / "foreign" / "notes.txt").read_text() == "mine"


def test_reused_output_folder_is_replaced_whole(tmp_path, capsys):
    out = tmp_path / "r"
    assert main(["simulate", "fukao2000", "--t-end", "2", "--out", str(out)]) == 0
    assert (out / "errors.png").exists()
    assert main(["simulate", "fukao2000", "--t-end", "2", "--no-figures", "--out", str(out)]) == 0
    assert not (out / "errors.png").exists()  # no old figure beside the new CSV
    assert (out / "trajectory.csv").exists()


ROBOT_FILE = "robot = Robot("
DESCRIPTIONS = [
    ("syntax error", "uni", UNI.replace("S = sp.Matrix(", "S = sp.Matrix((", 1), "syntax error"),
    ("undefined name", "uni", UNI.replace("S = sp.Matrix(", "S = undefined_name + sp.Matrix(", 1), "NameError"),
    ("exception", "uni", UNI.replace("S = sp.Matrix(", "S = 1 / 0 + sp.Matrix(", 1), "ZeroDivisionError"),
    ("nan parameter", "uni", UNI.replace("m: 10.0", 'm: float("nan")'), "parameter 'm' has the non-finite value nan"),
    ("name differs", "mybot", UNI, "defines the robot 'uni'"),
    ("no robot", "uni", "x = 1\n", "defines no `robot = Robot(...)`"),
    ("rank of A", "uni", UNI.replace("A=sp.Matrix([[s, -c, 0]]),", "A=sp.Matrix([[s, -c, 0], [s, -c, 0]]),"),
     "nu has 2 entries, expected n - m"),
    ("nominal outside its domain", "uni", UNI.replace("m: 10.0", "m: -10.0"), "parameter 'm' = -10 is outside its domain"),
    ("domain of a stranger", "uni", UNI.replace('domains={m: "positive"', 'domains={sp.Symbol("zz"): "positive"'),
     "domain given for 'zz'"),
    ("domain word", "uni", UNI.replace('domains={m: "positive"', 'domains={m: "big"'), "domain of 'm' must be one of"),
    ("controller name", "uni", sub(UNI, 'description="")', 'description="", name="my controller")'),
     "the name must be a Python identifier"),
    ("errors group", "uni", UNI + '\nimport dataclasses\ncontroller = dataclasses.replace(controller, errors="tracking")\n',
     "errors = 'tracking' is not one of its outputs"),
    ("two controllers of one name", "uni", UNI + "\ncontrollers = [controller, controller]\n", "two controllers are named"),
    ("non-linear unknown", "uni", UNI.replace("U=0,", "U=sp.sin(m * x),"), "parameter 'm' enters"),
    ("undeclared symbol", "uni", UNI.replace("T=m / 2 *", "T=sp.Symbol('zeta') * m / 2 *"), "undeclared symbol(s) zeta"),
    ("pose", "uni", UNI.replace("pose=(x, y, phi),", "pose=(x, y),", 1), "pose must name three coordinates"),
]


@pytest.mark.parametrize("case, stem, text, message", DESCRIPTIONS, ids=[c[0] for c in DESCRIPTIONS])
def test_bad_description(tmp_path, capsys, case, stem, text, message):
    d = tmp_path / "derive"
    d.mkdir()
    (d / f"{stem}.py").write_text(text.replace('name="unicycle"', 'name="uni"'))
    out = tmp_path / "gen"
    _one_line(capsys, main(["derive", "--derive-dir", str(d), "--out", str(out), stem]), message)
    assert not (out / "uni").exists() and not (out / "unicycle").exists()


def test_a_controller_declaration_error_names_the_robot_file_and_line(tmp_path, capsys):
    d = tmp_path / "derive"
    d.mkdir()
    (d / "uni.py").write_text(sub(UNI.replace('name="unicycle"', 'name="uni"'), 'description="")',
                                  'description="", name="k k")'))
    assert main(["derive", "--derive-dir", str(d), "--out", str(tmp_path / "gen"), "uni"]) == 2
    err = capsys.readouterr().err
    assert err.startswith(f"nhcodegen: error: uni: {d / 'uni.py'}:") and ": controller 'k k': the name must be" in err, err


def test_controller_module_colliding_with_a_description(tmp_path, capsys):
    d = tmp_path / "derive"
    d.mkdir()
    (d / "uni.py").write_text(UNI.replace('name="unicycle"', 'name="uni"') + "\ncontrollers = [controller, "
                              "__import__('dataclasses').replace(controller, name='two')]\n")
    (d / "uni_two.py").write_text(UNI.replace('name="unicycle"', 'name="uni_two"'))
    _one_line(capsys, main(["derive", "--derive-dir", str(d), "--out", str(tmp_path / "gen"), "uni"]),
              "is also the name of a description")


def test_derive_outside_a_checkout(tmp_path, capsys, monkeypatch):
    monkeypatch.chdir(tmp_path)
    _one_line(capsys, main(["derive"]), f"no robot descriptions (*.py) in {tmp_path / 'derive'}")


PLANS = [
    ("start in an obstacle", sub(PLAN, "start = [5.3, 12.0]", "start = [5.0, 5.2]"), "key 'start' [5.0, 5.2] is inside"),
    ("rho0 zero", sub(PLAN, "rho0 = 2.0", "rho0 = 0.0"), "key 'rho0' must be positive"),
    ("n empty", sub(PLAN, "n = [0.5, 1.0, 2.0]", "n = []"), "key 'n' must be a positive number or a list"),
    ("xi text", sub(PLAN, "xi = 1.0", 'xi = "a"'), "key 'xi' must be a number"),
    ("m three", sub(PLAN, "m = 2 ", "m = 3 "), "key 'm' must be 1 or 2"),
    ("potentials", sub(PLAN, 'potentials = ["classic", "new"]', 'potentials = ["bogus"]'), "key 'potentials' must be"),
    ("max_iterations", sub(PLAN, "max_iterations = 6000", "max_iterations = 0"), "key 'max_iterations' must be a positive"),
    ("window", sub(PLAN, "window = 200", "window = 1"), "key 'window' must be an integer > 1"),
    ("obstacle kind", sub(PLAN, 'kind = "circle"', 'kind = "cube"'), "must be circle, point or wall"),
    ("obstacle key", sub(PLAN, "radius = 1.0", "radius = 1.0\ncolour = 2"), "unknown key 'obstacles[0].colour'"),
    ("obstacle missing", sub(PLAN, "radius = 1.0", ""), "missing key 'obstacles[0].radius'"),
    ("track potential", sub(PLAN, 'potential = "new"', 'potential = "old"'), "key 'track.potential' must be"),
    ("track scenario missing", sub(PLAN, 'scenario = "fukao2000"', ""), "key 'track.scenario' must name"),
    ("track key", sub(PLAN, "v_max = 0.4", "v_maximum = 0.4"), "unknown key 'track.v_maximum'"),
    ("point", sub(PLAN, "goal = [5.0, 6.5]", "goal = [5.0]"), "key 'goal' must be a point [x, y]"),
]


@pytest.mark.parametrize("case, text, message", PLANS, ids=[c[0] for c in PLANS])
def test_bad_planning_file(tmp_path, capsys, case, text, message):
    p = tmp_path / "bad.toml"
    p.write_text(text)
    out = tmp_path / "out"
    _one_line(capsys, main(["plan", str(p), "--no-figures", "--out", str(out)]), message)
    assert not out.exists()


def test_tracking_with_a_plant_only_scenario(tmp_path, capsys):
    p = tmp_path / "bad.toml"
    p.write_text(sub(PLAN, 'scenario = "fukao2000"', 'scenario = "carlike_open_loop"'))
    _one_line(capsys, main(["simulate", str(p), "--no-figures", "--out", str(tmp_path / "o")]), "cannot track a path")


def _api_cases():
    from nhcodegen.runtime.planner.plan_scenario import load_plan_scenario
    from nhcodegen.runtime.simulation.budget import Budget
    from nhcodegen.runtime.simulation.controller_object import AdaptiveController
    from nhcodegen.runtime.simulation.reference import SampledReference
    from nhcodegen.runtime.simulation.scenario_schema import load_scenario

    plan = load_plan_scenario("gnron_circle")
    g = nhcodegen.load("diffdrive", "c")
    return [
        ("load unknown robot", lambda: nhcodegen.load("nosuch"), "no generated robot 'nosuch'"),
        ("load bad name", lambda: nhcodegen.load("../etc"), "is not a Python identifier"),
        ("load backend", lambda: nhcodegen.load("diffdrive", "fortran"), "unknown backend 'fortran'"),
        ("simulate method", lambda: nhcodegen.simulate("fukao2000", method="euler"), "unknown method 'euler'"),
        ("simulate backend", lambda: nhcodegen.simulate("fukao2000", backend="gpu"), "unknown backend 'gpu'"),
        ("C function shape", lambda: g.S(np.zeros(4), np.zeros(8)), "S: argument 'q' has shape (4,)"),
        ("controller design", lambda: AdaptiveController("diffdrive", {"K1": 1.0}, np.zeros(3), {}), "design lacks"),
        ("scenario dict", lambda: load_scenario({"name": "x"}), "missing key 'robot'"),
        ("force at the goal", lambda: plan.field("new", 0.5).force(plan.goal), "has no limit there"),
        ("sampled order", lambda: SampledReference([0.0, 0.0], {"v": [1.0, 1.0]}), "strictly increasing"),
        ("wall budget", lambda: nhcodegen.simulate("fukao2000", backend="python", t_end=5.0, budget=Budget(max_wall_s=0.0)),
         "wall-time budget"),
        ("evaluation budget", lambda: nhcodegen.simulate("fukao2000", method="solve_ivp", t_end=5.0,
                                                         budget=Budget(max_evaluations=50)), "evaluations at t ="),
    ]


API_IDS = ["load unknown robot", "load bad name", "load backend", "simulate method", "simulate backend", "C function shape",
           "controller design", "scenario dict", "force at the goal", "sampled order", "wall budget", "evaluation budget"]


@pytest.mark.parametrize("k", range(len(API_IDS)), ids=API_IDS)
def test_bad_api_call(k):
    case, call, message = _api_cases()[k]
    assert case == API_IDS[k]
    with pytest.raises(NhcodegenError) as info:
        call()
    assert message in str(info.value), str(info.value)
    assert "\n" not in str(info.value).strip()


def test_the_catalogue_is_large():
    n = len(SCENARIOS) + 1 + len(CLI) + 8 + 1 + len(DESCRIPTIONS) + 2 + len(PLANS) + 1 + len(API_IDS)
    assert n >= 100, n


def test_a_description_file_with_a_robot_keeps_the_template_honest():
    assert ROBOT_FILE in UNI and textwrap.dedent(UNI) == UNI


def test_a_signal_named_e_given_later_is_not_eulers_number():
    """v = "0.1 * e" with a signal e given after v read Euler's e, silently; t cannot name a signal; a
    constant's refusal says why."""
    from nhcodegen.errors import ScenarioError
    from nhcodegen.runtime.simulation.expression import parse_signals

    with pytest.raises(ScenarioError, match=r"'e' is a signal given after this one: a signal may use only those before it"):
        parse_signals({"v": "0.3 + 0.1 * e", "e": "sin(t)"}, "reference")
    _, out, _ = parse_signals({"e": "sin(t)", "v": "0.3 + 0.1 * e"}, "reference")
    assert set(out) == {"e", "v"}
    with pytest.raises(ScenarioError, match=r"reference.t: a signal named 't' cannot be given as an expression"):
        parse_signals({"t": "1.0"}, "reference")
