"""Shared fixtures: the in-process derivations of every robot in derive/ and random test points."""

from __future__ import annotations

import os
import pickle
import re
import sys
from pathlib import Path

import numpy as np
import pytest

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(Path(__file__).resolve().parent))  # tests/paper.py

DESCRIPTIONS = sorted(p for p in (ROOT / "derive").glob("*.py") if not p.name.startswith("_"))
ROBOTS = [p.stem for p in DESCRIPTIONS if re.search(r"Robot(\.from_urdf)?\(", p.read_text())]  # others: plain modules
# every generated module of a robot: one per controller (<robot>, <robot>_<controller>), read from the
# committed generated/ (test_determinism checks that it is what `make derive` writes)
MODULES = sorted(p.parent.name for p in (ROOT / "generated").glob("*/derivation.json"))


def _derive_every_module() -> dict:
    from nhcodegen.model.description import load_controllers, module_names
    from nhcodegen.pipeline import run
    from nhcodegen.symbolic.derivation import derive

    out = {}
    for name in ROBOTS:
        robot, controllers, source = load_controllers(ROOT / "derive" / f"{name}.py")
        D = derive(robot)
        names = module_names(robot, controllers)
        table = {c.name: n for c, n in zip(controllers, names, strict=True)} if controllers else {}
        for c, n in zip(controllers or [None], names, strict=True):
            out[n] = run(robot, c, source, module=n, controllers=table, derivation=D)
    return out


@pytest.fixture(scope="session")
def results(tmp_path_factory):
    """pipeline.Result of every generated module of every robot (one per controller), derived by the
    test run (not read from generated/), keyed by module name. Under pytest-xdist the first worker
    that needs it derives and pickles it into the run's shared temporary folder; the others wait on
    the lock and load it (one derivation per run instead of one per worker)."""
    worker = os.environ.get("PYTEST_XDIST_WORKER")
    try:
        import fcntl
    except ImportError:  # no flock: each worker derives for itself
        fcntl = None  # type: ignore[assignment]
    if worker is None or fcntl is None:
        return _derive_every_module()
    shared = tmp_path_factory.getbasetemp().parent  # the same folder for every worker of this run
    path = shared / "derived_results.pickle"
    with open(shared / "derived_results.lock", "w") as lock:
        fcntl.flock(lock, fcntl.LOCK_EX)
        if path.exists():
            return pickle.loads(path.read_bytes())
        out = _derive_every_module()
        tmp = path.with_suffix(".partial")
        tmp.write_bytes(pickle.dumps(out))
        tmp.replace(path)
        return out


@pytest.fixture(scope="session")
def diffdrive(results):
    return results["diffdrive"]


@pytest.fixture
def rng():
    return np.random.default_rng(12345)


def rtol_close(a, b, rtol=1e-12):
    """|a - b| <= rtol max(|b|, 1) entrywise: the generated functions against an independent form."""
    a, b = np.asarray(a), np.asarray(b)
    scale = np.maximum(np.abs(b), 1.0)
    assert np.all(np.abs(a - b) <= rtol * scale), np.abs(a - b).max()
