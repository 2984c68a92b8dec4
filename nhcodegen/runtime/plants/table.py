"""The scenario's ``[plant]`` table: which plant, and its integration and contact settings.

``kind = "model"`` (the default) integrates the generated ``plant_rhs`` (eqs. 4-5) by RK4 with
``timestep`` (s, default 1e-3). ``kind = "mujoco"`` builds a MuJoCo model (``model = "<file>.xml" |
"<file>.urdf"``, relative to the scenario's folder; default the module's PLANT_MODEL) and steps it
with ``timestep`` (default 2e-4 s); ``solref`` is the contact's time constant (s) or [time constant,
damping ratio] (default [0.0005, 1]: stiff, see docs/plants.md) and ``friction`` the wheels' sliding
friction coefficient (default 2). Every bad value is one ScenarioError naming the key.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

from nhcodegen.errors import ScenarioError
from nhcodegen.runtime.scenario_values import number, suggest

PLANT_KINDS = ("model", "mujoco")
KEYS = {"model": ("kind", "timestep"), "mujoco": ("kind", "model", "timestep", "solref", "friction")}
MODEL_TIMESTEP = 1e-3  # s, RK4 on plant_rhs: far below the closed loop's time constants
MUJOCO_TIMESTEP = 2e-4  # s, with the stiff contact below (docs/plants.md: measured against the model plant)
MUJOCO_SOLREF = (0.0005, 1.0)  # contact time constant (s) and damping ratio
MUJOCO_FRICTION = 2.0  # the wheels' sliding friction: no slip at the paper's torques


@dataclass(frozen=True)
class PlantSpec:
    """A validated ``[plant]`` table (``model`` still as written: make_plant resolves it)."""

    kind: str = "model"
    timestep: float = MODEL_TIMESTEP
    model: str | None = None
    solref: tuple[float, float] = MUJOCO_SOLREF
    friction: float = MUJOCO_FRICTION


def plant_spec(table: dict | None, src: str = "<object>") -> PlantSpec:
    """The PlantSpec of a ``[plant]`` table (None: the model plant), or a one-line ScenarioError."""
    where = f"scenario {src}"
    if table is None:
        return PlantSpec()
    if not isinstance(table, dict):
        raise ScenarioError(f"{where}: [plant] must be a table")
    kind = table.get("kind", "model")
    if kind not in PLANT_KINDS:
        raise ScenarioError(f"{where}: key 'plant.kind' must be one of {', '.join(PLANT_KINDS)}, got {kind!r}"
                            f"{suggest(str(kind), PLANT_KINDS)}")
    for k in table:
        if k not in KEYS[kind]:
            other = [c for c in PLANT_KINDS if k in KEYS[c]]
            why = f" (only with kind = \"{other[0]}\")" if other else suggest(k, KEYS[kind])
            raise ScenarioError(f"{where}: unknown key 'plant.{k}'{why}")
    default_step = MODEL_TIMESTEP if kind == "model" else MUJOCO_TIMESTEP
    timestep = number(table.get("timestep", default_step), "plant.timestep", where, positive=True, high=0.1)
    if kind == "model":
        return PlantSpec(kind, timestep)
    model = table.get("model")
    if model is not None and (not isinstance(model, str) or Path(model).suffix not in (".xml", ".urdf")):
        raise ScenarioError(f"{where}: key 'plant.model' must name an MJCF (.xml) or URDF (.urdf) file, got {model!r}")
    solref = _solref(table.get("solref", list(MUJOCO_SOLREF)), timestep, where, tuple(table))
    friction = number(table.get("friction", MUJOCO_FRICTION), "plant.friction", where, positive=True)
    return PlantSpec(kind, timestep, model, solref, friction)


def _solref(value, timestep: float, where: str, given_keys=()) -> tuple[float, float]:
    """[time constant, damping ratio] (a number: the time constant, damping ratio 1)."""
    if isinstance(value, int | float) and not isinstance(value, bool):
        value = [value, 1.0]
    if not isinstance(value, list) or len(value) != 2:
        raise ScenarioError(f"{where}: key 'plant.solref' must be a time constant (s) or [time constant, damping "
                            f"ratio], got {value!r}")
    tc = number(value[0], "plant.solref[0]", where, positive=True)
    ratio = number(value[1], "plant.solref[1]", where, positive=True)
    if tc < 2 * timestep:  # MuJoCo would silently raise it to 2 timesteps
        if "solref" in given_keys:
            raise ScenarioError(f"{where}: key 'plant.solref': the contact time constant {tc:g} s is below two "
                                f"timesteps (2 x {timestep:g} s), which MuJoCo cannot resolve")
        raise ScenarioError(f"{where}: key 'plant.timestep' = {timestep:g} s is too long for the default contact time "
                            f"constant (plant.solref, {tc:g} s): MuJoCo needs at least two timesteps in it (a shorter "
                            "timestep, or a longer plant.solref)")
    return (tc, ratio)
