"""make derive is deterministic (across runs and PYTHONHASHSEED) and the committed generated/ is fresh."""

import json
import os
import re
import subprocess
import sys

import pytest
import sympy as sp
from conftest import MODULES, ROOT, _owners

from nhcodegen.symbolic.derivation import too_big


def _start_derive(out, seed, names=()):
    """`nhcodegen derive` under PYTHONHASHSEED=seed into ``out``, started (``_files`` waits for it)."""
    env = {**os.environ, "PYTHONHASHSEED": str(seed)}
    return subprocess.Popen([sys.executable, "-m", "nhcodegen.cli", "derive", *names, "-q", "--out", str(out)], cwd=ROOT,
                            env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE)


def _files(proc, out):
    stdout, stderr = proc.communicate()
    if proc.returncode != 0:
        raise subprocess.CalledProcessError(proc.returncode, proc.args, stdout, stderr)
    return {str(p.relative_to(out)): p.read_bytes() for p in sorted(out.rglob("*")) if p.is_file()}


def _committed(names=None):
    return {str(p.relative_to(ROOT / "generated")): p.read_bytes()
            for p in sorted((ROOT / "generated").rglob("*")) if p.is_file() and "__pycache__" not in p.parts
            and (names is None or p.relative_to(ROOT / "generated").parts[0] in names)}


def _stale(derived: dict, committed: dict) -> list[str]:
    """The files that one side has and the other lacks, then those whose bytes differ."""
    return sorted(set(derived) ^ set(committed)) + [k for k in derived if k in committed and derived[k] != committed[k]]


def test_this_run_derives_the_committed_files(results):
    """Every module of every robot, as this test run derived it in-process (conftest.results, under
    this process's hash seed), is byte for byte what generated/ holds: generated/ is not stale."""
    committed = _committed(set(results))
    derived = {f"{m}/{name}": text.encode() for m, res in results.items() for name, text in res.files.items()}
    assert _stale(derived, committed) == [], f"generated/ is stale, run `make derive`: {_stale(derived, committed)}"


def _another_seed() -> int:
    """A PYTHONHASHSEED other than this process's: 0 (no randomization) under a random seed, else seed + 1."""
    own = os.environ.get("PYTHONHASHSEED", "random")
    return 0 if own == "random" else int(own) + 1


@pytest.mark.slow
def test_a_run_under_another_hash_seed_matches_this_one_and_committed(results, tmp_path):
    """`nhcodegen derive` under a hash seed other than this process's gives the bytes of this run's
    in-process derivation (conftest.results) and of generated/: a robot with URDF and two controllers
    (cart), a trailer and the plain potentials module (the other robots are compared with generated/
    by test_this_run_derives_the_committed_files)."""
    names = ("cart", "tractor_trailer", "potentials")
    proc = _start_derive(tmp_path / "a", _another_seed(), names)
    try:
        modules = sorted(m for m in MODULES if _owners(m)[0] in names)
        ours = {f"{m}/{name}": text.encode() for m in modules for name, text in results[m].files.items()}
        a = _files(proc, tmp_path / "a")
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
    assert modules == ["cart", "cart_fukao", "tractor_trailer"] and set(ours) <= set(a)
    assert [k for k in ours if ours[k] != a[k]] == []
    committed = _committed({k.split("/")[0] for k in a})
    assert _stale(a, committed) == [], f"generated/ is stale, run `make derive`: {_stale(a, committed)}"


def test_no_timestamps_in_generated():
    for name in [*MODULES, "potentials"]:
        for p in (ROOT / "generated" / name).iterdir():
            if p.name == "__pycache__":  # Python's bytecode of the imported module, not a generated file
                continue
            text = p.read_text()
            # no dates (2026-12-15) or clock times (02:46:14) anywhere in generated files
            assert not re.search(r"\b(19|20)\d\d-\d\d-\d\d\b|\b\d\d:\d\d:\d\d\b", text), p


def test_derivation_json_round_trips(results):
    for name, res in results.items():
        data = json.loads((ROOT / "generated" / name / "derivation.json").read_text())
        D = res.derivation
        names = data["q"] + data["q_dot"] + data["nu"] + data["nu_dot"] + list(data["parameters"])
        loc = {n: sp.Symbol(n) for n in names}

        def back(s, loc=loc):
            return sp.sympify(s, locals=loc)

        for key, obj in [("S", D.S), ("M", D.M), ("V", D.V), ("M_bar", D.M_bar), ("V_bar", D.V_bar),
                         ("G_bar", D.G_bar), ("B_bar", D.B_bar), ("Y", D.Y)]:
            if not data[key]:
                assert obj == sp.zeros(*obj.shape), (name, key)
                continue
            for i, row in enumerate(data[key]):
                for j, s in enumerate(row):
                    if s.startswith("<not printed"):  # PRINT_BUDGET: only what is too big to print
                        assert too_big(obj[i, j]), (name, key, i, j)
                    else:
                        assert sp.expand(back(s) - obj[i, j]) == 0, (name, key, i, j)
        for n, e in D.p.items():
            assert sp.simplify(back(data["p"][n]) - e) == 0
        for n, e in D.theta.items():
            assert sp.simplify(back(data["theta"][n]) - e) == 0
        assert data["unknown"] == [str(u) for u in D.robot.unknown]
