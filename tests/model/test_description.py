"""Descriptions run from the text read, under Python's default of writing bytecode caches: a file
rewritten within its mtime's second at the same size is run as it is now (a cached bytecode of the old
text would be stale), and loading writes nothing into the description's folder (no __pycache__, neither
for the description nor for a module it imports beside it)."""

from __future__ import annotations

import os
import sys

from nhcodegen.model.description import import_description


def test_a_rewritten_description_runs_its_new_text_and_leaves_no_bytecode(tmp_path, monkeypatch):
    monkeypatch.setattr(sys, "dont_write_bytecode", False)  # Python's default, whatever the environment says
    (tmp_path / "helper_nhc.py").write_text("SCALE = 2\n")
    path = tmp_path / "desc_nhc.py"
    path.write_text("import helper_nhc\nVALUE = 11 * helper_nhc.SCALE\n")
    stamp = os.stat(path).st_mtime_ns
    try:
        assert import_description(path).VALUE == 22
        path.write_text("import helper_nhc\nVALUE = 12 * helper_nhc.SCALE\n")  # same size
        os.utime(path, ns=(stamp, stamp))  # and the same mtime: a cached bytecode would pass for current
        assert import_description(path).VALUE == 24
    finally:
        sys.modules.pop("helper_nhc", None)  # the helper the description imported beside it
    assert sorted(p.name for p in tmp_path.iterdir()) == ["desc_nhc.py", "helper_nhc.py"]
    assert sys.dont_write_bytecode is False  # given back as it was
