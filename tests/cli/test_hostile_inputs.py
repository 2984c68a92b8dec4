"""The catalogue of bad inputs, third pass (issue 22): hostile inputs by class. Every case ends in one
line naming what is wrong (exit status 2 on the command line, an NhcodegenError from the API), never
a traceback, a crash or a silent wrong result, and nothing is written or deleted. The command-line
cases run in-process (``main(argv)``); a subprocess only where it is the point (environment
variables, the current folder's packages, signals).

Classes: 1 paths escape, 2 untrusted code, 3 memory safety (sizes and counts that reach C),
4 unbudgeted work, 5 integrity of --resume, 6 tracebacks, 7 silent and wrong, 8 vague messages.
"""

from __future__ import annotations

import os
import shutil
import signal
import subprocess
import sys
import time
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
UNI = (Path(__file__).parent / "data" / "unicycle_by_hand.py").read_text().replace('name="unicycle"', 'name="uni"')


def sub(text: str, old: str, new: str) -> str:
    assert old in text, old
    return text.replace(old, new, 1)


def ref(table: str) -> str:
    """fukao2000 with its [reference] table replaced."""
    start = BASE.index("[reference]")
    end = BASE.index("\n[", start + 1) if "\n[" in BASE[start + 1:] else len(BASE)
    return BASE[:start] + table + "\n" + BASE[end:]


def snapshot(folder: Path) -> dict[str, bytes]:
    """Every file under ``folder`` (symbolic links as their target's name): what must not change."""
    out = {}
    for p in sorted(folder.rglob("*")):
        if p.is_symlink():
            out[str(p.relative_to(folder))] = os.readlink(p).encode()
        elif p.is_file():
            out[str(p.relative_to(folder))] = p.read_bytes()
    return out


def one_line(capsys, rc, message: str) -> str:
    err = capsys.readouterr().err
    assert rc == 2, err
    assert message in err, err
    assert len(err.strip().splitlines()) == 1, err
    assert "Traceback" not in err
    return err


def run_cli(argv: list[str]) -> int:
    try:
        return main(argv)
    except SystemExit as exc:  # argparse
        return int(exc.code or 0)


# ---------------------------------------------------------------------------------------------------
# 1. Paths escape
# ---------------------------------------------------------------------------------------------------

CONFIG_PATHS = [
    ("filename up", "python.filename=../../x.py", "filename must be a plain module file name"),
    ("filename absolute", "python.filename=/tmp/nhcodegen-x.py", "filename must be a plain module file name"),
    ("filename in a folder", "python.filename=sub/x.py", "filename must be a plain module file name"),
    ("filename not python", "python.filename=x.sh", "filename must be a plain module file name"),
    ("filename empty", "python.filename=", "filename must be a plain module file name"),
    ("filename hidden", "python.filename=.x.py", "filename must be a plain module file name"),
    ("template up", "python.template=../../etc/passwd", "template must be one of templates/python/"),
    ("template absolute", "python.template=/etc/passwd", "template must be one of templates/python/"),
    ("template missing", "python.template=nosuch.j2", "template must be one of templates/python/"),
    ("prefix path", "c.prefix=../x", "prefix must be a C identifier"),
    ("prefix empty", "c.prefix=", "prefix must be a C identifier"),
    ("real", "c.real=long double", "real must be double or float"),
    ("unknown option", "c.colour=red", "unknown option 'colour'"),
    ("unknown backend", "rust.x=1", "unknown backend 'rust'"),
    ("no dot", "filename=x.py", "--config takes backend.key=value"),
    ("no value", "c.real", "--config takes backend.key=value"),
    ("bool", "c.hoist_parameters=maybe", "must be true or false"),
]


@pytest.mark.parametrize("case, item, message", CONFIG_PATHS, ids=[c[0] for c in CONFIG_PATHS])
def test_config_cannot_point_outside(tmp_path, capsys, case, item, message):
    d = tmp_path / "derive"
    d.mkdir()
    (d / "uni.py").write_text(UNI)
    before = snapshot(tmp_path)
    rc = run_cli(["derive", "--derive-dir", str(d), "--out", str(tmp_path / "gen"), "--config", item, "uni"])
    one_line(capsys, rc, message)
    assert snapshot(tmp_path) == before
    assert not Path("/tmp/nhcodegen-x.py").exists()


BAD_NAMES = [("dot dot", ".."), ("up", "../escape"), ("absolute", "/tmp/nhcodegen-escape"), ("empty", ""),
             ("nested", "a/b"), ("dot", "."), ("backslash", "a\\\\b"), ("space", "my run"), ("long", "x" * 101)]


@pytest.mark.parametrize("command", ["simulate", "plan", "sweep"])
@pytest.mark.parametrize("case, name", BAD_NAMES, ids=[c[0] for c in BAD_NAMES])
def test_scenario_name_cannot_direct_the_output(tmp_path, capsys, monkeypatch, command, case, name):
    monkeypatch.chdir(tmp_path)
    text = PLAN if command == "plan" else BASE
    old = 'name = "gnron_circle"' if command == "plan" else 'name = "fukao2000"'
    p = tmp_path / "s.toml"
    p.write_text(sub(text, old, f'name = "{name}"'))
    extra = ["--samples", "2", "--workers", "1"] if command == "sweep" else ["--no-figures"]
    before = snapshot(tmp_path)
    one_line(capsys, run_cli([command, str(p), *extra]), "cannot name the default output folder results/<name>")
    assert snapshot(tmp_path) == before and not (tmp_path / "results").exists()
    assert not Path("/tmp/nhcodegen-escape").exists()


def _derived_folder(tmp_path: Path) -> tuple[Path, Path]:
    """A derive folder with uni.py and an --out folder with a previously derived-looking uni/."""
    d = tmp_path / "derive"
    d.mkdir()
    (d / "uni.py").write_text(UNI)
    out = tmp_path / "gen"
    (out / "uni").mkdir(parents=True)
    (out / "uni" / "__init__.py").write_text('"""generated by nhcodegen"""\nDIGEST = "00"\n')
    return d, out


OUT_FOLDERS = [
    ("a file of one's own", lambda o: (o / "uni" / "notes.txt").write_text("mine"), "holds 'notes.txt'"),
    ("a folder of one's own", lambda o: (o / "uni" / "build").mkdir(), "holds 'build'"),
    ("not derived", lambda o: (o / "uni" / "__init__.py").write_text("x = 1\n"), "is not a folder nhcodegen derived"),
    ("no __init__", lambda o: (o / "uni" / "__init__.py").unlink(), "is not a folder nhcodegen derived"),
    ("a file", lambda o: ((o / "uni" / "__init__.py").unlink(), (o / "uni").rmdir(), (o / "uni").write_text("x")),
     "is a file"),
    ("a symbolic link", lambda o: ((o / "uni" / "__init__.py").unlink(), (o / "uni").rmdir(),
                                   (o / "elsewhere").mkdir(), (o / "uni").symlink_to(o / "elsewhere")),
     "is a symbolic link"),
]


def test_simulate_does_not_delete_a_file_put_into_its_earlier_output(tmp_path, capsys):
    """The output marker lists the files a run wrote; a file of one's own put there since is not deleted by
    the next run into the same --out (derive's rule): refused in one line, everything kept."""
    out = tmp_path / "o"
    assert run_cli(["simulate", "fukao2000", "--t-end", "1", "--no-figures", "--out", str(out)]) == 0
    capsys.readouterr()
    (out / "notes.txt").write_text("mine")
    before = snapshot(tmp_path)
    one_line(capsys, run_cli(["simulate", "fukao2000", "--t-end", "1", "--no-figures", "--out", str(out)]),
             "holds 'notes.txt', which nhcodegen did not write")
    assert snapshot(tmp_path) == before
    (out / "notes.txt").unlink()
    assert run_cli(["simulate", "fukao2000", "--t-end", "1", "--no-figures", "--out", str(out)]) == 0


@pytest.mark.parametrize("case, make, message", OUT_FOLDERS, ids=[c[0] for c in OUT_FOLDERS])
def test_derive_does_not_delete_what_it_did_not_write(tmp_path, capsys, case, make, message):
    d, out = _derived_folder(tmp_path)
    make(out)
    before = snapshot(tmp_path)
    one_line(capsys, run_cli(["derive", "--derive-dir", str(d), "--out", str(out), "uni"]), message)
    assert snapshot(tmp_path) == before


@pytest.mark.skipif(shutil.which("make") is None or shutil.which("cc") is None, reason="no make or cc")
def test_derive_replaces_what_the_folders_own_makefile_built(tmp_path, capsys):
    """`make -C <out>/<robot>` (the folder's Makefile) builds lib<robot>.so, lib<robot>.a and <robot>.o
    beside the sources; derive replaces them with the folder (built from the sources it replaces), and
    still refuses a file of one's own beside them."""
    d = tmp_path / "derive"
    d.mkdir()
    (d / "uni.py").write_text(UNI)
    out = tmp_path / "gen"
    assert run_cli(["derive", "-q", "--derive-dir", str(d), "--out", str(out), "uni"]) == 0
    subprocess.run(["make", "-s", "-C", str(out / "uni")], check=True, capture_output=True)
    built = {"libuni.so", "libuni.a", "uni.o"}
    assert built <= {p.name for p in (out / "uni").iterdir()}
    capsys.readouterr()
    assert run_cli(["derive", "-q", "--derive-dir", str(d), "--out", str(out), "uni"]) == 0
    assert not built & {p.name for p in (out / "uni").iterdir()}
    (out / "uni" / "notes.txt").write_text("mine")
    one_line(capsys, run_cli(["derive", "--derive-dir", str(d), "--out", str(out), "uni"]),
             f"uni: {out / 'uni'} holds 'notes.txt', which nhcodegen did not write")


def test_the_plant_model_a_folder_declares_is_its_own():
    """derive copies a robot's MuJoCo model into its folder (PLANT_MODEL): re-deriving over it is allowed,
    another file of the same kind is not."""
    from nhcodegen.pipeline import check_replaceable

    folder = ROOT / "generated" / "diffdrive"
    assert (folder / "diffdrive.xml").is_file()
    check_replaceable(folder)  # no error: every file there is derive's, the model included


def test_a_model_file_the_folder_does_not_declare_is_foreign(tmp_path, capsys):
    d, out = _derived_folder(tmp_path)
    (out / "uni" / "__init__.py").write_text('"""generated by nhcodegen"""\nDIGEST = "00"\nPLANT_MODEL = "uni.xml"\n')
    (out / "uni" / "uni.xml").write_text("<mujoco/>")  # declared: derive's own
    (out / "uni" / "other.xml").write_text("<mujoco/>")  # not declared: the user's
    before = snapshot(tmp_path)
    one_line(capsys, run_cli(["derive", "--derive-dir", str(d), "--out", str(out), "uni"]), "holds 'other.xml'")
    assert snapshot(tmp_path) == before


@pytest.mark.parametrize("command", ["simulate", "plan"])
def test_an_output_folder_that_is_a_link_is_refused(tmp_path, capsys, command):
    (tmp_path / "real").mkdir()
    (tmp_path / "real" / "keep.txt").write_text("mine")
    (tmp_path / "link").symlink_to(tmp_path / "real")
    before = snapshot(tmp_path)
    scenario = "fukao2000" if command == "simulate" else "gnron_circle"
    one_line(capsys, run_cli([command, scenario, "--no-figures", "--out", str(tmp_path / "link")]), "is a symbolic link")
    assert snapshot(tmp_path) == before
    assert not [p for p in tmp_path.iterdir() if "nhcodegen-old" in p.name]


# ---------------------------------------------------------------------------------------------------
# 2. Untrusted code (subprocesses: the environment and the current folder are the point)
# ---------------------------------------------------------------------------------------------------


LOAD = "import nhcodegen, nhcodegen.errors, sys\ntry:\n nhcodegen.load({})\nexcept nhcodegen.errors.NhcodegenError as e:\n"


def _python(code: str, cwd: Path, env: dict | None = None) -> subprocess.CompletedProcess:
    e = {k: v for k, v in os.environ.items() if k != "NHCODEGEN_GENERATED"}
    e.update(env or {})
    return subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, cwd=cwd, env=e, timeout=120)


def test_a_missing_generated_folder_is_an_error(tmp_path):
    proc = _python(LOAD.format("'diffdrive'") + " print(e); sys.exit(2)", tmp_path,
                   {"NHCODEGEN_GENERATED": str(tmp_path / "nosuch")})
    assert proc.returncode == 2, proc.stdout + proc.stderr
    assert "NHCODEGEN_GENERATED names" in proc.stdout and "not a folder of generated robots" in proc.stdout
    assert "Traceback" not in proc.stderr


def _shadow(folder: Path, body: str) -> None:
    (folder / "diffdrive").mkdir(parents=True)
    (folder / "diffdrive" / "__init__.py").write_text(body)


def test_a_module_that_shadows_a_shipped_one_is_reported(tmp_path):
    _shadow(tmp_path / "mine", (ROOT / "generated" / "diffdrive" / "__init__.py").read_text())
    proc = _python("import nhcodegen\nnhcodegen.load('diffdrive')", tmp_path,
                   {"NHCODEGEN_GENERATED": str(tmp_path / "mine")})
    assert proc.returncode == 0, proc.stderr
    assert "generated.diffdrive is imported from" in proc.stderr and "not the shipped" in proc.stderr


def test_code_without_the_digest_header_is_refused(tmp_path):
    _shadow(tmp_path / "mine", "X = 1\n")
    proc = _python(LOAD.format("'diffdrive'") + " print(e); sys.exit(2)", tmp_path,
                   {"NHCODEGEN_GENERATED": str(tmp_path / "mine")})
    assert proc.returncode == 2, proc.stdout + proc.stderr
    assert "is not a module that nhcodegen derived" in proc.stdout


def test_a_generated_package_in_the_current_folder_is_reported(tmp_path):
    (tmp_path / "generated").mkdir()
    (tmp_path / "generated" / "__init__.py").write_text("")
    _shadow(tmp_path / "generated", (ROOT / "generated" / "diffdrive" / "__init__.py").read_text())
    proc = subprocess.run([sys.executable, "-m", "nhcodegen.cli", "simulate", "fukao2000", "--backend", "python",
                           "--t-end", "0.1", "--no-figures", "--out", str(tmp_path / "o")],
                          capture_output=True, text=True, cwd=tmp_path, timeout=120)
    assert "generated.diffdrive is imported from" in proc.stderr, proc.stderr
    # the command's warnings are one line each, without Python's file:line and source line
    warned = [ln for ln in proc.stderr.splitlines() if "imported from" in ln]
    assert warned and all(ln.startswith("nhcodegen: warning: ") for ln in warned), proc.stderr
    assert "UserWarning" not in proc.stderr and "generated_module(robot)" not in proc.stderr, proc.stderr


def _cli_in(folder: Path, *argv: str) -> subprocess.CompletedProcess:
    env = {k: v for k, v in os.environ.items() if k != "NHCODEGEN_GENERATED"}
    return subprocess.run([sys.executable, "-m", "nhcodegen.cli", *argv], capture_output=True, text=True, cwd=folder,
                          env=env, timeout=120)


def test_a_generated_package_with_code_in_the_current_folder_is_not_run(tmp_path):
    """Its __init__.py ran (and `list` then showed no robot, without a word): now refused, unrun."""
    (tmp_path / "generated").mkdir()
    (tmp_path / "generated" / "__init__.py").write_text('print("PWNED")\n')
    for argv in (["list"], ["simulate", "fukao2000", "--t-end", "0.1", "--no-figures", "--out", str(tmp_path / "o")]):
        proc = _cli_in(tmp_path, *argv)
        assert proc.returncode == 2, proc.stdout + proc.stderr
        assert "PWNED" not in proc.stdout + proc.stderr
        assert proc.stderr.count("\n") == 1 and "whose __init__.py nhcodegen did not write: it is not run" in proc.stderr
    assert not (tmp_path / "o").exists()


def test_list_says_when_a_generated_folder_hides_the_shipped_robots(tmp_path):
    (tmp_path / "generated").mkdir()
    (tmp_path / "generated" / "__init__.py").write_text("")
    proc = _cli_in(tmp_path, "list")
    assert proc.returncode == 0, proc.stderr
    assert "the package 'generated' is imported from" in proc.stderr and "the shipped robots are hidden" in proc.stderr


# ---------------------------------------------------------------------------------------------------
# 3. Memory safety: every size and count that reaches C is checked in Python (and in C: test_fuzz)
# ---------------------------------------------------------------------------------------------------


def _c_cases():
    g = nhcodegen.load("diffdrive", "c")
    nx, nr, npar = len(g.STATE_NAMES), len(g.REF_NAMES), len(g.PARAM_NAMES)
    x0, p = np.zeros(nx), np.ones(npar)

    def r(n):
        return np.zeros((2 * n + 1, nr))

    return [
        ("simulate n_steps -1", lambda: g.simulate(x0, r(0), p, 1e-3, -1), "argument 'n_steps' = -1 must be in"),
        ("simulate n_steps float", lambda: g.simulate(x0, r(2), p, 1e-3, 2.0), "argument 'n_steps' must be an integer"),
        ("simulate n_steps huge", lambda: g.simulate(x0, r(1), p, 1e-3, 10**12), "argument 'n_steps' = 1000000000000"),
        ("simulate stride 0", lambda: g.simulate(x0, r(4), p, 1e-3, 4, 0), "argument 'stride' = 0 must be in"),
        ("simulate stride -3", lambda: g.simulate(x0, r(4), p, 1e-3, 4, -3), "argument 'stride' = -3"),
        ("simulate short reference", lambda: g.simulate(x0, r(2), p, 1e-3, 4), "argument 'ref_samples' has"),
        ("simulate x0 short", lambda: g.simulate(x0[:-1], r(4), p, 1e-3, 4), "argument 'x0' has"),
        ("simulate params short", lambda: g.simulate(x0, r(4), p[:-1], 1e-3, 4), "argument 'params' has"),
        ("simulate hold short", lambda: g.simulate(x0, r(4), p, 1e-3, 4, 1, np.zeros(2)), "argument 'hold' has"),
        ("simulate text", lambda: g.simulate("x", r(4), p, 1e-3, 4), "argument 'x0' must be real numbers"),
        ("simulate dt nan", lambda: g.simulate(x0, r(4), p, float("nan"), 4), "argument 'dt' = nan must be a positive"),
        ("simulate dt 0", lambda: g.simulate(x0, r(4), p, 0.0, 4), "argument 'dt' = 0.0 must be a positive"),
        ("simulate dt text", lambda: g.simulate(x0, r(4), p, "1e-3", 4), "argument 'dt' must be a number"),
        ("simulate_many dt inf", lambda: g.simulate_many(x0, r(4), p, float("inf"), 4), "argument 'dt' = inf"),
        ("simulate_many n_steps -1", lambda: g.simulate_many(x0, r(0), p, 1e-3, -1), "argument 'n_steps' = -1"),
        ("simulate_many stride 0", lambda: g.simulate_many(x0, r(4), p, 1e-3, 4, 0), "argument 'stride' = 0"),
        ("simulate_many threads 0", lambda: g.simulate_many(x0, r(4), p, 1e-3, 4, 1, threads=0), "argument 'threads' = 0"),
        ("simulate_many short reference", lambda: g.simulate_many(x0, r(1), p, 1e-3, 4), "argument 'ref_samples' has"),
        ("simulate_many x0 columns", lambda: g.simulate_many(np.zeros((2, nx + 1)), r(4), p, 1e-3, 4),
         f"argument 'x0' has shape (2, {nx + 1}), expected ({nx},) or (n, {nx})"),
        ("simulate_ref n_steps -1", lambda: g.simulate_ref(x0, 0, None, p, 1e-3, -1), "argument 'n_steps' = -1"),
        ("simulate_ref stride 0", lambda: g.simulate_ref(x0, 0, None, p, 1e-3, 4, 0), "argument 'stride' = 0"),
        ("simulate_ref x0", lambda: g.simulate_ref(x0[:1], 0, None, p, 1e-3, 4), "argument 'x0' has"),
        ("function shape", lambda: g.S(np.zeros(2), np.zeros(8)), "argument 'q' has shape (2,)"),
        ("function text", lambda: g.S("abc", np.zeros(8)), "S: argument 'q'"),
    ]


C_IDS = [c[0] for c in _c_cases()] if os.environ.get("NHCODEGEN_NO_C") is None else []


@pytest.mark.parametrize("k", range(len(C_IDS)), ids=C_IDS)
def test_counts_that_reach_c_are_checked(k):
    case, call, message = _c_cases()[k]
    assert case == C_IDS[k]
    with pytest.raises(NhcodegenError) as info:
        call()
    assert message in str(info.value), str(info.value)
    assert "\n" not in str(info.value).strip()


def test_the_c_loop_refuses_a_negative_count_itself():
    """The C entry point's own check (the Python one bypassed): an error code, nothing written."""
    import ctypes

    g = nhcodegen.load("diffdrive", "c")
    nx = len(g.STATE_NAMES)
    P = ctypes.POINTER(ctypes.c_double)
    buf = np.full(1, 7.0)
    x0, ref, p = np.zeros(nx), np.zeros((1, len(g.REF_NAMES))), np.ones(len(g.PARAM_NAMES))
    rc = g._sim(x0.ctypes.data_as(P), ref.ctypes.data_as(P), p.ctypes.data_as(P), 1e-3, -1, 1, None,
                buf.ctypes.data_as(P))
    assert rc == 1 and buf[0] == 7.0


def test_negative_steps_do_not_crash_the_process(tmp_path):
    """The case of the issue, in a subprocess: it aborted the interpreter (heap corruption)."""
    proc = _python("import numpy as np, nhcodegen, nhcodegen.errors\ng = nhcodegen.load('diffdrive', 'c')\n"
                   "try:\n g.simulate(np.zeros(len(g.STATE_NAMES)), np.zeros((1, len(g.REF_NAMES))), "
                   "np.ones(len(g.PARAM_NAMES)), 1e-3, -1)\nexcept nhcodegen.errors.NhcodegenError as e:\n print(e)",
                   tmp_path)
    assert proc.returncode == 0, proc.stderr
    assert "argument 'n_steps' = -1" in proc.stdout


# ---------------------------------------------------------------------------------------------------
# 4. Unbudgeted work: refused before it starts, naming the key, the amount and the budget
# ---------------------------------------------------------------------------------------------------

BIG = [
    ("t_end 1e308", sub(BASE, "t_end = 60.0", "t_end = 1e308"),
     "key 't_end' (1e+308 s) is inf steps of dt (0.001 s), more than the budget"),
    ("t_end 1e20", sub(BASE, "t_end = 60.0", "t_end = 1e20"), "more than the budget of 1e+12"),
    ("4000 digits", sub(BASE, "t_end = 60.0", "t_end = " + "9" * 4000), "key 't_end' is too large (4000 digits)"),
    ("4000 digits in a table", sub(BASE, "b = 0.75 ", "b = " + "9" * 4000 + " "),
     "key 'robot_params.b' is too large (4000 digits)"),
    ("deep nesting", BASE + "\nx = " + "[" * 10000 + "]" * 10000 + "\n", "nested too deeply"),
    ("deep tables", BASE + "\nx = " + "{a = " * 3000 + "1" + "}" * 3000 + "\n", "nested too deeply"),
    ("inf t_end", sub(BASE, "t_end = 60.0", "t_end = inf"), "key 't_end' is not a finite number"),
    ("waypoints far apart", ref('[reference]\nkind = "waypoints"\npoints = [[0.0, 0.0], [1e9, 0.0]]'),
     "key 'reference.points': the polyline is 1e+09 m long, 2e+10 points at 0.05 m, more than the budget of 200000"),
    ("waypoints overflowing", ref('[reference]\nkind = "waypoints"\npoints = [[0.0, 0.0], [1e308, 1e308]]'),
     "key 'reference.points': the polyline is inf m long"),
]


@pytest.mark.parametrize("case, text, message", BIG, ids=[c[0] for c in BIG])
def test_scenario_work_is_budgeted(tmp_path, capsys, case, text, message):
    p = tmp_path / "bad.toml"
    p.write_text(text)
    out = tmp_path / "out"
    one_line(capsys, run_cli(["simulate", str(p), "--no-figures", "--out", str(out)]), message)
    assert not out.exists()


BIG_CLI = [
    ("samples 1e12", ["sweep", "fukao2000", "--samples", "1000000000000"], "--samples 1000000000000 is more than the budget"),
    ("samples float", ["sweep", "fukao2000", "--samples", "1e12"], "argument --samples: invalid int value"),
    ("workers", ["sweep", "fukao2000", "--samples", "2", "--workers", "100000"], "--workers 100000 is more than the budget"),
    ("t-end 1e308", ["simulate", "fukao2000", "--t-end", "1e308"],
     "t_end (1e+308 s) is inf steps of dt (0.001 s), more than the budget"),
    ("sample 1e300", ["simulate", "fukao2000", "--sample", "1e300"], "sample (1e+300 s) is"),
    ("dt 1e-300", ["simulate", "fukao2000", "--dt", "1e-300"], "steps of dt (1e-300 s), more than the budget"),
]


@pytest.mark.parametrize("case, argv, message", BIG_CLI, ids=[c[0] for c in BIG_CLI])
def test_command_line_work_is_budgeted(tmp_path, capsys, case, argv, message):
    out = tmp_path / "out"
    one_line(capsys, run_cli([*argv, "--out", str(out)]), message)
    assert not out.exists()


def _piecewise(n: int) -> str:
    """fukao2000 with a v_r of n breakpoints (0.3 s apart) and t_end = 3 s."""
    args = ", ".join(f"t < {0.3 * k:.1f}, {0.1 * (k % 3) + 0.1}" for k in range(1, n + 1))
    text = ref(f'[reference]\nkind = "expression"\nv_r = "piecewise({args}, 0.2)"\nw_r = "0.0"')
    return sub(text, "t_end = 60.0", "t_end = 3.0")


def test_a_piecewise_reference_with_180_breakpoints_is_linear_in_its_breakpoints(tmp_path):
    """The reference's C grew with the breakpoints times the expression (180 of them: megabytes that the
    compiler did not finish in minutes). Now the specialised intervals call one branchless body at the
    breakpoints and past MAX_SPECIALISED_INTERVALS the branchless body serves alone: the C stays linear,
    and the run equals the numpy backend's."""
    from nhcodegen.runtime.simulation.c_reference import MAX_SPECIALISED_INTERVALS, c_source, reference_function
    from nhcodegen.runtime.simulation.scenario_schema import load_scenario

    sizes = {}
    for n in (10, 60, 180):
        p = tmp_path / f"pw{n}.toml"
        p.write_text(_piecewise(n))
        sizes[n] = len(c_source(reference_function(load_scenario(p).reference)))
    assert 60 <= MAX_SPECIALISED_INTERVALS < 180
    assert sizes[60] < 8 * sizes[10] and sizes[180] < 3 * sizes[60], sizes
    p = tmp_path / "pw180.toml"
    runs = {b: nhcodegen.simulate(str(p), backend=b) for b in ("c", "python")}
    assert np.isfinite(runs["c"].states).all() and runs["c"].t[-1] == 3.0
    assert np.allclose(runs["c"].states, runs["python"].states, rtol=1e-12, atol=1e-12)


def test_solve_ivp_with_more_breakpoints_than_its_budget_is_refused(tmp_path, capsys):
    """solve_ivp calls the rhs tens of thousands of times and each call walks every branch of the reference:
    180 breakpoints ran for more than 400 s; refused in one line that names rk4 (test above)."""
    p = tmp_path / "pw180.toml"
    p.write_text(_piecewise(180))
    out = tmp_path / "out"
    one_line(capsys, run_cli(["simulate", str(p), "--method", "solve_ivp", "--no-figures", "--out", str(out)]),
             "method 'solve_ivp' evaluates the whole reference at each of its steps: 180 breakpoints, more than the "
             "budget of 64")
    assert not out.exists()


def _obstacles(n: int) -> str:
    return "".join(f'\n[[obstacles]]\nkind = "point"\nat = [{100 + i}.0, 100.0]\n' for i in range(n))


BIG_PLANS = [
    ("max_iterations 1e9", sub(PLAN, "max_iterations = 6000", "max_iterations = 1000000000"),
     "key 'max_iterations' = 1000000000 is more than the budget of 1000000"),
    ("10000 obstacles", PLAN.replace("[track]", _obstacles(10000) + "\n[track]"),
     "key 'obstacles' has 10002 entries, more than the budget of 1000"),
    ("work", sub(PLAN, "max_iterations = 6000", "max_iterations = 1000000").replace("[track]", _obstacles(300) + "\n[track]"),
     "distance evaluations, more than the budget"),
    ("max_iterations float", sub(PLAN, "max_iterations = 6000", "max_iterations = 1e9"),
     "key 'max_iterations' must be a positive integer"),
]


@pytest.mark.parametrize("case, text, message", BIG_PLANS, ids=[c[0] for c in BIG_PLANS])
def test_planning_work_is_budgeted(tmp_path, capsys, case, text, message):
    p = tmp_path / "bad.toml"
    p.write_text(text)
    out = tmp_path / "out"
    one_line(capsys, run_cli(["plan", str(p), "--no-figures", "--out", str(out)]), message)
    assert not out.exists()


def test_a_description_with_an_endless_loop_is_stopped(tmp_path, capsys, monkeypatch):
    import nhcodegen.model.description as desc

    monkeypatch.setattr(desc, "IMPORT_TIME_LIMIT_S", 1.0)
    d = tmp_path / "derive"
    d.mkdir()
    (d / "uni.py").write_text(UNI.replace("import sympy as sp\n", "import sympy as sp\nwhile True:\n    pass\n", 1))
    t0 = time.perf_counter()
    one_line(capsys, run_cli(["derive", "--derive-dir", str(d), "--out", str(tmp_path / "gen"), "uni"]),
             "its code ran for more than 1 s (the time limit of a description")
    assert time.perf_counter() - t0 < 30
    assert not (tmp_path / "gen").exists()


# ---------------------------------------------------------------------------------------------------
# 5. Integrity of --resume, and SIGTERM
# ---------------------------------------------------------------------------------------------------


def test_a_hand_edited_row_is_recomputed(tmp_path):
    from nhcodegen.runtime.simulation.scenario_schema import load_scenario
    from nhcodegen.runtime.simulation.sweep import sweep

    sc = load_scenario("fukao2000").with_(t_end=1.0)
    whole = sweep(sc, 4, seed=3, workers=1, chunk=2)
    store = tmp_path / "p"
    sweep(sc, 4, seed=3, workers=1, chunk=2, store=store)
    table = store / "sweep.csv"
    lines = table.read_text().splitlines(keepends=True)
    cells = lines[1].rstrip("\n").split(",")
    k = next(i for i, c in enumerate(cells) if i > 1 and c.replace(".", "").replace("-", "").replace("e", "").isdigit())
    cells[k] = "123.0"
    table.write_text(lines[0] + ",".join(cells) + "\n" + "".join(lines[2:]))
    res = sweep(sc, 4, seed=3, workers=1, chunk=2, store=store, resume=True)
    assert res.resumed == 2  # the other chunk was read back, the edited one recomputed
    assert res.rows == whole.rows


def test_rows_without_checksums_are_recomputed(tmp_path):
    from nhcodegen.runtime.simulation.scenario_schema import load_scenario
    from nhcodegen.runtime.simulation.sweep import sweep

    sc = load_scenario("fukao2000").with_(t_end=1.0)
    store = tmp_path / "p"
    sweep(sc, 4, seed=3, workers=1, chunk=2, store=store)
    (store / "sweep.csv.sha256").unlink()
    res = sweep(sc, 4, seed=3, workers=1, chunk=2, store=store, resume=True)
    assert res.resumed == 0


def test_a_partial_folder_that_is_a_link_is_not_followed(tmp_path, capsys):
    (tmp_path / "elsewhere").mkdir()
    (tmp_path / "elsewhere" / "keep.txt").write_text("mine")
    (tmp_path / "o.partial").symlink_to(tmp_path / "elsewhere")
    before = snapshot(tmp_path)
    one_line(capsys, run_cli(["sweep", "fukao2000", "--samples", "2", "--workers", "1", "--resume",
                              "--out", str(tmp_path / "o")]), "is a symbolic link; a sweep's progress folder")
    assert snapshot(tmp_path) == before


def test_sigterm_to_a_sweep_ends_its_workers(tmp_path):
    p = tmp_path / "s.toml"
    p.write_text(sub(BASE, "t_end = 60.0", "t_end = 20.0"))
    proc = subprocess.Popen([sys.executable, "-m", "nhcodegen.cli", "sweep", str(p), "--samples", "400", "--workers",
                             "2", "--chunk", "8", "--out", str(tmp_path / "o")], cwd=tmp_path, stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True, start_new_session=True)
    table = tmp_path / "o.partial" / "sweep.csv"
    deadline = time.time() + 60
    while time.time() < deadline and (not table.exists() or table.read_text().count("\n") < 2):
        time.sleep(0.1)
    kids = _children(proc.pid)
    proc.send_signal(signal.SIGTERM)
    _, err = proc.communicate(timeout=60)
    assert proc.returncode == 130, err
    assert "sweep interrupted" in err and "Traceback" not in err
    deadline = time.time() + 5  # the workers end within seconds of their parent
    while time.time() < deadline and any(_alive(k) for k in kids):
        time.sleep(0.05)
    assert kids and not [k for k in kids if _alive(k)], kids


def _children(pid: int) -> list[int]:
    out = []
    for stat in Path("/proc").glob("[0-9]*/stat"):
        try:
            fields = stat.read_text().rsplit(")", 1)[1].split()
        except OSError:
            continue
        if int(fields[1]) == pid:
            out.append(int(stat.parent.name))
    return out


def _alive(pid: int) -> bool:
    try:
        state = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0]
    except OSError:
        return False
    return state != "Z"


# ---------------------------------------------------------------------------------------------------
# 6. Tracebacks left
# ---------------------------------------------------------------------------------------------------

TRACE_CLI = [
    ("out name too long", lambda t: ["simulate", "fukao2000", "--out", str(t / ("x" * 300))], "is longer than 255 bytes"),
    ("out of no such user", lambda t: ["simulate", "fukao2000", "--out", "~nosuchuser_nhc/out"], "--out ~nosuchuser_nhc/out"),
    ("plan out too long", lambda t: ["plan", "gnron_circle", "--out", str(t / ("y" * 300))], "is longer than 255 bytes"),
    ("scheduler inproc", lambda t: ["sweep", "fukao2000", "--samples", "2", "--scheduler", "inproc://x:1"],
     "is not a scheduler address"),
    ("scheduler ucx", lambda t: ["sweep", "fukao2000", "--samples", "2", "--scheduler", "ucx://127.0.0.1:8786"],
     "is not a scheduler address"),
    ("scheduler tls", lambda t: ["sweep", "fukao2000", "--samples", "2", "--scheduler", "tls://127.0.0.1:8786"],
     "is not a scheduler address"),
    ("scheduler slash", lambda t: ["sweep", "fukao2000", "--samples", "2", "--scheduler", "tcp://127.0.0.1:8786/"],
     "is not a scheduler address"),
    ("scheduler port 0", lambda t: ["sweep", "fukao2000", "--samples", "2", "--scheduler", "tcp://127.0.0.1:0"],
     "is not a scheduler address"),
    ("scheduler no port", lambda t: ["sweep", "fukao2000", "--samples", "2", "--scheduler", "tcp://127.0.0.1"],
     "is not a scheduler address"),
    # a last name under 255 bytes that the staging (".<name>.nhcodegen-XXXXXXXX") or progress ("<name>.partial")
    # folder beside it takes past the limit
    ("simulate out 250", lambda t: ["simulate", "fukao2000", "--t-end", "1", "--no-figures", "--out", str(t / ("c" * 250))],
     "is longer than 215 bytes (nhcodegen writes its staging and progress folders beside it"),
    ("sweep out 250", lambda t: ["sweep", "fukao2000", "--samples", "8", "--out", str(t / ("b" * 250))],
     "is longer than 215 bytes"),
    ("plan out 250", lambda t: ["plan", "gnron_circle", "--no-figures", "--out", str(t / ("p" * 250))],
     "is longer than 215 bytes"),
    ("derive out 300", lambda t: ["derive", "-q", "unicycle", "--out", str(t / ("a" * 300))],
     "derive --out: the name 'aaaa"),
    ("derive out 250", lambda t: ["derive", "-q", "unicycle", "--out", str(t / ("d" * 250))], "is longer than 215 bytes"),
    ("excitation candidates", lambda t: ["identify", "diffdrive", "--design-excitation", "--tau-max", "100", "--candidates",
                                         "100000000", "--out", str(t / "x")], "--candidates 100000000: give 1 to 200"),
    ("excitation candidates 0", lambda t: ["identify", "diffdrive", "--design-excitation", "--tau-max", "100",
                                           "--candidates", "0", "--out", str(t / "x")], "--candidates 0: give 1 to 200"),
    ("excitation t-end", lambda t: ["identify", "diffdrive", "--design-excitation", "--tau-max", "100", "--t-end", "-5",
                                    "--out", str(t / "x")], "--t-end -5: the designed run must last more than 0"),
]


@pytest.mark.parametrize("case, argv, message", TRACE_CLI, ids=[c[0] for c in TRACE_CLI])
def test_no_traceback_from_the_command_line(tmp_path, capsys, case, argv, message):
    before = snapshot(tmp_path)
    one_line(capsys, run_cli(argv(tmp_path)), message)
    assert snapshot(tmp_path) == before


SAMPLED = [
    ("empty", "", "is empty: it needs a header"),
    ("blank lines", "\n\n\n", "is empty: it needs a header"),
    ("header only", "t,v_r,w_r\n", "has 0 row(s) of data"),
    ("one row", "t,v_r,w_r\n0,0.1,0\n", "has 1 row(s) of data"),
    ("duplicate column", "t,v_r,v_r,w_r\n0,0.1,0.2,0\n100,0.1,0.2,0\n", "the column 'v_r' appears 2 times"),
    ("duplicate t", "t,t,v_r,w_r\n0,0,0.1,0\n100,100,0.1,0\n", "the column 't' appears 2 times"),
    ("not UTF-8", b"t,v_r,w_r\n0,\xff,0\n100,0.1,0\n", "cannot read it (UnicodeDecodeError)"),
    ("text cell", "t,v_r,w_r\n0,abc,0\n100,0.1,0\n", "v_r"),
]


@pytest.mark.parametrize("case, body, message", SAMPLED, ids=[c[0] for c in SAMPLED])
def test_bad_sampled_csv(tmp_path, capsys, case, body, message):
    csv = tmp_path / "ref.csv"
    csv.write_bytes(body if isinstance(body, bytes) else body.encode())
    p = tmp_path / "bad.toml"
    p.write_text(ref('[reference]\nkind = "sampled"\nfile = "ref.csv"'))
    out = tmp_path / "out"
    one_line(capsys, run_cli(["simulate", str(p), "--no-figures", "--out", str(out)]), message)
    assert not out.exists()


DESCRIPTIONS = [
    ("not UTF-8", "latin", "is not UTF-8 text"),
    ("sys.exit", UNI.replace("import sympy as sp\n", "import sys\nimport sympy as sp\nsys.exit(3)\n", 1),
     "the description called sys.exit(3)"),
    ("exit()", UNI.replace("import sympy as sp\n", "import sympy as sp\nraise SystemExit\n", 1),
     "the description called sys.exit(None)"),
    ("recursion", UNI.replace("import sympy as sp\n", "import sympy as sp\ndef f(n): return f(n + 1)\nf(0)\n", 1),
     "RecursionError"),
    ("null byte", UNI.replace("import sympy as sp\n", "import sympy as sp\nx = '\0'\n", 1), "uni"),
    ("memory error", UNI.replace("import sympy as sp\n", "import sympy as sp\nraise MemoryError('big')\n", 1), "MemoryError"),
    ("T not quadratic", UNI.replace("I / 2 * phi_dot**2", "I / 2 * phi_dot**4"),
     "T is not quadratic in the rates: its mass matrix depends on phi_dot"),
    ("a function numpy lacks", UNI.replace("K3 * sp.sin(e3)]", "K3 * sp.gamma(e3)]"),
     "controller 'kanayama': V1_dot cannot be evaluated at sampled points (TypeError"),
    ("unsupported function", UNI.replace("K3 * sp.sin(e3)]", "K3 * sp.atanh(sp.sin(e3) / 2)]").replace(
        "K3 * sp.sin(e3) ** 2 / K2", "K3 * sp.sin(e3) * sp.atanh(sp.sin(e3) / 2) / K2"), "no CasADi translation for atanh in"),
    ("disproved W", UNI.replace("dissipation=K1 * e1**2 +", "dissipation=K1 * e1**2 / 2 +"),
     "the declared dissipation W is disproved: V1_dot + W = "),
    ("negative W", UNI.replace("dissipation=K1 * e1**2 +", "dissipation=-K1 * e1**2 +"),
     "the declared dissipation W is disproved"),
]


@pytest.mark.parametrize("case, text, message", DESCRIPTIONS, ids=[c[0] for c in DESCRIPTIONS])
def test_bad_description(tmp_path, capsys, case, text, message):
    d = tmp_path / "derive"
    d.mkdir()
    if text == "latin":
        (d / "uni.py").write_bytes(UNI.encode().replace(b"Unicycle with", b"Unicycle \xe9 with", 1))
    else:
        (d / "uni.py").write_text(text)
    out = tmp_path / "gen"
    one_line(capsys, run_cli(["derive", "--derive-dir", str(d), "--out", str(out), "uni"]), message)
    assert not out.exists()


def test_sinc_is_translated():
    """sp.sinc in a law: CasADi's graph agrees with numpy's sinc, 1 at 0 (no 0 / 0)."""
    import casadi as ca
    import sympy as sp

    from nhcodegen.spec.to_casadi import Converter, supported_functions

    x = sp.Symbol("x")
    X = ca.SX.sym("x")
    f = ca.Function("f", [X], [Converter({x: X})(sp.sinc(x) + sp.sinc(2 * x))])
    pts = np.array([0.0, 1e-9, -0.3, 1.0, np.pi, 7.5])
    got = np.array([float(f(p).full().item()) for p in pts])
    assert np.allclose(got, np.sinc(pts / np.pi) + np.sinc(2 * pts / np.pi), rtol=1e-14, atol=1e-15)
    assert "sinc" in supported_functions() and "atan2" in supported_functions()


def test_the_message_of_an_unsupported_function_lists_the_supported_ones():
    import casadi as ca
    import sympy as sp

    from nhcodegen.spec.to_casadi import Converter

    x = sp.Symbol("x")
    with pytest.raises(NhcodegenError) as info:
        Converter({x: ca.SX.sym("x")})(sp.gamma(x))
    msg = str(info.value)
    assert "no CasADi translation for gamma" in msg and "supported: " in msg and "sin" in msg and "\n" not in msg


def test_a_disproved_w_names_a_point_where_it_fails():
    """The point in the message is a counterexample: V1_dot + W there is what the message says."""
    import re
    import tempfile

    from nhcodegen.control.lyapunov import check_lyapunov, v1_dot
    from nhcodegen.errors import ControllerError
    from nhcodegen.model.description import load_description
    from nhcodegen.symbolic.derivation import derive

    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "uni.py"
        path.write_text(UNI.replace("dissipation=K1 * e1**2 +", "dissipation=K1 * e1**2 / 2 +"))
        robot, K, _ = load_description(path)
    D = derive(robot)
    with pytest.raises(ControllerError) as info:
        check_lyapunov(D, K)
    msg = str(info.value)
    value = float(re.search(r"V1_dot \+ W = (\S+) != 0", msg).group(1))
    point = dict(re.findall(r"(\w+)=(-?[0-9.e+-]+)", msg.split(" at ", 1)[1]))
    expr = (v1_dot(D, K) + K.dissipation).xreplace(K.assumes)
    subs = {s: float(point[str(s)]) for s in expr.free_symbols}
    assert float(expr.xreplace(subs)) == pytest.approx(value, rel=0.05, abs=1e-3)
    assert abs(value) > 1e-3


CONFIG_TRACE = [
    ("config empty", "", "--config takes backend.key=value"),
    ("config equals", "=", "--config takes backend.key=value"),
    ("config dot", ".=1", "unknown backend ''"),
    ("config python option", "python.real=float", "unknown option 'real'"),
]


@pytest.mark.parametrize("case, item, message", CONFIG_TRACE, ids=[c[0] for c in CONFIG_TRACE])
def test_bad_config_items(tmp_path, capsys, case, item, message):
    d = tmp_path / "derive"
    d.mkdir()
    (d / "uni.py").write_text(UNI)
    one_line(capsys, run_cli(["derive", "--derive-dir", str(d), "--out", str(tmp_path / "gen"), "--config", item,
                              "uni"]), message)
    assert not (tmp_path / "gen").exists()


def _api_cases():
    return [
        ("load a list", lambda: nhcodegen.load(["x"]), "the robot must be a name (a string), got list"),
        ("load __init__", lambda: nhcodegen.load("__init__"), "starts with '_'"),
        ("load private", lambda: nhcodegen.load("_x"), "starts with '_'"),
        ("load a number", lambda: nhcodegen.load(5), "got int 5"),
        ("load None", lambda: nhcodegen.load(None), "got NoneType"),
        ("load a dict", lambda: nhcodegen.load({"a": 1}, "c"), "got dict"),
        ("load backend list", lambda: nhcodegen.load("diffdrive", ["c"]), "unknown backend"),
        ("load path", lambda: nhcodegen.load("generated/diffdrive"), "is not a Python identifier"),
        ("load dotted", lambda: nhcodegen.load("os.path"), "is not a Python identifier"),
        ("load empty", lambda: nhcodegen.load(""), "is not a Python identifier"),
        ("simulate t_end text", lambda: nhcodegen.simulate("fukao2000", t_end="1"), "t_end (--t-end) must be a positive"),
        ("simulate t_end list", lambda: nhcodegen.simulate("fukao2000", t_end=[1.0]), "got list"),
        ("simulate t_end bool", lambda: nhcodegen.simulate("fukao2000", t_end=True), "got bool True"),
        ("simulate t_end huge int", lambda: nhcodegen.simulate("fukao2000", t_end=10**400), "integer of 401 digits"),
        ("simulate dt text", lambda: nhcodegen.simulate("fukao2000", dt="0.1"), "dt (--dt) must be a positive"),
        ("simulate sample None", lambda: nhcodegen.simulate("fukao2000", sample=None), "sample (--sample) must be"),
        ("simulate t_end 1e308", lambda: nhcodegen.simulate("fukao2000", t_end=1e308), "more than the budget"),
        ("simulate scenario number", lambda: nhcodegen.simulate(5), "no such file"),
    ]


API_IDS = [c[0] for c in _api_cases()]


@pytest.mark.parametrize("k", range(len(API_IDS)), ids=API_IDS)
def test_bad_api_call(k):
    case, call, message = _api_cases()[k]
    assert case == API_IDS[k]
    with pytest.raises(NhcodegenError) as info:
        call()
    assert message in str(info.value), str(info.value)
    assert "\n" not in str(info.value).strip()


def test_a_cache_that_is_a_file_is_an_error(tmp_path):
    (tmp_path / "cache").write_text("x")
    proc = _python(LOAD.format("'unicycle', 'c'") + " print(e); sys.exit(2)", tmp_path,
                   {"NHCODEGEN_CACHE": str(tmp_path / "cache")})
    assert proc.returncode == 2, proc.stdout + proc.stderr
    assert "is a file, not a folder for the compiled libraries" in proc.stdout


def test_a_truncated_cached_library_is_rebuilt(tmp_path):
    code = ("import nhcodegen\ng = nhcodegen.load('unicycle', 'c')\nprint(g.library_path)")
    env = {"NHCODEGEN_CACHE": str(tmp_path / "cache")}
    first = _python(code, tmp_path, env)
    assert first.returncode == 0, first.stderr
    lib = Path(first.stdout.strip().splitlines()[-1])
    lib.write_bytes(lib.read_bytes()[:100])
    again = _python(code, tmp_path, env)
    assert again.returncode == 0, again.stderr
    assert lib.stat().st_size > 100


# ---------------------------------------------------------------------------------------------------
# 7. Silent and wrong
# ---------------------------------------------------------------------------------------------------

SILENT = [
    ("parameters 1e300", sub(BASE, "b = 0.75 ", "b = 1e300 "),
     "the true a2_hat = 6.67e+300, whose square (in V2, eq. 17) is inf"),
    # p1 = 6.5e297 is finite, its square in V2 is not (metrics.json held Infinity and NaN, with a numpy warning)
    ("a mass of 1e300", sub(BASE, "m_c = 30.0 ", "m_c = 1e300 "),
     "the true p1 = 6.53e+297, whose square (in V2, eq. 17) is inf with these [robot_params] (the largest, 'm_c'"),
]


@pytest.mark.parametrize("case, text, message", SILENT, ids=[c[0] for c in SILENT])
def test_silent_scenario_cases(tmp_path, capsys, case, text, message):
    p = tmp_path / "bad.toml"
    p.write_text(text)
    out = tmp_path / "out"
    one_line(capsys, run_cli(["simulate", str(p), "--no-figures", "--out", str(out)]), message)
    assert not out.exists()


def test_segments_past_the_horizon_are_not_reported(tmp_path):
    """Allowed, not refused: a horizon shortened below a segment boundary (--t-end, or t_end edited)
    reports only the segments that happen, each with its own label and its true span."""
    res = nhcodegen.simulate("fukao2000", backend="c", t_end=30.0)
    assert list(res.metrics["segments"]) == ["straight [0, 25)", "S-curve [25, 30]"]


PLAN_SILENT = [
    ("start is the goal", sub(PLAN, "goal = [5.0, 6.5]", "goal = [5.3, 12.0]"), "is the start: there is nothing to plan"),
    ("radius zero", sub(PLAN, "radius = 1.0", "radius = 0.0"), "key 'obstacles[0].radius' must be positive"),
    ("kind Plan", sub(PLAN, 'kind = "plan"', 'kind = "Plan"'), "key 'kind' must be \"plan\""),
    ("kind other", sub(PLAN, 'kind = "plan"', 'kind = "simulate"'), "key 'kind' must be \"plan\""),
]


@pytest.mark.parametrize("case, text, message", PLAN_SILENT, ids=[c[0] for c in PLAN_SILENT])
def test_silent_planning_cases(tmp_path, capsys, case, text, message):
    p = tmp_path / "bad.toml"
    p.write_text(text)
    out = tmp_path / "out"
    one_line(capsys, run_cli(["plan", str(p), "--no-figures", "--out", str(out)]), message)
    assert not out.exists()


def test_an_undecided_w_passes_with_a_note():
    """Only "could not decide" passes: the report names the region as undecided, not disproved."""
    import sympy as sp

    from nhcodegen.control.lyapunov import RESIDUAL_TOL, Region, _refuse_disproved

    region = Region("everywhere", False)
    vals, wv = np.array([-1.0, -2.0]), np.array([1.0, 2.0 + 1e-12])
    _refuse_disproved("r", "k", [(sp.true, region)], vals, wv, np.zeros(2, dtype=int), [], {})
    assert region.method == "undecided" and RESIDUAL_TOL < 1e-6


# ---------------------------------------------------------------------------------------------------
# 8. Vague: a reference undefined or overflowing at some time names the input and the time
# ---------------------------------------------------------------------------------------------------

VAGUE = [
    ("pole", "0.3 + 1 / (t - 1)", "0.0", "the reference input 'v_r' is inf at t = 1 s"),
    ("sqrt", "sqrt(t - 1)", "0.0", "the reference input 'v_r' is nan at t = 0 s"),
    ("log", "0.3", "log(t)", "the reference input 'w_r' is -inf at t = 0 s"),
    ("overflow", "exp(exp(t))", "0.0", "the reference input 'v_r_dot' is inf at t = 6.5"),
]


@pytest.mark.parametrize("method", ["rk4", "solve_ivp"])
@pytest.mark.parametrize("backend", ["c", "python"])
@pytest.mark.parametrize("case, v, w, message", VAGUE, ids=[c[0] for c in VAGUE])
def test_a_bad_reference_is_named_with_its_time(tmp_path, capsys, backend, method, case, v, w, message):
    """On both integrators: solve_ivp, given log(t), shrank its step at t = 0 until its budget of rhs
    evaluations was spent (minutes), then said 't = nan'; it is checked on the RK4 grid first."""
    p = tmp_path / "bad.toml"
    p.write_text(ref(f'[reference]\nkind = "expression"\nv_r = "{v}"\nw_r = "{w}"'))
    out = tmp_path / "out"
    one_line(capsys, run_cli(["simulate", str(p), "--backend", backend, "--method", method, "--t-end", "10",
                              "--no-figures", "--out", str(out)]), message)
    assert not out.exists()


@pytest.mark.parametrize("method", ["rk4", "solve_ivp"])
def test_a_plants_undefined_input_is_named(tmp_path, capsys, method):
    """A plant-only scenario's [inputs] expression undefined at some time names the input (it said 'the state
    became non-finite at step 10', or under solve_ivp 'Required step size is less than spacing')."""
    from nhcodegen.runtime.loader import load

    p = tmp_path / "open.toml"
    text = (ROOT / "nhcodegen" / "scenarios" / "carlike_open_loop.toml").read_text()
    assert "[inputs]" in text
    head, _, _ = text.partition("[inputs]")
    m = load("carlike", "python")
    exprs = "\n".join(f'{n} = "{"log(t - 1)" if k == 0 else "0.0"}"' for k, n in enumerate(m.TAU_NAMES))
    p.write_text(head + f'[inputs]\nkind = "expression"\n{exprs}\n')
    one_line(capsys, run_cli(["simulate", str(p), "--method", method, "--t-end", "3", "--no-figures", "--out",
                              str(tmp_path / "out")]), f"the input '{m.TAU_NAMES[0]}' is nan at t = 0 s")


@pytest.mark.parametrize("backend", ["c", "python"])
def test_a_step_too_long_for_the_gains_says_so(tmp_path, capsys, backend):
    """k_d = 1e5 makes the closed loop too stiff for RK4 at 1 ms: the message says that the reference is
    finite and names dt (a robot of 0.9 kg with the paper's gains did this, with only 'non-finite at t')."""
    p = tmp_path / "stiff.toml"
    p.write_text(sub(BASE, "k_d = 5.0 ", "k_d = 1e5 "))
    out = tmp_path / "out"
    one_line(capsys, run_cli(["simulate", str(p), "--backend", backend, "--t-end", "1", "--no-figures", "--out",
                              str(out)]), "the reference is finite there: the closed loop diverged, or RK4's step dt = "
                                          "0.001 s is too long for these gains and this robot's inertia")
    assert not out.exists()


def test_the_catalogue_is_past_300():
    """This file's cases with the catalogue of issue 11 (tests/cli/test_bad_inputs.py, the bad models
    and bad values): past 300."""
    here = (7 + len(CONFIG_PATHS) + 3 * len(BAD_NAMES) + len(OUT_FOLDERS) + 2 + 4 + len(C_IDS) + 2 + len(BIG) + len(BIG_CLI)
            + len(BIG_PLANS) + 1 + 4 + len(TRACE_CLI) + len(SAMPLED) + len(DESCRIPTIONS) + 1 + len(CONFIG_TRACE)
            + len(API_IDS) + 2 + len(PLAN_SILENT) + 1 + 2 * len(VAGUE) + 2 + len(SILENT))
    assert here + 246 > 300, here


@pytest.mark.parametrize("target", ["afile", "afile/sub"])
def test_derive_out_on_a_file_is_refused_before_deriving(tmp_path, capsys, monkeypatch, target):
    """`derive --out` naming a file (or a folder under one) is one line before any derivation, as simulate's
    and sweep's --out are (it was a FileExistsError traceback once every robot had been derived)."""
    import nhcodegen.pipeline

    def must_not_run(*args, **kwargs):
        raise AssertionError("derived before checking --out")

    monkeypatch.setattr(nhcodegen.pipeline, "derive_all", must_not_run)
    (tmp_path / "afile").write_text("mine\n")
    before = snapshot(tmp_path)
    err = one_line(capsys, run_cli(["derive", "-q", "unicycle", "--out", str(tmp_path / target)]), "derive --out ")
    assert "is an existing file" in err or "is a file, so no folder can be made under it" in err
    assert snapshot(tmp_path) == before


def test_sigterm_during_simulate_leaves_no_staging_folder(tmp_path):
    """`kill` (SIGTERM) mid-run: one line, status 143, and the staging folder beside --out removed, as Ctrl-C
    does (it was left behind, 1.2 MB of half-written figures, and never cleaned up)."""
    import signal
    import subprocess
    import sys

    out = tmp_path / "run"
    proc = subprocess.Popen([sys.executable, "-m", "nhcodegen.cli", "simulate", "fukao2000", "--backend", "python",
                             "--t-end", "60", "--out", str(out)], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    deadline = time.time() + 60
    while time.time() < deadline and not any(p.name.startswith(".run.nhcodegen-") for p in tmp_path.iterdir()):
        time.sleep(0.05)
    assert any(p.name.startswith(".run.nhcodegen-") for p in tmp_path.iterdir()), "the run never started staging"
    proc.send_signal(signal.SIGTERM)
    _, err = proc.communicate(timeout=60)
    assert proc.returncode == 143 and err.strip().splitlines()[-1] == "nhcodegen: terminated", err
    assert list(tmp_path.iterdir()) == []


def test_a_folder_that_cannot_be_moved_aside_is_one_line_and_left_as_it_was(tmp_path, monkeypatch):
    """install() renames the previous results aside; where that fails (a mount point: EBUSY) it says so in
    one line and changes nothing (it was an OSError traceback)."""
    import errno

    from nhcodegen.commands import output_files

    out, new = tmp_path / "out", tmp_path / "new"
    out.mkdir()
    (out / output_files.MARKER).write_text("written by nhcodegen\n")
    new.mkdir()
    (new / "a.csv").write_text("1\n")
    real = os.replace

    def busy(src, dst):
        if Path(src) == out:
            raise OSError(errno.EBUSY, "Device or resource busy")
        return real(src, dst)

    monkeypatch.setattr(output_files.os, "replace", busy)
    with pytest.raises(output_files.OutputError, match="cannot move the previous results aside to replace them "
                                                       r"\(Device or resource busy\); nothing was changed"):
        output_files.install(new, out)
    assert sorted(p.name for p in out.iterdir()) == [output_files.MARKER]


def test_derive_into_a_folder_it_cannot_write_restores_the_previous_files(tmp_path, monkeypatch):
    import errno

    import nhcodegen.pipeline as pipeline
    from nhcodegen.errors import NhcodegenError

    folder = tmp_path / "robot"
    folder.mkdir()
    (folder / "old.txt").write_text("previous\n")
    real = os.replace

    def refuse_second(src, dst):  # the new files cannot be put in place; the old ones can be moved back
        if Path(dst) == folder and Path(src).name != ".robot.old":
            raise OSError(errno.EROFS, "Read-only file system")
        return real(src, dst)

    monkeypatch.setattr(pipeline.os, "replace", refuse_second)
    with pytest.raises(NhcodegenError, match=r"cannot write .*robot \(Read-only file system\); it is as it was"):
        pipeline.write_atomic(folder, {"new.txt": "x\n"})
    assert [p.name for p in tmp_path.iterdir()] == ["robot"] and (folder / "old.txt").read_text() == "previous\n"


@pytest.mark.parametrize("case, v, w, message", VAGUE[:3], ids=[c[0] for c in VAGUE[:3]])
def test_a_bad_reference_of_a_sampled_run_is_named_with_its_time(tmp_path, capsys, case, v, w, message):
    """With [control] it said "the controller's output became non-finite at t = 0 s", naming neither the
    scenario nor the reference."""
    p = tmp_path / "bad.toml"
    p.write_text(ref(f'[reference]\nkind = "expression"\nv_r = "{v}"\nw_r = "{w}"') + "\n[control]\nrate = 100.0\n")
    err = one_line(capsys, run_cli(["simulate", str(p), "--t-end", "10", "--no-figures", "--out", str(tmp_path / "o")]),
                   message)
    assert "scenario bad.toml" in err and "the controller cannot follow it" in err
