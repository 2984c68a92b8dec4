"""Simulating a scenario: fixed-step RK4 in Python or through the generated C loop, or scipy's
``solve_ivp`` as the accurate cross-check. The controller only ever sees the state (q, q_dot from
the plant, its own estimates) and the design gains, through the generated closed loop.
"""

from __future__ import annotations

import csv
import itertools
import math
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from nhcodegen.errors import InputError, NhcodegenError, ScenarioError, SimulationError
from nhcodegen.runtime.loader import load
from nhcodegen.runtime.reference import half_step_samples
from nhcodegen.runtime.scenario import Scenario, load_scenario

METHODS = ("rk4", "solve_ivp")


@dataclass
class SimulationResult:
    scenario: Scenario
    backend: str
    method: str
    t: np.ndarray
    states: np.ndarray
    state_names: tuple[str, ...]
    outputs: np.ndarray
    output_names: tuple[str, ...]
    reference: np.ndarray
    reference_names: tuple[str, ...]
    params: np.ndarray
    wall_time: float
    metrics: dict = field(default_factory=dict)

    def state(self, name: str) -> np.ndarray:
        return self.states[:, self.state_names.index(name)]

    def output(self, name: str) -> np.ndarray:
        return self.outputs[:, self.output_names.index(name)]

    @property
    def e(self) -> np.ndarray:
        return np.stack([self.output(n) for n in ("e1", "e2", "e3")], axis=1)

    @property
    def V2(self) -> np.ndarray:
        return self.output("V2")

    def to_csv(self, path) -> Path:
        """Header row, then t, the STATE_NAMES, then e1, e2, e3, nu1_c, nu2_c, tau_r, tau_l, V2 per sample."""
        path = Path(path)
        data = np.column_stack([self.t, self.states, self.outputs])
        with path.open("w", newline="") as fh:
            w = csv.writer(fh)
            w.writerow(["t", *self.state_names, *self.output_names])
            for row in data:
                w.writerow([f"{v:.10g}" for v in row])
        return path

    def plot(self, folder) -> list[Path]:
        from nhcodegen.runtime.plots import plot_result

        return plot_result(self, Path(folder))


class Progress:
    """A small progress bar on stderr, shown once the work has taken more than ``delay`` seconds."""

    def __init__(self, total: int, enabled: bool, label: str = "simulating", delay: float = 0.5) -> None:
        self.total, self.enabled, self.t0, self.last = total, enabled, time.perf_counter(), -1
        self.label, self.delay = label, delay

    def __call__(self, done: int) -> None:
        if not self.enabled or time.perf_counter() - self.t0 < self.delay:
            return
        pct = int(100 * done / self.total)
        if pct != self.last:
            self.last = pct
            bar = "#" * (pct // 4)
            sys.stderr.write(f"\r  {self.label} [{bar:<25}] {pct:3d}%")
            sys.stderr.flush()

    def close(self) -> None:
        if self.enabled and self.last >= 0:
            sys.stderr.write("\n")


def hold_mask(model, adaptation: bool) -> np.ndarray | None:
    """Flags of the state entries to hold (the estimates) when adaptation is off; None when it is on."""
    if adaptation:
        return None
    est = set(getattr(model, "ESTIMATE_NAMES", ()))
    return np.array([1.0 if n in est else 0.0 for n in model.STATE_NAMES])


def _rk4_python(model, x0, ref_half, params, dt, n_steps, stride, hold, progress) -> np.ndarray:
    rhs = model.closed_loop_rhs
    x = np.array(x0, dtype=float)
    out = np.empty((n_steps // stride + 1, x.size))
    out[0] = x
    keep = None if hold is None else (hold == 0).astype(float)
    h = dt / 2
    for k in range(n_steps):
        r0, r1, r2 = ref_half[2 * k], ref_half[2 * k + 1], ref_half[2 * k + 2]
        try:
            k1 = rhs(x, r0, params)
            if keep is not None:
                k1 = k1 * keep
            k2 = rhs(x + h * k1, r1, params)
            if keep is not None:
                k2 = k2 * keep
            k3 = rhs(x + h * k2, r1, params)
            if keep is not None:
                k3 = k3 * keep
            k4 = rhs(x + dt * k3, r2, params)
            if keep is not None:
                k4 = k4 * keep
        except (ValueError, ZeroDivisionError, OverflowError) as exc:  # the Python backend's scalar math
            raise SimulationError(f"the state became non-finite at t = {k * dt:g} s ({exc})") from None
        x = x + dt / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
        if (k + 1) % stride == 0:
            if not np.all(np.isfinite(x)):
                bad = int(np.flatnonzero(~np.isfinite(x))[0])
                raise SimulationError(f"the state became non-finite at t = {(k + 1) * dt:g} s "
                                      f"(index {bad}, {model.STATE_NAMES[bad]})")
            out[(k + 1) // stride] = x
            if k % 600 == 0:
                progress(k)
    return out


def _solve_ivp(model, reference, x0, params, t_end, t_samples, hold, rtol, atol) -> np.ndarray:
    from scipy.integrate import solve_ivp

    keep = None if hold is None else (hold == 0).astype(float)
    rhs_f = model.closed_loop_rhs

    def rhs(t, x):
        f = rhs_f(x, reference(t), params)
        return f if keep is None else f * keep

    # integrate between the reference's breakpoints so the solver never steps over a kink
    breaks = [b for b in getattr(reference, "breakpoints", ()) if 0 < b < t_end]
    edges = [0.0, *breaks, t_end]
    out = np.empty((t_samples.size, len(x0)))
    x = np.array(x0, dtype=float)
    for a, b in itertools.pairwise(edges):
        last = b == t_end
        sel = (t_samples >= a) & ((t_samples <= b) if last else (t_samples < b))
        te = t_samples[sel]
        te_full = te if te.size and te[-1] == b else np.append(te, b)
        sol = solve_ivp(rhs, (a, b), x, method="DOP853", rtol=rtol, atol=atol, t_eval=te_full)
        if sol.status != 0:
            raise SimulationError(f"solve_ivp failed on [{a:g}, {b:g}]: {sol.message}")
        out[sel] = sol.y[:, : te.size].T
        x = sol.y[:, -1]
    return out


def _check_positive(value, name) -> float:
    v = float(value)
    if not math.isfinite(v) or v <= 0:
        raise ScenarioError(f"{name} must be a positive finite number, got {value}")
    return v


def simulate(scenario, backend: str = "python", method: str = "rk4", *, t_end: float | None = None,
             dt: float | None = None, sample: float = 0.01, progress: bool = False, rtol: float = 1e-10,
             atol: float = 1e-10, adaptation: bool | None = None) -> SimulationResult:
    """Run ``scenario`` and return a SimulationResult with the trajectory, the signals and the metrics.

    ``scenario``: a shipped name ("fukao2000"), a TOML path or a Scenario. ``backend``: "python" or
    "c"; ``method``: "rk4" (fixed step dt) or "solve_ivp" (DOP853 at rtol/atol). Samples every
    ``sample`` seconds (a multiple of dt for RK4).
    """
    from nhcodegen.runtime.metrics import compute_metrics

    sc = load_scenario(scenario)
    if method not in METHODS:
        raise NhcodegenError(f"unknown method '{method}', expected one of {', '.join(METHODS)}")
    t_end = _check_positive(sc.t_end if t_end is None else t_end, "t_end")
    dt = _check_positive(sc.dt if dt is None else dt, "dt")
    sample = _check_positive(sample, "sample")
    if dt > t_end:
        raise ScenarioError(f"dt ({dt:g}) is larger than t_end ({t_end:g})")
    stride = round(sample / dt)
    if stride < 1 or abs(stride * dt - sample) > 1e-9 * sample:
        raise ScenarioError(f"sample ({sample:g} s) must be a multiple of dt ({dt:g} s)")
    n_steps = round(t_end / dt)
    if abs(n_steps * dt - t_end) > 1e-9 * t_end:
        raise ScenarioError(f"t_end ({t_end:g} s) must be a multiple of dt ({dt:g} s)")
    n_steps -= n_steps % stride
    model = load(sc.robot, backend)
    x0, params = sc.x0(), sc.params()
    for label, arr, names in (("initial state", x0, model.STATE_NAMES), ("parameters", params, model.PARAM_NAMES)):
        if not np.all(np.isfinite(arr)):
            k = int(np.flatnonzero(~np.isfinite(arr))[0])
            raise InputError(f"{label} contains NaN or inf at index {k} ({names[k]})")
    hold = hold_mask(model, sc.adaptation if adaptation is None else adaptation)
    t_samples = dt * stride * np.arange(n_steps // stride + 1)
    bar = Progress(n_steps, progress)
    t0 = time.perf_counter()
    if method == "rk4":
        ref_half = half_step_samples(sc.reference, 0.0, dt, n_steps)
        if backend == "c":
            X = model.simulate(x0, ref_half, params, dt, n_steps, stride, hold)
        else:
            X = _rk4_python(model, x0, ref_half, params, dt, n_steps, stride, hold, bar)
        R = ref_half[:: 2 * stride]
    else:
        X = _solve_ivp(model, sc.reference, x0, params, t_samples[-1], t_samples, hold, rtol, atol)
        R = np.asarray(sc.reference(t_samples))
    bar.close()
    with np.errstate(all="ignore"):
        Y = np.asarray(model.closed_loop_outputs(X, R, params))
    wall = time.perf_counter() - t0
    res = SimulationResult(
        scenario=sc, backend=backend, method=method, t=t_samples, states=X, state_names=tuple(model.STATE_NAMES),
        outputs=Y, output_names=tuple(model.OUTPUT_NAMES), reference=R, reference_names=tuple(model.REF_NAMES),
        params=params, wall_time=wall,
    )
    res.metrics = compute_metrics(res, model)
    return res
