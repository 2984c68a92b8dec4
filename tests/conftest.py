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


@pytest.fixture(scope="session")
def results():
    """pipeline.Result of every robot, derived in this process (not read from generated/)."""
    from nhcodegen.pipeline import load_description, run

    out = {}
    for name in ROBOTS:
        robot, controller, source = load_description(ROOT / "derive" / f"{name}.py")
        out[name] = run(robot, controller, source)
    return out


@pytest.fixture(scope="session")
def diffdrive(results):
    return results["diffdrive"]


@pytest.fixture
def rng():
    return np.random.default_rng(12345)
