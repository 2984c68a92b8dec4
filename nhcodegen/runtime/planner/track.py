"""Plan, then track: the planned path becomes the reference of a tracking controller, which drives its
robot (with the true parameters, gains and initial estimates of a base scenario) along it. Any robot
whose controller declares a reference robot with unicycle kinematics in a planar pose (REF_UNICYCLE)
can track a plan; the robot and the reference robot start on the path's first point, heading along it."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from nhcodegen.errors import ScenarioError
from nhcodegen.runtime.planner.plan_scenario import PlanScenario, run_plans
from nhcodegen.runtime.planner.planner import PlanResult
from nhcodegen.runtime.simulation.path_reference import PathReference
from nhcodegen.runtime.simulation.scenario_schema import load_scenario
from nhcodegen.runtime.simulation.simulate import DEFAULT_SAMPLE, SimulationResult, simulate

SETTLE = 10.0  # s of simulation after the reference has stopped at the goal


@dataclass
class PlanTrackResult:
    plans: list[PlanResult]
    tracked_plan: PlanResult
    reference: PathReference
    simulation: SimulationResult
    final_distance_to_goal: float
    goal_tolerance: float

    def metrics(self) -> dict:
        """The plans' summaries, the tracked plan, the reference's summary and the tracking metrics, as a dict."""
        return {
            "plans": [p.summary() for p in self.plans],
            "tracked_plan": self.tracked_plan.label,
            "reference": self.reference.summary(),
            "tracking": self.simulation.metrics,
            "final_distance_to_goal": self.final_distance_to_goal,
            "goal_tolerance": self.goal_tolerance,
            "within_tolerance": self.final_distance_to_goal <= self.goal_tolerance,
        }


def plan_and_track(sc: PlanScenario, backend: str = "c", sample: float = DEFAULT_SAMPLE) -> PlanTrackResult:
    """Plan (run_plans), turn the chosen path into a time-parameterized reference and simulate the [track]
    scenario's controller on it; returns a PlanTrackResult."""
    if sc.track is None:
        raise ScenarioError(f"scenario {sc.source}: no [track] section, nothing to track (use `nhcodegen plan`)")
    tr = sc.track
    plans = run_plans(sc, backend)
    want = [p for p in plans if p.info["kind"] == tr["potential"] and (tr["potential"] == "classic" or p.info["n"] == tr["n"])]
    if not want:
        kinds = sorted({p.info["kind"] for p in plans})
        if tr["potential"] not in kinds:
            raise ScenarioError(f"scenario {sc.source}: key 'track.potential' = {tr['potential']!r} is not among the "
                                f"planned potentials ({', '.join(kinds)}: key 'potentials')")
        raise ScenarioError(f"scenario {sc.source}: key 'track.n' ({tr['n']:g}) is not among the planned n")
    chosen = want[0]
    if chosen.outcome != "reached":
        raise ScenarioError(f"scenario {sc.source}: the path of '{chosen.label}' did not reach the goal "
                            f"({chosen.outcome}); nothing to track")
    ref = PathReference(chosen.path, tr["v_max"], tr["a_max"], tr["a_lat_max"], smoothing=tr["smoothing"])
    base = load_scenario(tr["scenario"])
    mod = base.module()
    if not base.closed_loop or not getattr(mod, "REF_UNICYCLE", False) or not mod.POSE_NAMES:
        raise ScenarioError(f"scenario {sc.source}: key 'track.scenario': '{base.module_name}' cannot track a path: it "
                            "needs a controller whose reference robot is a unicycle in a declared pose, and a robot pose")
    ref.names = tuple(mod.REF_NAMES[:2])
    start = dict(zip(("x", "y", "heading"), (float(v) for v in ref.pose(0.0)[0]), strict=True))
    initial = dict(base.initial)
    for names in (mod.POSE_NAMES, mod.REF_POSE_NAMES):
        initial.update(zip(names, start.values(), strict=True))
    if base.control is not None:  # a sampled-data tracking scenario: a whole number of its control periods
        t_end = math.ceil((ref.duration + SETTLE) * base.control.rate - 1e-9) / base.control.rate
    else:
        t_end = math.ceil((ref.duration + SETTLE) / sample) * sample
    # one metric segment over the whole run: the tracking scenario's own segments belong to its reference
    tsc = base.with_(name=f"{sc.name}_track", reference=ref, initial=initial, t_end=t_end,
                     metrics={"segments": (), "labels": ()}, figures={"shade": ()})
    res = simulate(tsc, backend=backend, sample=sample)
    px, py = mod.POSE_NAMES[:2]
    final = float(np.hypot(res.state(px)[-1] - sc.goal[0], res.state(py)[-1] - sc.goal[1]))
    return PlanTrackResult(plans, chosen, ref, res, final, tr["goal_tolerance"])
