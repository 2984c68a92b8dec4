"""Scenarios: a robot (and which of its controllers), its true parameters, the design gains, the
initial state, the reference (or, for a robot without a controller, the inputs), the horizon, and
how to report the run, read from TOML (see the shipped ``nhcodegen/scenarios/*.toml``).

Keys (every key but the first six is optional; all are checked against the generated module's
declarations, so a missing or misspelled key, a non-finite value, or a non-positive dt or t_end
raises a ScenarioError naming the key):

    name, robot, t_end, dt             the scenario's name, the robot (derive/<robot>.py), horizon and RK4 step [s]
    [robot_params]                     the true physical parameters (PHYSICAL_NAMES)
    [initial]                          the initial state (STATE_NAMES; PLANT_STATE_NAMES without a controller)
    controller = "name"                one of the robot's controllers (default: its first)
    [gains]                            the design gains (required with a controller)
    [reference]                        kind = "paper" | "constant" | "expression" | "sampled" | "waypoints"
    [inputs]                           a robot without a controller: kind = "constant" | "expression" | "sampled"
    [adaptation] enabled = true        false holds the estimates at their initial values
    [metrics] segments = [t1, t2]      interior boundaries of the segments metrics are reported on
              labels = ["a", "b", "c"] (default: the whole run, one segment)
    [figures] shade = [[t1, t2]]       time intervals shaded in the time-series figures
    [sweep]                            relative = 0.3, ranges = {name = [low, high]}, seed = 0
"""

from __future__ import annotations

import itertools
import pickle
import tomllib
from dataclasses import dataclass, field, replace
from functools import lru_cache
from importlib import resources
from pathlib import Path
from typing import Any

import numpy as np

from nhcodegen.domains import describe, in_domain
from nhcodegen.errors import NhcodegenError, ScenarioError
from nhcodegen.runtime.loader import generated_module
from nhcodegen.runtime.numbers import number, suggest
from nhcodegen.runtime.simulation.reference import ConstantReference, ExpressionReference, SampledReference

TOP_KEYS = {"name", "robot", "controller", "description", "t_end", "dt", "robot_params", "gains", "initial",
            "reference", "inputs", "adaptation", "sweep", "metrics", "figures"}
REQUIRED_TOP = ("name", "robot", "t_end", "dt", "robot_params", "initial")
REFERENCE_KINDS = ("paper", "constant", "expression", "sampled", "waypoints")
INPUT_KINDS = ("constant", "expression", "sampled")


def shipped_scenarios() -> dict[str, Path]:
    """The shipped scenario files, name -> path."""
    folder = resources.files("nhcodegen") / "scenarios"
    return {Path(str(p)).stem: Path(str(p)) for p in folder.iterdir() if str(p).endswith(".toml")}


def shipped_reference(name: str) -> Path:
    """The path of the shipped reference ``name`` (nhcodegen/scenarios/references/<name>.toml)."""
    return Path(str(resources.files("nhcodegen") / "scenarios" / "references" / f"{name}.toml"))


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

    def __post_init__(self) -> None:
        if not self.module_name:
            self.module_name = resolve_module(self.robot, self.controller, self.source)

    def module(self):
        """The generated module this scenario runs."""
        return generated_module(self.module_name)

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
        """The initial state in the order of state_names."""
        return np.array([self.initial[n] for n in self.state_names], dtype=float)

    def params(self) -> np.ndarray:
        """The closed loop's params (PARAM_NAMES), or the plant's physical parameters."""
        m = self.module()
        both = {**self.robot_params, **self.gains}
        names = m.PARAM_NAMES if self.closed_loop else m.PHYSICAL_NAMES
        return np.array([both[n] for n in names], dtype=float)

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


def _where(src: str) -> str:
    return f"scenario {src}"


def resolve_module(robot: str, controller: str | None, src: str = "<object>") -> str:
    """The generated module of ``robot``'s ``controller`` (its default when None), from its CONTROLLERS."""
    try:
        mod = generated_module(robot)
    except NhcodegenError as exc:
        raise ScenarioError(f"{_where(src)}: key 'robot': {exc}") from None
    table = dict(getattr(mod, "CONTROLLERS", {}))
    if controller is None:
        return robot
    if controller not in table:
        have = ", ".join(table) or "none (a plant only)"
        raise ScenarioError(f"{_where(src)}: key 'controller': '{robot}' has no controller '{controller}' "
                            f"(its controllers: {have}){suggest(controller, table)}")
    return table[controller]


def _table(data: dict, section: str, names, src: str, optional=()) -> dict[str, float]:
    tab = data.get(section)
    if not isinstance(tab, dict):
        raise ScenarioError(f"{_where(src)}: [{section}] must be a table")
    for k in tab:
        if k not in names:
            raise ScenarioError(f"{_where(src)}: unknown key '{section}.{k}'{suggest(k, names)}")
    out = {}
    for n in names:
        if n not in tab:
            if n in optional:
                continue
            raise ScenarioError(f"{_where(src)}: missing key '{section}.{n}'")
        out[n] = number(tab[n], f"{section}.{n}", _where(src))
    return out


def _check_keys(spec: dict, allowed: set, section: str, src: str) -> None:
    for k in spec:
        if k not in allowed:
            raise ScenarioError(f"{_where(src)}: unknown key '{section}.{k}'{suggest(k, allowed)}")


def _sampled(spec: dict, names, section: str, src: str, base: Path | None):
    path = Path(str(spec.get("file", "")))
    if not path.is_absolute() and base is not None:
        path = base / path
    if not spec.get("file") or not path.is_file():
        raise ScenarioError(f"{_where(src)}: key '{section}.file': no such file {path}")
    try:
        arr = np.genfromtxt(path, delimiter=",", names=True, invalid_raise=True)
    except ValueError as exc:
        first = str(exc).strip().splitlines()[-1] if str(exc).strip() else "unreadable"
        raise ScenarioError(f"{_where(src)}: {section} file {path.name}: not a rectangular CSV ({first.strip()})") from None
    cols = arr.dtype.names or ()
    for need in ("t", *names):
        if need not in cols:
            raise ScenarioError(f"{_where(src)}: {section} file {path.name} lacks the column '{need}' "
                                f"(it has: {', '.join(cols) or 'no header'})")
    try:
        return SampledReference(np.atleast_1d(arr["t"]), {n: np.atleast_1d(arr[n]) for n in names},
                                {n: np.atleast_1d(arr[f"{n}_dot"]) for n in names if f"{n}_dot" in cols},
                                where=f"{_where(src)}: {section} file {path.name}")
    except NhcodegenError as exc:
        raise ScenarioError(str(exc)) from None


def _expressions(spec: dict, names, section: str, src: str) -> ExpressionReference:
    _check_keys(spec, {"kind", "constants", *names}, section, src)
    consts = spec.get("constants", {})
    if not isinstance(consts, dict):
        raise ScenarioError(f"{_where(src)}: key '{section}.constants' must be a table of name = number")
    for k in consts:
        if not str(k).isidentifier() or k in names or k in ("t", "pi", "e"):
            raise ScenarioError(f"{_where(src)}: key '{section}.constants.{k}' is not a usable name")
    constants = {k: number(v, f"{section}.constants.{k}", _where(src)) for k, v in consts.items()}
    missing = [n for n in names if n not in spec]
    if missing:
        raise ScenarioError(f"{_where(src)}: missing key '{section}.{missing[0]}' (an expression of t)")
    return ExpressionReference({n: spec[n] for n in names}, constants, where=f"{_where(src)}: {section}")


def _paper(spec: dict, names, src: str) -> ExpressionReference:
    _check_keys(spec, {"kind", "radius"}, "reference", src)
    data = _loads(shipped_reference("paper").read_text())
    gives = tuple(k for k in data if k not in ("kind", "constants"))
    if tuple(names) != gives:
        raise ScenarioError(f"{_where(src)}: the paper's reference gives ({', '.join(gives)}), the controller takes "
                            f"({', '.join(names)}): give a [reference] table")
    consts = dict(data["constants"])
    if "radius" in spec:
        consts["radius"] = number(spec["radius"], "reference.radius", _where(src), positive=True)
    return ExpressionReference({n: data[n] for n in names}, consts, where="paper reference")


def _reference(spec, mod, src: str, base: Path | None):
    names = tuple(mod.REF_NAMES[: len(mod.REF_NAMES) // 2])
    if spec is None:
        return _paper({}, names, src)
    if not isinstance(spec, dict):
        raise ScenarioError(f"{_where(src)}: [reference] must be a table")
    kind = spec.get("kind", "paper")
    if kind not in REFERENCE_KINDS:
        raise ScenarioError(f"{_where(src)}: key 'reference.kind' must be one of {', '.join(REFERENCE_KINDS)}, got {kind!r}")
    if kind == "paper":
        return _paper(spec, names, src)
    if kind == "constant":
        _check_keys(spec, {"kind", *names}, "reference", src)
        return ConstantReference({n: number(spec.get(n, 0.0), f"reference.{n}", _where(src)) for n in names})
    if kind == "expression":
        return _expressions(spec, names, "reference", src)
    if kind == "sampled":
        _check_keys(spec, {"kind", "file"}, "reference", src)
        return _sampled(spec, names, "reference", src, base)
    return _waypoints(spec, mod, src)


def _waypoints(spec: dict, mod, src: str):
    from nhcodegen.runtime.planning.path_reference import PathReference

    _check_keys(spec, {"kind", "points", "v_max", "a_max", "a_lat_max", "smoothing"}, "reference", src)
    if not getattr(mod, "REF_UNICYCLE", False):
        raise ScenarioError(f"{_where(src)}: key 'reference.kind': a waypoint reference drives a reference robot with "
                            f"unicycle kinematics in a declared pose; controller '{getattr(mod, 'CONTROLLER', '?')}' "
                            "declares none (KinematicController(pose=...))")
    pts = spec.get("points")
    if not isinstance(pts, list) or len(pts) < 2 or not all(isinstance(p, list) and len(p) == 2 for p in pts):
        raise ScenarioError(f"{_where(src)}: key 'reference.points' must be a list of at least 2 points [x, y]")
    P = np.array([[number(c, f"reference.points[{i}]", _where(src)) for c in p] for i, p in enumerate(pts)])
    lim = {k: number(spec.get(k, d), f"reference.{k}", _where(src), positive=True)
           for k, d in (("v_max", 0.4), ("a_max", 0.2), ("a_lat_max", 0.3), ("smoothing", 0.03))}
    dense = _densify(P)
    try:
        ref = PathReference(dense, lim["v_max"], lim["a_max"], lim["a_lat_max"], smoothing=lim["smoothing"])
    except NhcodegenError as exc:
        raise ScenarioError(f"{_where(src)}: key 'reference.points': {exc}") from None
    ref.names = tuple(mod.REF_NAMES[:2])
    return ref


def _densify(P: np.ndarray, spacing: float = 0.05) -> np.ndarray:
    """The polyline through the waypoints, resampled every ``spacing`` m (the smoother needs >= 6 points)."""
    out = [P[0]]
    for a, b in itertools.pairwise(P):
        n = max(2, int(np.ceil(np.linalg.norm(b - a) / spacing)))
        out.extend(a + (b - a) * s for s in np.linspace(0, 1, n + 1)[1:])
    return np.array(out)


def _inputs(spec, mod, src: str, base: Path | None):
    names = tuple(mod.TAU_NAMES)
    if not isinstance(spec, dict):
        raise ScenarioError(f"{_where(src)}: '{mod.ROBOT}' has no controller: give an [inputs] table "
                            f"(kind = {' | '.join(INPUT_KINDS)}) with {', '.join(names)}")
    kind = spec.get("kind", "constant")
    if kind not in INPUT_KINDS:
        raise ScenarioError(f"{_where(src)}: key 'inputs.kind' must be one of {', '.join(INPUT_KINDS)}, got {kind!r}")
    if kind == "constant":
        _check_keys(spec, {"kind", *names}, "inputs", src)
        return ConstantReference({n: number(spec.get(n, 0.0), f"inputs.{n}", _where(src)) for n in names})
    if kind == "expression":
        return _expressions(spec, names, "inputs", src)
    _check_keys(spec, {"kind", "file"}, "inputs", src)
    return _sampled(spec, names, "inputs", src, base)


def _sweep(spec, names, src: str) -> dict:
    """[sweep]: relative = 0.3 (every true parameter within +-30 %), ranges = {b = [lo, hi], ...}, seed = 0."""
    out: dict[str, Any] = {"relative": 0.3, "ranges": {}, "seed": 0}
    if spec is None:
        return out
    if not isinstance(spec, dict):
        raise ScenarioError(f"{_where(src)}: [sweep] must be a table")
    _check_keys(spec, set(out), "sweep", src)
    if "relative" in spec:
        out["relative"] = number(spec["relative"], "sweep.relative", _where(src), nonnegative=True)
        if not out["relative"] < 1:
            raise ScenarioError(f"{_where(src)}: key 'sweep.relative' must be in [0, 1), got {out['relative']:g}")
    seed = spec.get("seed", 0)
    if isinstance(seed, bool) or not isinstance(seed, int) or seed < 0:
        raise ScenarioError(f"{_where(src)}: key 'sweep.seed' must be a non-negative integer")
    out["seed"] = seed
    ranges = spec.get("ranges", {})
    if not isinstance(ranges, dict):
        raise ScenarioError(f"{_where(src)}: key 'sweep.ranges' must be a table of name = [low, high]")
    for k, v in ranges.items():
        if k not in names:
            raise ScenarioError(f"{_where(src)}: unknown key 'sweep.ranges.{k}'{suggest(k, names)}")
        if not isinstance(v, list) or len(v) != 2:
            raise ScenarioError(f"{_where(src)}: key 'sweep.ranges.{k}' must be [low, high]")
        lo, hi = (number(x, f"sweep.ranges.{k}", _where(src)) for x in v)
        if not lo < hi:
            raise ScenarioError(f"{_where(src)}: key 'sweep.ranges.{k}' needs low < high")
        out["ranges"][k] = (lo, hi)
    return out


def _metrics(spec, src: str) -> dict:
    if spec is None:
        return {"segments": (), "labels": ()}
    if not isinstance(spec, dict):
        raise ScenarioError(f"{_where(src)}: [metrics] must be a table")
    _check_keys(spec, {"segments", "labels"}, "metrics", src)
    seg = spec.get("segments", [])
    if not isinstance(seg, list):
        raise ScenarioError(f"{_where(src)}: key 'metrics.segments' must be a list of times [t1, t2, ...] (s)")
    b = [number(v, f"metrics.segments[{i}]", _where(src), positive=True) for i, v in enumerate(seg)]
    if any(y <= x for x, y in itertools.pairwise(b)):
        raise ScenarioError(f"{_where(src)}: key 'metrics.segments' must increase strictly, got {b}")
    labels = spec.get("labels", [])
    if not isinstance(labels, list) or not all(isinstance(x, str) for x in labels) or (labels and len(labels) != len(b) + 1):
        raise ScenarioError(f"{_where(src)}: key 'metrics.labels' must be {len(b) + 1} strings, one per segment")
    return {"segments": tuple(b), "labels": tuple(labels)}


def _figures(spec, src: str) -> dict:
    if spec is None:
        return {"shade": ()}
    if not isinstance(spec, dict):
        raise ScenarioError(f"{_where(src)}: [figures] must be a table")
    _check_keys(spec, {"shade"}, "figures", src)
    shade = spec.get("shade", [])
    if not isinstance(shade, list) or not all(isinstance(s, list) and len(s) == 2 for s in shade):
        raise ScenarioError(f"{_where(src)}: key 'figures.shade' must be a list of [t_start, t_end] pairs")
    out = []
    for i, (a, b) in enumerate(shade):
        lo, hi = number(a, f"figures.shade[{i}]", _where(src)), number(b, f"figures.shade[{i}]", _where(src))
        if not lo < hi:
            raise ScenarioError(f"{_where(src)}: key 'figures.shade[{i}]' needs t_start < t_end")
        out.append((lo, hi))
    return {"shade": tuple(out)}


def from_dict(data: dict, src: str = "<dict>", base: Path | None = None) -> Scenario:
    """A Scenario from parsed TOML, every key checked against the generated module's declarations;
    ``src`` names it in errors, ``base`` is the folder relative file names are read from."""
    _check_keys_top(data, src)
    robot = data["robot"]
    if not isinstance(robot, str):
        raise ScenarioError(f"{_where(src)}: key 'robot' must be a string")
    controller = data.get("controller")
    if controller is not None and not isinstance(controller, str):
        raise ScenarioError(f"{_where(src)}: key 'controller' must be a string")
    module_name = resolve_module(robot, controller, src)
    mod = generated_module(module_name)
    closed = hasattr(mod, "STATE_NAMES")
    t_end = number(data["t_end"], "t_end", _where(src), positive=True)
    dt = number(data["dt"], "dt", _where(src), positive=True)
    if dt > t_end:
        raise ScenarioError(f"{_where(src)}: key 'dt' ({dt:g}) is larger than t_end ({t_end:g})")
    adaptation = data.get("adaptation", {"enabled": True})
    if not isinstance(adaptation, dict) or set(adaptation) - {"enabled"} or not isinstance(adaptation.get("enabled", True), bool):
        raise ScenarioError(f"{_where(src)}: [adaptation] takes one key, enabled = true | false")
    for key, need in (("gains", closed), ("reference", closed), ("inputs", not closed)):
        if key in data and not need:
            what = "has no controller" if closed is False else "has a controller"
            raise ScenarioError(f"{_where(src)}: key '{key}': '{module_name}' {what}; remove [{key}]")
    if closed and "gains" not in data:
        raise ScenarioError(f"{_where(src)}: missing key 'gains'")
    reference = _reference(data.get("reference"), mod, src, base) if closed else None
    inputs = None if closed else _inputs(data.get("inputs"), mod, src, base)
    state_names = tuple(mod.STATE_NAMES) if closed else tuple(mod.PLANT_STATE_NAMES)
    optional = tuple(mod.REF_POSE_NAMES) if getattr(reference, "pose", None) is not None and closed else ()
    initial = _table(data, "initial", state_names, src, optional=optional)
    if optional:
        given = [n for n in optional if n in initial]
        if given:
            raise ScenarioError(f"{_where(src)}: key 'initial.{given[0]}' is set by the waypoint reference "
                                "(the reference robot starts on the path); remove it")
        initial.update(zip(optional, (float(v) for v in reference.pose(0.0)[0]), strict=True))  # type: ignore[union-attr]
        initial = {n: initial[n] for n in state_names}
    gains_names = tuple(n for n in mod.DESIGN_NAMES if n not in mod.PHYSICAL_NAMES) if closed else ()
    robot_params = _table(data, "robot_params", mod.PHYSICAL_NAMES, src)
    gains = _table(data, "gains", gains_names, src) if closed else {}
    check_admissible(mod, robot_params, gains, initial, src)
    description = data.get("description", "")
    if not isinstance(description, str):
        raise ScenarioError(f"{_where(src)}: key 'description' must be a string")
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
    )


def check_admissible(mod, robot_params: dict, gains: dict, initial: dict, src: str) -> None:
    """Parameters, gains and initial states inside the domains the description declares (DOMAINS), and every estimate
    kept up by a projection starting at or above the bound the projection guarantees (e.g. eq. 51)."""
    domains = dict(getattr(mod, "DOMAINS", {}))
    for section, values in (("robot_params", robot_params), ("gains", gains), ("initial", initial)):
        for name, v in values.items():
            rule = domains.get(name)
            if rule and not in_domain(v, rule):
                raise ScenarioError(f"{_where(src)}: key '{section}.{name}' = {v:g} must be {describe(rule)} "
                                    f"(the domain {mod.ROBOT_NAME} declares)")
    names = getattr(mod, "PROJECTION_NAMES", ())
    if names:
        both = {**robot_params, **gains}
        vals = np.asarray(mod.projection_bounds(np.array([both[n] for n in mod.DESIGN_NAMES]))).ravel()
        for i, n in enumerate(names):
            bound = float(vals[len(names) + i])
            if initial[n] < bound:
                raise ScenarioError(f"{_where(src)}: key 'initial.{n}' = {initial[n]:g} is below {bound:.6g}, the "
                                    f"lowest value its projection keeps (controller '{mod.CONTROLLER}'); start at or above it")


def _check_keys_top(data: dict, src: str) -> None:
    for k in data:
        if k not in TOP_KEYS:
            raise ScenarioError(f"{_where(src)}: unknown key '{k}'{suggest(k, TOP_KEYS)}")
    for k in REQUIRED_TOP:
        if k not in data:
            raise ScenarioError(f"{_where(src)}: missing key '{k}'")


def load_scenario(scenario) -> Scenario:
    """A Scenario from a shipped name, a path to a TOML file, or a Scenario (returned as is)."""
    if isinstance(scenario, Scenario):
        return scenario
    if isinstance(scenario, dict):
        return from_dict(scenario)
    data, path = read_toml(scenario)
    return from_dict(data, src=path.name, base=path.parent)


@lru_cache(maxsize=64)
def _parsed(text: str) -> bytes:
    return pickle.dumps(tomllib.loads(text))


def _loads(text: str) -> dict:
    """tomllib.loads, parsed once per process and text (a fresh copy each call: parsing costs more than a
    copy, and a scenario is loaded on every simulate() call)."""
    return pickle.loads(_parsed(text))


def read_toml(scenario) -> tuple[dict, Path]:
    """The parsed TOML of a shipped scenario name or a path, with one-line errors."""
    text = str(scenario)
    shipped = shipped_scenarios()
    path = shipped[text] if text in shipped else Path(text)
    if not path.is_file():
        names = ", ".join(sorted(shipped))
        raise ScenarioError(f"scenario '{text}': no such file, and no shipped scenario of that name (shipped: {names})")
    try:
        return _loads(path.read_text()), path
    except tomllib.TOMLDecodeError as exc:
        raise ScenarioError(f"{_where(path.name)}: not valid TOML: {exc}") from None
    except (OSError, UnicodeDecodeError) as exc:
        raise ScenarioError(f"{_where(path.name)}: cannot read the file ({exc.__class__.__name__}: {exc})") from None
