"""The model plant: the reduced dynamics (4)-(5) of the generated module with the true parameters,
integrated by classical RK4 at a fixed ``timestep`` with τ held over each ``advance``."""

from __future__ import annotations

import math

import numpy as np

from nhcodegen.errors import PlantDiverged, ScenarioError
from nhcodegen.runtime.loader import load
from nhcodegen.runtime.scenario_values import number, suggest

MODEL_KEYS = ("timestep",)


class ModelPlant:
    """(q_dot, nu_dot) = plant_rhs((q, nu), tau, physical) (eqs. 4-5) by RK4 substeps of at most ``timestep``."""

    kind = "model"

    def __init__(self, module: str, physical, *, backend: str = "python", timestep: float = 1e-3) -> None:
        self.m = m = load(module, backend)
        self.physical = np.asarray([physical[n] for n in m.PHYSICAL_NAMES] if isinstance(physical, dict)
                                   else physical, dtype=float)
        self.timestep = float(timestep)
        self.n_q = len(m.Q_NAMES)
        self._x = np.zeros(self.n_q + len(m.NU_NAMES))
        self._t = 0.0
        self._steps = 0

    @classmethod
    def from_table(cls, module: str, table: dict, *, backend: str, physical: dict | None,
                   where: str = "scenario") -> ModelPlant:
        """The model plant of a ``[plant]`` table (its keys but ``kind``: ``timestep``)."""
        for k in table:
            if k not in MODEL_KEYS:
                raise ScenarioError(f"{where}: unknown key 'plant.{k}' for kind = \"model\"{suggest(k, MODEL_KEYS)}")
        if physical is None:
            raise ScenarioError(f"{where}: the model plant needs the true parameters ([robot_params])")
        step = number(table.get("timestep", 1e-3), "plant.timestep", where, positive=True)
        return cls(module, physical, backend=backend, timestep=step)

    def reset(self, q0, nu0) -> None:
        self._x = np.concatenate([np.asarray(q0, dtype=float), np.asarray(nu0, dtype=float)])
        self._t = 0.0
        self._steps = 0

    @property
    def t(self) -> float:
        return self._t

    def state(self) -> tuple[np.ndarray, np.ndarray]:
        return self._x[: self.n_q].copy(), self._x[self.n_q:].copy()

    def advance(self, tau, duration: float) -> None:
        """τ held for ``duration`` s: ceil(duration / timestep) equal RK4 steps."""
        if duration <= 0:
            return
        tau = np.asarray(tau, dtype=float)
        n = max(1, math.ceil(duration / self.timestep - 1e-9))
        h = duration / n
        f, p, x = self.m.plant_rhs, self.physical, self._x
        with np.errstate(all="ignore"):
            for _ in range(n):
                k1 = f(x, tau, p)
                k2 = f(x + 0.5 * h * k1, tau, p)
                k3 = f(x + 0.5 * h * k2, tau, p)
                k4 = f(x + h * k3, tau, p)
                x = x + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
        self._steps += n
        if not np.all(np.isfinite(x)):
            bad = int(np.flatnonzero(~np.isfinite(x))[0])
            raise PlantDiverged(self._t + duration, f"{self.m.PLANT_STATE_NAMES[bad]} became non-finite")
        self._x = x
        self._t += duration

    def diagnostics(self) -> dict:
        return {"plant": self.kind, "timestep": self.timestep, "steps": self._steps}
