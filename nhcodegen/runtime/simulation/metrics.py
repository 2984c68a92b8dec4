"""Metrics of a run, from what the generated module and the scenario declare: the controller's
tracking errors (ERROR_NAMES) finally and as RMS and max |.| over the scenario's segments, the
estimates beside their true values (a, theta and p of the true robot), the largest increase of V2
between samples (eq. 18), each declared projection's guaranteed bound (e.g. eq. 51), and whether the
reference meets what the controller's convergence result asks of it eventually (conditions.py). An
open-loop run reports the final state and the inputs' ranges. A module with holonomic constraints
(``Robot(holonomic=...)``) reports, open or closed loop, their drift along the run: ``holonomic_drift``,
the largest |f(q)| over the samples (``max``, at ``max_at_t``) and its ``final`` value."""

from __future__ import annotations

import numpy as np

from nhcodegen.runtime.holonomic import drift_metrics
from nhcodegen.runtime.simulation.reference_conditions import reference_conditions


def segment_table(res, signals: np.ndarray, names) -> dict[str, dict]:
    """RMS and max |.| of ``signals`` (columns ``names``) over the scenario's metric segments."""
    t = res.t  # sorted (the sample times): a segment is a slice, found by bisection (no mask, no copy)
    segs = res.scenario.segments(float(t[-1]))
    # one signal per row, so that each reduction runs along contiguous memory; the squares and the
    # magnitudes once for every segment (add.reduce / count is what np.mean computes, to the bit)
    rows = np.ascontiguousarray(np.asarray(signals, dtype=float).T)
    squares, magnitudes = rows * rows, np.abs(rows)
    out = {}
    for k, (lo, hi, label) in enumerate(segs):
        closed = k == len(segs) - 1
        i0, i1 = int(np.searchsorted(t, lo, "left")), int(np.searchsorted(t, hi, "right" if closed else "left"))
        if i1 <= i0:
            continue
        rms = np.sqrt(np.add.reduce(squares[:, i0:i1], axis=1) / (i1 - i0))
        max_abs = np.maximum.reduce(magnitudes[:, i0:i1], axis=1)
        out[label] = {"rms": dict(zip(names, rms.tolist(), strict=True)),
                      "max_abs": dict(zip(names, max_abs.tolist(), strict=True))}
    return out


def true_estimates(model, params) -> dict[str, float]:
    """The values the estimates converge to in the ideal case: a, theta and p of the true robot."""
    phys = np.asarray(params)[: len(model.PHYSICAL_NAMES)]
    out = {}
    for fn, names in (("a_true", model.A_NAMES), ("theta_true", model.THETA_NAMES), ("p_true", model.P_NAMES)):
        vals = np.asarray(getattr(model, fn)(phys)).ravel()
        hats = names if fn == "a_true" else tuple(f"{n}_hat" for n in names)
        out.update({h: float(v) for h, v in zip(hats, vals, strict=True)})
    return out


def _common(res) -> dict:
    return {
        "scenario": res.scenario.name,
        "robot": res.scenario.robot,
        "controller": getattr(res.scenario.module(), "CONTROLLER", "") or None,
        "backend": res.backend,
        "method": res.method,
        "t_end": float(res.t[-1]),
        "dt": float(res.scenario.dt) if res.method == "rk4" else None,
        "samples": int(res.t.size),
        "wall_time_s": float(res.wall_time),
    }


def _open_loop_metrics(res) -> dict:
    m = _common(res)
    m["final_state"] = {n: float(v) for n, v in zip(res.state_names, res.states[-1], strict=True)}
    m["inputs"] = {n: {"min": float(res.outputs[:, i].min()), "max": float(res.outputs[:, i].max())}
                   for i, n in enumerate(res.output_names)}
    return m


def _with_drift(m: dict, res, model) -> dict:
    """``m`` with the run's holonomic drift (holonomic.drift_metrics), where the module declares constraints."""
    drift = drift_metrics(model, res.t, res.states, res.state_names, res.params)
    if drift:
        m["holonomic_drift"] = drift
    return m


def projection_checks(model, res, dV2: np.ndarray | None = None) -> dict:
    """Each declared projection: the estimate's minimum against its guaranteed bound, the samples
    where the projection acts, and V2's largest increase where it does not act (``dV2``: V2's
    increments between samples, computed here when not given)."""
    names = getattr(model, "PROJECTION_NAMES", ())
    if not names:
        return {}
    both = dict(zip(model.PARAM_NAMES, np.asarray(res.params), strict=True))
    vals = np.asarray(model.projection_bounds(np.array([both[n] for n in model.DESIGN_NAMES]))).ravel()
    k = len(names)
    thresholds, bounds = vals[:k], vals[k:]
    dV2 = np.diff(res.V2) if dV2 is None else dV2
    out: dict = {}
    inactive_all = np.ones(dV2.size, dtype=bool)
    for i, n in enumerate(names):
        x = res.states[:, res.state_names.index(n)]
        inactive = (x[:-1] > thresholds[i]) & (x[1:] > thresholds[i])
        inactive_all &= inactive
        out[n] = {"min": float(x.min()), "bound": float(bounds[i]), "holds": bool(x.min() >= bounds[i]),
                  "threshold": float(thresholds[i]), "projection_active_samples": int((x <= thresholds[i]).sum())}
    out["V2_max_increase_projection_inactive"] = float(dV2[inactive_all].max()) if inactive_all.any() else None
    return out


def compute_metrics(res, model) -> dict:
    """The metrics of a run (see the module docstring) as a JSON-ready dict; ``model`` is the generated
    module (for the true values of the estimates and the projections' bounds)."""
    if not res.closed_loop:
        return _with_drift(_open_loop_metrics(res), res, model)
    e, names = res.e, res.error_names
    truth = true_estimates(model, res.params)
    final = res.states[-1]
    V2 = res.V2
    dV2 = np.diff(V2)
    m = _common(res)
    m.update({
        "adaptation": bool(res.scenario.adaptation),
        "errors": list(names),
        "final": {n: float(e[-1, i]) for i, n in enumerate(names)},
        "initial": {n: float(e[0, i]) for i, n in enumerate(names)},
        "segments": segment_table(res, e, names),
        "segments_past_end": [float(b) for b in res.scenario.metrics["segments"] if b >= float(res.t[-1])],
        "estimates": {n: {"final": float(final[res.state_names.index(n)]), "true": truth[n]} for n in truth},
        "V2": {
            "initial": float(V2[0]),
            "final": float(V2[-1]),
            "max_increase_between_samples": float(dV2.max()) if dV2.size else 0.0,
            "max_increase_at_t": float(res.t[int(np.argmax(dV2)) + 1]) if dV2.size else 0.0,
        },
    })
    conditions = reference_conditions(model, res.t, res.reference, res.reference_names)
    if conditions:
        m["reference_conditions"] = conditions
    proj = projection_checks(model, res, dV2)
    if proj:
        m["V2"]["max_increase_projection_inactive"] = proj.pop("V2_max_increase_projection_inactive")
        m["projections"] = proj
    return _with_drift(m, res, model)
