"""Metrics of a run: final errors, RMS and max |e| by segment, estimates beside their true values,
the largest increase of V2 between samples (eq. 18), and the bound of eq. (51) on a2_hat."""

from __future__ import annotations

import math

import numpy as np

SPLIT = 25.0  # s: the straight segment ends, the S-curve begins (Section IV-D)


def _segment(t, e, lo, hi, closed=False):
    sel = (t >= lo) & ((t <= hi) if closed else (t < hi))
    if not sel.any():
        return None
    seg = e[sel]
    return {
        "rms": {f"e{i + 1}": float(np.sqrt(np.mean(seg[:, i] ** 2))) for i in range(seg.shape[1])},
        "max_abs": {f"e{i + 1}": float(np.max(np.abs(seg[:, i]))) for i in range(seg.shape[1])},
    }


def true_estimates(model, params) -> dict[str, float]:
    """The values the estimates converge to in the ideal case: a, theta and p of the true robot."""
    phys = params[: len(model.PHYSICAL_NAMES)]
    out = {}
    for fn, names in (("a_true", model.A_NAMES), ("theta_true", model.THETA_NAMES), ("p_true", model.P_NAMES)):
        vals = np.asarray(getattr(model, fn)(phys)).ravel()
        hats = names if fn == "a_true" else tuple(f"{n}_hat" for n in names)
        out.update({h: float(v) for h, v in zip(hats, vals, strict=True)})
    return out


def compute_metrics(res, model) -> dict:
    t, e = res.t, res.e
    t_end = float(t[-1])
    truth = true_estimates(model, res.params)
    final = res.states[-1]
    est = {n: {"final": float(final[res.state_names.index(n)]), "true": truth[n]} for n in truth}
    segments = {}
    first = _segment(t, e, 0.0, min(SPLIT, t_end))
    if first:
        segments[f"[0, {SPLIT:g})"] = first
    if t_end > SPLIT:
        segments[f"[{SPLIT:g}, {t_end:g}]"] = _segment(t, e, SPLIT, t_end, closed=True)
    V2 = res.V2
    dV2 = np.diff(V2)
    m = {
        "scenario": res.scenario.name,
        "backend": res.backend,
        "method": res.method,
        "adaptation": bool(res.scenario.adaptation),
        "t_end": t_end,
        "dt": float(res.scenario.dt) if res.method == "rk4" else None,
        "samples": int(t.size),
        "final": {f"e{i + 1}": float(e[-1, i]) for i in range(e.shape[1])},
        "initial": {f"e{i + 1}": float(e[0, i]) for i in range(e.shape[1])},
        "segments": segments,
        "estimates": est,
        "V2": {
            "initial": float(V2[0]),
            "final": float(V2[-1]),
            "max_increase_between_samples": float(dV2.max()) if dV2.size else 0.0,
        },
        "wall_time_s": float(res.wall_time),
    }
    names = res.state_names
    gains = dict(zip(model.PARAM_NAMES, res.params, strict=True))
    if "a2_hat" in names and "delta" in gains:
        a2 = res.states[:, names.index("a2_hat")]
        delta = float(gains["delta"])
        bound = (2 - math.sqrt(2)) / 2 * delta
        inactive = (a2[:-1] > delta) & (a2[1:] > delta)
        m["a2_hat"] = {"min": float(a2.min()), "bound_eq51": bound, "holds": bool(a2.min() >= bound),
                       "delta": delta, "projection_active_samples": int((a2 <= delta).sum())}
        m["V2"]["max_increase_projection_inactive"] = float(dV2[inactive].max()) if inactive.any() else None
    return m
