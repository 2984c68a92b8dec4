"""The scenario TOML schema and its validation: a robot (and which of its controllers), its true parameters, the design gains, the
initial state, the reference (or, for a robot without a controller, the inputs), the horizon, and
how to report the run, read from TOML (see the shipped ``nhcodegen/scenarios/*.toml``).

Keys (every key but the first six is optional; all are checked against the generated module's
declarations, so a missing or misspelled key, a non-finite value, or a non-positive dt or t_end
raises a ScenarioError naming the key):

    name, robot, t_end, dt             the scenario's name, the robot (derive/<robot>.py), horizon and RK4 step [s]
    [robot_params]                     the true physical parameters (PHYSICAL_NAMES)
    [initial]                          the initial state (STATE_NAMES; PLANT_STATE_NAMES without a controller)
    [initial] p_from = "identified.json"  p_hat from `nhcodegen identify` (relative to the scenario file)
    controller = "name"                one of the robot's controllers (default: its first)
    [gains]                            the design gains (required with a controller)
    [reference]                        kind = "paper" | "constant" | "expression" | "sampled" | "waypoints"
    [inputs]                           a robot without a controller: kind = "constant" | "expression" | "sampled"
    [adaptation] enabled = true        false holds the estimates at their initial values; leakage, leakage_to,
                                       dead_zone, bounds: robust update laws (sampled-data runs)
    [control] rate = <Hz>              sampled-data control (delay, torque_limit, anti_windup, compensate, ...;
    [sensors], [plant]                 runtime/sampled/settings.py); without [control] the continuous loop
    [metrics] segments = [t1, t2]      interior boundaries of the segments metrics are reported on
              labels = ["a", "b", "c"] (default: the whole run, one segment)
    [figures] shade = [[t1, t2]]       time intervals shaded in the time-series figures
    [sweep]                            relative = 0.3, ranges = {name = [low, high]}, seed = 0
"""

from __future__ import annotations

import copy
import itertools
import os
import sys
from dataclasses import replace
from pathlib import Path
from typing import Any

import numpy as np

from nhcodegen.domains import describe, in_domain
from nhcodegen.errors import ScenarioError
from nhcodegen.runtime.generated_modules import generated_module
from nhcodegen.runtime.plants import plant_spec
from nhcodegen.runtime.sampled.settings import (
    ADAPTATION_KEYS,
    RobustSettings,
    SensorSettings,
    control_settings,
    robust_settings,
    sensor_settings,
)
from nhcodegen.runtime.scenario_values import check_keys, number, suggest
from nhcodegen.runtime.simulation.reference_factory import inputs_from_toml, reference_from_toml
from nhcodegen.runtime.simulation.scenario import Scenario, resolve_module, where
from nhcodegen.runtime.simulation.scenario_files import read_toml, shipped_scenarios

TOP_KEYS = {"name", "robot", "controller", "description", "t_end", "dt", "robot_params", "gains", "initial",
            "reference", "inputs", "adaptation", "sweep", "metrics", "figures", "control", "sensors", "plant"}
REQUIRED_TOP = ("name", "robot", "t_end", "dt", "robot_params", "initial")
MAX_STEPS = 1e12  # t_end / dt of a scenario (simulate's Budget refuses far fewer before a run)


def _table(data: dict, section: str, names, src: str, optional=()) -> dict[str, float]:
    tab = data.get(section)
    if not isinstance(tab, dict):
        raise ScenarioError(f"{where(src)}: [{section}] must be a table")
    for k in tab:
        if k not in names:
            raise ScenarioError(f"{where(src)}: unknown key '{section}.{k}'{suggest(k, names)}")
    out = {}
    for n in names:
        if n not in tab:
            if n in optional:
                continue
            raise ScenarioError(f"{where(src)}: missing key '{section}.{n}'")
        out[n] = number(tab[n], f"{section}.{n}", where(src))
    return out


def _sweep(spec, names, src: str) -> dict:
    """[sweep]: relative = 0.3 (every true parameter within +-30 %), ranges = {b = [lo, hi], ...}, seed = 0."""
    out: dict[str, Any] = {"relative": 0.3, "ranges": {}, "seed": 0}
    if spec is None:
        return out
    if not isinstance(spec, dict):
        raise ScenarioError(f"{where(src)}: [sweep] must be a table")
    check_keys(spec, set(out), "sweep", where(src))
    if "relative" in spec:
        out["relative"] = number(spec["relative"], "sweep.relative", where(src), nonnegative=True)
        if not out["relative"] < 1:
            raise ScenarioError(f"{where(src)}: key 'sweep.relative' must be in [0, 1), got {out['relative']:g}")
    seed = spec.get("seed", 0)
    if isinstance(seed, bool) or not isinstance(seed, int) or seed < 0:
        raise ScenarioError(f"{where(src)}: key 'sweep.seed' must be a non-negative integer")
    out["seed"] = seed
    ranges = spec.get("ranges", {})
    if not isinstance(ranges, dict):
        raise ScenarioError(f"{where(src)}: key 'sweep.ranges' must be a table of name = [low, high]")
    for k, v in ranges.items():
        if k not in names:
            raise ScenarioError(f"{where(src)}: unknown key 'sweep.ranges.{k}'{suggest(k, names)}")
        if not isinstance(v, list) or len(v) != 2:
            raise ScenarioError(f"{where(src)}: key 'sweep.ranges.{k}' must be [low, high]")
        lo, hi = (number(x, f"sweep.ranges.{k}", where(src)) for x in v)
        if not lo < hi:
            raise ScenarioError(f"{where(src)}: key 'sweep.ranges.{k}' needs low < high")
        out["ranges"][k] = (lo, hi)
    return out


def _metrics(spec, src: str) -> dict:
    if spec is None:
        return {"segments": (), "labels": ()}
    if not isinstance(spec, dict):
        raise ScenarioError(f"{where(src)}: [metrics] must be a table")
    check_keys(spec, {"segments", "labels"}, "metrics", where(src))
    seg = spec.get("segments", [])
    if not isinstance(seg, list):
        raise ScenarioError(f"{where(src)}: key 'metrics.segments' must be a list of times [t1, t2, ...] (s)")
    b = [number(v, f"metrics.segments[{i}]", where(src), positive=True) for i, v in enumerate(seg)]
    if any(y <= x for x, y in itertools.pairwise(b)):
        raise ScenarioError(f"{where(src)}: key 'metrics.segments' must increase strictly, got {b}")
    labels = spec.get("labels", [])
    if not isinstance(labels, list) or not all(isinstance(x, str) for x in labels) or (labels and len(labels) != len(b) + 1):
        raise ScenarioError(f"{where(src)}: key 'metrics.labels' must be {len(b) + 1} strings, one per segment")
    return {"segments": tuple(b), "labels": tuple(labels)}


def _figures(spec, src: str) -> dict:
    if spec is None:
        return {"shade": ()}
    if not isinstance(spec, dict):
        raise ScenarioError(f"{where(src)}: [figures] must be a table")
    check_keys(spec, {"shade"}, "figures", where(src))
    shade = spec.get("shade", [])
    if not isinstance(shade, list) or not all(isinstance(s, list) and len(s) == 2 for s in shade):
        raise ScenarioError(f"{where(src)}: key 'figures.shade' must be a list of [t_start, t_end] pairs")
    out = []
    for i, (a, b) in enumerate(shade):
        lo, hi = number(a, f"figures.shade[{i}]", where(src)), number(b, f"figures.shade[{i}]", where(src))
        if not lo < hi:
            raise ScenarioError(f"{where(src)}: key 'figures.shade[{i}]' needs t_start < t_end")
        out.append((lo, hi))
    return {"shade": tuple(out)}


def _p_from(initial: dict, mod, src: str, base: Path | None) -> dict:
    """[initial] p_from = "identified.json": p_hat starts at the values `nhcodegen identify` wrote."""
    import json

    name = initial.pop("p_from")
    if not isinstance(name, str):
        raise ScenarioError(f"{where(src)}: key 'initial.p_from' must be a file name (identified.json)")
    path = Path(name) if base is None or Path(name).is_absolute() else base / name
    try:
        found = json.loads(path.read_text())["p"]
        values = {k: None if v["value"] is None else float(v["value"]) for k, v in found.items()}
    except (OSError, ValueError, KeyError, TypeError) as exc:
        raise ScenarioError(f"{where(src)}: key 'initial.p_from': cannot read p from {path} "
                            f"({exc.__class__.__name__})") from None
    names = list(getattr(mod, "P_NAMES", ()))
    if sorted(values) != sorted(names):
        raise ScenarioError(f"{where(src)}: key 'initial.p_from': {path} has p = {', '.join(values) or 'none'}, "
                            f"the module's p is {', '.join(names) or 'empty'}")
    missing = [n for n in names if values[n] is None and f"{n}_hat" not in initial]
    if missing:  # the log did not determine them: the scenario must say where they start
        raise ScenarioError(f"{where(src)}: key 'initial.p_from': {path} leaves {', '.join(missing)} undetermined (its "
                            f"log did not excite them); set {', '.join(f'initial.{n}_hat' for n in missing)} beside "
                            "p_from")
    for n in names:
        if values[n] is None:
            continue
        if f"{n}_hat" in initial:
            raise ScenarioError(f"{where(src)}: key 'initial.{n}_hat' is set by p_from; remove one of them")
        initial[f"{n}_hat"] = values[n]
    return initial


def from_dict(data: dict, src: str = "<dict>", base: Path | None = None) -> Scenario:
    """A Scenario from parsed TOML, every key checked against the generated module's declarations;
    ``src`` names it in errors, ``base`` is the folder relative file names are read from."""
    _check_keys_top(data, src)
    robot = data["robot"]
    if not isinstance(robot, str):
        raise ScenarioError(f"{where(src)}: key 'robot' must be a string")
    controller = data.get("controller")
    if controller is not None and not isinstance(controller, str):
        raise ScenarioError(f"{where(src)}: key 'controller' must be a string")
    module_name = resolve_module(robot, controller, src)
    mod = generated_module(module_name)
    closed = hasattr(mod, "STATE_NAMES")
    t_end = number(data["t_end"], "t_end", where(src), positive=True)
    dt = number(data["dt"], "dt", where(src), positive=True)
    if dt > t_end:
        raise ScenarioError(f"{where(src)}: key 'dt' ({dt:g}) is larger than t_end ({t_end:g})")
    if t_end / dt > MAX_STEPS:
        raise ScenarioError(f"{where(src)}: key 't_end' ({t_end:g} s) is {t_end / dt:.3g} steps of dt ({dt:g} s), more "
                            f"than the budget of {MAX_STEPS:.3g}")
    adaptation = data.get("adaptation", {"enabled": True})
    robust_keys = set(ADAPTATION_KEYS) - {"enabled"}
    if not isinstance(adaptation, dict) or not isinstance(adaptation.get("enabled", True), bool):
        raise ScenarioError(f"{where(src)}: [adaptation] takes enabled = true | false (and, with [control], the robust keys)")
    check_keys(adaptation, set(ADAPTATION_KEYS), "adaptation", where(src))
    sampled = sampled_tables(data, mod, closed, src, base)
    if set(adaptation) & robust_keys and sampled["control"] is None:
        key = sorted(set(adaptation) & robust_keys)[0]
        raise ScenarioError(f"{where(src)}: key 'adaptation.{key}' is for sampled-data runs: give a [control] table")
    held_with = sorted(set(adaptation) & (robust_keys - {"bounds", "domain_bounds"}))
    if adaptation.get("enabled", True) is False and held_with:
        raise ScenarioError(f"{where(src)}: key 'adaptation.{held_with[0]}' modifies the update laws, which "
                            "adaptation.enabled = false turns off: remove one")
    for key, need in (("gains", closed), ("reference", closed), ("inputs", not closed)):
        if key in data and not need:
            what = "has no controller" if closed is False else "has a controller"
            raise ScenarioError(f"{where(src)}: key '{key}': '{module_name}' {what}; remove [{key}]")
    if closed and "gains" not in data:
        raise ScenarioError(f"{where(src)}: missing key 'gains'")
    reference = reference_from_toml(data.get("reference"), mod, src, base) if closed else None
    inputs = None if closed else inputs_from_toml(data.get("inputs"), mod, src, base)
    state_names = tuple(mod.STATE_NAMES) if closed else tuple(mod.PLANT_STATE_NAMES)
    optional = tuple(mod.REF_POSE_NAMES) if getattr(reference, "pose", None) is not None and closed else ()
    if isinstance(data.get("initial"), dict) and "p_from" in data["initial"]:
        data = {**data, "initial": _p_from(dict(data["initial"]), mod, src, base)}
    initial = _table(data, "initial", state_names, src, optional=optional)
    if optional:
        given = [n for n in optional if n in initial]
        if given:
            raise ScenarioError(f"{where(src)}: key 'initial.{given[0]}' is set by the waypoint reference "
                                "(the reference robot starts on the path); remove it")
        initial.update(zip(optional, (float(v) for v in reference.pose(0.0)[0]), strict=True))  # type: ignore[union-attr]
        initial = {n: initial[n] for n in state_names}
    gains_names = tuple(n for n in mod.DESIGN_NAMES if n not in mod.PHYSICAL_NAMES) if closed else ()
    robot_params = _table(data, "robot_params", mod.PHYSICAL_NAMES, src)
    gains = _table(data, "gains", gains_names, src) if closed else {}
    check_admissible(mod, robot_params, gains, initial, src)
    # a box given by hand holds the estimate's start too (domain_bounds' half-lines are there to correct a sign)
    given = adaptation.get("bounds", {}) if isinstance(adaptation.get("bounds"), dict) else {}
    for name, (lo, hi) in sampled["robust"].bounds.items():
        if name in given and name in initial and not lo <= initial[name] <= hi:
            raise ScenarioError(f"{where(src)}: key 'initial.{name}' = {initial[name]:g} is outside its [adaptation] "
                                f"bounds [{lo:g}, {hi:g}] (the projection would move it at the first sample)")
    if given and closed:
        _warn_bounds_exclude_truth(mod, robot_params, sampled["robust"].bounds, given, src)
    description = data.get("description", "")
    if not isinstance(description, str):
        raise ScenarioError(f"{where(src)}: key 'description' must be a string")
    return Scenario(
        sweep=_sweep(data.get("sweep"), mod.PHYSICAL_NAMES, src),
        name=str(data["name"]),
        robot=robot,
        controller=controller,
        module_name=module_name,
        t_end=t_end,
        dt=dt,
        robot_params=robot_params,
        gains=gains,
        initial=initial,
        reference=reference,
        inputs=inputs,
        adaptation=adaptation.get("enabled", True),
        metrics=_metrics(data.get("metrics"), src),
        figures=_figures(data.get("figures"), src),
        description=description,
        source=src,
        **sampled,
    )


def sampled_tables(data: dict, mod, closed: bool, src: str, base: Path | None = None) -> dict:
    """[control], [sensors], [plant] and the robust keys of [adaptation] (runtime/sampled/settings.py); a
    [sensors] or [plant] table, or a robust key, needs a [control] table. The plant's ``model`` file is made
    absolute here (relative to ``base``, the scenario's folder), so the run does not depend on the cwd."""
    w = where(src)
    for key in ("control", "sensors", "plant"):
        if key in data and not closed:
            raise ScenarioError(f"{w}: key '{key}': '{mod.ROBOT}' has no controller; remove [{key}]")
    control = control_settings(data.get("control"), mod, w)
    if control is None:
        for key in ("sensors", "plant"):
            if key in data:
                raise ScenarioError(f"{w}: [{key}] is for sampled-data runs: give a [control] table (rate = <Hz>)")
    plant = data.get("plant")
    if plant is not None:
        plant_spec(plant, src)
        model = plant.get("model")
        if isinstance(model, str) and base is not None and not Path(model).is_absolute():
            plant = {**plant, "model": str(Path(base) / model)}
    return {"control": control, "sensors": sensor_settings(data.get("sensors"), mod, w) if closed else SensorSettings(),
            "robust": robust_settings(data.get("adaptation", {}), mod, w) if closed else RobustSettings(),
            "plant": dict(plant) if plant is not None else None}


def _warn_bounds_exclude_truth(mod, robot_params: dict, bounds: dict, given, src: str) -> None:
    """One warning line per box given by hand that leaves out the estimate's true value (a, theta, p of
    [robot_params]): the projection then keeps the estimate from it, and its guarantee does not hold."""
    import warnings

    from nhcodegen.runtime.simulation.metrics import true_estimates

    truth = true_estimates(mod, np.array([robot_params[n] for n in mod.PHYSICAL_NAMES]))
    for name, (lo, hi) in bounds.items():
        if name in given and name in truth and not lo <= truth[name] <= hi:
            warnings.warn(f"{where(src)}: the [adaptation] bounds of {name}, [{lo:g}, {hi:g}], leave out its true value "
                          f"{truth[name]:.6g} (of [robot_params]): the projection keeps the estimate from it, and its "
                          "guarantee needs the box to hold the truth", stacklevel=2)


def _check_true_parameters(mod, robot_params: dict, src: str) -> None:
    """a, theta and p of the true robot (what the estimates converge to) finite: a 1e300 parameter whose
    square overflows is refused naming the key, not reported as NaN."""
    if not all(hasattr(mod, f) for f in ("a_true", "theta_true", "p_true")):
        return
    phys = np.array([robot_params[n] for n in mod.PHYSICAL_NAMES])
    for fn, names in (("a_true", mod.A_NAMES), ("theta_true", mod.THETA_NAMES), ("p_true", mod.P_NAMES)):
        with np.errstate(all="ignore"):
            vals = np.asarray(getattr(mod, fn)(phys), dtype=float).ravel()
            squares = vals * vals  # V2 (eq. 17) sums the estimates' squared errors
        bad = np.flatnonzero(~np.isfinite(vals) | ~np.isfinite(squares))
        if bad.size:
            big = max(robot_params, key=lambda k: abs(robot_params[k]))
            v = vals[bad[0]]
            what = f"is {v}" if not np.isfinite(v) else f"= {v:.3g}, whose square (in V2, eq. 17) is {squares[bad[0]]}"
            raise ScenarioError(f"{where(src)}: the true {names[bad[0]]} {what} with these [robot_params] (the "
                                f"largest, '{big}' = {robot_params[big]:g}, overflows in its products)")


def check_admissible(mod, robot_params: dict, gains: dict, initial: dict, src: str) -> None:
    """Parameters, gains and initial states inside the domains the description declares (DOMAINS), and every estimate
    kept up by a projection starting at or above the bound the projection guarantees (e.g. eq. 51)."""
    domains = dict(getattr(mod, "DOMAINS", {}))
    for section, values in (("robot_params", robot_params), ("gains", gains), ("initial", initial)):
        for name, v in values.items():
            rule = domains.get(name)
            if rule and not in_domain(v, rule):
                controller = str(getattr(mod, "CONTROLLER", ""))
                owner = (f"controller '{controller}' of {mod.ROBOT_NAME}" if section == "gains" and controller
                         else mod.ROBOT_NAME)
                raise ScenarioError(f"{where(src)}: key '{section}.{name}' = {v:g} must be {describe(rule)} "
                                    f"(the domain {owner} declares)")
    _check_true_parameters(mod, robot_params, src)
    names = getattr(mod, "PROJECTION_NAMES", ())
    if names:
        both = {**robot_params, **gains}
        vals = np.asarray(mod.projection_bounds(np.array([both[n] for n in mod.DESIGN_NAMES]))).ravel()
        for i, n in enumerate(names):
            bound = float(vals[len(names) + i])
            if initial[n] < bound:
                raise ScenarioError(f"{where(src)}: key 'initial.{n}' = {initial[n]:g} is below {bound:.6g}, the "
                                    f"lowest value its projection keeps (controller '{mod.CONTROLLER}'); start at or above it")


def _check_keys_top(data: dict, src: str) -> None:
    if data.get("kind") == "plan":
        raise ScenarioError(f"{where(src)}: a planning scenario (kind = \"plan\") where a simulation scenario (a robot, "
                            "its controller and a reference) is needed")
    for k in data:
        if k not in TOP_KEYS:
            raise ScenarioError(f"{where(src)}: unknown key '{k}'{suggest(k, TOP_KEYS)}")
    for k in REQUIRED_TOP:
        if k not in data:
            raise ScenarioError(f"{where(src)}: missing key '{k}'")


_SHIPPED_LOADED: dict[tuple[str, str], tuple[Scenario, object, object]] = {}


def _fresh_copy(sc: Scenario) -> Scenario:
    """A Scenario equal to ``sc`` that shares nothing mutable with it: the tables, and the reference and
    the inputs (their expressions and constants; rebuilt from their text, whose compilation is cached
    per process). Only the frozen settings ([control], [sensors], [robust]) are shared."""
    return replace(sc, robot_params=dict(sc.robot_params), gains=dict(sc.gains), initial=dict(sc.initial),
                   sweep=copy.deepcopy(sc.sweep), metrics=copy.deepcopy(sc.metrics), figures=copy.deepcopy(sc.figures),
                   plant=copy.deepcopy(sc.plant), reference=copy.deepcopy(sc.reference), inputs=copy.deepcopy(sc.inputs))


def _module_of(sc: Scenario) -> tuple[object, object]:
    """What a checked scenario was checked against: its generated module object and that module's digest
    (a module imported anew, or reloaded after a re-derive, differs in one of them)."""
    mod = sys.modules.get(f"generated.{sc.module_name}")
    return mod, getattr(mod, "DIGEST", None)


def load_scenario(scenario) -> Scenario:
    """A Scenario from a shipped name, a path to a TOML file, or a Scenario (returned as is).

    A shipped name is read and checked once per process and generated module (a fresh copy each
    call: simulate() loads its scenario on every call); files are read and checked on every call."""
    if isinstance(scenario, Scenario):
        return scenario
    if isinstance(scenario, dict):
        return from_dict(scenario)
    key = (str(scenario), os.environ.get("NHCODEGEN_GENERATED", ""))
    hit = _SHIPPED_LOADED.get(key)
    if hit is not None:
        mod, digest = _module_of(hit[0])
        if mod is hit[1] and digest == hit[2]:
            return _fresh_copy(hit[0])
    data, path = read_toml(scenario)
    sc = from_dict(data, src=path.name, base=path.parent)
    if str(scenario) in shipped_scenarios():
        _SHIPPED_LOADED[key] = (_fresh_copy(sc), *_module_of(sc))
    return sc
