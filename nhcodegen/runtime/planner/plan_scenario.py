"""Planning scenarios (TOML) and running them.

Keys (all required unless marked):

    name = "gnron_circle"
    kind = "plan"                       # marks a planning scenario
    start = [x, y]                      # m
    goal = [x, y]                       # m
    xi = 1.0                            # attractive scaling factor (> 0)
    eta = 1.0                           # repulsive scaling factor (> 0)
    rho0 = 2.0                          # influence distance of the obstacles, m (> 0)
    m = 2                               # attractive exponent, 1 or 2
    n = [0.5, 1.0, 2.0]                 # exponent(s) of the new potential (> 0); one run each
    potentials = ["classic", "new"]     # (optional) which potentials to run, default both
    step = 0.05                         # largest step of the descent, m (> 0)
    tolerance = 0.02                    # goal tolerance, m (> 0)
    max_iterations = 5000               # iteration limit (> 0)
    window = 200                        # (optional) steps without progress before stalled/oscillating

    [[obstacles]]                       # any number of them
    kind = "circle"                     # centre = [x, y], radius = R (> 0; a point is kind = "point")
    kind = "point"                      # at = [x, y]
    kind = "wall"                       # from = [x, y], to = [x, y] (distinct)

    [track]                             # (optional) plan, then track the plan with the dynamic robot
    scenario = "fukao2000"              # (required) whose robot, controller, gains and initial estimates are used
    v_max = 0.4                         # m/s;  a_max = 0.2 (m/s^2);  a_lat_max = 0.3 (m/s^2)
    potential = "new"                   # the run whose path is tracked; n = 2.0 picks among the n
    goal_tolerance = 0.1                # m: the tracked robot must end this close to the goal
    smoothing = 0.03                    # m: RMS distance the smoothed reference curve may keep from the path

Every bad value gives a ScenarioError naming the key.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from nhcodegen.errors import ScenarioError
from nhcodegen.runtime.planner.field import Obstacles, PotentialField
from nhcodegen.runtime.planner.planner import PlanResult, plan
from nhcodegen.runtime.scenario_values import number, suggest
from nhcodegen.runtime.simulation.scenario_files import read_toml

KEYS = {"name", "description", "kind", "start", "goal", "xi", "eta", "rho0", "m", "n", "potentials", "step", "tolerance",
        "max_iterations", "window", "obstacles", "track"}
REQUIRED = ("name", "start", "goal", "xi", "eta", "rho0", "m", "n", "step", "tolerance", "max_iterations")
TRACK_KEYS = {"scenario", "v_max", "a_max", "a_lat_max", "potential", "n", "goal_tolerance", "smoothing"}


@dataclass
class PlanScenario:
    name: str
    start: np.ndarray
    goal: np.ndarray
    obstacles: Obstacles
    xi: float
    eta: float
    rho0: float
    m: int
    n: tuple[float, ...]
    potentials: tuple[str, ...]
    step: float
    tolerance: float
    max_iterations: int
    window: int = 200
    track: dict | None = None
    source: str = "<object>"
    info: dict = field(default_factory=dict)

    def runs(self) -> list[tuple[str, str, float]]:
        """(label, kind, n) of every run: the classic potential, then the new one for each n."""
        out = []
        if "classic" in self.potentials:
            out.append(("classic", "classic", 0.0))
        if "new" in self.potentials:
            out += [(f"new n={nv:g}", "new", nv) for nv in self.n]
        return out

    def field(self, kind: str, n: float, backend: str = "python") -> PotentialField:
        """The potential field of this scenario with the potential ``kind`` ("classic" or "new") and exponent ``n``."""
        return PotentialField(self.goal, self.obstacles, self.xi, self.eta, self.rho0, n=n, m=self.m, kind=kind,
                              backend=backend)


def _err(src, msg):
    return ScenarioError(f"scenario {src}: {msg}")


def _point(v, key, src) -> np.ndarray:
    if not isinstance(v, list) or len(v) != 2:
        raise _err(src, f"key '{key}' must be a point [x, y]")
    return np.array([number(c, f"{key}[{i}]", f"scenario {src}") for i, c in enumerate(v)])


def _obstacles(items, src) -> Obstacles:
    if items is None:
        items = []
    if not isinstance(items, list):
        raise _err(src, "key 'obstacles' must be an array of tables ([[obstacles]])")
    circles, walls = [], []
    for i, ob in enumerate(items):
        where = f"obstacles[{i}]"
        if not isinstance(ob, dict) or "kind" not in ob:
            raise _err(src, f"{where} needs a 'kind' (circle, point or wall)")
        kind = ob["kind"]
        allowed = {"circle": {"kind", "centre", "radius"}, "point": {"kind", "at"}, "wall": {"kind", "from", "to"}}
        if kind not in allowed:
            raise _err(src, f"key '{where}.kind' must be circle, point or wall, got {kind!r}")
        for k in ob:
            if k not in allowed[kind]:
                raise _err(src, f"unknown key '{where}.{k}'{suggest(k, allowed[kind])}")
        for k in allowed[kind] - {"kind"}:
            if k not in ob:
                raise _err(src, f"missing key '{where}.{k}'")
        if kind == "circle":
            c = _point(ob["centre"], f"{where}.centre", src)
            circles.append([*c, number(ob["radius"], f"{where}.radius", f"scenario {src}", positive=True)])
        elif kind == "point":
            circles.append([*_point(ob["at"], f"{where}.at", src), 0.0])
        else:
            a, b = _point(ob["from"], f"{where}.from", src), _point(ob["to"], f"{where}.to", src)
            if np.linalg.norm(b - a) == 0:
                raise _err(src, f"{where}: a wall of zero length (from == to)")
            walls.append([*a, *b])
    return Obstacles(np.array(circles).reshape(-1, 3), np.array(walls).reshape(-1, 4))


MAX_ITERATIONS = 1_000_000  # descent steps of one planning run
MAX_OBSTACLES = 1_000
MAX_WORK = 500_000_000  # iterations x (obstacles + 1) x runs: distance evaluations of a whole planning scenario


def from_dict(data: dict, src: str = "<dict>") -> PlanScenario:
    """A PlanScenario from parsed TOML; ScenarioError naming the key that is missing, unknown or invalid,
    or the key whose amount of work is over its budget (MAX_ITERATIONS, MAX_OBSTACLES, MAX_WORK)."""
    if "kind" not in data and "robot" in data:
        raise _err(src, "a simulation scenario (it names a robot) where a planning one (kind = \"plan\") is needed: "
                        "run it with `nhcodegen simulate`")
    for k in data:
        if k not in KEYS:
            raise _err(src, f"unknown key '{k}'{suggest(k, KEYS)}")
    if data.get("kind", "plan") != "plan":
        raise _err(src, f"key 'kind' must be \"plan\" in a planning scenario, got {data.get('kind')!r}")
    for k in REQUIRED:
        if k not in data:
            raise _err(src, f"missing key '{k}'")
    iters = data["max_iterations"]
    if isinstance(iters, int) and not isinstance(iters, bool) and iters > MAX_ITERATIONS:
        raise _err(src, f"key 'max_iterations' = {iters} is more than the budget of {MAX_ITERATIONS}")
    obs = data.get("obstacles")
    if isinstance(obs, list) and len(obs) > MAX_OBSTACLES:
        raise _err(src, f"key 'obstacles' has {len(obs)} entries, more than the budget of {MAX_OBSTACLES}")
    m = data["m"]
    if m not in (1, 2) or isinstance(m, bool):
        raise _err(src, f"key 'm' must be 1 or 2, got {m!r}")
    ns = data["n"] if isinstance(data["n"], list) else [data["n"]]
    if not ns:
        raise _err(src, "key 'n' must be a positive number or a list of them")
    n_values = tuple(number(v, "n", f"scenario {src}", positive=True) for v in ns)
    pots = data.get("potentials", ["classic", "new"])
    if not isinstance(pots, list) or not pots or any(p not in ("classic", "new") for p in pots):
        raise _err(src, "key 'potentials' must be a list of \"classic\" and/or \"new\"")
    iters = data["max_iterations"]
    if isinstance(iters, bool) or not isinstance(iters, int) or iters <= 0:
        raise _err(src, f"key 'max_iterations' must be a positive integer, got {iters!r}")
    window = data.get("window", 200)
    if isinstance(window, bool) or not isinstance(window, int) or window <= 1:
        raise _err(src, f"key 'window' must be an integer > 1, got {window!r}")
    sc = PlanScenario(
        name=str(data["name"]), start=_point(data["start"], "start", src), goal=_point(data["goal"], "goal", src),
        obstacles=_obstacles(data.get("obstacles"), src), xi=number(data["xi"], "xi", f"scenario {src}", positive=True),
        eta=number(data["eta"], "eta", f"scenario {src}", positive=True),
        rho0=number(data["rho0"], "rho0", f"scenario {src}", positive=True),
        m=int(m), n=n_values, potentials=tuple(pots), step=number(data["step"], "step", f"scenario {src}", positive=True),
        tolerance=number(data["tolerance"], "tolerance", f"scenario {src}", positive=True), max_iterations=iters, window=window,
        source=src,
    )
    distance = math.hypot(sc.goal[0] - sc.start[0], sc.goal[1] - sc.start[1])
    if 0 < distance <= sc.tolerance:  # (a start at the goal is refused below, as such)
        raise _err(src, f"key 'tolerance' = {sc.tolerance:g} m is not below the start's distance to the goal "
                        f"({distance:.4g} m): the start would count as reached, with no path")
    if 0 < distance < sc.step:
        raise _err(src, f"key 'step' = {sc.step:g} m is longer than the start's distance to the goal ({distance:.4g} m): "
                        "the descent would jump past the goal and the obstacles; take a small fraction of it")
    work = iters * (len(obs) + 1 if isinstance(obs, list) else 1) * len(sc.runs())
    if work > MAX_WORK:
        raise _err(src, f"key 'max_iterations' = {iters} with {len(obs or [])} obstacles and {len(sc.runs())} runs is "
                        f"{work:.3g} distance evaluations, more than the budget of {MAX_WORK:.3g}")
    if np.array_equal(sc.start, sc.goal):
        raise _err(src, f"key 'goal' {sc.goal.tolist()} is the start: there is nothing to plan")
    for label, p in (("start", sc.start), ("goal", sc.goal)):
        c = sc.obstacles.clearance(p)
        if c <= 0:
            raise _err(src, f"key '{label}' {p.tolist()} is inside or on an obstacle (clearance {c:.3g} m)")
    if "track" in data:
        sc.track = _track(data["track"], src, sc)
    return sc


def _missing_track_scenario(src):
    raise _err(src, "key 'track.scenario' must name the scenario whose robot, gains and initial estimates track the plan")


def _track(t, src, sc) -> dict:
    if not isinstance(t, dict):
        raise _err(src, "[track] must be a table")
    for k in t:
        if k not in TRACK_KEYS:
            raise _err(src, f"unknown key 'track.{k}'{suggest(k, TRACK_KEYS)}")
    out = {
        "scenario": t["scenario"] if isinstance(t.get("scenario"), str) else _missing_track_scenario(src),
        "v_max": number(t.get("v_max", 0.4), "track.v_max", f"scenario {src}", positive=True),
        "a_max": number(t.get("a_max", 0.2), "track.a_max", f"scenario {src}", positive=True),
        "a_lat_max": number(t.get("a_lat_max", 0.3), "track.a_lat_max", f"scenario {src}", positive=True),
        "potential": t.get("potential", "new"),
        "n": number(t.get("n", sc.n[-1]), "track.n", f"scenario {src}", positive=True),
        "goal_tolerance": number(t.get("goal_tolerance", 0.1), "track.goal_tolerance", f"scenario {src}", positive=True),
        "smoothing": number(t.get("smoothing", 0.03), "track.smoothing", f"scenario {src}", positive=True),
    }
    if out["potential"] not in ("classic", "new"):
        raise _err(src, "key 'track.potential' must be \"classic\" or \"new\"")
    return out


def load_plan_scenario(scenario) -> PlanScenario:
    """A PlanScenario from a shipped name, a TOML path or a PlanScenario (returned as is)."""
    if isinstance(scenario, PlanScenario):
        return scenario
    data, path = read_toml(scenario)
    return from_dict(data, src=path.name)


def is_plan_scenario(scenario) -> bool:
    """Whether ``scenario`` is a planning scenario (``kind = "plan"``) rather than a simulation one."""
    if isinstance(scenario, PlanScenario):
        return True
    try:
        data, _ = read_toml(scenario)
    except ScenarioError:
        return False
    return data.get("kind") == "plan"


def run_plans(sc: PlanScenario, backend: str = "python") -> list[PlanResult]:
    """Plan with every (potential, n) of the scenario; one PlanResult per run, in the scenario's order."""
    results = []
    for label, kind, n in sc.runs():
        pf = sc.field(kind, n, backend)
        res = plan(pf, sc.start, step=sc.step, tolerance=sc.tolerance, max_iterations=sc.max_iterations,
                   window=sc.window, label=label)
        res.info.update({"kind": kind, "n": n if kind == "new" else None})
        results.append(res)
    return results
