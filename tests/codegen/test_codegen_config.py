"""The backends' config objects reach the generated code from a description (`codegen = {...}`) and
from the command line (`nhcodegen derive --config c.real=float`); a C prefix of one's own works end to
end; bad options are one line."""

import shutil
import subprocess

import numpy as np
import pytest
from conftest import ROOT

import nhcodegen
from nhcodegen.cli import main
from nhcodegen.runtime.loader import add_generated_path

UNI = (ROOT / "derive" / "unicycle.py").read_text()


def _derive(tmp_path, name, extra="", argv=()):
    d = tmp_path / "derive"
    d.mkdir(exist_ok=True)
    (d / f"{name}.py").write_text(UNI.replace('name="unicycle"', f'name="{name}"') + extra)
    return main(["derive", "--derive-dir", str(d), "--out", str(tmp_path / "gen"), "-q", *argv, name])


def test_a_c_prefix_of_ones_own_works_end_to_end(tmp_path):
    assert _derive(tmp_path, "unizz", '\ncodegen = {"c": {"prefix": "zz"}}\n') == 0
    header = (tmp_path / "gen" / "unizz" / "unizz.h").read_text()
    assert "int zz_closed_loop_rhs(" in header and "unizz_closed_loop_rhs" not in header
    add_generated_path(tmp_path / "gen")
    c, py = nhcodegen.load("unizz", "c"), nhcodegen.load("unizz", "python")
    assert c.C_PREFIX == "zz"
    rng = np.random.default_rng(1)
    x, r, p = rng.uniform(0.5, 1.5, len(c.STATE_NAMES)), rng.uniform(0.1, 0.5, 4), rng.uniform(0.5, 2, len(c.PARAM_NAMES))
    np.testing.assert_allclose(c.closed_loop_rhs(x, r, p), py.closed_loop_rhs(x, r, p), rtol=1e-12, atol=1e-12)


def test_float_library_from_the_command_line(tmp_path, capsys):
    assert _derive(tmp_path, "unifl", argv=["--config", "c.real=float", "--config", "python.hoist_parameters=false"]) == 0
    folder = tmp_path / "gen" / "unifl"
    assert "#define NHCODEGEN_REAL float" in (folder / "unifl.h").read_text()
    cc = shutil.which("cc") or shutil.which("gcc")
    subprocess.run([cc, "-std=c99", "-Wall", "-Werror", "-c", str(folder / "unifl.c"), "-o", str(tmp_path / "f.o")],
                   check=True)
    add_generated_path(tmp_path / "gen")
    with pytest.raises(nhcodegen.errors.NhcodegenError, match="computes in float"):
        nhcodegen.load("unifl", "c")
    assert nhcodegen.load("unifl", "python").C_REAL == "float"


@pytest.mark.parametrize("extra, argv, message", [
    ("", ["--config", "c.reel=float"], "codegen.c: unknown option 'reel'"),
    ("", ["--config", "oops"], "--config takes backend.key=value"),
    ("", ["--config", "c.real=half"], "real must be double or float"),
    ("", ["--config", "java.x=1"], "unknown backend 'java'"),
    ("\ncodegen = {\"c\": {\"hoist_parameters\": \"yes\"}}\n", [], "codegen.c.hoist_parameters must be true or false"),
    ("\ncodegen = {\"c\": {\"prefix\": \"1x\"}}\n", [], "prefix must be a C identifier"),
])
def test_bad_options_are_one_line(tmp_path, capsys, extra, argv, message):
    assert _derive(tmp_path, "unibad", extra, argv) == 2
    err = capsys.readouterr().err
    assert message in err and len(err.strip().splitlines()) == 1, err
    assert not (tmp_path / "gen" / "unibad").exists()


def test_a_c_prefix_with_several_controllers_gives_each_library_its_own(tmp_path):
    """The default controller's library takes the prefix, the others <prefix>_<controller>: both load,
    agree with Python, and link into one program without a clash."""
    extra = ('\nimport dataclasses\nsecond = dataclasses.replace(controller, name="second")\n'
             'controllers = [controller, second]\ncodegen = {"c": {"prefix": "zz"}}\n')
    assert _derive(tmp_path, "unitwo", extra) == 0
    gen = tmp_path / "gen"
    assert "int zz_closed_loop_rhs(" in (gen / "unitwo" / "unitwo.h").read_text()
    assert "int zz_second_closed_loop_rhs(" in (gen / "unitwo_second" / "unitwo_second.h").read_text()
    add_generated_path(gen)
    for module, prefix in (("unitwo", "zz"), ("unitwo_second", "zz_second")):
        c, py = nhcodegen.load(module, "c"), nhcodegen.load(module, "python")
        assert c.C_PREFIX == prefix
        rng = np.random.default_rng(2)
        x, r, p = rng.uniform(0.5, 1.5, len(c.STATE_NAMES)), rng.uniform(0.1, 0.5, 4), rng.uniform(0.5, 2, len(c.PARAM_NAMES))
        np.testing.assert_allclose(c.closed_loop_rhs(x, r, p), py.closed_loop_rhs(x, r, p), rtol=1e-12, atol=1e-12)
    cc = shutil.which("cc") or shutil.which("gcc")
    (tmp_path / "main.c").write_text("int main(void) { return 0; }\n")
    objs = []
    for module in ("unitwo", "unitwo_second"):
        objs.append(str(tmp_path / f"{module}.o"))
        subprocess.run([cc, "-std=c99", "-c", str(gen / module / f"{module}.c"), "-o", objs[-1]], check=True)
    subprocess.run([cc, str(tmp_path / "main.c"), *objs, "-lm", "-o", str(tmp_path / "both")], check=True)
