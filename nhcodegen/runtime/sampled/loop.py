"""The sampled-data loop: at t_k = k T the sensors read the plant's true state, the controller returns a
torque (from the measurement only) and advances its own state; the torque reaches the plant ``delay`` s
later and is held until the next one arrives (zero torque before the first). The plant integrates its
own dynamics between those instants. A plant that diverges ends the run at that time (recorded, not raised).
"""

from __future__ import annotations

from collections import deque
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Protocol

import numpy as np

from nhcodegen.errors import SimulationError
from nhcodegen.runtime.plants.base import Plant
from nhcodegen.runtime.sampled.digital_controller import DigitalController
from nhcodegen.runtime.sampled.sensors import Sensors


class Clock(Protocol):
    """What the loop asks of a budget (runtime.simulation.budget.Budget): ``tick(t)`` raises a
    SimulationError once the run's wall time is spent."""

    def tick(self, t_sim: float, evaluations: int = 0) -> None: ...

    def check_plan(self, n_steps: int, n_bytes: int, what: str, remedy: str = "") -> None: ...


@dataclass
class SampledRun:
    """One row per control sample: the true and the measured (q, nu), the controller's state x_c (at the
    sample, before its step), the commanded and the sent (saturated) torque, which inputs saturated."""

    t: np.ndarray
    q: np.ndarray
    nu: np.ndarray
    q_meas: np.ndarray
    nu_meas: np.ndarray
    x_c: np.ndarray
    tau_cmd: np.ndarray
    tau: np.ndarray
    saturated: np.ndarray
    diverged: str | None = None
    diagnostics: dict = field(default_factory=dict)


def run_sampled(plant: Plant, controller: DigitalController, sensors: Sensors, reference: Callable,
                q0, nu0, n_samples: int, progress: Callable[[int], None] | None = None,
                budget: Clock | None = None) -> SampledRun:
    """``n_samples`` control periods from (q0, nu0); rows 0..n_samples (the last row: the state at the end,
    with the torque of the final period repeated). ``budget``: its wall time is checked every period (a
    SimulationError naming the time reached when it is spent)."""
    T = controller.control.period
    D = controller.control.delay
    plant.reset(np.asarray(q0, dtype=float), np.asarray(nu0, dtype=float))
    n_tau = len(controller.m.TAU_NAMES)
    rows: dict[str, list] = {k: [] for k in ("t", "q", "nu", "q_meas", "nu_meas", "x_c", "tau_cmd", "tau", "sat")}
    pending: deque[tuple[float, np.ndarray]] = deque()
    tau_now = np.zeros(n_tau)
    diverged = None
    k = 0
    for k in range(n_samples + 1):
        t = k * T
        q, nu = plant.state()
        q_m, nu_m = sensors.measure(q, nu)
        x_c = controller.x_c.copy()
        x_c[: controller.n_qr] = controller.reported_q_r(t, reference)
        if k == n_samples:
            tau = rows["tau"][-1] if rows["tau"] else tau_now
            for key, v in (("t", t), ("q", q), ("nu", nu), ("q_meas", q_m), ("nu_meas", nu_m), ("x_c", x_c),
                           ("tau_cmd", rows["tau_cmd"][-1] if rows["tau_cmd"] else tau), ("tau", tau),
                           ("sat", rows["sat"][-1] if rows["sat"] else np.zeros(n_tau, bool))):
                rows[key].append(v)
            break
        if budget is not None:
            budget.tick(t)
        try:
            tau = controller.step(t, q_m, nu_m, reference)
        except (SimulationError, FloatingPointError, np.linalg.LinAlgError, ValueError) as exc:
            diverged = f"the controller failed at t = {t:g} s ({exc})"
            break
        if not np.isfinite(tau).all() or not np.isfinite(controller.x_c).all():
            diverged = f"the controller's output became non-finite at t = {t:g} s"
            break
        for key, v in (("t", t), ("q", q), ("nu", nu), ("q_meas", q_m), ("nu_meas", nu_m), ("x_c", x_c),
                       ("tau_cmd", controller.tau_cmd), ("tau", tau), ("sat", controller.saturated.copy())):
            rows[key].append(v)
        pending.append((t + D, tau))
        s = t
        try:
            while pending and pending[0][0] < t + T - 1e-12 * max(1.0, t):
                ta, tv = pending.popleft()
                if ta > s:
                    plant.advance(tau_now, ta - s)
                    s = ta
                tau_now = tv
            plant.advance(tau_now, t + T - s)
        except SimulationError as exc:
            diverged = str(exc)
            break
        if progress is not None and k % 100 == 0:
            progress(k)
    if not rows["t"]:  # nothing ran: the controller failed at the first sample
        raise SimulationError(f"{diverged}: the run stopped at its first sample")
    arr = {k2: np.array(v) for k2, v in rows.items()}
    return SampledRun(arr["t"], arr["q"], arr["nu"], arr["q_meas"], arr["nu_meas"], arr["x_c"], arr["tau_cmd"],
                      arr["tau"], arr["sat"], diverged, plant.diagnostics())


class TabulatedReference:
    """The reference evaluated once on a grid of ``step`` s over [0, t_end] (one vectorized call); a time on
    the grid reads the table, any other time calls the reference."""

    def __init__(self, reference: Callable, t_end: float, step: float) -> None:
        self.reference, self.step = reference, float(step)
        n = int(np.ceil(t_end / step - 1e-9)) + 1
        grid = step * np.arange(n)
        self.table = np.asarray(reference(grid), dtype=float).reshape(n, -1)

    def __call__(self, t: float) -> np.ndarray:
        k = round(t / self.step)
        if 0 <= k < len(self.table) and abs(k * self.step - t) <= 1e-9 * max(1.0, abs(t)):
            return self.table[k]
        return np.asarray(self.reference(t), dtype=float).ravel()
