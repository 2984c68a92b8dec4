"""Importing a description file derive/<robot>.py (no code generation is imported here, so a
derivation alone stays light).

A description defines ``robot = Robot(...)`` and optionally its kinematic controllers: ``controller``
(one, the default) and/or ``controllers = [c1, c2, ...]`` (several, each with a distinct ``name``;
the default is ``controller`` when given, else the first). The default's generated module is
``generated/<robot>/``; every other controller's is ``generated/<robot>_<name>/``.
"""

from __future__ import annotations

import importlib.util
import signal
import sys
import threading
from contextlib import contextmanager
from pathlib import Path
from types import ModuleType

from nhcodegen.errors import ModelError
from nhcodegen.model.controller import KinematicController
from nhcodegen.model.robot import Robot

__all__ = ["load_controllers", "load_description", "module_names"]

IMPORT_TIME_LIMIT_S = 120.0  # the most a description's own code may run (an endless loop is refused)


class _TimeLimit(BaseException):
    """Raised inside a description's code when it runs past IMPORT_TIME_LIMIT_S."""


@contextmanager
def _time_limit(seconds: float):
    """SIGALRM after ``seconds`` raises _TimeLimit in the running code (main thread on POSIX only;
    elsewhere no limit)."""
    usable = hasattr(signal, "setitimer") and threading.current_thread() is threading.main_thread()
    if not usable or seconds <= 0:
        yield
        return

    def _fire(signum, frame):
        raise _TimeLimit()

    old = signal.signal(signal.SIGALRM, _fire)
    signal.setitimer(signal.ITIMER_REAL, seconds)
    try:
        yield
    finally:
        signal.setitimer(signal.ITIMER_REAL, 0)
        signal.signal(signal.SIGALRM, old)


def import_description(path: Path):
    """Execute a description file as a module; its errors become one ModelError naming the file and line."""
    path = Path(path)
    name = f"_nhc_derive_{path.stem}"
    spec = importlib.util.spec_from_file_location(name, path)
    if spec is None or spec.loader is None:
        raise ModelError(path.stem, f"cannot import {path}")
    try:
        source = path.read_bytes().decode("utf-8")
    except OSError as exc:
        raise ModelError(path.stem, f"cannot read {path} ({exc.strerror or exc})") from None
    except UnicodeDecodeError as exc:
        raise ModelError(path.stem, f"{path} is not UTF-8 text (byte {exc.start}): save it as UTF-8") from None
    mod = importlib.util.module_from_spec(spec)
    sys.path.insert(0, str(path.parent))
    # the text just read is what runs, compiled here: no bytecode is read or written for it (a cached
    # one is stale when the file changed within its mtime's second at the same size) and nothing lands
    # in the user's folder (__pycache__), for the description or for what it imports beside it
    writes_bytecode = sys.dont_write_bytecode
    sys.dont_write_bytecode = True
    try:
        with _time_limit(IMPORT_TIME_LIMIT_S):
            exec(compile(source, str(path), "exec"), mod.__dict__)
    except _TimeLimit:
        raise ModelError(path.stem, f"{path}: its code ran for more than {IMPORT_TIME_LIMIT_S:g} s (the time limit "
                                    "of a description; an endless loop?)") from None
    except SystemExit as exc:
        raise ModelError(path.stem, f"{path}:{_line(exc, path)}: the description called sys.exit({exc.code!r}); "
                                    "a description defines `robot`, it does not exit") from None
    except SyntaxError as exc:
        raise ModelError(path.stem, f"{path}:{exc.lineno}: syntax error: {exc.msg}") from None
    except ModelError as exc:
        msg = str(exc).removeprefix(f"{exc.model}: ")
        if exc.model != path.stem:  # e.g. "controller 'x'": the robot (the file's name) first, as everywhere
            raise ModelError(path.stem, f"{path}:{_line(exc, path)}: {exc.model}: {msg}") from None
        raise ModelError(exc.model, f"{path}:{_line(exc, path)}: {msg}") from None
    except Exception as exc:  # the description is the user's code: name the file and line, not a traceback
        raise ModelError(path.stem, f"{path}:{_line(exc, path)}: {type(exc).__name__}: {exc}") from None
    finally:
        sys.dont_write_bytecode = writes_bytecode
        sys.path.remove(str(path.parent))
    return mod


def _line(exc: BaseException, path: Path) -> int | str:
    """The line of ``path`` where ``exc`` was raised (the innermost frame in that file)."""
    line: int | str = "?"
    tb = exc.__traceback__
    while tb is not None:
        if Path(tb.tb_frame.f_code.co_filename).resolve() == path.resolve():
            line = tb.tb_lineno
        tb = tb.tb_next
    return line


def controllers_of(mod, robot: Robot) -> list[KinematicController]:
    """The description's controllers, the default first (see the module docstring)."""
    default = getattr(mod, "controller", None)
    many = getattr(mod, "controllers", None)
    if default is not None and not isinstance(default, KinematicController):
        raise ModelError(robot.name, "`controller` must be a KinematicController")
    if many is None:
        return [default] if default is not None else []
    if not isinstance(many, list | tuple) or not all(isinstance(c, KinematicController) for c in many):
        raise ModelError(robot.name, "`controllers` must be a list of KinematicController")
    many = list(many)
    names = [c.name for c in many]
    dup = sorted({n for n in names if names.count(n) > 1})
    if dup:
        raise ModelError(robot.name, f"two controllers are named '{dup[0]}' (give each a distinct name=...)")
    if default is not None:
        if not any(c is default for c in many):
            raise ModelError(robot.name, "`controller` (the default) must be one of `controllers`")
        many = [default, *(c for c in many if c is not default)]
    return many


def module_names(robot: Robot, controllers: list[KinematicController]) -> list[str]:
    """The generated module of each controller: the default's is the robot's name, the others' <robot>_<name>."""
    if not controllers:
        return [robot.name]
    return [robot.name, *(f"{robot.name}_{c.name}" for c in controllers[1:])]


def load_controllers(path: Path, mod: ModuleType | None = None) -> tuple[Robot, list[KinematicController], str]:
    """Import derive/<robot>.py (``mod``: the module import_description already made of it); return its
    ``robot``, all its controllers (default first) and its source text."""
    path = Path(path)
    mod = import_description(path) if mod is None else mod
    robot = getattr(mod, "robot", None)
    if not isinstance(robot, Robot):
        raise ModelError(path.stem, f"{path} defines no `robot = Robot(...)`")
    if robot.name != path.stem:
        raise ModelError(path.stem, f"{path} defines the robot '{robot.name}': name the file {robot.name}.py or the "
                                    f"robot '{path.stem}' (generated/{robot.name}/ belongs to {robot.name}.py)")
    source = path.read_text()
    if robot.plant_model is not None:  # relative to the description; its text joins the source (the digest)
        model = Path(robot.plant_model)
        model = model if model.is_absolute() else path.parent / model
        if not model.is_file():
            raise ModelError(robot.name, f"plant_model: no such file {model}")
        robot.plant_model = str(model)
        source = with_plant_model(source, model)
    return robot, controllers_of(mod, robot), source


def with_plant_model(source: str, model: Path) -> str:
    """The text a description's digest is taken of: its source, then its plant model's text (one rule
    for derive and for the freshness check of ``derive --if-stale``)."""
    return source + f"\n# plant model {model.name}\n" + model.read_text()


def load_description(path: Path) -> tuple[Robot, KinematicController | None, str]:
    """Import derive/<robot>.py; return its ``robot``, its default controller (or None) and its source text."""
    robot, controllers, source = load_controllers(path)
    return robot, (controllers[0] if controllers else None), source
