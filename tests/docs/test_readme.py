"""What the README shows works as written: its Python examples run, in order, in a fresh folder (the
abridged excerpt of a description, marked as such in the text before it, is skipped)."""

import re
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]


def _blocks() -> list[str]:
    text = (ROOT / "README.md").read_text()
    out = []
    for m in re.finditer(r"```python\n(.*?)```", text, re.S):
        before = text[max(0, m.start() - 200): m.start()]
        if "abridged" not in before:
            out.append(m.group(1))
    return out


def test_readme_python_examples_run_as_written(tmp_path):
    blocks = _blocks()
    assert len(blocks) >= 3
    (tmp_path / "readme.py").write_text("\n".join(blocks))
    proc = subprocess.run([sys.executable, "readme.py"], cwd=tmp_path, capture_output=True, text=True, timeout=900)
    assert proc.returncode == 0, proc.stderr[-3000:]
