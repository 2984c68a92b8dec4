"""Holonomic constraints f(q) = 0 of a generated robot (``Robot(holonomic=...)``) at run time.

Only their gradients enter the dynamics (as rows of A), so a run keeps f constant up to the
integrator's error: a start must satisfy f(q0) = 0 (:func:`make_consistent` solves it for one
coordinate per constraint, or refuses in one line), and a run's drift max |f(q(t))| is reported
(:func:`drift`) and can be projected out (:func:`project`).
"""

from __future__ import annotations

import numpy as np

from nhcodegen.errors import InputError


def _funcs(model):
    import casadi as ca

    if "holonomic" not in model.FUNCTIONS:
        return None
    h = model.casadi("holonomic")
    q = ca.SX.sym("q", len(model.Q_NAMES))
    p = ca.SX.sym("p", len(model.PHYSICAL_NAMES))
    f = h(q, p)
    return ca.Function("holonomic_newton", [q, p], [f, ca.jacobian(f, q)])


def _physical(model, physical) -> np.ndarray:
    if physical is None:
        return np.array([model.PHYSICAL_DEFAULTS[k] for k in model.PHYSICAL_NAMES], dtype=float)
    return np.asarray(physical, dtype=float).ravel()


def solved_coordinates(model, q0, physical=None) -> tuple[str, ...]:
    """The coordinate each constraint is solved for: the largest gradient entry at q0 among the
    coordinates whose rates are not independent velocities (NU_INDEX), one per constraint."""
    fj = _funcs(model)
    if fj is None:
        return ()
    _, J = (np.array(v, dtype=float) for v in fj(np.asarray(q0, dtype=float), _physical(model, physical)))
    free = [k for k in range(J.shape[1]) if k not in set(getattr(model, "NU_INDEX", ()) or ())]
    out: list[int] = []
    for r in range(J.shape[0]):
        k = max((k for k in free if k not in out), key=lambda k: abs(J[r, k]))
        out.append(k)
    return tuple(model.Q_NAMES[k] for k in out)


def make_consistent(model, q0, physical=None, solve_for=None, tol: float = 1e-12, steps: int = 50) -> np.ndarray:
    """q0 with f(q0) = 0, by Newton's method in the coordinates ``solve_for`` (names; default
    :func:`solved_coordinates`); InputError in one line when no such q is found near q0."""
    q = np.array(q0, dtype=float).ravel()
    fj = _funcs(model)
    if fj is None:
        return q
    robot = model.ROBOT_NAME
    if q.size != len(model.Q_NAMES) or not np.all(np.isfinite(q)):
        raise InputError(f"{robot}: q0 must be {len(model.Q_NAMES)} finite numbers ({', '.join(model.Q_NAMES)})")
    p = _physical(model, physical)
    names = tuple(solve_for) if solve_for is not None else solved_coordinates(model, q, p)
    bad = [n for n in names if n not in model.Q_NAMES]
    if bad:
        raise InputError(f"{robot}: cannot solve the holonomic constraints for '{bad[0]}': not a coordinate")
    idx = [list(model.Q_NAMES).index(n) for n in names]
    for _ in range(steps):
        f, J = (np.array(v, dtype=float) for v in fj(q, p))
        f = f.ravel()
        if np.abs(f).max() <= tol:
            return q
        Jk = J[:, idx]
        if np.linalg.matrix_rank(Jk) < len(f):
            break
        q[idx] -= np.linalg.lstsq(Jk, f, rcond=None)[0]
        if not np.all(np.isfinite(q)):
            break
    f = np.array(fj(q, p)[0], dtype=float).ravel()
    if np.all(np.isfinite(f)) and np.abs(f).max() <= tol * 1e3:
        return q
    raise InputError(f"{robot}: the initial state violates holonomic constraint(s) f(q0) = 0 and no "
                     f"{', '.join(names)} near the given one satisfies them (|f| = {np.abs(f).max():.2e} after "
                     f"{steps} Newton steps): give a consistent q0")


def drift(model, q, physical=None) -> np.ndarray:
    """|f(q)| for each row of ``q`` (a trajectory, shape (N, len(Q_NAMES))), its largest entry per row,
    from the module's own generated ``holonomic`` function (the C library's on the C backend)."""
    q = np.atleast_2d(np.asarray(q, dtype=float))
    if "holonomic" not in model.FUNCTIONS:
        return np.zeros(q.shape[0])
    p = _physical(model, physical)
    return np.array([np.abs(np.asarray(model.holonomic(row, p), dtype=float)).max() for row in q])


def drift_metrics(model, t, states, state_names, physical) -> dict:
    """A run's drift of the holonomic constraints for metrics.json: the largest |f(q)| over the
    samples, when it occurs, and its final value; {} for a module without holonomic constraints."""
    if "holonomic" not in model.FUNCTIONS:
        return {}
    idx = [list(state_names).index(n) for n in model.Q_NAMES]
    d = drift(model, np.asarray(states)[:, idx], np.asarray(physical, dtype=float)[: len(model.PHYSICAL_NAMES)])
    k = int(np.argmax(d))
    return {"max": float(d[k]), "max_at_t": float(t[k]), "final": float(d[-1])}


def project(model, q, physical=None) -> np.ndarray:
    """q moved back onto f = 0 (a few Newton steps in the solved coordinates): the drift projected out."""
    return make_consistent(model, q, physical)
