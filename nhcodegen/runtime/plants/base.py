"""The interface every plant offers the control loop, and ``make_plant``, which builds the plant a
scenario's ``[plant]`` table asks for.

A plant holds the true robot: it starts from (q, nu) in the module's Q_NAMES and NU_NAMES order,
advances under inputs tau (TAU_NAMES) held constant for a given duration (a zero-order hold, as a
sampled-data controller drives a motor), and reports the true (q, nu) and its own diagnostics. A plant
whose state stops being finite, or whose physics engine reports an instability, raises PlantDiverged
naming the time, never resets itself.
"""

from __future__ import annotations

from pathlib import Path
from typing import Protocol

import numpy as np

from nhcodegen.errors import ScenarioError
from nhcodegen.runtime.loader import load
from nhcodegen.runtime.plants.table import plant_spec


class Plant(Protocol):
    """The true robot behind a controller (see the module's docstring)."""

    kind: str  # "model" | "mujoco"
    physical: np.ndarray  # the true parameters (PHYSICAL_NAMES order) it was made with

    def reset(self, q0: np.ndarray, nu0: np.ndarray) -> None:
        """Start over at time 0 from q0 (Q_NAMES) and nu0 (NU_NAMES)."""
        ...

    def advance(self, tau: np.ndarray, duration: float) -> None:
        """Run ``duration`` seconds with the inputs tau (TAU_NAMES) held constant."""
        ...

    def state(self) -> tuple[np.ndarray, np.ndarray]:
        """The true (q, nu) now."""
        ...

    @property
    def t(self) -> float:
        """The plant's time (s) since the last reset."""
        ...

    def diagnostics(self) -> dict:
        """What metrics.json reports of the plant: {"plant": kind, ...}."""
        ...


def make_plant(module, table: dict | None, *, backend: str, base_dir: Path, physical=None,
               src: str = "<object>") -> Plant:
    """The plant of a scenario's ``[plant]`` table (None: the model plant) for the generated ``module``
    (its name or the module), calling the generated functions of ``backend``.

    ``physical``: the true parameters (PHYSICAL_NAMES order, or a dict; default PHYSICAL_DEFAULTS);
    the model plant integrates with them, the MuJoCo plant uses them only to map nu to MuJoCo's joint
    rates (its masses and lengths are the model file's). ``base_dir``: the folder that ``model`` is
    relative to (the scenario's). ``src`` names the scenario in errors."""
    spec = plant_spec(table, src)
    m = load(module if isinstance(module, str) else module.ROBOT, backend)
    phys = _physical(m, physical, src)
    if spec.kind == "model":
        from nhcodegen.runtime.plants.model import ModelPlant

        return ModelPlant(m, phys, spec.timestep)
    from nhcodegen.runtime.plants.mujoco import MujocoPlant
    from nhcodegen.runtime.plants.mujoco_model import model_file

    path = model_file(m, spec.model, Path(base_dir), src)
    _warn_unfollowed(m, phys, path, src)
    return MujocoPlant(m, phys, spec, path, src)


def _warn_unfollowed(m, phys: np.ndarray, path: Path, src: str) -> None:
    """One warning line when the true parameters differ from the module's nominal ones: the MuJoCo plant's
    masses and lengths are its model file's, so a changed [robot_params] changes what the run reports as
    true (V2, the estimates' targets) and the map of nu to the joints (S, B_bar), not the robot's bodies."""
    import warnings

    nominal = np.array([m.PHYSICAL_DEFAULTS[n] for n in m.PHYSICAL_NAMES], dtype=float)
    moved = [(n, float(v), float(w)) for n, v, w in zip(m.PHYSICAL_NAMES, phys, nominal, strict=True)
             if not np.isclose(v, w, rtol=1e-12, atol=0.0)]
    if moved:
        said = ", ".join(f"{n} = {v:g} (the module's {w:g})" for n, v, w in moved[:4]) + (" ..." if len(moved) > 4 else "")
        warnings.warn(f"scenario {src}: the MuJoCo plant takes its masses and lengths from {path.name}, not from "
                      f"[robot_params]: {said} leave the simulated robot as the file has it (they set what the run "
                      f"reports as true, V2 and the estimates' targets, and how nu maps to the joints); edit "
                      f"{path.name} to change the robot", stacklevel=3)


def _physical(m, physical, src: str) -> np.ndarray:
    """The true parameters as a PHYSICAL_NAMES vector."""
    if physical is None:
        return np.array([m.PHYSICAL_DEFAULTS[n] for n in m.PHYSICAL_NAMES], dtype=float)
    if isinstance(physical, dict):
        missing = [n for n in m.PHYSICAL_NAMES if n not in physical]
        if missing:
            raise ScenarioError(f"scenario {src}: the plant lacks the parameter '{missing[0]}'")
        physical = [physical[n] for n in m.PHYSICAL_NAMES]
    out = np.asarray(physical, dtype=float)
    if out.shape != (len(m.PHYSICAL_NAMES),) or not np.all(np.isfinite(out)):
        raise ScenarioError(f"scenario {src}: the plant's parameters must be {len(m.PHYSICAL_NAMES)} finite numbers "
                            f"({', '.join(m.PHYSICAL_NAMES)})")
    return out
