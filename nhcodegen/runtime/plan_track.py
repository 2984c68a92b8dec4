"""Plan, then track: the planned path becomes the reference of the adaptive tracking controller,
which drives the dynamic two-wheeled robot (with the unknown parameters of a base scenario) along it."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from nhcodegen.errors import ScenarioError
from nhcodegen.runtime.path_reference import PathReference
from nhcodegen.runtime.plan_scenario import PlanScenario, run_plans
from nhcodegen.runtime.planner import PlanResult
from nhcodegen.runtime.scenario import load_scenario
from nhcodegen.runtime.simulate import SimulationResult, simulate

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
        return {
            "plans": [p.summary() for p in self.plans],
            "tracked_plan": self.tracked_plan.label,
            "reference": self.reference.summary(),
            "tracking": self.simulation.metrics,
            "final_distance_to_goal": self.final_distance_to_goal,
            "goal_tolerance": self.goal_tolerance,
            "within_tolerance": self.final_distance_to_goal <= self.goal_tolerance,
        }


def plan_and_track(sc: PlanScenario, backend: str = "c", sample: float = 0.01) -> PlanTrackResult:
    if sc.track is None:
        raise ScenarioError(f"scenario {sc.source}: no [track] section, nothing to track (use `nhcodegen plan`)")
    tr = sc.track
    plans = run_plans(sc, backend)
    want = [p for p in plans if p.info["kind"] == tr["potential"] and (tr["potential"] == "classic" or p.info["n"] == tr["n"])]
    if not want:
        raise ScenarioError(f"scenario {sc.source}: key 'track.n' ({tr['n']:g}) is not among the planned n")
    chosen = want[0]
    if chosen.outcome != "reached":
        raise ScenarioError(f"scenario {sc.source}: the path of '{chosen.label}' did not reach the goal "
                            f"({chosen.outcome}); nothing to track")
    ref = PathReference(chosen.path, tr["v_max"], tr["a_max"], tr["a_lat_max"], smoothing=tr["smoothing"])
    base = load_scenario(tr["scenario"])
    x0, y0, phi0 = ref.pose(0.0)[0]
    initial = {**base.initial, "x": x0, "y": y0, "phi": phi0, "x_r": x0, "y_r": y0, "phi_r": phi0,
               "nu1": 0.0, "nu2": 0.0, "theta_r": 0.0, "theta_l": 0.0}
    t_end = math.ceil((ref.duration + SETTLE) / sample) * sample
    tsc = base.with_(name=f"{sc.name}_track", reference=ref, initial=initial, t_end=t_end)
    res = simulate(tsc, backend=backend, sample=sample)
    final = float(np.hypot(res.state("x")[-1] - sc.goal[0], res.state("y")[-1] - sc.goal[1]))
    return PlanTrackResult(plans, chosen, ref, res, final, tr["goal_tolerance"])
