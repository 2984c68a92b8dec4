"""docs/guide.md, section 6 ("From a URDF"), run as written on its own: its titled blocks become files in
a temporary folder, its sh blocks run there in order, and the outputs it shows are what they print
(test_guide.py runs the rest of the guide, and checks that this section's files are none of theirs)."""

from __future__ import annotations

import os
import re
import subprocess
import sys

import pytest
from test_guide import MARK, _shim, blocks


def shown(title: str) -> list[str]:
    found = [t for lang, ti, t in blocks(urdf=True) if lang == "text" and ti == title]
    assert len(found) == 1, title
    return found[0].rstrip("\n").splitlines()


@pytest.fixture(scope="module")
def ran(tmp_path_factory):
    root = tmp_path_factory.mktemp("urdf_guide")
    for lang, title, text in blocks(urdf=True):
        if title and lang in ("python", "toml", "xml"):
            (root / title).parent.mkdir(parents=True, exist_ok=True)
            (root / title).write_text(text)
    bindir = root / ".bin"
    bindir.mkdir()
    _shim(bindir, "nhcodegen", f'exec "{sys.executable}" -m nhcodegen.cli "$@"')
    sh = [text for lang, _, text in blocks(urdf=True) if lang == "sh"]
    script = "\n".join(f"echo {MARK}\n{t}" for t in sh)
    env = {k: v for k, v in os.environ.items() if k != "NHCODEGEN_GENERATED"}
    env["PATH"] = f"{bindir}{os.pathsep}{env.get('PATH', '')}"
    proc = subprocess.run(["bash", "-euo", "pipefail", "-c", script], cwd=root, env=env, capture_output=True,
                          text=True, timeout=900)
    assert proc.returncode == 0, proc.stdout[-3000:] + proc.stderr[-3000:]
    return root, dict(zip(sh, proc.stdout.split(f"{MARK}\n")[1:], strict=True))


def _out(ran, command: str) -> list[str]:
    return next(out for text, out in ran[1].items() if command in text).splitlines()


def test_the_section_has_its_blocks():
    kinds = [(lang, title) for lang, title, _ in blocks(urdf=True)]
    assert ("xml", "myrover.urdf") in kinds and ("python", "derive/myrover_adaptive.py") in kinds
    assert ("toml", "myrover_eight.toml") in kinds and sum(lang == "sh" for lang, _ in kinds) == 3


def test_derive_urdf_prints_what_the_guide_shows(ran):
    out = _out(ran, "--urdf")
    for line in shown("urdf derive output"):
        assert line in out, (line, out)


def test_the_description_from_the_urdf_derives(ran):
    out = _out(ran, "myrover_adaptive")
    for line in shown("urdf description output"):
        assert line in out, (line, out)


def test_the_figure_eight_prints_the_summary_the_guide_shows(ran):
    def mask(line):
        return re.sub(r" in \d+\.\d+ s$", " in <time> s", line)

    got = [mask(x) for x in _out(ran, "nhcodegen simulate")]
    want = [mask(x) for x in shown("rover summary")]
    assert len(got) == len(want)
    for g, w in zip(got, want, strict=True):
        if w.strip().startswith("written to "):
            assert g.rstrip("/").endswith("results/rover"), g
        else:
            assert g == w
    assert (ran[0] / "results" / "rover" / "metrics.json").is_file()
