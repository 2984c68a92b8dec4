"""The order `make test` hands files to its workers (conftest.LONGEST_FIRST): every listed file exists,
none twice, the hook puts them first, and the Makefile keeps xdist from reordering them by their
number of tests."""

from __future__ import annotations

from conftest import LONGEST_FIRST, ROOT


def test_the_longest_files_are_there_once():
    assert len(set(LONGEST_FIRST)) == len(LONGEST_FIRST)
    missing = [f for f in LONGEST_FIRST if not (ROOT / "tests" / f).is_file()]
    assert not missing, missing


def test_make_test_keeps_the_order():
    line = next(ln for ln in (ROOT / "Makefile").read_text().splitlines() if "pytest" in ln and "-n auto" in ln)
    assert "--dist loadfile" in line and "--no-loadscope-reorder" in line, line


def test_the_collection_starts_with_them():
    """The hook on a collection in another order: the listed files lead, in the list's order, and the
    others, and the tests within a file, keep theirs."""
    from types import SimpleNamespace

    import conftest

    tests = ROOT / "tests"
    others = ["a/test_first.py", "z/test_last.py"]
    order = [others[0], LONGEST_FIRST[2], LONGEST_FIRST[0], others[1], LONGEST_FIRST[2]]
    items = [SimpleNamespace(path=tests / f, k=k) for k, f in enumerate(order)]
    conftest.pytest_collection_modifyitems(None, items)
    got = [(it.path.relative_to(tests).as_posix(), it.k) for it in items]
    assert got == [(LONGEST_FIRST[0], 2), (LONGEST_FIRST[2], 1), (LONGEST_FIRST[2], 4), (others[0], 0), (others[1], 3)]
