"""A scenario's sampled-data run: the plant of its [plant] table, the sensors of [sensors], the controller
at the [control] rate with the robust settings of [adaptation]; returns what SimulationResult holds.

The result's state rows are the TRUE (q, nu) beside the controller's own state, so every metric reports
the true errors; its ``tau`` outputs are the torques the controller sent (after saturation; the plant
receives each ``delay`` s later); the measured q and nu, the commanded torque and the saturation flags
are extra signals (``SimulationResult.signals``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from nhcodegen.errors import ScenarioError
from nhcodegen.runtime.plants import make_plant
from nhcodegen.runtime.plants.table import MUJOCO_TIMESTEP
from nhcodegen.runtime.sampled.digital_controller import DigitalController
from nhcodegen.runtime.sampled.loop import Clock, TabulatedReference, run_sampled
from nhcodegen.runtime.sampled.sensors import Sensors
from nhcodegen.runtime.sampled.settings import ControlSettings, RobustSettings, SensorSettings
from nhcodegen.runtime.sampled.stability import check_start


@dataclass
class SampledOutcome:
    t: np.ndarray
    states: np.ndarray
    reference: np.ndarray
    outputs: np.ndarray
    signals: dict[str, np.ndarray] = field(default_factory=dict)
    metrics: dict = field(default_factory=dict)


def sample_count(t_end: float, rate: float, where: str) -> int:
    """The number of control periods in [0, t_end] (t_end must be a whole number of periods)."""
    n = round(t_end * rate)
    if n < 1 or abs(n / rate - t_end) > 1e-9 * t_end:
        raise ScenarioError(f"{where}: t_end ({t_end:g} s) must be a whole number of control periods "
                            f"(control.rate = {rate:g} Hz)")
    return n


def run_scenario_sampled(sc, model, backend: str, t_end: float, params: np.ndarray, *, control: ControlSettings,
                         sensors: SensorSettings, robust: RobustSettings, plant_table: dict | None,
                         adaptation: bool = True, budget: Clock | None = None, dt: float | None = None) -> SampledOutcome:
    """The sampled-data run of Scenario ``sc`` on ``model`` (the loaded module of ``backend``), refused
    before it starts when its control periods, its plant's steps or what it stores are over ``budget``,
    and stopped when ``budget``'s wall time is spent. ``dt``: the model plant's step (default the
    scenario's dt; never longer than a control period)."""
    where = f"scenario {sc.source}"
    n = sample_count(t_end, control.rate, where)
    if control.delay >= t_end:
        raise ScenarioError(f"{where}: control.delay ({control.delay:g} s) is not shorter than the run (t_end = "
                            f"{t_end:g} s): no torque the controller sends would act on the plant")
    T = control.period
    table = dict(plant_table or {})
    if table.get("kind", "model") == "model":
        table.setdefault("timestep", min(float(sc.dt if dt is None else dt), T))
    grid = 1e-3 if abs(T / 1e-3 - round(T / 1e-3)) < 1e-9 and abs(control.delay / 1e-3 - round(control.delay / 1e-3)) < 1e-9 \
        else T
    if budget is not None:
        plant_step = float(table.get("timestep", MUJOCO_TIMESTEP if table.get("kind") == "mujoco" else T))
        n_ref = len(model.REF_NAMES)
        width = 2 * (len(model.Q_NAMES) + len(model.NU_NAMES)) + len(sc.state_names) + 4 * len(model.TAU_NAMES)
        # per row: the loop's 9 small arrays (their values, and about 120 bytes of each object) until they
        # are stacked (twice the values then), the outputs and the reference; then the reference table
        per_row = 16 * width + 9 * 120 + 8 * (len(model.OUTPUT_NAMES) + n_ref)
        stored = (n + 1) * per_row + 8 * ((t_end + control.delay) / grid + 3) * n_ref
        budget.check_plan(max(n, math.ceil(t_end / plant_step - 1e-9)), int(stored),
                          f"{where} ({n:.3g} control periods of {T:g} s over {t_end:g} s, the plant at "
                          f"{plant_step:g} s)", remedy="lower control.rate")
    plant = make_plant(sc.module_name, table, backend=backend, base_dir=Path.cwd(), physical=sc.robot_params,
                       src=sc.source)
    x0 = sc.x0()
    n_q, n_nu = len(model.Q_NAMES), len(model.NU_NAMES)
    ctl = DigitalController(model, sc.design(), x0[n_q + n_nu:], control, robust, adaptation)
    ref = TabulatedReference(sc.reference, t_end + control.delay + 2 * T, grid)
    loop = check_start(model, ctl, plant.physical, x0[:n_q], x0[n_q:n_q + n_nu], ref, control, where)
    run = run_sampled(plant, ctl, Sensors(sensors, model, T), ref, x0[:n_q], x0[n_q:n_q + n_nu], n,
                      budget=budget)
    X = np.column_stack([run.q, run.nu, run.x_c])
    R = np.stack([ref(float(t)) for t in run.t])
    with np.errstate(all="ignore"):
        Y = np.asarray(model.closed_loop_outputs(X, R, params)).reshape(X.shape[0], -1).copy()
    names = tuple(model.OUTPUT_NAMES)
    for i, tn in enumerate(model.TAU_NAMES):
        Y[:, names.index(tn)] = run.tau[:, i]
    signals = {
        **{f"{n}_meas": run.q_meas[:, i] for i, n in enumerate(model.Q_NAMES)},
        **{f"{n}_meas": run.nu_meas[:, i] for i, n in enumerate(model.NU_NAMES)},
        **{f"{n}_cmd": run.tau_cmd[:, i] for i, n in enumerate(model.TAU_NAMES)},
        **{f"{n}_saturated": run.saturated[:, i].astype(float) for i, n in enumerate(model.TAU_NAMES)},
    }
    est = run.x_c[:, ctl.n_qr:]
    metrics = {
        "plant": plant.kind,
        "plant_diagnostics": run.diagnostics,
        "control": {"rate": control.rate, "delay": control.delay,
                    "torque_limit": list(control.torque_limit) if control.torque_limit else None,
                    "anti_windup": control.anti_windup, "compensate": control.compensate,
                    "integrator": control.integrator, "q_dot": control.q_dot, "runs_on": ctl.runs_on,
                    "velocity_loop": loop},
        "sensors": {"encoder_counts": sensors.encoder_counts, "encoders": list(sensors.encoders),
                    "rate_filter": sensors.rate_filter, "noise": dict(sensors.noise), "seed": sensors.seed},
        "robust_adaptation": {"leakage": list(robust.leakage) if robust.leakage else None,
                              "dead_zone": robust.dead_zone, "bounds": {k: [x if math.isfinite(x) else None for x in v]
                                                                     for k, v in robust.bounds.items()}},
        "saturation": {n: float(run.saturated[:-1, i].mean()) if run.t.size > 1 else 0.0
                       for i, n in enumerate(model.TAU_NAMES)},
        "tau_cmd_max_abs": {n: float(np.max(np.abs(run.tau_cmd[:, i]))) for i, n in enumerate(model.TAU_NAMES)},
        "estimates_max_abs": {n: float(np.max(np.abs(est[:, i]))) for i, n in enumerate(model.ESTIMATE_NAMES)},
        "diverged": run.diverged,
        "completed": run.diverged is None and math.isclose(float(run.t[-1]), n * T, rel_tol=1e-9),
    }
    return SampledOutcome(run.t, X, R, Y, signals, metrics)
