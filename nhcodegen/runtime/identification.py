"""Identification: the parameters p of eq. (8) from a logged run, by least squares (`nhcodegen identify`).

The log has a column ``t``, the module's PLANT_STATE_NAMES (q, then nu) and its TAU_NAMES, the torque
held from its sample to the next (zero-order hold). Between samples k and k+1 the reduced dynamics
M_bar nu_dot + V_bar nu + G_bar = Y p + Y0 = B_bar tau (eqs. 5, 8) are taken at the midpoint:

    nu_dot ~ (nu[k+1] - nu[k]) / dt,  q_dot ~ (q[k+1] - q[k]) / dt,  (q, nu) ~ their averages,
    tau = tau[k],

which is exact to O(dt^2) for a noise-free log and needs no filter. A log of a continuous torque
sampled at t[k] (``--torque sampled``, e.g. the trajectory.csv of ``nhcodegen simulate``) takes the
interval's mean (tau[k] + tau[k+1]) / 2 instead, again O(dt^2). Measured logs (encoder angles, rates
by differences) are noisy, and the differences amplify the noise: ``--cutoff HZ`` first passes q, nu
and tau through the same zero-phase low-pass (a 4th-order Butterworth run forwards and backwards,
scipy.signal.filtfilt), so that noise above HZ does not dominate; the torque is filtered like the
states, so that both sides of the equation see the same filter.

The stacked rows Y p = B_bar tau - Y0 are solved by least squares. Written to DIR/identified.json:
``{"p": {"p1": {"value", "std"}, ...}, "rank", "condition_number", "samples", "cutoff_hz"}`` (strict JSON:
the value and std of an entry the log leaves undetermined, below full rank, are null, and so is a
condition number that is not finite), std from the residual variance times diag((A^T A)^-1), the
pseudo-inverse below full rank (an entry the log does determine then keeps its value and std). The
condition number is that of A with its columns scaled
to unit norm; above CONDITION_LIMIT (or below full rank) the log does not excite every entry, and a
one-line warning names the entries that cannot be told apart (the largest components of the weakest
right singular vector). DIR/identified.png plots measured against predicted B_bar tau.
"""

from __future__ import annotations

import csv
from pathlib import Path

import numpy as np

from nhcodegen.errors import NhcodegenError

#: a condition number (columns scaled to unit norm) above which entries of p are reported as not told apart
CONDITION_LIMIT = 1e4


def read_log(path: Path, names: list[str]) -> dict[str, np.ndarray]:
    """The columns ``t`` and ``names`` of a CSV log as float arrays; one-line errors for what is missing."""
    try:
        with path.open(newline="") as fh:
            rows = list(csv.reader(fh))
    except OSError as exc:
        raise NhcodegenError(f"log {path}: cannot read ({exc.strerror})") from None
    if len(rows) < 4:
        raise NhcodegenError(f"log {path}: needs a header and at least 3 samples")
    head = [h.strip() for h in rows[0]]
    missing = [n for n in ["t", *names] if n not in head]
    if missing:
        raise NhcodegenError(f"log {path}: missing column(s) {', '.join(missing)} (needs t, {', '.join(names)})")
    twice = [n for n in ["t", *names] if head.count(n) > 1]
    if twice:
        raise NhcodegenError(f"log {path}: column '{twice[0]}' appears {head.count(twice[0])} times; which one is meant?")
    out = {}
    for n in ["t", *names]:
        j = head.index(n)
        try:
            col = np.array([float(r[j]) for r in rows[1:]])
        except (ValueError, IndexError):
            raise NhcodegenError(f"log {path}: column '{n}' has an entry that is not a number") from None
        if not np.all(np.isfinite(col)):
            raise NhcodegenError(f"log {path}: column '{n}' has a non-finite entry (row {int(np.argmin(np.isfinite(col))) + 2})")
        out[n] = col
    dt = np.diff(out["t"])
    if np.any(dt <= 0):
        raise NhcodegenError(f"log {path}: t must increase (row {int(np.argmax(dt <= 0)) + 3})")
    return out


def lowpass(x: np.ndarray, t: np.ndarray, cutoff: float) -> np.ndarray:
    """Zero-phase 4th-order Butterworth low-pass along axis 0 (filtfilt) at ``cutoff`` Hz. The filter
    assumes equal steps: a log whose steps differ (beyond the rounding of its written times) is refused,
    naming the first uneven row, rather than filtered as if it were uniform."""
    from scipy.signal import butter, filtfilt

    steps = np.diff(t)
    h = float(np.median(steps))
    uneven = np.flatnonzero(np.abs(steps - h) > 1e-6 * h)
    if uneven.size:
        k = int(uneven[0])
        raise NhcodegenError(f"--cutoff needs a log sampled at equal steps: the step before row {k + 3} is "
                             f"{steps[k]:g} s, against the log's {h:g} s (resample the log, or leave --cutoff out)")
    fs = 1.0 / h
    if not 0 < cutoff < fs / 2:
        raise NhcodegenError(f"--cutoff must lie in (0, {fs / 2:g}) Hz, the Nyquist frequency of the log")
    b, a = butter(4, cutoff / (fs / 2))
    return filtfilt(b, a, x, axis=0)


TORQUE_KINDS = ("held", "sampled")


def regression_rows(model, log: dict, cutoff: float | None = None, torque: str = "held"):
    """A (rows, len(p)) and b (rows,) with A p = b: Y at the interval midpoints and B_bar tau - Y0;
    ``torque``: "held" (tau[k] acts over the interval) or "sampled" (samples of a continuous torque, such
    as the trajectory.csv of `nhcodegen simulate`: the interval's mean (tau[k] + tau[k+1]) / 2)."""
    if torque not in TORQUE_KINDS:
        raise NhcodegenError(f"--torque must be one of {', '.join(TORQUE_KINDS)}, got {torque!r}")
    q_names, nu_names, tau_names = list(model.Q_NAMES), list(model.NU_NAMES), list(model.TAU_NAMES)
    t = log["t"]
    q = np.column_stack([log[n] for n in q_names])
    nu = np.column_stack([log[n] for n in nu_names])
    tau = np.column_stack([log[n] for n in tau_names])
    if cutoff is not None:
        q, nu, tau = (lowpass(x, t, cutoff) for x in (q, nu, tau))
    dt = np.diff(t)[:, None]
    q_mid, nu_mid = (q[1:] + q[:-1]) / 2, (nu[1:] + nu[:-1]) / 2
    q_dot, nu_dot = np.diff(q, axis=0) / dt, np.diff(nu, axis=0) / dt
    phys_defaults = dict(model.PHYSICAL_DEFAULTS)
    design_defaults = dict(getattr(model, "DESIGN_DEFAULTS", {}))
    design = np.array([phys_defaults.get(n, design_defaults.get(n, 0.0)) for n in model.DESIGN_NAMES])
    physical = np.array([phys_defaults[n] for n in model.PHYSICAL_NAMES])
    N = len(dt)
    D = np.broadcast_to(design, (N, len(design)))
    P = np.broadcast_to(physical, (N, len(physical)))
    Y = np.asarray(model.regressor(q_mid, q_dot, nu_mid, nu_dot, D)).reshape(N, len(nu_names), -1)
    B = np.asarray(model.B_bar(q_mid, P)).reshape(N, len(nu_names), len(tau_names))
    tau_k = tau[:-1] if torque == "held" else (tau[:-1] + tau[1:]) / 2
    rhs = np.einsum("nij,nj->ni", B, tau_k)
    if hasattr(model, "feedforward"):  # known dynamics Y0 (only modules that have them)
        rhs = rhs - np.asarray(model.feedforward(q_mid, q_dot, nu_mid, nu_dot, D)).reshape(N, len(nu_names))
    return Y.reshape(N * len(nu_names), -1), rhs.reshape(-1), N


def identify(model, log: dict, cutoff: float | None = None, torque: str = "held") -> dict:
    """Least squares for p (module doc); returns the identified.json object plus 'warning' (or None)
    and the fit (measured, predicted) for the figure."""
    A, b, N = regression_rows(model, log, cutoff, torque)
    names = list(model.P_NAMES)
    if not names:
        raise NhcodegenError(f"{model.ROBOT_NAME}: p is empty (every parameter is known); nothing to identify")
    norms = np.linalg.norm(A, axis=0)
    silent = norms <= 1e-8 * (norms.max() if norms.size else 1.0)  # columns the log does not excite at all
    scale = np.where(silent, 1.0, norms)
    As = A / scale
    n = len(names)
    # zero rows up to len(p) (they change neither the singular values nor the row space), so that Vt is
    # square and its rows past the rank span every direction the log does not see, also for a short log
    padded = As if As.shape[0] >= n else np.vstack([As, np.zeros((n - As.shape[0], n))])
    _U, s, Vt = np.linalg.svd(padded, full_matrices=False)
    tol = s[0] * max(As.shape) * np.finfo(float).eps if s.size and s[0] > 0 else 0.0
    rank = int(np.sum(s > tol))
    cond = float(s[0] / s[-1]) if s[-1] > tol else float("inf")
    x, *_ = np.linalg.lstsq(As, b, rcond=None)
    p = x / scale
    resid = b - A @ p
    dof = max(A.shape[0] - rank, 1)
    sigma2 = float(resid @ resid) / dof
    # the entries the log leaves undetermined: those with a component along a direction it does not
    # see at all (a singular value at the rank tolerance); every other entry has one value over all
    # least-squares solutions (its basis vector is in A's row space), and its std from the pseudo-inverse
    undetermined: set[int] = {int(j) for j in np.flatnonzero(silent)}
    if rank < n:
        undetermined |= {int(j) for j in np.flatnonzero(np.abs(Vt[rank:]).max(axis=0) > 1e-8)}
    # (A^T A)^+ from the same SVD and the same rank as the solution (at full rank (A^T A)^-1, without
    # squaring the condition number)
    Vr = Vt[:rank]
    cov = sigma2 * (Vr.T / s[:rank] ** 2) @ Vr / np.outer(scale, scale)
    std = np.sqrt(np.maximum(np.diag(cov), 0.0))
    std[sorted(undetermined)] = float("inf")
    warning = None
    if rank < n or cond > CONDITION_LIMIT:
        weak = set(undetermined)
        for sk, v in zip(s, Vt, strict=True):  # every direction weaker than the limit allows
            if sk <= s[0] / CONDITION_LIMIT:
                a = np.abs(v)
                weak |= {j for j in range(n) if a[j] > 0.2 * a.max()}
        what = f"rank {rank} of {n}" if rank < n else f"condition number {cond:.3g} > {CONDITION_LIMIT:g}"
        warning = (f"{model.ROBOT_NAME}: the log does not excite every entry of p ({what}): "
                   f"{', '.join(names[j] for j in sorted(weak))} cannot be told apart")
    out = {
        # strict JSON: an entry the log leaves undetermined has null for its value and its std, and a
        # condition number that is not finite is null
        "p": {n: {"value": None if j in undetermined else float(v), "std": float(e) if np.isfinite(e) else None}
              for j, (n, v, e) in enumerate(zip(names, p, std, strict=True))},
        "rank": rank,
        "condition_number": cond if np.isfinite(cond) else None,
        "samples": int(N),
        "cutoff_hz": cutoff,
        "torque": torque,
        "robot": model.ROBOT_NAME,
    }
    return {"result": out, "warning": warning, "measured": b.reshape(N, -1), "predicted": (A @ p).reshape(N, -1),
            "t": log["t"][:-1] + np.diff(log["t"]) / 2}
