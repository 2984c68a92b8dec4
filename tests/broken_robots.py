"""The shipped differential-drive robot and unicycle (derive/), rebuilt with one thing changed: the
material of the tests that break a model (tests/symbolic/test_bad_models.py) or a controller
(tests/control/test_controller_checks.py) on purpose."""

import importlib.util

from conftest import ROOT

from nhcodegen.model import Robot


def _module(name):
    spec = importlib.util.spec_from_file_location(f"_test_{name}", ROOT / "derive" / f"{name}.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


dd = _module("diffdrive")
uni = _module("unicycle")


def diffdrive(**changes):
    kw = dict(name="broken", q=dd.q, A=dd.A, T=dd.T, U=0, B=dd.B, parameters=dd.robot.parameters,
              unknown=dd.robot.unknown, independent_velocities=[dd.theta_r, dd.theta_l])
    kw.update(changes)
    return Robot(**kw)


def unicycle(**changes):
    kw = dict(name="broken", q=uni.q, A=uni.robot.A, T=uni.robot.T, U=0, B=uni.S, parameters=uni.robot.parameters,
              unknown=uni.robot.unknown, S=uni.S)
    kw.update(changes)
    return Robot(**kw)
