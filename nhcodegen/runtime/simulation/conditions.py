"""What a controller asks of its reference, checked on every closed-loop run.

The generated module declares two sets of rules on the reference inputs u_r and their derivatives
(``KinematicController(requires=..., converges_if=...)``; rules as for domains, plus "zero"):

- REFERENCE_REQUIRES: where the controller's claim V1_dot <= 0 holds (e.g. v_r >= 0 for a forward-only
  design). A run whose reference leaves it anywhere on its output samples is refused before it starts.
- REFERENCE_CONVERGES_IF: what the convergence result asks of the reference eventually (e.g. w_r -> 0
  for the paper's Theorem IV.1). It is checked on the samples of the last quarter of the horizon; where
  it fails the run gets a note (metrics.json and the command's summary), not an error: the loop stays
  stable, but the errors need not vanish.

Values within ``TOL`` of a bound count as on it (a reference that stops, v_r = 0.25 (1 + cos(pi t / 5))
at t = 25 s, evaluates to about -1e-17).
"""

from __future__ import annotations

import numpy as np

from nhcodegen.domains import describe
from nhcodegen.errors import ScenarioError

TOL = 1e-9
EVENTUALLY = 0.75  # "eventually" is the last quarter of the horizon


def satisfied(values: np.ndarray, rule: str) -> np.ndarray:
    """Whether each value satisfies ``rule`` ("positive", "nonnegative", "nonzero", "zero", "[lo, hi]"), within TOL."""
    v = np.asarray(values, dtype=float)
    if rule.startswith("["):
        lo, hi = (float(x) for x in rule.strip("[]").split(","))
        return (v >= lo - TOL) & (v <= hi + TOL)
    return {"positive": v > TOL, "nonnegative": v >= -TOL, "nonzero": np.abs(v) > TOL, "zero": np.abs(v) <= TOL}[rule]


def _columns(model, reference, t: np.ndarray, names) -> dict[str, np.ndarray]:
    R = np.asarray(reference(t), dtype=float).reshape(t.size, -1)
    index = {n: i for i, n in enumerate(model.REF_NAMES)}
    return {n: R[:, index[n]] for n in names}


def check_requires(model, reference, t: np.ndarray, where: str) -> None:
    """Refuse a reference that leaves REFERENCE_REQUIRES at any of the times ``t``, naming the input,
    the time and the value."""
    rules = dict(getattr(model, "REFERENCE_REQUIRES", {}))
    if not rules:
        return
    for name, col in _columns(model, reference, t, rules).items():
        bad = ~satisfied(col, rules[name])
        if bad.any():
            k = int(np.flatnonzero(bad)[0])
            raise ScenarioError(
                f"{where}: controller '{model.CONTROLLER}' requires {name} {describe(rules[name])} (its Lyapunov "
                f"claim V1_dot <= 0 holds only there), but the reference has {name} = {col[k]:.6g} at t = {t[k]:g} s")


def convergence_notes(model, t: np.ndarray, R: np.ndarray, names) -> list[str]:
    """One note per REFERENCE_CONVERGES_IF rule that the samples ``R`` (columns ``names``) break in the
    last quarter of the run, with the first time and value where they do."""
    rules = dict(getattr(model, "REFERENCE_CONVERGES_IF", {}))
    if not rules or t.size == 0:
        return []
    tail = t >= EVENTUALLY * t[-1]
    notes = []
    for name, rule in rules.items():
        col = R[tail, list(names).index(name)]
        bad = ~satisfied(col, rule)
        if bad.any():
            k = int(np.flatnonzero(bad)[0])
            notes.append(f"controller '{model.CONTROLLER}' makes the errors converge when, eventually, {name} is "
                         f"{describe(rule)}; the reference has {name} = {col[k]:.4g} at t = {t[tail][k]:g} s (in the "
                         "last quarter of the run), so the errors need not vanish")
    return notes
