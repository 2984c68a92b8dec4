"""docs/guide.md, run exactly as written: its titled blocks become files in a temporary folder, its
``sh`` blocks run there in order (one shell, so ``export`` carries over), and the outputs it shows
(``text`` blocks with a title) are compared with what the commands print. Section 6 (a URDF) is a
start of its own: test_urdf_guide.py runs its blocks in a fresh folder, as a URDF user starting there
does, and this run leaves them out (the two runs were the same commands; a test here checks that the
section's files are none of the others', so it runs after them as it runs alone)."""

from __future__ import annotations

import csv
import os
import re
import stat
import subprocess
import sys
import tomllib
from pathlib import Path

import pytest

GUIDE = Path(__file__).resolve().parents[2] / "docs" / "guide.md"
FENCE = re.compile(r'^```(\w+)(?: title="([^"]+)")?\n(.*?)^```$', re.MULTILINE | re.DOTALL)
MARK = "@@guide-block@@"
URDF_SECTION = "## 6. From a URDF"


def _urdf_span(text: str) -> tuple[int, int]:
    start = text.index(URDF_SECTION)
    end = text.find("\n## ", start + len(URDF_SECTION))
    return start, end if end > 0 else len(text)


def blocks(urdf: bool | None = None) -> list[tuple[str, str | None, str]]:
    """(language, title or None, text) of the fenced blocks of the guide, in order: every block, or
    only those of section 6 (``urdf=True``), or only those outside it (``urdf=False``)."""
    text = GUIDE.read_text()
    start, end = _urdf_span(text)
    return [(m.group(1), m.group(2), m.group(3)) for m in FENCE.finditer(text)
            if urdf is None or (start <= m.start() < end) == urdf]


def shown(title: str) -> list[str]:
    """The lines of the ``text`` block with this title."""
    found = [t for lang, ti, t in blocks() if lang == "text" and ti == title]
    assert len(found) == 1, f"the guide has {len(found)} text blocks titled {title!r}"
    return found[0].rstrip("\n").splitlines()


def _shim(folder: Path, name: str, body: str) -> None:
    path = folder / name
    path.write_text(f"#!/bin/sh\n{body}\n")
    path.chmod(path.stat().st_mode | stat.S_IEXEC)


@pytest.fixture(scope="module")
def guide(tmp_path_factory):
    """The temporary folder after every block has run, and the output of each sh block."""
    root = tmp_path_factory.mktemp("guide")
    for lang, title, text in blocks():
        if title and lang in ("python", "toml", "xml"):
            (root / title).parent.mkdir(parents=True, exist_ok=True)
            (root / title).write_text(text)
    # `nhcodegen` and `python` as a user has them: this interpreter, with the project installed
    bindir = root / ".bin"
    bindir.mkdir()
    _shim(bindir, "nhcodegen", f'exec "{sys.executable}" -m nhcodegen.cli "$@"')
    _shim(bindir, "python", f'exec "{sys.executable}" "$@"')
    script = "\n".join(f"echo {MARK}\n{text}" for lang, _, text in blocks(urdf=False) if lang == "sh")
    env = {k: v for k, v in os.environ.items() if k != "NHCODEGEN_GENERATED"}
    env["PATH"] = f"{bindir}{os.pathsep}{env.get('PATH', '')}"
    proc = subprocess.run(["bash", "-euo", "pipefail", "-c", script], cwd=root, env=env, capture_output=True,
                          text=True, timeout=1200)
    assert proc.returncode == 0, proc.stdout[-3000:] + proc.stderr[-3000:]
    outputs = proc.stdout.split(f"{MARK}\n")[1:]
    return root, outputs


def _output_of(outputs: list[str], command: str) -> str:
    sh = [t for lang, _, t in blocks(urdf=False) if lang == "sh"]
    return next(out for text, out in zip(sh, outputs, strict=True) if command in text)


def test_the_guide_has_what_the_test_runs():
    kinds = [(lang, title) for lang, title, _ in blocks()]
    assert ("python", "derive/mycart.py") in kinds and ("toml", "mycart_lane.toml") in kinds
    assert sum(lang == "sh" for lang, _ in kinds) >= 3


def test_the_urdf_section_writes_files_of_its_own():
    """Section 6 runs alone (test_urdf_guide.py); in the guide's order it comes after sections 1 to 5
    in the same folder: none of its files is one of theirs, so it runs there as it runs alone."""
    mine = {title for lang, title, _ in blocks(urdf=True) if title and lang in ("python", "toml", "xml")}
    others = {title for lang, title, _ in blocks(urdf=False) if title and lang in ("python", "toml", "xml")}
    assert "myrover.urdf" in mine and "derive/mycart.py" in others and not mine & others
    assert sum(lang == "sh" for lang, _, _ in blocks(urdf=True)) == 3
    assert len(blocks(urdf=True)) + len(blocks(urdf=False)) == len(blocks())


def test_every_toml_block_parses():
    for lang, title, text in blocks():
        if lang == "toml":
            assert isinstance(tomllib.loads(text), dict), title


def test_derive_prints_what_the_guide_shows(guide):
    _, outputs = guide
    out = _output_of(outputs, "nhcodegen derive").splitlines()
    for line in shown("derive output"):
        assert line in out, (line, out)


def _summaries(text: str) -> list[list[str]]:
    runs: list[list[str]] = []
    for line in text.splitlines():
        if line.startswith("mycart_lane:"):
            runs.append([])
        if runs:
            runs[-1].append(line)
    return runs


def _mask(line: str) -> str:
    return re.sub(r" in \d+\.\d+ s$", " in <time> s", line)


@pytest.mark.parametrize("k, backend", [(0, "c"), (1, "python")])
def test_both_backends_print_the_summary_the_guide_shows(guide, k, backend):
    _, outputs = guide
    runs = _summaries(_output_of(outputs, "nhcodegen simulate"))
    assert len(runs) == 2
    want = [_mask(line.replace("(c, rk4)", f"({backend}, rk4)")) for line in shown("summary")]
    got = [_mask(line) for line in runs[k]]
    assert len(got) == len(want)
    for g, w in zip(got, want, strict=True):
        if w.strip().startswith("written to "):  # the folder is printed in full
            assert g.rstrip("/").endswith(f"results/{backend}"), g
        else:
            assert g == w


def test_the_run_writes_what_the_guide_lists(guide):
    root, _ = guide
    out = root / "results" / "c"
    names = {p.name for p in out.iterdir()}
    assert {"trajectory.csv", "metrics.json", "path.png", "errors.png", "nu_tilde.png", "inputs.png", "reference.png",
            "V2.png", "estimates_p_hat.png"} <= names
    assert "estimates_a_hat.png" not in names and "estimates_theta_hat.png" not in names  # groups left empty
    with (out / "trajectory.csv").open() as fh:
        head = next(csv.reader(fh))
    assert head[:11] == ["t", "X", "Y", "th", "speed", "turn", "X_r", "Y_r", "th_r", "p1_hat", "p2_hat"]
    assert head[-1] == "V2"


def test_the_python_example_prints_what_the_guide_shows(guide):
    _, outputs = guide
    assert _output_of(outputs, "python use_mycart.py").splitlines() == shown("use_mycart.py output")


def test_the_sweep_reports_the_users_errors(guide):
    root, _ = guide
    with (root / "results" / "sweep" / "sweep.csv").open() as fh:
        rows = list(csv.DictReader(fh))
    assert len(rows) == 4 and all(r["status"] == "ok" for r in rows)
    assert {"rms_along", "rms_across", "rms_turn_err"} <= set(rows[0])
    assert all(8.0 <= float(r["mass"]) <= 16.0 for r in rows)
    assert all(0.8 * 0.8 <= float(r["J"]) <= 0.8 * 1.2 for r in rows)


def test_the_scenario_errors_the_guide_quotes(guide):
    """The three one-line scenario errors of section 3.1, from the same files with one mistake each."""
    root, _ = guide
    text = (root / "mycart_lane.toml").read_text()
    cases = {
        "unknown key 'gains.kx' (did you mean 'k_x'?)": text.replace("k_x = 1.5", "kx = 1.5"),
        "missing key 'initial.p2_hat'": re.sub(r"^p2_hat = .*$", "", text, flags=re.MULTILINE),
        "key 'robot_params.mass' = -1 must be positive (the domain mycart declares)": text.replace("mass = 12.0", "mass = -1"),
    }
    guide_text = GUIDE.read_text()
    code = ["import sys", "from nhcodegen.errors import ScenarioError",
            "from nhcodegen.runtime.simulation.scenario_schema import load_scenario",
            "for path in sys.argv[1:]:",
            "    try:\n        load_scenario(path)\n    except ScenarioError as exc:\n        print(exc)"]
    paths = []
    for k, body in enumerate(cases.values()):
        paths.append(str(root / f"bad{k}.toml"))
        Path(paths[-1]).write_text(body)
    env = {**os.environ, "NHCODEGEN_GENERATED": str(root / "gen")}
    proc = subprocess.run([sys.executable, "-c", "\n".join(code), *paths], capture_output=True, text=True, env=env,
                          cwd=root)
    lines = proc.stdout.splitlines()
    assert len(lines) == 3, proc.stdout + proc.stderr
    for (msg, _), line, path in zip(cases.items(), lines, paths, strict=True):
        assert line == f"scenario {Path(path).name}: {msg}"
        assert msg in guide_text


def test_identify_recovers_the_carts_p(guide):
    """Section 5: the log of the cart's own plant gives p = (mass, J) = (12, 0.8) to 1e-6."""
    import json

    root, _ = guide
    d = json.loads((root / "results" / "ident" / "identified.json").read_text())
    assert d["rank"] == 2 and d["samples"] == 4000
    assert abs(d["p"]["p1"]["value"] / 12.0 - 1) < 1e-6 and abs(d["p"]["p2"]["value"] / 0.8 - 1) < 1e-6
    assert (root / "results" / "ident" / "identified.png").exists()


def test_design_excitation_writes_a_scenario(guide):
    import tomllib

    root, outputs = guide
    sc = tomllib.loads((root / "results" / "exc" / "excitation.toml").read_text())
    assert sc["robot"] == "mycart" and sc["reference"]["kind"] == "expression"
    assert "condition number" in _output_of(outputs, "--design-excitation")
