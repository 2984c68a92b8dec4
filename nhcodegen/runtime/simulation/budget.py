"""Budgets that bound every run: nothing the runtime starts may hang or exhaust memory.

A run is refused before it starts when its fixed-step count or the memory for what it stores
(trajectory, signals, reference samples) is over budget, and stopped with a SimulationError naming
the simulated time reached when its wall time or (for solve_ivp) its count of right-hand-side
evaluations runs out (the generated C loop, one call otherwise, then runs in parts with the budget
checked between them: simulate.py). The defaults fit a workstation; pass a Budget to ``simulate`` to
change them.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field

from nhcodegen.errors import ScenarioError, SimulationError


@dataclass
class Budget:
    max_steps: int = 200_000_000  # fixed RK4 steps (the generated C loop does about 5 million per second)
    max_memory_bytes: int = 4 * 2**30  # what a run stores: trajectory, outputs, reference samples
    max_wall_s: float = 3600.0  # wall-clock time of one run
    max_evaluations: int = 20_000_000  # right-hand-side evaluations of an adaptive integrator
    _t0: float = field(default=0.0, repr=False)
    _evals: int = field(default=0, repr=False)

    def start(self) -> Budget:
        """Start the clock and the evaluation count; returns the budget."""
        self._t0, self._evals = time.perf_counter(), 0
        return self

    def check_plan(self, n_steps: int, n_bytes: int, what: str, remedy: str = "") -> None:
        """Refuse a run before allocating anything when it is over the step or memory budget; ``remedy``:
        what to change instead of the continuous run's dt and --sample (a sampled run's control rate)."""
        if n_steps > self.max_steps:
            raise ScenarioError(f"{what} needs {n_steps:.3g} steps, more than the budget of {self.max_steps:.3g} "
                                f"({remedy or 'raise dt'}, shorten t_end, or pass a larger Budget(max_steps=...))")
        if n_bytes > self.max_memory_bytes:
            raise ScenarioError(f"{what} would store {n_bytes / 2**30:.3g} GiB, more than the budget of "
                                f"{self.max_memory_bytes / 2**30:.3g} GiB ({remedy or 'raise --sample'}, shorten t_end, or "
                                "pass a larger Budget(max_memory_bytes=...))")

    def tick(self, t_sim: float, evaluations: int = 0) -> None:
        """Count ``evaluations`` and stop the run when a budget is spent; ``t_sim`` is the time reached."""
        self._evals += evaluations
        if self._evals > self.max_evaluations:
            raise SimulationError(f"the integrator used its budget of {self.max_evaluations:.3g} right-hand-side "
                                  f"evaluations at t = {t_sim:g} s (a stiff or singular closed loop?)")
        elapsed = time.perf_counter() - self._t0
        if elapsed > self.max_wall_s:  # the elapsed time too: setting a long run up may take most of it
            raise SimulationError(f"the run used its wall-time budget of {self.max_wall_s:g} s at t = {t_sim:g} s "
                                  f"({elapsed:.2g} s since it started)")
