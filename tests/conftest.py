"""Shared fixtures: the in-process derivations of every robot in derive/ and random test points."""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
import pytest

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(Path(__file__).resolve().parent))  # tests/paper.py

DESCRIPTIONS = sorted(p for p in (ROOT / "derive").glob("*.py") if not p.name.startswith("_"))
ROBOTS = [p.stem for p in DESCRIPTIONS if "Robot(" in p.read_text()]  # the others are plain modules
# every generated module of a robot: one per controller (<robot>, <robot>_<controller>), read from the
# committed generated/ (test_determinism checks that it is what `make derive` writes)
MODULES = sorted(p.parent.name for p in (ROOT / "generated").glob("*/derivation.json"))


@pytest.fixture(scope="session")
def results():
    """pipeline.Result of every generated module of every robot (one per controller), derived in this
    process (not read from generated/), keyed by module name."""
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
