"""A scenario as data: the robot (and which of its controllers), its true parameters, the design gains,
the initial state, the reference (or the inputs of a robot without a controller), the horizon, and
how to report the run. Read from TOML by nhcodegen.runtime.simulation.scenario_schema.
"""

from __future__ import annotations

import sys
from dataclasses import dataclass, field, replace
from typing import Any

import numpy as np

from nhcodegen.errors import NhcodegenError, ScenarioError
from nhcodegen.runtime.generated_modules import generated_module
from nhcodegen.runtime.sampled.settings import ControlSettings, RobustSettings, SensorSettings
from nhcodegen.runtime.scenario_values import suggest


def where(src: str) -> str:
    """How errors name a scenario: ``scenario <src>``."""
    return f"scenario {src}"


@dataclass
class Scenario:
    name: str
    robot: str
    t_end: float
    dt: float
    robot_params: dict[str, float]
    gains: dict[str, float]
    initial: dict[str, float]
    reference: Any = None
    adaptation: bool = True
    source: str = "<object>"
    sweep: dict = field(default_factory=lambda: {"relative": 0.3, "ranges": {}, "seed": 0})
    controller: str | None = None
    module_name: str = ""
    inputs: Any = None
    metrics: dict = field(default_factory=lambda: {"segments": (), "labels": ()})
    figures: dict = field(default_factory=lambda: {"shade": ()})
    description: str = ""
    # sampled-data control (runtime/sampled/): None runs the continuous fused loop
    control: ControlSettings | None = None
    sensors: SensorSettings = field(default_factory=SensorSettings)
    robust: RobustSettings = field(default_factory=RobustSettings)
    plant: dict | None = None

    def __post_init__(self) -> None:
        if not self.module_name:
            self.module_name = resolve_module(self.robot, self.controller, self.source)

    def __getstate__(self) -> dict:
        """What pickling keeps (a sweep sends its scenario to its workers): the fields, not the module."""
        return {k: v for k, v in self.__dict__.items() if k != "_module"}

    def module(self):
        """The generated module this scenario runs, found once per Scenario (a run asks for it some twenty
        times) and kept as a plain attribute, not a field (dataclasses.asdict and replace never see it)."""
        mod = self.__dict__.get("_module")
        if mod is None or sys.modules.get(f"generated.{self.module_name}") is not mod:
            mod = self.__dict__["_module"] = generated_module(self.module_name)
        return mod

    @property
    def closed_loop(self) -> bool:
        """True when the module has a controller (a closed loop to simulate), False for a plant."""
        return hasattr(self.module(), "STATE_NAMES")

    @property
    def state_names(self) -> tuple[str, ...]:
        """The names of the simulated state: STATE_NAMES, or PLANT_STATE_NAMES for a plant."""
        m = self.module()
        return tuple(m.STATE_NAMES) if self.closed_loop else tuple(m.PLANT_STATE_NAMES)

    def x0(self) -> np.ndarray:
        """The initial state in the order of state_names (an InputError naming a missing or unknown entry,
        as the TOML path refuses them, where a Scenario is built or changed in code)."""
        from nhcodegen.runtime.scenario_values import by_name

        return np.array(by_name(f"scenario {self.source}: initial", dict(self.initial), tuple(self.state_names)),
                        dtype=float)

    def params(self) -> np.ndarray:
        """The closed loop's params (PARAM_NAMES), or the plant's physical parameters."""
        m = self.module()
        from nhcodegen.runtime.scenario_values import by_name

        both = {**self.robot_params, **self.gains}
        names = m.PARAM_NAMES if self.closed_loop else m.PHYSICAL_NAMES
        return np.array(by_name(f"scenario {self.source}: robot_params and gains", both, tuple(names)), dtype=float)

    def design(self) -> dict[str, float]:
        """What the controller may know: the known physical parameters and the gains (DESIGN_NAMES)."""
        both = {**self.robot_params, **self.gains}
        return {n: both[n] for n in self.module().DESIGN_NAMES}

    def segments(self, t_end: float) -> list[tuple[float, float, str]]:
        """The metric segments (lo, hi, label) that lie in [0, t_end]; the last one is closed."""
        edges = [0.0, *(b for b in self.metrics["segments"] if 0 < b < t_end), t_end]
        labels = list(self.metrics["labels"])
        out = []
        for k in range(len(edges) - 1):
            lo, hi = edges[k], edges[k + 1]
            close = "]" if k == len(edges) - 2 else ")"
            span = f"[{lo:g}, {hi:g}{close}"
            out.append((lo, hi, f"{labels[k]} {span}" if k < len(labels) else span))
        return out

    def with_(self, **changes) -> Scenario:
        """A copy with the given fields changed."""
        return replace(self, **changes)


def resolve_module(robot: str, controller: str | None, src: str = "<object>") -> str:
    """The generated module of ``robot``'s ``controller`` (its default when None), from its CONTROLLERS."""
    try:
        mod = generated_module(robot)
    except NhcodegenError as exc:
        raise ScenarioError(f"{where(src)}: key 'robot': {exc}") from None
    table = dict(getattr(mod, "CONTROLLERS", {}))
    if controller is None:
        return robot
    if controller not in table:
        have = ", ".join(table) or "none (a plant only)"
        raise ScenarioError(f"{where(src)}: key 'controller': '{robot}' has no controller '{controller}' "
                            f"(its controllers: {have}){suggest(controller, table)}")
    return table[controller]
