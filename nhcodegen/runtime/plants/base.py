"""What the sampled-data loop needs of a plant (the interface every plant implements).

A plant holds the true state of the robot; the loop reads it only through sensors. τ (TAU_NAMES) is
held constant over each call of ``advance``; q and ν are in the module's Q_NAMES and NU_NAMES order.
"""

from __future__ import annotations

from pathlib import Path
from typing import Protocol

import numpy as np

from nhcodegen.errors import ScenarioError, SimulationError


class PlantDiverged(SimulationError):
    """The plant's state became non-finite (or its engine reported an instability) at time ``t``."""

    def __init__(self, t: float, what: str) -> None:
        self.t = float(t)
        super().__init__(f"the plant diverged at t = {t:g} s ({what})")


class Plant(Protocol):
    kind: str  # "model" | "mujoco"

    def reset(self, q0: np.ndarray, nu0: np.ndarray) -> None: ...

    def advance(self, tau: np.ndarray, duration: float) -> None: ...

    def state(self) -> tuple[np.ndarray, np.ndarray]: ...

    @property
    def t(self) -> float: ...

    def diagnostics(self) -> dict: ...


PLANT_KINDS = ("model", "mujoco")


def make_plant(module, table: dict | None, *, backend: str, base_dir: Path | None = None,
               physical: dict | None = None, where: str = "scenario") -> Plant:
    """The plant a scenario's ``[plant]`` table asks for (``kind = "model"`` by default). ``module``: the
    generated module's name; ``physical``: the true parameters (PHYSICAL_NAMES) the model plant integrates."""
    table = dict(table or {})
    kind = table.pop("kind", "model")
    if kind not in PLANT_KINDS:
        raise ScenarioError(f"{where}: key 'plant.kind' must be one of {', '.join(PLANT_KINDS)}, got {kind!r}")
    if kind == "model":
        from nhcodegen.runtime.plants.model import ModelPlant

        return ModelPlant.from_table(module, table, backend=backend, physical=physical, where=where)
    try:
        from nhcodegen.runtime.plants import mujoco as mj  # type: ignore[attr-defined]
    except ImportError:
        raise ScenarioError(f"{where}: key 'plant.kind': the MuJoCo plant is not part of this build "
                            "(nhcodegen/runtime/plants/mujoco.py)") from None
    return mj.make(module, table, backend=backend, base_dir=base_dir, physical=physical, where=where)
