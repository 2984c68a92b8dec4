"""Simulating a scenario, as a short pipeline: check the time grid and build the run's context
(``RunContext``: the scenario, the module, the grid, the budget), run one of the integrators of
``INTEGRATORS`` — fixed-step RK4 in Python or through the generated C loop, or scipy's ``solve_ivp`` as
the accurate cross-check — or, with a ``[control]`` table, the sampled-data loop (runtime/sampled/), and
wrap the samples in a SimulationResult with the metrics. In the fused continuous loop the controller
only sees the state (q, q_dot from the plant, its own estimates) and the design gains; in the sampled
loop it sees measurements only. A robot without a controller runs open loop: its plant (eqs. 4-5)
driven by the scenario's inputs.
"""

from __future__ import annotations

import csv
import itertools
import math
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from nhcodegen.errors import InputError, NhcodegenError, ScenarioError, SimulationError
from nhcodegen.runtime.loader import load
from nhcodegen.runtime.progress import Progress
from nhcodegen.runtime.rk4 import rk4_step
from nhcodegen.runtime.simulation.budget import Budget
from nhcodegen.runtime.simulation.c_reference import has_c_loop, simulate_c
from nhcodegen.runtime.simulation.reference import check_names, half_step_samples
from nhcodegen.runtime.simulation.reference_conditions import check_requires
from nhcodegen.runtime.simulation.scenario import Scenario
from nhcodegen.runtime.simulation.scenario_schema import load_scenario

METHODS = ("rk4", "solve_ivp")


@dataclass
class SimulationResult:
    """A run: the samples of the state, the outputs and the reference, and what the figures and metrics
    need without reloading the module (``model``: the loaded generated module; ``signals``: the sampled
    loop's measured and commanded signals by name, empty for a continuous run)."""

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
        """The samples of state entry ``name``."""
        return self.states[:, self.state_names.index(name)]

    def output(self, name: str) -> np.ndarray:
        """The samples of output signal ``name`` (OUTPUT_NAMES; the inputs of an open-loop run)."""
        return self.outputs[:, self.output_names.index(name)]

    error_names: tuple[str, ...] = ()
    model: Any = None
    signals: dict[str, np.ndarray] = field(default_factory=dict)

    @property
    def e(self) -> np.ndarray:
        """The controller's tracking errors (its declared ERROR_NAMES), one column each (a new array,
        each column contiguous in memory)."""
        if not self.error_names:
            return np.zeros((self.t.size, 0))
        idx = [self.output_names.index(n) for n in self.error_names]
        return np.asarray(self.outputs).T[idx].T

    @property
    def V2(self) -> np.ndarray | None:
        """V2 of eq. (17) along the run (None for an open-loop run)."""
        return self.output("V2") if "V2" in self.output_names else None

    @property
    def closed_loop(self) -> bool:
        """Whether the run had a controller (it then has V2)."""
        return "V2" in self.output_names

    @property
    def sampled(self) -> bool:
        """Whether the run was the sampled-data loop (a [control] table)."""
        return bool(self.signals)

    def to_csv(self, path) -> Path:
        """Header row, then per sample t, the state (STATE_NAMES) and the outputs (OUTPUT_NAMES; the inputs
        of an open-loop run), then a sampled run's measured and commanded signals."""
        path = Path(path)
        names = list(self.signals)
        data = np.column_stack([self.t, self.states, self.outputs, *(self.signals[n] for n in names)])
        with path.open("w", newline="") as fh:
            w = csv.writer(fh)
            w.writerow(["t", *self.state_names, *self.output_names, *names])
            for row in data:
                w.writerow([f"{v:.10g}" for v in row])
        return path

    def plot(self, folder) -> list[Path]:
        """Write the run's figures into ``folder`` (see run_figures.py); returns their paths."""
        from nhcodegen.runtime.simulation.run_figures import plot_result

        return plot_result(self, Path(folder))


@dataclass
class RunContext:
    """What every integrator needs of a run: the scenario and its module, the checked time grid (n_steps
    steps of dt, a sample every ``stride`` steps at ``t_samples``), the initial state and parameters, the
    estimates to hold, the tolerances of solve_ivp, the budget and the progress bar."""

    sc: Scenario
    model: Any
    backend: str
    method: str
    dt: float
    n_steps: int
    stride: int
    t_samples: np.ndarray
    x0: np.ndarray
    params: np.ndarray
    hold: np.ndarray | None
    rtol: float
    atol: float
    budget: Budget
    bar: Progress
    what: str
    n_ref: int
    t_end: float  # as given (the continuous paths run n_steps, whole output intervals; the sampled loop this)

    def half_steps(self, signal) -> np.ndarray:
        """``signal`` at every RK4 half step (2 n_steps + 1 rows), within the budget."""
        self.budget.check_plan(0, 8 * (2 * self.n_steps + 1) * self.n_ref,
                               self.what + ", the reference at every half step")
        return half_step_samples(signal, 0.0, self.dt, self.n_steps)


def hold_mask(model, adaptation: bool) -> np.ndarray | None:
    """Flags of the state entries to hold (the estimates) when adaptation is off; None when it is on."""
    if adaptation:
        return None
    est = set(getattr(model, "ESTIMATE_NAMES", ()))
    return np.array([1.0 if n in est else 0.0 for n in model.STATE_NAMES])


def _keep(hold) -> np.ndarray | None:
    return None if hold is None else (hold == 0).astype(float)


def _rk4(rhs, x0, signal_half, dt, n_steps, stride, names, progress, budget: Budget, keep=None) -> np.ndarray:
    """Fixed-step RK4 of x_dot = rhs(x, u) with u sampled at every half step (2 n + 1 rows); the state
    every ``stride`` steps; ``keep`` (0/1 per entry) holds the entries marked 0 at their initial value."""
    x = np.array(x0, dtype=float)
    out = np.empty((n_steps // stride + 1, x.size))
    out[0] = x

    def f(x, u):
        d = rhs(x, u)
        return d if keep is None else d * keep

    for k in range(n_steps):
        u0, u1, u2 = signal_half[2 * k], signal_half[2 * k + 1], signal_half[2 * k + 2]
        try:
            x = rk4_step(f, x, dt, u0, u1, u2)
        except (ValueError, ZeroDivisionError, OverflowError) as exc:  # a backend's scalar math
            raise SimulationError(f"the state became non-finite at step {k + 1} (t = {(k + 1) * dt:g} s; {exc})") from None
        if (k + 1) % stride == 0:
            _check_finite(x, k + 1, dt, names)
            out[(k + 1) // stride] = x
        if k % 500 == 0:
            progress(k)
            budget.tick((k + 1) * dt)
    return out


# --- the integrators of the closed loop: each returns the states and the reference at the samples, and
# the outputs when it computed them (else None: closed_loop_outputs computes them afterwards)
Samples = tuple[np.ndarray, np.ndarray, "np.ndarray | None"]


# the generated C loop's speed on the paper's robot (budget.py); a run longer than a twentieth of its
# wall-time budget at that speed runs in parts, the budget checked between them
C_STEPS_PER_S = 5e6
BUDGET_SHARE = 1 / 20


def _in_parts(ctx: RunContext, part) -> Samples:
    """``part(x, k0, m)`` (the samples of steps k0 .. k0 + m from state x) over the whole run: one call
    when the run is short against the wall-time budget (every run of the default budget: its result to
    the bit), else parts of whole samples, each about BUDGET_SHARE of the budget at the speed measured
    on the one before, with the budget checked (and the progress shown) between them."""
    n, stride = ctx.n_steps, ctx.stride
    share = ctx.budget.max_wall_s * BUDGET_SHARE
    if n <= C_STEPS_PER_S * share:
        return part(ctx.x0, 0, n)
    parts, x, k0 = [], ctx.x0, 0
    m = stride * max(1, 2000 // stride)
    while k0 < n:
        m = min(m, n - k0)
        t = time.perf_counter()
        parts.append(part(x, k0, m))
        rate = m / max(time.perf_counter() - t, 1e-9)
        x, k0 = parts[-1][0][-1], k0 + m
        ctx.bar(k0)
        ctx.budget.tick(k0 * ctx.dt)
        m = stride * max(1, int(rate * share) // stride)

    def joined(i: int) -> np.ndarray:  # the parts' samples, each part's first row its predecessor's last
        return np.vstack([parts[0][i], *(p[i][1:] for p in parts[1:])])

    return joined(0), joined(1), joined(2) if parts[0][2] is not None else None


def _rk4_c(ctx: RunContext) -> Samples:
    """The generated C loop; the reference computed in C inside it where it can be (c_reference.py)."""
    model, ref, p, dt, stride, hold = ctx.model, ctx.sc.reference, ctx.params, ctx.dt, ctx.stride, ctx.hold
    if has_c_loop(model, ref):
        return _in_parts(ctx, lambda x, k0, m: simulate_c(model, ref, x, p, dt, m, stride, hold, k0))
    ref_half = ctx.half_steps(ref)

    def part(x, k0, m):
        X = model.simulate(x, ref_half[2 * k0: 2 * (k0 + m) + 1], p, dt, m, stride, hold, step0=k0)
        return X, ref_half[2 * k0: 2 * (k0 + m) + 1: 2 * stride], None

    return _in_parts(ctx, part)


def _rk4_python(ctx: RunContext) -> Samples:
    """RK4 in Python of either backend's closed_loop_rhs."""
    ref_half = ctx.half_steps(ctx.sc.reference)
    rhs, params = ctx.model.closed_loop_rhs, ctx.params
    X = _rk4(lambda x, r: rhs(x, r, params), ctx.x0, ref_half, ctx.dt, ctx.n_steps, ctx.stride, ctx.model.STATE_NAMES,
             ctx.bar, ctx.budget, _keep(ctx.hold))
    return X, ref_half[:: 2 * ctx.stride], None


MAX_SOLVE_IVP_BREAKPOINTS = 64


def _solve_ivp(ctx: RunContext) -> Samples:
    """scipy's DOP853 at rtol/atol, between the reference's breakpoints (it never steps over a kink)."""
    from scipy.integrate import solve_ivp

    keep, rhs_f, reference, params, budget = _keep(ctx.hold), ctx.model.closed_loop_rhs, ctx.sc.reference, ctx.params, ctx.budget
    t_samples = ctx.t_samples
    t_end = float(t_samples[-1])

    def rhs(t, x):
        budget.tick(t, 1)
        f = rhs_f(x, reference(t), params)
        return f if keep is None else f * keep

    # an undefined reference first, on the RK4 grid: solve_ivp would shrink its step there until its budget is spent
    _reference_first(ctx, reference, tuple(ctx.model.REF_NAMES), "reference input", "solve_ivp cannot step over it")
    every = list(getattr(reference, "breakpoints", ()))
    if len(every) > MAX_SOLVE_IVP_BREAKPOINTS:  # each rhs call walks every branch; each breakpoint restarts it
        raise SimulationError(f"method 'solve_ivp' evaluates the whole reference at each of its steps: "
                              f"{len(every)} breakpoints, more than the budget of {MAX_SOLVE_IVP_BREAKPOINTS}; use "
                              "method 'rk4' (its reference is compiled or sampled once)")
    breaks = [b for b in every if 0 < b < t_end]
    edges = [0.0, *breaks, t_end]
    out = np.empty((t_samples.size, len(ctx.x0)))
    x = np.array(ctx.x0, dtype=float)
    for a, b in itertools.pairwise(edges):
        last = b == t_end
        sel = (t_samples >= a) & ((t_samples <= b) if last else (t_samples < b))
        te = t_samples[sel]
        te_full = te if te.size and te[-1] == b else np.append(te, b)
        sol = solve_ivp(rhs, (a, b), x, method="DOP853", rtol=ctx.rtol, atol=ctx.atol, t_eval=te_full)
        if sol.status != 0:
            raise SimulationError(f"solve_ivp failed on [{a:g}, {b:g}]: {sol.message}")
        out[sel] = sol.y[:, : te.size].T
        x = sol.y[:, -1]
    return out, np.asarray(reference(t_samples)).reshape(t_samples.size, -1), None


INTEGRATORS: dict[tuple[str, str], Callable[[RunContext], Samples]] = {
    ("rk4", "c"): _rk4_c,
    ("rk4", "python"): _rk4_python,
    ("solve_ivp", "c"): _solve_ivp,
    ("solve_ivp", "python"): _solve_ivp,
}


DEFAULT_SAMPLE = 0.01  # s: the output interval of a continuous run when none is given (--sample, sample=)
MAX_STEPS_RATIO = 1e15  # t_end / dt and sample / dt beyond this cannot be counted in steps


def _check_positive(value, name) -> float:
    if isinstance(value, bool) or not isinstance(value, int | float | np.floating | np.integer):
        raise ScenarioError(f"{name} must be a positive finite number, got {type(value).__name__} {value!r}")
    try:
        v = float(value)
    except OverflowError:
        raise ScenarioError(f"{name} must be a positive finite number, got an integer of {len(str(value))} digits") from None
    if not math.isfinite(v) or v <= 0:
        raise ScenarioError(f"{name} must be a positive finite number, got {value}")
    return v


def _grid(sc: Scenario, method: str, t_end, dt, sample) -> tuple[float, float, float, int, int]:
    """The checked time grid: t_end, dt, the output interval, the stride of the samples and the number of steps."""
    t_end = _check_positive(sc.t_end if t_end is None else t_end, "t_end (--t-end)")
    dt = _check_positive(sc.dt if dt is None else dt, "dt (--dt)")
    sample = _check_positive(sample, "sample (--sample)")
    if sc.control is not None:  # the sampled loop stores one row per control period: --sample does not apply
        sample = dt
    if dt > sample * (1 + 1e-12) and method == "rk4":
        raise ScenarioError(f"dt ({dt:g} s) is larger than the output interval (--sample, {sample:g} s): "
                            "take a smaller dt or a larger sample")
    if dt > t_end:
        raise ScenarioError(f"dt ({dt:g}) is larger than t_end ({t_end:g})")
    for label, span in (("t_end", t_end), ("sample", sample)):
        if span / dt > MAX_STEPS_RATIO:
            raise ScenarioError(f"{label} ({span:g} s) is {span / dt:.3g} steps of dt ({dt:g} s), more than the budget "
                                f"of {MAX_STEPS_RATIO:.3g}")
    stride = round(sample / dt)
    if stride < 1 or abs(stride * dt - sample) > 1e-9 * sample:
        raise ScenarioError(f"scenario {sc.source}: the output interval (--sample, {sample:g} s) must be a multiple "
                            f"of dt ({dt:g} s, the scenario's dt or --dt): take another dt or --sample")
    n_steps = round(t_end / dt)
    if abs(n_steps * dt - t_end) > 1e-9 * t_end:
        raise ScenarioError(f"scenario {sc.source}: t_end ({t_end:g} s) must be a multiple of dt ({dt:g} s, the "
                            "scenario's dt or --dt)")
    n_steps -= n_steps % stride
    if n_steps < 1:
        raise ScenarioError(f"t_end ({t_end:g} s) is shorter than one output interval ({sample:g} s)")
    return t_end, dt, sample, stride, n_steps


def _context(sc: Scenario, backend: str, method: str, t_end, dt, sample, progress: bool, rtol: float, atol: float,
             adaptation: bool | None, budget: Budget | None) -> RunContext:
    """Every check of the run before it starts (grid, budget, names, finite values, the reference's
    horizon and the controller's conditions on it), and the context the integrators read."""
    t_end, dt, sample, stride, n_steps = _grid(sc, method, t_end, dt, sample)
    model = load(sc.module_name, backend)
    budget = (budget or Budget()).start()
    width = len(sc.state_names) + len(getattr(model, "OUTPUT_NAMES", model.TAU_NAMES)) + 1
    n_ref = len(model.REF_NAMES) if sc.closed_loop else 2 * len(model.TAU_NAMES)
    what = f"scenario {sc.source} ({t_end:g} s at dt = {dt:g} s, samples every {sample:g} s)"
    # what every path stores; the paths that sample the reference at each half step check that too
    # (a sampled run stores one row per control period: its own plan, runtime/sampled/scenario_run.py, counts them)
    budget.check_plan(n_steps if method == "rk4" else 0,
                      0 if sc.control is not None else 8 * (n_steps // stride + 1) * (width + n_ref), what)
    x0, params = sc.x0(), sc.params()
    signal = sc.reference if sc.closed_loop else sc.inputs
    check_names(signal, model.REF_NAMES[: len(model.REF_NAMES) // 2] if sc.closed_loop else model.TAU_NAMES,
                f"scenario {sc.source}")
    if hasattr(signal, "check_horizon"):
        try:
            signal.check_horizon(n_steps * dt)
        except InputError as exc:
            raise ScenarioError(str(exc)) from None
    names_p = model.PARAM_NAMES if sc.closed_loop else model.PHYSICAL_NAMES
    for label, arr, names in (("initial state", x0, sc.state_names), ("parameters", params, names_p)):
        if not np.all(np.isfinite(arr)):
            k = int(np.flatnonzero(~np.isfinite(arr))[0])
            raise InputError(f"{label} contains NaN or inf at index {k} ({names[k]})")
    if sc.closed_loop:  # at every RK4 half step, not only at the samples
        check_requires(model, sc.reference, 0.5 * dt, 2 * n_steps + 1, f"scenario {sc.source}")
    hold = hold_mask(model, sc.adaptation if adaptation is None else adaptation) if sc.closed_loop else None
    return RunContext(sc, model, backend, method, dt, n_steps, stride, dt * stride * np.arange(n_steps // stride + 1),
                      x0, params, hold, rtol, atol, budget, Progress(n_steps, progress), what, n_ref, t_end)


def simulate(scenario, backend: str = "python", method: str = "rk4", *, t_end: float | None = None,
             dt: float | None = None, sample: float = DEFAULT_SAMPLE, progress: bool = False, rtol: float = 1e-10,
             atol: float = 1e-10, adaptation: bool | None = None, budget: Budget | None = None) -> SimulationResult:
    """Run ``scenario`` and return a SimulationResult with the trajectory, the signals and the metrics.

    ``scenario``: a shipped name ("fukao2000"), a TOML path or a Scenario. ``backend``: "python" or
    "c"; ``method``: "rk4" (fixed step dt) or "solve_ivp" (DOP853 at rtol/atol). Samples every
    ``sample`` seconds (a multiple of dt for RK4). ``budget`` bounds the steps, the memory stored, the
    wall time and the evaluations of solve_ivp (see budget.py); a run over it is refused or stopped.
    A scenario with a ``[control]`` table runs the sampled-data loop instead (``method`` must be rk4;
    one sample per control period; see runtime/sampled/).
    """
    sc = load_scenario(scenario)
    if backend not in ("python", "c"):
        raise NhcodegenError(f"unknown backend '{backend}', expected python or c")
    if method not in METHODS:
        raise NhcodegenError(f"unknown method '{method}', expected one of {', '.join(METHODS)}")
    ctx = _context(sc, backend, method, t_end, dt, sample, progress, rtol, atol, adaptation, budget)
    if sc.control is not None:
        return _sampled(ctx, adaptation)
    t0 = time.perf_counter()
    if not sc.closed_loop:
        X, U = _open_loop(ctx)
        ctx.bar.close()
        return _result(ctx, X, tuple(ctx.model.TAU_NAMES), U, np.zeros((ctx.t_samples.size, 0)), (), t0)
    try:
        X, R, Y = INTEGRATORS[ctx.method, ctx.backend](ctx)
    except SimulationError as exc:
        if "non-finite" not in str(exc):  # a budget spent, say: nothing to blame on the reference
            raise
        blame_reference(sc.reference, tuple(ctx.model.REF_NAMES), ctx.dt, ctx.n_steps, f"scenario {sc.source}")
        if ctx.method != "rk4":
            raise
        # the reference is finite: the closed loop itself diverged, or RK4's step is too long for it
        raise SimulationError(f"scenario {sc.source}: {exc}; the reference is finite there: the closed loop diverged, "
                              f"or RK4's step dt = "
                              f"{ctx.dt:g} s is too long for these gains and this robot's inertia (try a smaller dt "
                              "or smaller gains)") from None
    ctx.bar.close()
    if Y is None:
        with np.errstate(all="ignore"):
            Y = np.asarray(ctx.model.closed_loop_outputs(X, R, ctx.params))
    return _result(ctx, X, tuple(ctx.model.OUTPUT_NAMES), Y, R, tuple(ctx.model.REF_NAMES), t0)


def _result(ctx: RunContext, X, output_names, Y, R, reference_names, t0: float, t=None,
            signals: dict | None = None, extra: dict | None = None) -> SimulationResult:
    from nhcodegen.runtime.simulation.metrics import compute_metrics

    m = ctx.model
    res = SimulationResult(
        scenario=ctx.sc, backend=ctx.backend, method=ctx.method, t=ctx.t_samples if t is None else t, states=X,
        state_names=tuple(ctx.sc.state_names), outputs=Y, output_names=output_names, reference=R,
        reference_names=reference_names, params=ctx.params, wall_time=time.perf_counter() - t0,
        error_names=tuple(getattr(m, "ERROR_NAMES", ())) if ctx.sc.closed_loop else (), model=m,
        signals=signals or {},
    )
    res.metrics = compute_metrics(res, m)
    if extra:
        res.metrics.update(extra)
    return res


def _sampled(ctx: RunContext, adaptation: bool | None) -> SimulationResult:
    """The [control] table's sampled-data loop (runtime/sampled/scenario_run.py)."""
    from nhcodegen.runtime.sampled.scenario_run import run_scenario_sampled

    sc = ctx.sc
    assert sc.control is not None
    if not sc.closed_loop:
        raise ScenarioError(f"scenario {sc.source}: key 'control': '{sc.module_name}' has no controller; remove [control]")
    if ctx.method != "rk4":
        raise ScenarioError(f"scenario {sc.source}: a [control] table runs the sampled-data loop; method "
                            f"'{ctx.method}' is for the continuous one")
    # an undefined reference named by input and time, as the continuous run does (not "the controller's output")
    _reference_first(ctx, sc.reference, tuple(ctx.model.REF_NAMES), "reference input", "the controller cannot follow it")
    t0 = time.perf_counter()
    # t_end as given: one sample per control period, so the output interval does not cut it (a t_end that is
    # not a whole number of periods is refused there, not rounded down to --sample's grid)
    run = run_scenario_sampled(sc, ctx.model, ctx.backend, ctx.t_end, ctx.params,
                               control=sc.control, sensors=sc.sensors, robust=sc.robust, plant_table=sc.plant,
                               adaptation=sc.adaptation if adaptation is None else adaptation, budget=ctx.budget,
                               dt=ctx.dt)
    ctx.bar.close()
    return _result(ctx, run.states, tuple(ctx.model.OUTPUT_NAMES), run.outputs, run.reference,
                   tuple(ctx.model.REF_NAMES), t0, t=run.t, signals=run.signals, extra=run.metrics)


#: the most RK4 steps whose half steps a reference is checked at before a run (a longer run is refused by its
#: budget, or meets the reference in its own checks)
CHECK_FIRST_MAX_STEPS = 5_000_000


def _reference_first(ctx: RunContext, signal, names: tuple, what: str, after: str) -> None:
    """blame_reference before a run whose integrator would not name an undefined signal itself."""
    if ctx.n_steps <= CHECK_FIRST_MAX_STEPS:
        blame_reference(signal, names, ctx.dt, ctx.n_steps, f"scenario {ctx.sc.source}", what=what, after=after)


def blame_reference(reference, names: tuple, dt: float, n_steps: int, where: str, what: str = "reference input",
                    after: str = "the state became non-finite after it") -> None:
    """After a run became non-finite (or before solve_ivp, which would spend its budget on it): the first
    half step t = k dt / 2 where the reference (or a plant's inputs, ``what``) is NaN or inf (e.g.
    1/(t - 1), sqrt(t - 1), log(t)) raises a SimulationError naming the input and the time; returns when
    it is finite throughout (the closed loop diverged)."""
    block = 1 << 16
    for lo in range(0, 2 * n_steps + 1, block):
        t = 0.5 * dt * np.arange(lo, min(2 * n_steps + 1, lo + block))
        try:
            with np.errstate(all="ignore"):
                vals = np.asarray(reference(t), dtype=float).reshape(t.size, -1)
        except (ArithmeticError, ValueError):
            continue
        bad = ~np.isfinite(vals)
        if bad.any():
            i, j = (int(a[0]) for a in np.nonzero(bad))
            name = names[j] if j < len(names) else f"entry {j}"
            raise SimulationError(f"{where}: the {what} '{name}' is {vals[i, j]} at t = {t[i]:g} s (its expression is "
                                  f"undefined or overflows there; {after})")


def _open_loop(ctx: RunContext):
    """The plant alone, (q_dot, nu_dot) = plant_rhs((q, nu), tau(t), physical) (eqs. 4-5): RK4 at dt (the
    inputs sampled at the half steps), or solve_ivp; returns the states and the inputs at the samples."""
    model, inputs, params = ctx.model, ctx.sc.inputs, ctx.params
    n_tau = len(model.TAU_NAMES)
    rhs = model.plant_rhs
    _reference_first(ctx, inputs, tuple(model.TAU_NAMES), "input", "the plant cannot be driven through it")
    if ctx.method == "rk4":
        U = ctx.half_steps(inputs)[:, :n_tau]
        with np.errstate(all="ignore"):
            out = _rk4(lambda x, u: rhs(x, u, params), ctx.x0, U, ctx.dt, ctx.n_steps, ctx.stride,
                       model.PLANT_STATE_NAMES, ctx.bar, ctx.budget)
        return out, U[:: 2 * ctx.stride]
    from scipy.integrate import solve_ivp

    budget, t_samples = ctx.budget, ctx.t_samples

    def f(t, x):
        budget.tick(t, 1)
        return rhs(x, inputs(t)[:n_tau], params)

    sol = solve_ivp(f, (0.0, float(t_samples[-1])), np.asarray(ctx.x0, dtype=float), method="DOP853", rtol=ctx.rtol,
                    atol=ctx.atol, t_eval=t_samples)
    if sol.status != 0 or sol.y.shape[1] != t_samples.size:
        raise SimulationError(f"solve_ivp failed: {sol.message}")
    return sol.y.T, np.asarray(inputs(t_samples))[:, :n_tau]


def _check_finite(x, step: int, dt: float, names) -> None:
    """The C loop's message for a state non-finite at ``step`` (the same words on both backends), and the
    first entry that is."""
    if not np.all(np.isfinite(x)):
        bad = int(np.flatnonzero(~np.isfinite(x))[0])
        raise SimulationError(f"the state became non-finite at step {step} (t = {step * dt:g} s; first at "
                              f"entry {bad}, {names[bad]})")
