"""The order `make test` hands files to its workers (conftest.LONGEST_FIRST): every listed file exists,
none twice, and the Makefile keeps xdist from reordering them by their number of tests."""

from __future__ import annotations

from conftest import LONGEST_FIRST, ROOT


def test_the_longest_files_are_there_once():
    assert len(set(LONGEST_FIRST)) == len(LONGEST_FIRST)
    missing = [f for f in LONGEST_FIRST if not (ROOT / "tests" / f).is_file()]
    assert not missing, missing


def test_make_test_keeps_the_order():
    line = next(ln for ln in (ROOT / "Makefile").read_text().splitlines() if "pytest" in ln and "-n auto" in ln)
    assert "--dist loadfile" in line and "--no-loadscope-reorder" in line, line


def test_the_collection_starts_with_them(request):
    files = []
    for item in request.session.items:
        rel = item.path.relative_to(ROOT / "tests").as_posix()
        if not files or files[-1] != rel:
            files.append(rel)
    listed = [f for f in files if f in LONGEST_FIRST]
    assert files[: len(listed)] == listed == [f for f in LONGEST_FIRST if f in files]
