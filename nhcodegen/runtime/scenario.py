"""Scenarios: a robot, its true parameters, the design gains, the initial state, the reference and
the horizon, read from TOML (see the shipped ``nhcodegen/scenarios/fukao2000.toml``).

Every key is checked against the generated module's names: a missing or misspelled key, a
non-finite value, or a non-positive dt or t_end raises a ScenarioError naming the key.
"""

from __future__ import annotations

import difflib
import math
import tomllib
from dataclasses import dataclass, field, replace
from importlib import resources
from pathlib import Path

import numpy as np

from nhcodegen.errors import NhcodegenError, ScenarioError
from nhcodegen.runtime.loader import generated_module
from nhcodegen.runtime.reference import ConstantReference, PaperReference, SampledReference

TOP_KEYS = {"name", "robot", "t_end", "dt", "robot_params", "gains", "initial", "reference", "adaptation", "sweep"}
REQUIRED_TOP = ("name", "robot", "t_end", "dt", "robot_params", "gains", "initial")
REFERENCE_KINDS = ("paper", "constant", "sampled")


def shipped_scenarios() -> dict[str, Path]:
    folder = resources.files("nhcodegen") / "scenarios"
    return {Path(str(p)).stem: Path(str(p)) for p in folder.iterdir() if str(p).endswith(".toml")}


@dataclass
class Scenario:
    name: str
    robot: str
    t_end: float
    dt: float
    robot_params: dict[str, float]
    gains: dict[str, float]
    initial: dict[str, float]
    reference: object = field(default_factory=PaperReference)
    adaptation: bool = True
    source: str = "<object>"
    sweep: dict = field(default_factory=lambda: {"relative": 0.3, "ranges": {}, "seed": 0})

    def module(self):
        return generated_module(self.robot)

    def x0(self) -> np.ndarray:
        return np.array([self.initial[n] for n in self.module().STATE_NAMES], dtype=float)

    def params(self) -> np.ndarray:
        m = self.module()
        both = {**self.robot_params, **self.gains}
        return np.array([both[n] for n in m.PARAM_NAMES], dtype=float)

    def design(self) -> dict[str, float]:
        """What the controller may know: the known physical parameters and the gains (DESIGN_NAMES)."""
        both = {**self.robot_params, **self.gains}
        return {n: both[n] for n in self.module().DESIGN_NAMES}

    def with_(self, **changes) -> Scenario:
        return replace(self, **changes)


def _where(src: str) -> str:
    return f"scenario {src}"


def _suggest(key: str, options) -> str:
    close = difflib.get_close_matches(key, sorted(options), n=1, cutoff=0.5)
    return f" (did you mean '{close[0]}'?)" if close else ""


def _number(value, key: str, src: str, positive: bool = False) -> float:
    if isinstance(value, bool) or not isinstance(value, int | float):
        raise ScenarioError(f"{_where(src)}: key '{key}' must be a number, got {value!r}")
    v = float(value)
    if not math.isfinite(v):
        raise ScenarioError(f"{_where(src)}: key '{key}' is not a finite number ({v})")
    if positive and v <= 0:
        raise ScenarioError(f"{_where(src)}: key '{key}' must be positive, got {v:g}")
    return v


def _table(data: dict, section: str, names, src: str) -> dict[str, float]:
    tab = data.get(section)
    if not isinstance(tab, dict):
        raise ScenarioError(f"{_where(src)}: [{section}] must be a table")
    for k in tab:
        if k not in names:
            raise ScenarioError(f"{_where(src)}: unknown key '{section}.{k}'{_suggest(k, names)}")
    out = {}
    for n in names:
        if n not in tab:
            raise ScenarioError(f"{_where(src)}: missing key '{section}.{n}'")
        out[n] = _number(tab[n], f"{section}.{n}", src)
    return out


def _reference(spec, src: str, base: Path | None):
    if spec is None:
        return PaperReference()
    if not isinstance(spec, dict):
        raise ScenarioError(f"{_where(src)}: [reference] must be a table")
    kind = spec.get("kind", "paper")
    if kind not in REFERENCE_KINDS:
        raise ScenarioError(f"{_where(src)}: key 'reference.kind' must be one of {', '.join(REFERENCE_KINDS)}, got {kind!r}")
    allowed = {"paper": {"kind", "radius"}, "constant": {"kind", "v_r", "w_r"}, "sampled": {"kind", "file"}}[kind]
    for k in spec:
        if k not in allowed:
            raise ScenarioError(f"{_where(src)}: unknown key 'reference.{k}'{_suggest(k, allowed)}")
    if kind == "paper":
        return PaperReference(_number(spec.get("radius", 1.5), "reference.radius", src, positive=True))
    if kind == "constant":
        v = _number(spec.get("v_r", 0.0), "reference.v_r", src)
        w = _number(spec.get("w_r", 0.0), "reference.w_r", src)
        return ConstantReference(v, w)
    path = Path(spec.get("file", ""))
    if not path.is_absolute() and base is not None:
        path = base / path
    if not path.is_file():
        raise ScenarioError(f"{_where(src)}: key 'reference.file': no such file {path}")
    arr = np.genfromtxt(path, delimiter=",", names=True)
    cols = arr.dtype.names or ()
    for need in ("t", "v_r", "w_r"):
        if need not in cols:
            raise ScenarioError(f"{_where(src)}: reference file {path} lacks the column '{need}'")
    try:
        return SampledReference(arr["t"], arr["v_r"], arr["w_r"], arr["v_r_dot"] if "v_r_dot" in cols else None,
                                arr["w_r_dot"] if "w_r_dot" in cols else None)
    except NhcodegenError as exc:
        raise ScenarioError(f"{_where(src)}: {exc}") from None


def _sweep(spec, names, src: str) -> dict:
    """[sweep]: relative = 0.3 (every true parameter within +-30 %), ranges = {b = [lo, hi], ...}, seed = 0."""
    out = {"relative": 0.3, "ranges": {}, "seed": 0}
    if spec is None:
        return out
    if not isinstance(spec, dict):
        raise ScenarioError(f"{_where(src)}: [sweep] must be a table")
    for k in spec:
        if k not in out:
            raise ScenarioError(f"{_where(src)}: unknown key 'sweep.{k}'{_suggest(k, out)}")
    if "relative" in spec:
        out["relative"] = _number(spec["relative"], "sweep.relative", src)
        if not 0 <= out["relative"] < 1:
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
            raise ScenarioError(f"{_where(src)}: unknown key 'sweep.ranges.{k}'{_suggest(k, names)}")
        if not isinstance(v, list) or len(v) != 2:
            raise ScenarioError(f"{_where(src)}: key 'sweep.ranges.{k}' must be [low, high]")
        lo, hi = (_number(x, f"sweep.ranges.{k}", src) for x in v)
        if not lo < hi:
            raise ScenarioError(f"{_where(src)}: key 'sweep.ranges.{k}' needs low < high")
        out["ranges"][k] = (lo, hi)
    return out


def from_dict(data: dict, src: str = "<dict>", base: Path | None = None) -> Scenario:
    for k in data:
        if k not in TOP_KEYS:
            raise ScenarioError(f"{_where(src)}: unknown key '{k}'{_suggest(k, TOP_KEYS)}")
    for k in REQUIRED_TOP:
        if k not in data:
            raise ScenarioError(f"{_where(src)}: missing key '{k}'")
    robot = data["robot"]
    if not isinstance(robot, str):
        raise ScenarioError(f"{_where(src)}: key 'robot' must be a string")
    try:
        mod = generated_module(robot)
    except NhcodegenError as exc:
        raise ScenarioError(f"{_where(src)}: key 'robot': {exc}") from None
    if not hasattr(mod, "STATE_NAMES"):
        raise ScenarioError(f"{_where(src)}: key 'robot': '{robot}' has no controller to simulate")
    t_end = _number(data["t_end"], "t_end", src, positive=True)
    dt = _number(data["dt"], "dt", src, positive=True)
    if dt > t_end:
        raise ScenarioError(f"{_where(src)}: key 'dt' ({dt:g}) is larger than t_end ({t_end:g})")
    adaptation = data.get("adaptation", {"enabled": True})
    if not isinstance(adaptation, dict) or set(adaptation) - {"enabled"} or not isinstance(adaptation.get("enabled", True), bool):
        raise ScenarioError(f"{_where(src)}: [adaptation] takes one key, enabled = true | false")
    sweep = _sweep(data.get("sweep"), mod.PHYSICAL_NAMES, src)
    return Scenario(
        sweep=sweep,
        name=str(data["name"]),
        robot=robot,
        t_end=t_end,
        dt=dt,
        robot_params=_table(data, "robot_params", mod.PHYSICAL_NAMES, src),
        gains=_table(data, "gains", tuple(n for n in mod.DESIGN_NAMES if n not in mod.PHYSICAL_NAMES), src),
        initial=_table(data, "initial", mod.STATE_NAMES, src),
        reference=_reference(data.get("reference"), src, base),
        adaptation=adaptation.get("enabled", True),
        source=src,
    )


def load_scenario(scenario) -> Scenario:
    """A Scenario from a shipped name, a path to a TOML file, or a Scenario (returned as is)."""
    if isinstance(scenario, Scenario):
        return scenario
    if isinstance(scenario, dict):
        return from_dict(scenario)
    data, path = read_toml(scenario)
    return from_dict(data, src=path.name, base=path.parent)


def read_toml(scenario) -> tuple[dict, Path]:
    """The parsed TOML of a shipped scenario name or a path, with one-line errors."""
    text = str(scenario)
    shipped = shipped_scenarios()
    path = shipped[text] if text in shipped else Path(text)
    if not path.is_file():
        names = ", ".join(sorted(shipped))
        raise ScenarioError(f"scenario '{text}': no such file, and no shipped scenario of that name (shipped: {names})")
    try:
        return tomllib.loads(path.read_text()), path
    except tomllib.TOMLDecodeError as exc:
        raise ScenarioError(f"{_where(path.name)}: not valid TOML: {exc}") from None
