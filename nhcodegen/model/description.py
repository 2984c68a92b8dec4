"""Importing a description file derive/<robot>.py (no code generation is imported here, so a
derivation alone stays light)."""

from __future__ import annotations

import importlib.util
import sys
from pathlib import Path

from nhcodegen.errors import ModelError
from nhcodegen.model.controller import KinematicController
from nhcodegen.model.robot import Robot

__all__ = ["load_description"]


def _import(path: Path):
    path = Path(path)
    name = f"_nhc_derive_{path.stem}"
    spec = importlib.util.spec_from_file_location(name, path)
    if spec is None or spec.loader is None:
        raise ModelError(path.stem, f"cannot import {path}")
    mod = importlib.util.module_from_spec(spec)
    sys.path.insert(0, str(path.parent))
    try:
        spec.loader.exec_module(mod)
    finally:
        sys.path.remove(str(path.parent))
    return mod


def load_description(path: Path):
    """Import derive/<robot>.py and return its ``robot`` and (optional) ``controller``."""
    path = Path(path)
    mod = _import(path)
    robot = getattr(mod, "robot", None)
    if not isinstance(robot, Robot):
        raise ModelError(path.stem, f"{path} defines no `robot = Robot(...)`")
    controller = getattr(mod, "controller", None)
    if controller is not None and not isinstance(controller, KinematicController):
        raise ModelError(robot.name, "`controller` must be a KinematicController")
    return robot, controller, path.read_text()
