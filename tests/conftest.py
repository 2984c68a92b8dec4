"""Shared fixtures: the in-process derivations of every robot in derive/ and random test points."""

from __future__ import annotations

import os
import pickle
import re
import sys
from collections.abc import Mapping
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


# `make test` hands whole files to two workers (pytest-xdist: --dist loadfile --no-loadscope-reorder) in
# the order collected. The files that took longest (their seconds in a `--durations=0` run on 2 cores)
# go first, so that the last ones handed out are short and both workers finish together; xdist's own
# order (by number of tests) put some of the longest last, and one worker idled while the other ran
# them. A file not listed keeps its place after these; a stale list costs time, never a test.
LONGEST_FIRST = (
    "runtime/test_generic_runtime.py",  # 57 s
    "control/test_designs.py",  # 44 s
    "runtime/simulation/test_fast_paths.py",  # 38 s
    "codegen/test_bad_values.py",  # 35 s
    "symbolic/test_properties.py",  # 33 s
    "codegen/test_cross_compile.py",  # 32 s
    "runtime/sampled/test_sampled_runs.py",  # 32 s
    "docs/test_guide.py",  # 30 s
    "codegen/test_determinism.py",  # 27 s
    "symbolic/test_trailer_oracle.py",  # 26 s
    "runtime/sampled/test_mujoco_robustness.py",  # 25 s
    "cli/test_hostile_inputs.py",  # 22 s
    "codegen/test_cmake_package.py",  # 21 s
    "symbolic/test_bicycle.py",  # 19 s
    "codegen/test_fuzz.py",  # 19 s
    "end_to_end/test_known_dynamics.py",  # 17 s
    "cli/test_cli.py",  # 16 s
    "end_to_end/test_own_robot.py",  # 14 s
    "docs/test_urdf_guide.py",  # 13 s
    "model/test_urdf.py",  # 13 s
    "codegen/test_codegen_config.py",  # 13 s
    "runtime/simulation/test_controller_object.py",  # 12 s
    "runtime/simulation/test_runtime.py",  # 10 s
    "codegen/test_c_build.py",  # 10 s
    "runtime/sampled/test_mujoco_paper_run.py",  # 10 s
)


def pytest_collection_modifyitems(config, items):
    rank = {name: k for k, name in enumerate(LONGEST_FIRST)}
    tests = ROOT / "tests"

    def key(item) -> int:
        try:
            return rank.get(Path(item.path).relative_to(tests).as_posix(), len(rank))
        except ValueError:  # collected from outside tests/
            return len(rank)

    items.sort(key=key)  # stable: the tests of a file, and the files not listed, keep their order


def _derive_robot(name: str) -> dict:
    """pipeline.Result of every generated module of the robot derive/<name>.py (one per controller),
    keyed by module name; one symbolic derivation shared by its controllers."""
    from nhcodegen.model.description import load_controllers, module_names
    from nhcodegen.pipeline import run
    from nhcodegen.symbolic.derivation import derive

    robot, controllers, source = load_controllers(ROOT / "derive" / f"{name}.py")
    D = derive(robot)
    names = module_names(robot, controllers)
    table = {c.name: n for c, n in zip(controllers, names, strict=True)} if controllers else {}
    return {n: run(robot, c, source, module=n, controllers=table, derivation=D)
            for c, n in zip(controllers or [None], names, strict=True)}


def _owners(module: str) -> list[str]:
    """The robots that can own a generated module: its name is <robot> or <robot>_<controller>
    (module_names), longest robot name first (diffdrive_offset is a robot, not diffdrive's controller)."""
    return sorted((r for r in ROBOTS if module == r or module.startswith(r + "_")), key=len, reverse=True)


class _Derived(Mapping):
    """Module name -> pipeline.Result, derived by the test run robot by robot when first asked for.
    ``results[m]`` derives only the robot that owns m; iterating it (or len) derives every robot, so
    its keys are those the derivations give. Under pytest-xdist each robot is derived once per run:
    the worker that takes the robot's lock derives it and pickles it into the run's shared folder,
    the others load it. Asked for every robot, a worker first takes the robots whose lock is free and
    waits on the others last, so two workers derive different robots side by side."""

    def __init__(self, shared: Path | None):
        self._shared = shared  # None: no xdist (or no flock): derive in this process only
        self._robots: dict[str, dict] = {}

    def _robot(self, name: str, block: bool = True) -> dict | None:
        if name in self._robots:
            return self._robots[name]
        if self._shared is None:
            self._robots[name] = _derive_robot(name)
            return self._robots[name]
        import fcntl

        path = self._shared / f"derived_{name}.pickle"
        with open(self._shared / f"derived_{name}.lock", "w") as lock:
            try:
                fcntl.flock(lock, fcntl.LOCK_EX | (0 if block else fcntl.LOCK_NB))
            except BlockingIOError:  # another worker is deriving it
                return None
            if path.exists():
                out = pickle.loads(path.read_bytes())
            else:
                out = _derive_robot(name)
                tmp = path.with_suffix(".partial")
                tmp.write_bytes(pickle.dumps(out))
                tmp.replace(path)
        self._robots[name] = out
        return out

    def _every_robot(self) -> dict:
        if len(self._robots) < len(ROBOTS):
            for name in ROBOTS:  # the free ones first, then wait for those another worker derives
                self._robot(name, block=False)
            for name in ROBOTS:
                self._robot(name)
        out: dict = {}
        for name in ROBOTS:
            out.update(self._robots[name])
        return out

    def __getitem__(self, module: str):
        for name in _owners(module):
            found = self._robot(name)
            if module in found:
                return found[module]
        raise KeyError(module)

    def __iter__(self):
        return iter(self._every_robot())

    def __len__(self) -> int:
        return len(self._every_robot())


@pytest.fixture(scope="session")
def results(tmp_path_factory):
    """pipeline.Result of every generated module of every robot (one per controller), derived by the
    test run (not read from generated/), keyed by module name, each robot when a test first needs one
    of its modules (_Derived: one derivation per robot per run, shared by the xdist workers)."""
    try:
        import fcntl  # noqa: F401
    except ImportError:  # no flock: each worker derives for itself
        return _Derived(None)
    if os.environ.get("PYTEST_XDIST_WORKER") is None:
        return _Derived(None)
    return _Derived(tmp_path_factory.getbasetemp().parent)  # the same folder for every worker of this run


@pytest.fixture(scope="session")
def diffdrive(results):
    return results["diffdrive"]


@pytest.fixture(scope="session")
def python_control():
    """python-control (the optional extra "control", part of dev), imported by the tests that use it
    (tests/interop/): its import takes seconds, and every worker collects every file."""
    return pytest.importorskip("control")


@pytest.fixture
def rng():
    return np.random.default_rng(12345)


def rtol_close(a, b, rtol=1e-12):
    """|a - b| <= rtol max(|b|, 1) entrywise: the generated functions against an independent form."""
    a, b = np.asarray(a), np.asarray(b)
    scale = np.maximum(np.abs(b), 1.0)
    assert np.all(np.abs(a - b) <= rtol * scale), np.abs(a - b).max()
