"""The model plant: the generated reduced dynamics (q_dot, nu_dot) = plant_rhs((q, nu), tau) of eqs.
(4)-(5), with the true parameters, integrated by classical RK4 in substeps no longer than the declared
timestep over each interval of held inputs: on the C backend the whole interval in one call of the
library's ``<prefix>_plant_advance``, on the Python backend substep by substep."""

from __future__ import annotations

import math

import numpy as np

from nhcodegen.errors import PlantDiverged
from nhcodegen.runtime.plants.held import held_inputs
from nhcodegen.runtime.rk4 import rk4_step_floats


class ModelPlant:
    """plant_rhs by RK4 (``timestep``: the longest substep, s) on the module ``m`` of either backend."""

    kind = "model"

    def __init__(self, m, physical: np.ndarray, timestep: float) -> None:
        self.m = m
        self.physical = np.asarray(physical, dtype=float)
        self.timestep = float(timestep)
        self.n_q = len(m.Q_NAMES)
        self._x = np.zeros(len(m.PLANT_STATE_NAMES))
        self._t = 0.0
        self._steps = 0
        self._in_c = hasattr(m, "plant_advance")  # the C library's stepper (a library built before it: per step)

    def reset(self, q0, nu0) -> None:
        x = np.concatenate([np.asarray(q0, dtype=float).ravel(), np.asarray(nu0, dtype=float).ravel()])
        if x.shape != self._x.shape:
            raise ValueError(f"plant reset: q0 and nu0 need {self.n_q} and {len(self._x) - self.n_q} entries "
                             f"(Q_NAMES, NU_NAMES), got {len(np.ravel(q0))} and {len(np.ravel(nu0))}")
        self._x, self._t, self._steps = x, 0.0, 0

    def advance(self, tau, duration: float) -> None:
        """RK4 steps of equal length h <= timestep covering ``duration`` with tau held (eqs. 4-5)."""
        tau = held_inputs(self.m, tau, duration)
        n = max(1, math.ceil(duration / self.timestep - 1e-9))
        h = duration / n
        p, x = self.physical, self._x
        if self._in_c:
            x, _ = self.m.plant_advance(x, tau, p, h, n)
        else:  # in floats through the generated .lists call: the bits of numpy's RK4, without its cost per operation
            rhs, p_list, tau_list = self.m.plant_rhs.lists, p.tolist(), np.asarray(tau, dtype=float).tolist()

            def f(xs, u):
                return rhs(xs, u, p_list)

            xs = x.tolist()
            for _ in range(n):
                xs = rk4_step_floats(f, xs, h, tau_list, tau_list, tau_list)
            x = np.array(xs)
        if not np.isfinite(x).all():
            bad = self.m.PLANT_STATE_NAMES[int(np.flatnonzero(~np.isfinite(x))[0])]
            raise PlantDiverged(self._t, f"the model plant's state '{bad}' became non-finite "
                                         f"(inputs {', '.join(f'{v:.3g}' for v in tau)})")
        self._x, self._t, self._steps = x, self._t + duration, self._steps + n

    def state(self) -> tuple[np.ndarray, np.ndarray]:
        return self._x[: self.n_q].copy(), self._x[self.n_q:].copy()

    @property
    def t(self) -> float:
        return self._t

    def diagnostics(self) -> dict:
        return {"plant": self.kind, "timestep": self.timestep, "integrator": "rk4", "steps": self._steps}
