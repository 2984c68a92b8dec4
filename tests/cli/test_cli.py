"""The nhcodegen command line end to end, and every bad input with its one-line error and no output."""

import json
import os
import re
import subprocess
import sys
from pathlib import Path

import pytest

from nhcodegen.cli import main
from nhcodegen.runtime.simulation.scenario_files import shipped_scenarios

BASE = shipped_scenarios()["fukao2000"].read_text()


def test_simulate_end_to_end(tmp_path):
    out = tmp_path / "res"
    proc = subprocess.run([sys.executable, "-m", "nhcodegen.cli", "simulate", "fukao2000", "--backend", "c",
                           "--out", str(out)], capture_output=True, text=True)
    assert proc.returncode == 0, proc.stderr
    names = sorted(p.name for p in out.iterdir())
    figures = ["reference", "path", "errors", "nu_tilde", "inputs", "estimates_a_hat", "estimates_theta_hat",
               "estimates_p_hat", "V2"]
    assert names == sorted([".nhcodegen-output", "trajectory.csv", "metrics.json", *(f"{f}.png" for f in figures)])
    header = (out / "trajectory.csv").read_text().splitlines()[0]
    assert header.startswith("t,x,y,phi,theta_r,theta_l,nu1,nu2,x_r,y_r,phi_r,a1_hat,a2_hat,")
    assert header.endswith(",p3_hat,e1,e2,e3,nu1_c,nu2_c,tau_r,tau_l,V2")
    m = json.loads((out / "metrics.json").read_text())
    for key in ("final", "segments", "estimates", "V2", "projections", "wall_time_s"):
        assert key in m
    # the scenario declares its segments ([metrics] in fukao2000.toml)
    assert list(m["segments"]) == ["straight [0, 25)", "S-curve [25, 35)", "straight [35, 60]"]
    assert set(m["segments"]["straight [0, 25)"]) == {"rms", "max_abs"}
    assert set(m["segments"]["straight [0, 25)"]["rms"]) == {"e1", "e2", "e3"}
    assert m["estimates"]["p1_hat"]["true"] == pytest.approx(0.37955, abs=1e-5)
    assert "written to" in proc.stdout


def test_compare_writes_the_table(tmp_path):
    assert main(["simulate", "fukao2000", "--t-end", "30", "--compare", "--no-figures", "--out", str(tmp_path / "r")]) == 0
    table = (tmp_path / "r" / "comparison.md").read_text()
    assert "(a) exact parameters, adaptation off" in table and "(c) adaptive" in table
    m = json.loads((tmp_path / "r" / "metrics.json").read_text())
    assert len(m["comparison"]) == 3


def _toml(tmp_path, text):
    p = tmp_path / "bad.toml"
    p.write_text(text)
    return str(p)


BAD = [
    (lambda tp: ["simulate", "nosuch"], "scenario 'nosuch': no such file"),
    (lambda tp: ["simulate", _toml(tp, BASE.replace("p3_hat = 0.27", ""))], "missing key 'initial.p3_hat'"),
    (lambda tp: ["simulate", _toml(tp, BASE.replace("K3 = 5.0", "K4 = 5.0"))], "unknown key 'gains.K4' (did you mean"),
    (lambda tp: ["simulate", _toml(tp, BASE.replace("t_end = 60.0", "t_ned = 60.0"))], "unknown key 't_ned'"),
    (lambda tp: ["simulate", _toml(tp, BASE.replace("dt = 0.001", "dt = -0.001"))], "key 'dt' must be positive"),
    (lambda tp: ["simulate", _toml(tp, BASE.replace("t_end = 60.0", "t_end = -1.0"))], "key 't_end' must be positive"),
    (lambda tp: ["simulate", _toml(tp, BASE.replace("K1 = 5.0", "K1 = nan"))], "key 'gains.K1' is not a finite number"),
    (lambda tp: ["simulate", _toml(tp, BASE.replace("y = -0.5", "y = inf"))], "key 'initial.y' is not a finite number"),
    (lambda tp: ["simulate", _toml(tp, BASE.replace('robot = "diffdrive"', 'robot = "tank"'))], "no generated robot 'tank'"),
    (lambda tp: ["simulate", _toml(tp, BASE + "\n[[[")], "not valid TOML"),
    (lambda tp: ["simulate", "fukao2000", "--dt", "-0.001"], "dt (--dt) must be a positive finite number"),
    (lambda tp: ["simulate", "fukao2000", "--t-end", "-5"], "t_end (--t-end) must be a positive finite number"),
    (lambda tp: ["simulate", "fukao2000", "--t-end", "nan"], "t_end (--t-end) must be a positive finite number"),
    (lambda tp: ["simulate", "fukao2000", "--sample", "0.0015"], "must be a multiple of dt"),
]


@pytest.mark.parametrize("argv, message", BAD)
def test_bad_input_one_line_error_no_output(tmp_path, capsys, argv, message):
    out = tmp_path / "out"
    rc = main([*argv(tmp_path), "--out", str(out), "--no-figures"])
    err = capsys.readouterr().err
    assert rc == 2
    assert message in err, err
    assert len(err.strip().splitlines()) == 1, err
    assert not out.exists()
    assert not [p for p in tmp_path.iterdir() if p.name.startswith(".nhcodegen-")]


def test_help_on_every_command():
    for argv in (["--help"], ["derive", "--help"], ["simulate", "--help"]):
        proc = subprocess.run([sys.executable, "-m", "nhcodegen.cli", *argv], capture_output=True, text=True)
        assert proc.returncode == 0 and "usage: nhcodegen" in proc.stdout


def test_console_script_installed():
    exe = Path(sys.executable).parent / "nhcodegen"
    proc = subprocess.run([str(exe), "--help"], capture_output=True, text=True)
    assert proc.returncode == 0 and "simulate" in proc.stdout


def test_derive_unknown_robot(capsys):
    assert main(["derive", "nosuch"]) == 2
    err = capsys.readouterr().err
    assert "no description" in err and "the descriptions there: bicycle, carlike" in err and "did you mean" not in err
    assert main(["derive", "diffdrvie"]) == 2  # misspelled: the closest name offered
    assert "(did you mean 'diffdrive'? the descriptions there: " in capsys.readouterr().err


def test_diverging_run_is_one_line(tmp_path, capsys):
    p = tmp_path / "neg.toml"
    p.write_text(BASE.replace("K1 = 5.0 ", "K1 = 1e6 "))  # in its domain, but far too stiff for RK4 at 1 ms
    where = {}
    for backend in ("c", "python"):
        out = tmp_path / f"o_{backend}"
        assert main(["simulate", str(p), "--backend", backend, "--no-figures", "--out", str(out)]) == 2
        err = capsys.readouterr().err
        assert "the state became non-finite at step" in err and len(err.strip().splitlines()) == 1, err
        assert not out.exists()
        assert err.startswith(f"nhcodegen: error: scenario {p.name}: the state became"), err  # names the scenario
        where[backend] = re.search(r"non-finite at step \d+ \(t = [^)]* s; first at entry \d+, \w+\)", err).group(0)
    assert where["c"] == where["python"]  # the same divergence in the same words on both backends, entry included


def test_version_and_list(capsys):
    import nhcodegen

    with pytest.raises(SystemExit) as info:
        main(["--version"])
    assert info.value.code == 0 and capsys.readouterr().out.strip() == f"nhcodegen {nhcodegen.__version__}"
    assert main(["list"]) == 0
    out = capsys.readouterr().out
    assert "controller 'fukao' (module diffdrive)" in out and "plant only" in out
    assert "fukao2000 " in out and "the paper's experiment" in out


def _derive_uni(tmp_path) -> tuple[Path, Path, str]:
    """derive/unicycle.py renamed 'uni', in its own derive folder, derived once into tmp_path/gen."""
    d = tmp_path / "derive"
    d.mkdir()
    text = (Path(__file__).resolve().parents[2] / "derive" / "unicycle.py").read_text().replace('name="unicycle"', 'name="uni"')
    (d / "uni.py").write_text(text)
    gen = tmp_path / "gen"
    assert main(["derive", "--derive-dir", str(d), "--out", str(gen), "-q"]) == 0
    return d, gen, text


def test_derive_runs_a_description_once(tmp_path):
    """derive executes the user's description file one time (its options and its robot come from that
    one run), however many controllers it has."""
    d = tmp_path / "derive"
    d.mkdir()
    text = (Path(__file__).resolve().parents[2] / "derive" / "unicycle.py").read_text().replace('name="unicycle"', 'name="uni"')
    runs = tmp_path / "runs.txt"
    (d / "uni.py").write_text(text + f"\nwith open({str(runs)!r}, 'a') as _f:\n    _f.write('run\\n')\n")
    assert main(["derive", "--derive-dir", str(d), "--out", str(tmp_path / "gen"), "-q"]) == 0
    assert runs.read_text() == "run\n"


def test_derive_if_stale_judges_by_digest(tmp_path, capsys):
    d, gen, text = _derive_uni(tmp_path)
    first = (gen / "uni" / "__init__.py").read_text()
    capsys.readouterr()
    assert main(["derive", "--derive-dir", str(d), "--out", str(gen), "-q", "--if-stale"]) == 0
    assert "up to date" in capsys.readouterr().out
    os.utime(d / "uni.py", (1, 1))  # file times do not matter, only the digest
    assert main(["derive", "--derive-dir", str(d), "--out", str(gen), "-q", "--if-stale"]) == 0
    assert "up to date" in capsys.readouterr().out
    (d / "uni.py").write_text(text.replace("m: 10.0", "m: 11.0"))
    assert main(["derive", "--derive-dir", str(d), "--out", str(gen), "-q", "--if-stale"]) == 0
    assert "uni: " in capsys.readouterr().out
    assert (gen / "uni" / "__init__.py").read_text() != first


@pytest.mark.parametrize("damage", ["edit C", "edit __init__", "delete header"])
def test_derive_if_stale_derives_again_a_folder_edited_by_hand(tmp_path, capsys, damage):
    """The digest of the description says nothing of the files' state: CONTENTS (a sha256 of the files
    derive wrote) does, so a hand-edited or incomplete folder is derived again and the edit is gone."""
    d, gen, _ = _derive_uni(tmp_path)
    modules = sorted(p.parent.name for p in gen.glob("*/derivation.json"))
    before = {m: {p.name: p.read_text() for p in (gen / m).iterdir() if p.is_file()} for m in modules}
    capsys.readouterr()
    target = gen / "uni"
    if damage == "edit C":
        c = next(target.glob("*.c"))
        c.write_text(c.read_text().replace("return 0;", "return 1;", 1))
    elif damage == "edit __init__":
        init = target / "__init__.py"
        init.write_text(init.read_text() + "\nHACK = 1\n")
    else:
        (target / f"{target.name}.h").unlink()
    assert main(["derive", "--derive-dir", str(d), "--out", str(gen), "-q", "--if-stale"]) == 0
    assert "up to date" not in capsys.readouterr().out
    after = {m: {p.name: p.read_text() for p in (gen / m).iterdir() if p.is_file()} for m in modules}
    assert after == before
    assert main(["derive", "--derive-dir", str(d), "--out", str(gen), "-q", "--if-stale"]) == 0
    assert "up to date" in capsys.readouterr().out


def test_committed_generated_is_fresh_by_digest():
    """What a fresh clone's `make demo` relies on: no robot needs deriving."""
    from nhcodegen.pipeline import is_fresh

    root = Path(__file__).resolve().parents[2]
    stale = [p.stem for p in sorted((root / "derive").glob("[!_]*.py")) if not is_fresh(p, root / "generated")]
    assert stale == []


@pytest.mark.slow
def test_animations(tmp_path):
    from PIL import Image

    assert main(["simulate", "fukao2000", "--t-end", "6", "--no-figures", "--animate", "--out", str(tmp_path / "s")]) == 0
    gif = tmp_path / "s" / "animation.gif"
    with Image.open(gif) as im:
        assert im.n_frames >= 30 and im.size[0] >= 400
    assert gif.stat().st_size < 5e6
    assert main(["plan", "gnron_circle", "--no-figures", "--animate", "--out", str(tmp_path / "p")]) == 0
    with Image.open(tmp_path / "p" / "planning.gif") as im:
        assert im.n_frames >= 30


def test_ctrl_c_is_one_line_and_status_130(monkeypatch, capsys):
    """Ctrl-C in any command: `nhcodegen: interrupted` and the conventional exit status 130, no traceback
    (a sweep says what it kept: tests/runtime/simulation/test_sweep_resume.py)."""
    import nhcodegen.cli as cli

    def interrupted(args):
        raise KeyboardInterrupt

    monkeypatch.setattr(cli, "cmd_simulate", interrupted)
    assert cli.main(["simulate", "fukao2000"]) == 130
    assert capsys.readouterr().err == "nhcodegen: interrupted\n"


def test_segments_past_a_shortened_run_are_said(tmp_path, capsys):
    """fukao2000's [metrics] segments end at 25 and 35 s; a 12 s run reports one segment and says why the
    others, with their labels, are missing (they were dropped without a word)."""
    out = tmp_path / "short"
    assert main(["simulate", "fukao2000", "--t-end", "12", "--no-figures", "--out", str(out)]) == 0
    said = capsys.readouterr().out
    assert "note: [metrics] segment boundaries at 25, 35 s lie at or past the run's end (12 s)" in said
    m = json.loads((out / "metrics.json").read_text())
    assert m["segments_past_end"] == [25.0, 35.0] and len(m["segments"]) == 1


def test_sample_under_control_is_said(tmp_path):
    out = tmp_path / "s"
    with pytest.warns(UserWarning, match=r"--sample 0.5 is left aside: a \[control\] run writes one row per control "
                                         r"period \(1/50 s\)"):
        assert main(["simulate", "fukao2000_noisy", "--t-end", "2", "--sample", "0.5", "--no-figures", "--out",
                     str(out)]) == 0
