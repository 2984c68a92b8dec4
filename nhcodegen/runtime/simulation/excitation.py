"""`nhcodegen identify ROBOT --design-excitation --tau-max T`: a multi-sine run that excites every entry of p.

A candidate is a sum of three sines per signal, frequencies drawn from a grid between 0.05 and 1.5 Hz,
phases at random (seeded, so the design is deterministic). For a module with a controller the signals
are the reference inputs u_r (the closed loop tracks them, estimates held at the true values:
``[adaptation] enabled = false``), faded in over the first RAMP_S seconds from the robot's rest; for a
plant without one they are the torques themselves. Each
candidate is simulated, its amplitudes scaled until the largest |tau| of the run lies within the torque
limit (using 80 to 100 % of it), and scored by the condition number of the stacked regressor along it (columns scaled to unit
norm, as ``identify`` reports it). The best candidate is written as a scenario, ready for
``nhcodegen simulate`` and, with its log, for ``identify``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from nhcodegen.errors import NhcodegenError, SimulationError

GRID_HZ = np.arange(0.05, 1.51, 0.05)
SINES = 3
DT = 0.002  # the designed run's step, s (default of --dt)
# the reference inputs are faded in over this long (at most a quarter of the run): the robot starts at
# rest, and a reference that does not would make the first instant's catch-up the torque peak that the
# scaling sees, leaving the rest of the run barely excited
RAMP_S = 2.0


@dataclass(frozen=True)
class Candidate:
    amplitudes: np.ndarray  # (signals, SINES)
    frequencies: np.ndarray
    phases: np.ndarray
    condition_number: float
    tau_peak: float


def _expressions(names, c_amp, freqs, phases, ramp: float = 0.0) -> dict[str, str]:
    """The multi-sine of every signal as expression text; ``ramp`` > 0: faded in over its first ``ramp``
    seconds by (1 - cos(pi t / ramp)) / 2, so that it starts at 0 with a zero rate."""
    out = {}
    for i, n in enumerate(names):
        terms = [f"{a:.6g} * sin(2 * pi * {f:.4g} * t + {p:.6g})" for a, f, p in zip(c_amp[i], freqs[i], phases[i],
                                                                                     strict=True)]
        out[n] = " + ".join(terms)
        if ramp > 0:
            out[n] = f"piecewise(t < {ramp:g}, (1 - cos(pi * t / {ramp:g})) / 2, 1) * ({out[n]})"
    return out


def _base(m, robot: str, t_end: float, dt: float) -> dict:
    phys = {n: float(v) for n, v in m.PHYSICAL_DEFAULTS.items()}
    data: dict = {"name": f"{robot}_excitation", "robot": m.ROBOT_NAME, "t_end": t_end, "dt": dt}
    if robot != m.ROBOT_NAME and getattr(m, "CONTROLLER", ""):
        data["controller"] = m.CONTROLLER
    data["robot_params"] = phys
    P = np.array([phys[n] for n in m.PHYSICAL_NAMES])
    if hasattr(m, "STATE_NAMES"):
        data["gains"] = {n: float(v) for n, v in m.DESIGN_DEFAULTS.items()}
        true: dict[str, float] = {}
        for fn, names in (("a_true", m.A_NAMES), ("theta_true", [f"{n}_hat" for n in m.THETA_NAMES]),
                          ("p_true", [f"{n}_hat" for n in m.P_NAMES])):
            if names:
                true.update(zip(names, np.ravel(getattr(m, fn)(P)).tolist(), strict=True))
        data["initial"] = {n: float(true.get(n, 0.0)) for n in m.STATE_NAMES}
        data["adaptation"] = {"enabled": False}
    else:
        data["initial"] = {n: 0.0 for n in m.PLANT_STATE_NAMES}
    return data


def _condition(m, res) -> tuple[float, float]:
    from nhcodegen.runtime.identification import regression_rows

    log = {"t": res.t, **{n: res.state(n) for n in m.PLANT_STATE_NAMES}, **{n: res.output(n) for n in m.TAU_NAMES}}
    A, _, _ = regression_rows(m, log)
    norms = np.linalg.norm(A, axis=0)
    if np.any(norms <= 1e-12 * max(norms.max(), 1e-300)):
        return float("inf"), 0.0
    s = np.linalg.svd(A / norms, compute_uv=False)
    tau = np.column_stack([res.output(n) for n in m.TAU_NAMES])
    return float(s[0] / s[-1]), float(np.abs(tau).max())


def design_excitation(module: str, tau_max: float, *, t_end: float = 40.0, candidates: int = 8, seed: int = 0,
                      backend: str = "c", dt: float = DT) -> tuple[dict, list[Candidate]]:
    """The scenario (as a dict) of the best of ``candidates`` multi-sines, each run at step ``dt``, and
    every candidate scored. When none stays within the limit and runs failed, the error quotes the last
    failure (a loop too stiff for ``dt`` fails at every amplitude: a smaller --dt is the remedy)."""
    from nhcodegen.runtime.loader import load
    from nhcodegen.runtime.simulation.scenario_schema import from_dict
    from nhcodegen.runtime.simulation.simulate import simulate

    if not tau_max > 0:
        raise NhcodegenError("--tau-max must be a positive torque limit")
    m = load(module, "python")
    if not m.P_NAMES:
        raise NhcodegenError(f"{module}: p is empty (every parameter is known); nothing to excite")
    closed = hasattr(m, "STATE_NAMES")
    names = list(m.REF_NAMES[: len(m.REF_NAMES) // 2]) if closed else list(m.TAU_NAMES)
    section = "reference" if closed else "inputs"
    base = _base(m, module, t_end, dt)
    ramp = min(RAMP_S, t_end / 4) if closed else 0.0  # torques of a plant may start at any value
    rng = np.random.default_rng(seed)
    scored: list[Candidate] = []
    runs, failed, last_failure = 0, 0, ""
    for _ in range(candidates):
        freqs = np.array([np.sort(rng.choice(GRID_HZ, SINES, replace=False)) for _ in names])
        phases = rng.uniform(0, 2 * np.pi, (len(names), SINES))
        amp = np.full((len(names), SINES), (0.3 if closed else tau_max) / SINES)
        cond, peak = float("inf"), 0.0
        for _ in range(6):  # scale until the run uses 80-100 % of the torque limit
            data = {**base, section: {"kind": "expression", **_expressions(names, amp, freqs, phases, ramp)}}
            runs += 1
            try:
                res = simulate(from_dict(data, f"{module} excitation"), backend=backend, sample=dt)
            except SimulationError as exc:  # the state became non-finite: too much, back off (a bad scenario is raised)
                amp, peak = amp / 2, float("inf")
                failed, last_failure = failed + 1, str(exc).removeprefix(f"scenario {module} excitation: ")
                continue
            cond, peak = _condition(m, res)
            if 0.8 * tau_max <= peak <= tau_max:
                break
            amp = amp * 0.95 * tau_max / peak
        if peak <= tau_max:
            scored.append(Candidate(amp, freqs, phases, cond, peak))
    if not scored and failed:
        raise NhcodegenError(f"{module}: no candidate stays within --tau-max {tau_max:g}; {failed} of the {runs} runs at "
                             f"dt = {dt:g} s failed (a loop too stiff for the step fails at every amplitude: give a "
                             f"smaller --dt), the last with: {last_failure}")
    if not scored:
        raise NhcodegenError(f"{module}: no candidate stays within --tau-max {tau_max:g}")
    best = min(scored, key=lambda c: c.condition_number)
    scenario = {**base, section: {"kind": "expression", **_expressions(names, best.amplitudes, best.frequencies,
                                                                       best.phases, ramp)}}
    scenario["description"] = (f"multi-sine excitation for identify: condition number {best.condition_number:.3g}, "
                               f"max |tau| {best.tau_peak:.3g} <= {tau_max:g}")
    return scenario, scored


def to_toml(data: dict) -> str:
    """A scenario dict (strings, numbers, booleans, one level of tables) as TOML."""
    def value(v) -> str:
        if isinstance(v, bool):
            return "true" if v else "false"
        if isinstance(v, str):
            return '"' + v.replace("\\", "\\\\").replace('"', '\\"') + '"'
        return repr(float(v))

    lines = [f"{k} = {value(v)}" for k, v in data.items() if not isinstance(v, dict)]
    for k, v in data.items():
        if isinstance(v, dict):
            lines += ["", f"[{k}]", *(f"{kk} = {value(vv)}" for kk, vv in v.items())]
    return "\n".join(lines) + "\n"
