"""What a controller asks of its reference, checked on every closed-loop run.

The generated module declares two sets of rules on the reference inputs u_r and their derivatives
(``KinematicController(requires=..., converges_if=...)``; rules as for domains, plus "zero"):

- REFERENCE_REQUIRES: where the controller's claim V1_dot <= 0 holds (e.g. v_r >= 0 for a forward-only
  design). A run whose reference leaves it at any RK4 half step is refused before it starts; values
  within ``TOL`` of a bound count as on it (a reference that stops, v_r = 0.25 (1 + cos(pi t / 5)) at
  t = 25 s, evaluates to about -1e-17).
- REFERENCE_CONVERGES_IF: what the convergence result asks of the reference eventually (e.g. w_r -> 0
  and v_r not -> 0 for the paper's Theorem IV.1). A finite run can only approximate "eventually": a
  "zero" rule asks the last sample to be within ``REL`` of the input's largest magnitude over the run
  (so a decaying w_r passes), the other rules ask it of every sample of the last quarter of the
  horizon (so a v_r that decays to zero is not "positive"). Where a rule fails the run gets a note
  (metrics.json, the command's summary, a sweep's summary), not an error: the loop stays stable, the
  errors need not vanish.
"""

from __future__ import annotations

import numpy as np

from nhcodegen.domains import describe, interval
from nhcodegen.errors import ScenarioError

TOL = 1e-9
REL = 1e-3  # converges_if: within REL x the input's largest magnitude over the run counts as zero
EVENTUALLY = 0.75  # "eventually" is the last quarter of the horizon
CHUNK = 100_000  # reference samples evaluated at a time by check_requires


def satisfied(values: np.ndarray, rule: str) -> np.ndarray:
    """Whether each value satisfies ``rule`` ("positive", "nonnegative", "nonzero", "zero", "[lo, hi]"), within TOL."""
    v = np.asarray(values, dtype=float)
    if rule.startswith("["):
        lo, hi = interval(rule)
        return (v >= lo - TOL) & (v <= hi + TOL)
    return {"positive": v > TOL, "nonnegative": v >= -TOL, "nonzero": np.abs(v) > TOL, "zero": np.abs(v) <= TOL}[rule]


def _columns(model, reference, t: np.ndarray, names) -> dict[str, np.ndarray]:
    R = np.asarray(reference(t), dtype=float).reshape(t.size, -1)
    index = {n: i for i, n in enumerate(model.REF_NAMES)}
    return {n: R[:, index[n]] for n in names}


def check_requires(model, reference, step: float, count: int, where: str) -> None:
    """Refuse a reference that leaves REFERENCE_REQUIRES at any of the times k step, 0 <= k < count
    (evaluated CHUNK at a time), naming the input, the first time outside and the value there."""
    rules = dict(getattr(model, "REFERENCE_REQUIRES", {}))
    if not rules:
        return
    for lo in range(0, count, CHUNK):
        ts = step * np.arange(lo, min(count, lo + CHUNK))
        for name, col in _columns(model, reference, ts, rules).items():
            bad = ~satisfied(col, rules[name])
            if bad.any():
                k = int(np.flatnonzero(bad)[0])
                raise ScenarioError(
                    f"{where}: controller '{model.CONTROLLER}' requires {name} {describe(rules[name])} (its Lyapunov "
                    f"claim V1_dot <= 0 holds only there), but the reference has {name} = {col[k]:.6g} at "
                    f"t = {ts[k]:g} s")


def _eventually(t: np.ndarray, col: np.ndarray, rule: str) -> tuple[bool, int, str]:
    """Whether ``col`` satisfies ``rule`` eventually (module docstring), the sample that decides, and how
    to say what was found there."""
    tol = REL * max(float(np.abs(col).max()), TOL)
    if rule == "zero":
        return abs(col[-1]) <= tol, t.size - 1, "ends with"
    tail = np.flatnonzero(t >= EVENTUALLY * t[-1])
    seg = col[tail]
    if rule in ("positive", "nonnegative"):
        i = int(np.argmin(seg))
        ok = seg[i] > tol if rule == "positive" else seg[i] >= -tol
        return bool(ok), int(tail[i]), "has its smallest value over the last quarter of the run,"
    if rule == "nonzero":
        i = int(np.argmin(np.abs(seg)))
        return bool(abs(seg[i]) > tol), int(tail[i]), "has its value nearest zero over the last quarter of the run,"
    lo, hi = interval(rule)
    off = np.maximum(np.maximum(lo - seg, seg - hi), 0.0)
    i = int(np.argmax(off))
    return bool(off[i] <= tol), int(tail[i]), "is farthest outside over the last quarter of the run,"


def convergence_notes(model, t: np.ndarray, R: np.ndarray, names) -> list[str]:
    """One note per REFERENCE_CONVERGES_IF rule that the samples ``R`` (columns ``names``, at times ``t``)
    break eventually, with the value and time that decide it."""
    rules = dict(getattr(model, "REFERENCE_CONVERGES_IF", {}))
    if not rules or t.size == 0:
        return []
    notes = []
    for name, rule in rules.items():
        col = np.asarray(R[:, list(names).index(name)], dtype=float)
        ok, k, found = _eventually(t, col, rule)
        if not ok:
            notes.append(f"controller '{model.CONTROLLER}' makes the errors converge when, eventually, {name} is "
                         f"{describe(rule)}; the reference {found} {name} = {col[k]:.4g} at t = {t[k]:g} s, so the "
                         "errors need not vanish")
    return notes


def reference_conditions(model, t: np.ndarray, R: np.ndarray, names) -> dict:
    """What metrics.json and a sweep's summary.json report: the rules, whether converges_if held and the
    notes, for the reference samples ``R`` (columns ``names``) at times ``t``; {} without rules."""
    rules = {k: dict(getattr(model, f"REFERENCE_{k.upper()}", {})) for k in ("requires", "converges_if")}
    if not any(rules.values()):
        return {}
    notes = convergence_notes(model, t, R, names)
    return {**rules, "converges_if_met": not notes, "notes": notes}
