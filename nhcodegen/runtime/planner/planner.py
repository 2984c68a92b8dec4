"""Descent along the total force of a potential field, with explicit outcomes instead of hanging.

Each iteration moves a bounded step along F / |F| (never farther than the goal), shrinking the step
when the force reverses direction and growing it back while the direction holds, and never into an
obstacle (a step that would enter a circle, cross a wall or touch a surface is halved until it does
not). Outcomes:

- ``reached``: within ``tolerance`` of the goal;
- ``stalled``: no progress towards the goal for ``window`` steps while staying within a few steps of
  one point (a local minimum or a spurious equilibrium); ``stalled_at`` is that point;
- ``oscillating``: no progress for ``window`` steps while still moving over a wider region;
- ``max_iterations``: none of the above within the iteration limit, the distance still improving
  in its last steps. At the limit a run that has made no progress for min(window, limit / 2) steps
  (at least 10), as one whose limit is shorter than ``window`` can be, is ``stalled`` or
  ``oscillating`` by the same spread rule, over those steps.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field

import numpy as np

from nhcodegen.runtime.planner.field import PotentialField


@dataclass
class PlanResult:
    outcome: str
    path: np.ndarray
    final_distance: float
    iterations: int
    force_evaluations: int
    min_clearance: float
    wall_time: float
    stalled_at: list[float] | None = None
    label: str = ""
    info: dict = field(default_factory=dict)

    def summary(self) -> dict:
        """The run as a JSON-ready dict: label, outcome, final distance to the goal, iterations, force
        evaluations, smallest clearance, where it stalled, wall time."""
        return {
            "label": self.label,
            "outcome": self.outcome,
            "final_distance": self.final_distance,
            "iterations": self.iterations,
            "force_evaluations": self.force_evaluations,
            "min_clearance": self.min_clearance,
            "stalled_at": self.stalled_at,
            "wall_time_s": self.wall_time,
            **self.info,
        }


def plan(pf: PotentialField, start, *, step: float, tolerance: float, max_iterations: int,
         window: int = 200, label: str = "") -> PlanResult:
    """Descend the total force of ``pf`` from ``start`` with steps of at most ``step`` m until the goal is
    within ``tolerance`` (``reached``), the distance stops improving for ``window`` iterations
    (``stalled`` or ``oscillating``), or ``max_iterations`` pass. Steps never enter an obstacle.
    Returns a PlanResult with the path and the outcome."""
    t0 = time.perf_counter()
    evals0 = pf.evaluations
    q = np.asarray(start, dtype=float).copy()
    goal = pf.goal
    path = [q.copy()]
    h = step
    prev_dir = None
    best = float(np.linalg.norm(q - goal))
    best_at = 0
    outcome, stalled_at = "max_iterations", None
    min_step = tolerance * 1e-3
    for k in range(1, max_iterations + 1):
        d = float(np.linalg.norm(q - goal))
        if d <= tolerance:
            outcome = "reached"
            break
        F = pf.force(q)
        nF = float(np.linalg.norm(F))
        if not np.isfinite(nF) or nF == 0.0:
            outcome, stalled_at = "stalled", q.tolist()
            break
        direction = F / nF
        if prev_dir is not None:
            h = h * 0.5 if direction @ prev_dir < 0 else min(step, h * 1.2)
        h = max(h, min_step)
        dq = min(h, d) * direction
        for _ in range(60):
            if pf.obstacles.move_is_safe(q, q + dq):
                break
            dq = dq / 2
        else:
            outcome, stalled_at = "stalled", q.tolist()
            break
        q = q + dq
        path.append(q.copy())
        prev_dir = direction
        d_new = float(np.linalg.norm(q - goal))
        if d_new <= tolerance:  # also when this was the last allowed step
            outcome = "reached"
            break
        if d_new < best - 1e-3 * tolerance:
            best, best_at = d_new, k
        elif k - best_at >= window:
            outcome, stalled_at = _no_progress(path[-window:], step)
            break
    else:  # the limit: a run that stopped improving long enough before it is classed as above
        stale = max_iterations - best_at
        if stale >= max(10, min(window, max_iterations // 2)):
            outcome, stalled_at = _no_progress(path[-stale:], step)
    P = np.array(path)
    clear = min(pf.obstacles.clearance(p) for p in P) if len(P) else np.inf
    return PlanResult(
        outcome=outcome, path=P, final_distance=float(np.linalg.norm(P[-1] - goal)), iterations=len(P) - 1,
        force_evaluations=pf.evaluations - evals0, min_clearance=float(clear), wall_time=time.perf_counter() - t0,
        stalled_at=stalled_at, label=label,
    )


def _no_progress(recent: list[np.ndarray], step: float) -> tuple[str, list[float] | None]:
    """A run that made no progress over the points ``recent``: ``stalled`` at their mean when they stay
    within 3 steps of it, else ``oscillating``."""
    pts = np.array(recent)
    spread = float(np.max(np.linalg.norm(pts - pts.mean(axis=0), axis=1)))
    if spread <= 3 * step:
        return "stalled", pts.mean(axis=0).tolist()
    return "oscillating", None
