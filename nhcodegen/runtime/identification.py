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
``{"p": {"p1": {"value", "std"}, ...}, "rank", "condition_number", "samples", "relative_residual", "cutoff_hz"}`` (strict JSON:
the value and std of an entry the log leaves undetermined, below full rank, are null, and so is a
condition number that is not finite), std from the residual variance times diag((A^T A)^-1), the
pseudo-inverse below full rank (an entry the log does determine then keeps its value and std). The
condition number is that of A with its columns scaled
to unit norm; above CONDITION_LIMIT (or below full rank) the log does not excite every entry, and a
one-line warning names the entries that cannot be told apart (the largest components of the weakest
right singular vector). A determined fit can still be wrong where its std says nothing (noise in nu biases
least squares): one-line warnings name a relative residual above RESIDUAL_LIMIT, an entry of the opposite
sign to p at the description's parameters, a log whose q and nu disagree through q_dot = S(q) nu (eq. 4,
KINEMATICS_LIMIT; units, other runs, noise) and a step GAP_LIMIT times the median.
DIR/identified.png plots measured against predicted B_bar tau.
"""

from __future__ import annotations

import csv
from pathlib import Path

import numpy as np

from nhcodegen.errors import NhcodegenError

#: a condition number (columns scaled to unit norm) above which entries of p are reported as not told apart
CONDITION_LIMIT = 1e4
#: the fit's relative residual |b - A p| / |b| above which the identified values are reported as unreliable
RESIDUAL_LIMIT = 0.3
#: the relative disagreement of a coordinate's differences with S(q) nu above which the log is reported
KINEMATICS_LIMIT = 0.1
#: a step longer than this many times the log's median step is reported (a gap in the log)
GAP_LIMIT = 10.0


class LogData(dict):
    """The columns of a log by name, and ``lines``: the file's line of each sample (blank lines skipped)."""

    lines: np.ndarray | None = None


def _line(log, k: int) -> int:
    """The file line of sample k of ``log`` (its header line 1 and no blank lines where unknown)."""
    lines = getattr(log, "lines", None)
    return int(lines[k]) if lines is not None else k + 2


def read_log(path: Path, names: list[str]) -> dict[str, np.ndarray]:
    """The columns ``t`` and ``names`` of a CSV log as float arrays; one-line errors for what is missing,
    naming the file's line. Blank lines are skipped; a byte-order mark (as spreadsheets write) is read."""
    try:
        with path.open(newline="", encoding="utf-8-sig") as fh:
            reader = csv.reader(fh)
            rows = [(reader.line_num, r) for r in reader if any(c.strip() for c in r)]
    except OSError as exc:
        raise NhcodegenError(f"log {path}: cannot read ({exc.strerror})") from None
    except (UnicodeDecodeError, csv.Error) as exc:
        raise NhcodegenError(f"log {path}: not a CSV text file ({exc})") from None
    if len(rows) < 4:
        raise NhcodegenError(f"log {path}: needs a header and at least 3 samples")
    head = [h.strip() for h in rows[0][1]]
    missing = [n for n in ["t", *names] if n not in head]
    if missing:
        raise NhcodegenError(f"log {path}: missing column(s) {', '.join(missing)} (needs t, {', '.join(names)})")
    twice = [n for n in ["t", *names] if head.count(n) > 1]
    if twice:
        raise NhcodegenError(f"log {path}: column '{twice[0]}' appears {head.count(twice[0])} times; which one is meant?")
    line = np.array([k for k, _ in rows[1:]])
    out = {}
    for n in ["t", *names]:
        j = head.index(n)
        col = np.empty(len(rows) - 1)
        for i, (k, r) in enumerate(rows[1:]):
            try:
                col[i] = float(r[j])
            except (ValueError, IndexError):
                got = "no entry" if j >= len(r) else f"{r[j]!r}"
                raise NhcodegenError(f"log {path}: column '{n}' has an entry that is not a number (line {k}: "
                                     f"{got})") from None
        if not np.all(np.isfinite(col)):
            raise NhcodegenError(f"log {path}: column '{n}' has a non-finite entry (line {line[np.argmin(np.isfinite(col))]})")
        out[n] = col
    dt = np.diff(out["t"])
    if np.any(dt <= 0):
        raise NhcodegenError(f"log {path}: t must increase (line {line[int(np.argmax(dt <= 0)) + 1]})")
    log = LogData(out)
    log.lines = line
    return log


def lowpass(x: np.ndarray, t: np.ndarray, cutoff: float, log=None) -> np.ndarray:
    """Zero-phase 4th-order Butterworth low-pass along axis 0 (filtfilt) at ``cutoff`` Hz. The filter
    assumes equal steps: a log whose steps differ (beyond the rounding of its written times) is refused,
    naming the file line of the first uneven step (``log``'s lines), rather than filtered as if it were uniform."""
    from scipy.signal import butter, filtfilt

    steps = np.diff(t)
    h = float(np.median(steps))
    uneven = np.flatnonzero(np.abs(steps - h) > 1e-6 * h)
    if uneven.size:
        k = int(uneven[0])
        raise NhcodegenError(f"--cutoff needs a log sampled at equal steps: the step before line {_line(log, k + 1)} is "
                             f"{steps[k]:g} s, against the log's {h:g} s (resample the log, or leave --cutoff out)")
    fs = 1.0 / h
    if not 0 < cutoff < fs / 2:
        raise NhcodegenError(f"--cutoff must lie in (0, {fs / 2:g}) Hz, the Nyquist frequency of the log")
    b, a = butter(4, cutoff / (fs / 2))
    pad = 3 * max(len(a), len(b))  # filtfilt's default padding: the log must be longer
    if len(t) <= pad:
        raise NhcodegenError(f"--cutoff needs a log of at least {pad + 1} samples (the filter runs both ways over "
                             f"{pad} padded samples), the log has {len(t)}; leave --cutoff out")
    return filtfilt(b, a, x, axis=0)


TORQUE_KINDS = ("held", "sampled")


def _nominal_physical(model) -> np.ndarray:
    """The description's physical parameters (PHYSICAL_DEFAULTS), in PHYSICAL_NAMES order."""
    defaults = dict(model.PHYSICAL_DEFAULTS)
    return np.array([defaults[n] for n in model.PHYSICAL_NAMES], dtype=float)


def _coordinates(model, log: dict) -> np.ndarray:
    """q from the log, the angles (UNITS "rad") unwrapped: an encoder log kept mod 2 pi jumps by 2 pi
    where the angle wraps, and a difference across the jump is no rate."""
    units = dict(getattr(model, "UNITS", {}))
    cols = [log[n] for n in model.Q_NAMES]
    return np.column_stack([np.unwrap(c) if units.get(n) == "rad" else c for n, c in zip(model.Q_NAMES, cols, strict=True)])


def regression_rows(model, log: dict, cutoff: float | None = None, torque: str = "held"):
    """A (rows, len(p)) and b (rows,) with A p = b: Y at the interval midpoints and B_bar tau - Y0;
    ``torque``: "held" (tau[k] acts over the interval) or "sampled" (samples of a continuous torque, such
    as the trajectory.csv of `nhcodegen simulate`: the interval's mean (tau[k] + tau[k+1]) / 2)."""
    if torque not in TORQUE_KINDS:
        raise NhcodegenError(f"--torque must be one of {', '.join(TORQUE_KINDS)}, got {torque!r}")
    nu_names, tau_names = list(model.NU_NAMES), list(model.TAU_NAMES)
    t = log["t"]
    q = _coordinates(model, log)
    nu = np.column_stack([log[n] for n in nu_names])
    tau = np.column_stack([log[n] for n in tau_names])
    if cutoff is not None:
        q, nu, tau = (lowpass(x, t, cutoff, log) for x in (q, nu, tau))
    dt = np.diff(t)[:, None]
    q_mid, nu_mid = (q[1:] + q[:-1]) / 2, (nu[1:] + nu[:-1]) / 2
    q_dot, nu_dot = np.diff(q, axis=0) / dt, np.diff(nu, axis=0) / dt
    phys_defaults = dict(model.PHYSICAL_DEFAULTS)
    design_defaults = dict(getattr(model, "DESIGN_DEFAULTS", {}))
    design = np.array([phys_defaults.get(n, design_defaults.get(n, 0.0)) for n in model.DESIGN_NAMES])
    physical = _nominal_physical(model)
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


def kinematic_mismatch(model, log: dict, cutoff: float | None = None) -> dict[str, float]:
    """Per coordinate, |dq/dt - S(q) nu| / max(|dq/dt|, |S(q) nu|) over the log (the differences of its q
    against its own nu through the kinematics, eq. 4, at the description's parameters), after the same
    filter as the fit; coordinates that hardly move in either form are left out. A log in other units
    (angles in degrees, t in ms) or with q and nu from different runs fails it by far."""
    t = log["t"]
    q = _coordinates(model, log)
    nu = np.column_stack([log[n] for n in model.NU_NAMES])
    if cutoff is not None:
        q, nu = lowpass(q, t, cutoff, log), lowpass(nu, t, cutoff, log)
    dt = np.diff(t)[:, None]
    N = len(dt)
    physical = np.broadcast_to(_nominal_physical(model), (N, len(model.PHYSICAL_NAMES)))
    S = np.asarray(model.S((q[1:] + q[:-1]) / 2, physical)).reshape(N, len(model.Q_NAMES), len(model.NU_NAMES))
    predicted = np.einsum("nij,nj->ni", S, (nu[1:] + nu[:-1]) / 2)
    measured = np.diff(q, axis=0) / dt
    out = {}
    for k, name in enumerate(model.Q_NAMES):
        size = max(float(np.linalg.norm(measured[:, k])), float(np.linalg.norm(predicted[:, k])))
        if size > 1e-9 * np.sqrt(N):
            out[name] = float(np.linalg.norm(measured[:, k] - predicted[:, k])) / size
    return out


def _plausibility(model, log: dict, cutoff, p, std, names, rel: float, undetermined) -> list[str]:
    """Warnings about a fit that is determined but not to be trusted: a large relative residual ``rel``, a
    sign opposite to the description's own values of p, a log whose q and nu disagree, a gap between samples."""
    robot = model.ROBOT_NAME
    out = []
    if rel > RESIDUAL_LIMIT:
        out.append(f"{robot}: the fit leaves {rel:.0%} of B_bar tau unexplained (relative residual {rel:.3g}): "
                   "noise in the differenced rates biases least squares (try --cutoff), or the log is not of this "
                   "model; the values and their std are not to be trusted")
    nominal = np.asarray(model.p_true(_nominal_physical(model)), dtype=float).ravel()
    flipped = [j for j in range(len(names)) if j not in undetermined and nominal[j] != 0.0
               and np.sign(p[j]) == -np.sign(nominal[j]) and abs(p[j]) > 3.0 * std[j]]  # not within noise of 0
    if flipped:
        out.append(f"{robot}: " + ", ".join(f"{names[j]} = {p[j]:.4g}" for j in flipped)
                   + ": opposite in sign to what the description's parameters give ("
                   + ", ".join(f"{names[j]} = {nominal[j]:.4g}" for j in flipped)
                   + "): noise in the rates (try --cutoff), or a log of another model or in other units")
    bad = {n: r for n, r in kinematic_mismatch(model, log, cutoff).items() if r > KINEMATICS_LIMIT}
    if bad:
        worst = max(bad, key=lambda n: bad[n])
        out.append(f"{robot}: the log's q and nu disagree: the differences of {', '.join(bad)} depart from S(q) nu "
                   f"(eq. 4) by up to {bad[worst]:.0%} ({worst}); check the units (t in s, angles in rad) and that "
                   "q and nu come from the same run, or filter noisy positions with --cutoff")
    steps = np.diff(log["t"])
    h = float(np.median(steps))
    if cutoff is None and steps.max() > GAP_LIMIT * h:
        k = int(np.argmax(steps))
        out.append(f"{robot}: the log has a gap: the step before line {_line(log, k + 1)} is {steps[k]:g} s, "
                   f"{steps[k] / h:.0f} times its median {h:g} s (the fit takes it as one interval; split the log "
                   "there or resample it)")
    return out


def identify(model, log: dict, cutoff: float | None = None, torque: str = "held") -> dict:
    """Least squares for p (module doc); returns the identified.json object plus 'warnings' (one line
    each: entries the log cannot tell apart, then :func:`_plausibility`) and the fit (measured,
    predicted) for the figure."""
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
    warnings = []
    if rank < n or cond > CONDITION_LIMIT:
        weak = set(undetermined)
        for sk, v in zip(s, Vt, strict=True):  # every direction weaker than the limit allows
            if sk <= s[0] / CONDITION_LIMIT:
                a = np.abs(v)
                weak |= {j for j in range(n) if a[j] > 0.2 * a.max()}
        what = f"rank {rank} of {n}" if rank < n else f"condition number {cond:.3g} > {CONDITION_LIMIT:g}"
        warnings.append(f"{model.ROBOT_NAME}: the log does not excite every entry of p ({what}): "
                        f"{', '.join(names[j] for j in sorted(weak))} cannot be told apart")
    rel = float(np.linalg.norm(resid)) / max(float(np.linalg.norm(b)), 1e-300)
    warnings += _plausibility(model, log, cutoff, p, std, names, rel, undetermined)
    out = {
        # strict JSON: an entry the log leaves undetermined has null for its value and its std, and a
        # condition number that is not finite is null
        "p": {n: {"value": None if j in undetermined else float(v), "std": float(e) if np.isfinite(e) else None}
              for j, (n, v, e) in enumerate(zip(names, p, std, strict=True))},
        "rank": rank,
        "condition_number": cond if np.isfinite(cond) else None,
        "samples": int(N),
        "relative_residual": rel,
        "cutoff_hz": cutoff,
        "torque": torque,
        "robot": model.ROBOT_NAME,
    }
    return {"result": out, "warnings": warnings, "measured": b.reshape(N, -1), "predicted": (A @ p).reshape(N, -1),
            "t": log["t"][:-1] + np.diff(log["t"]) / 2}
