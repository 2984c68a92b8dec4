"""What the sampled-data loop needs of a plant (the interface every plant implements), and the factory of
a scenario's [plant] table. A plant that diverges raises nhcodegen.errors.PlantDiverged naming the time.

A plant holds the true state of the robot; the loop reads it only through sensors. τ (TAU_NAMES) is
held constant over each call of ``advance``; q and ν are in the module's Q_NAMES and NU_NAMES order.
"""

from __future__ import annotations

from pathlib import Path
from typing import Protocol

import numpy as np

from nhcodegen.errors import ScenarioError
from nhcodegen.runtime.scenario_values import number, suggest


class Plant(Protocol):
    kind: str  # "model" | "mujoco"

    def reset(self, q0: np.ndarray, nu0: np.ndarray) -> None: ...

    def advance(self, tau: np.ndarray, duration: float) -> None: ...

    def state(self) -> tuple[np.ndarray, np.ndarray]: ...

    @property
    def t(self) -> float: ...

    def diagnostics(self) -> dict: ...


PLANT_KINDS = ("model", "mujoco")


def check_plant_table(table, where: str) -> None:
    """The one-line error of a bad ``[plant]`` table (its kind, and the keys that kind takes)."""
    if not isinstance(table, dict):
        raise ScenarioError(f"{where}: [plant] must be a table")
    kind = table.get("kind", "model")
    if kind not in PLANT_KINDS:
        raise ScenarioError(f"{where}: key 'plant.kind' must be one of {', '.join(PLANT_KINDS)}, got {kind!r}")
    if kind == "model":
        from nhcodegen.runtime.plants.model import MODEL_KEYS

        for k in table:
            if k != "kind" and k not in MODEL_KEYS:
                raise ScenarioError(f"{where}: unknown key 'plant.{k}' for kind = \"model\"{suggest(k, MODEL_KEYS)}")
        if "timestep" in table:
            number(table["timestep"], "plant.timestep", where, positive=True)


def make_plant(module, table: dict | None, *, backend: str, base_dir: Path | None = None,
               physical: dict | None = None, where: str = "scenario") -> Plant:
    """The plant a scenario's ``[plant]`` table asks for (``kind = "model"`` by default). ``module``: the
    generated module's name; ``physical``: the true parameters (PHYSICAL_NAMES) the model plant integrates."""
    table = dict(table or {})
    check_plant_table(table, where)
    kind = table.pop("kind", "model")
    if kind == "model":
        from nhcodegen.runtime.plants.model import ModelPlant

        return ModelPlant.from_table(module, table, backend=backend, physical=physical, where=where)
    try:
        from nhcodegen.runtime.plants import mujoco as mj  # type: ignore[attr-defined]
    except ImportError:
        raise ScenarioError(f"{where}: key 'plant.kind': the MuJoCo plant is not part of this build "
                            "(nhcodegen/runtime/plants/mujoco.py)") from None
    return mj.make(module, table, backend=backend, base_dir=base_dir, physical=physical, where=where)
