"""The generated plant in python-control (the optional extra ``control``, version 0.10).

``plant_system(robot)`` is the reduced dynamics (eqs. 4-5) q_dot = S(q) nu,
M_bar nu_dot + V_bar nu + G_bar = B_bar tau as a ``control.NonlinearIOSystem``: inputs TAU_NAMES,
states and outputs Q_NAMES + NU_NAMES, parameters the true physical parameters (PHYSICAL_NAMES, by
name: ``params={"m_c": 35.0}`` in ``input_output_response`` overrides one). Its right-hand side is the
generated ``plant_rhs``.

``linearize(robot, x0, u0)`` is the linearization about a point (x0, u0) of a trajectory, from the
exact derivatives of the generated CasADi graph (not a finite difference): for a trajectory
x*(t), u*(t) of the plant, deviations obey d(dx)/dt = A dx + B du with A, B taken at (x*(t), u*(t)).
"""

from __future__ import annotations

import casadi as ca
import numpy as np

from nhcodegen.errors import InputError, NhcodegenError
from nhcodegen.runtime.loader import load
from nhcodegen.runtime.scenario_values import physical_values


def _control():
    """python-control, imported on first use (its import takes seconds: scipy.signal and more)."""
    try:
        import control
    except ImportError:  # pragma: no cover - exercised only where the extra is missing
        raise NhcodegenError("python-control is not installed: pip install 'nhcodegen[control]' (control 0.10)") from None
    return control


def _plant_model(robot: str, backend: str):
    m = load(robot, backend)
    if "plant_rhs" not in m.FUNCTIONS:
        raise NhcodegenError(f"{robot}: no generated plant_rhs (is it a robot? plant functions: S, M_bar, plant_rhs)")
    return m


def plant_system(robot: str, physical=None, backend: str = "python", name: str | None = None):
    """The plant of ``robot`` as a ``control.NonlinearIOSystem`` (eqs. 4-5).

    Args:
        robot: a generated robot with a plant (``diffdrive``, ``unicycle``, ...).
        physical: the true physical parameters, a dict by name (missing ones take PHYSICAL_DEFAULTS)
            or a vector in PHYSICAL_NAMES order; they become the system's ``params``.
        backend: which generated code evaluates plant_rhs ("python" or "c").
        name: the system's name (default: the robot's).

    Returns:
        A continuous-time NonlinearIOSystem with inputs TAU_NAMES, states and outputs
        Q_NAMES + NU_NAMES (full-state output).
    """
    ct = _control()
    m = _plant_model(robot, backend)
    params = physical_values(m, robot, physical)
    order = tuple(m.PHYSICAL_NAMES)
    rhs = m.plant_rhs

    def updfcn(t, x, u, p):
        return rhs(x, u, np.array([p[k] for k in order]))

    def outfcn(t, x, u, p):
        return x

    states = [*m.Q_NAMES, *m.NU_NAMES]
    return ct.nlsys(updfcn, outfcn, inputs=list(m.TAU_NAMES), states=states, outputs=states,
                    params=params, name=name or robot)


def linearize(robot: str, x0, u0, physical=None, minimal: bool = False, keep=None):
    """The plant linearized about (x0, u0): a ``control.StateSpace`` with A = d plant_rhs / dx,
    B = d plant_rhs / d tau (exact, by CasADi's AD of the generated graph), C = I, D = 0.

    Args:
        robot: a generated robot with a plant.
        x0: the state (q, nu) at the point, Q_NAMES + NU_NAMES order.
        u0: the torque at the point, TAU_NAMES order.
        physical: as for :func:`plant_system`.
        minimal: in the robot's minimal coordinates: coordinates that only integrate what others
            integrate already are dropped (the paper's robot's wheel angles beside x and phi:
            :func:`nhcodegen.runtime.linearization.redundant_coordinates`), never the pose or ``keep``.
        keep: coordinate names (Q_NAMES) never dropped, besides the pose (POSE_NAMES); only with ``minimal``.

    Returns:
        The StateSpace of the deviations from the trajectory through (x0, u0), with the signal
        names of :func:`plant_system` (the kept ones); its attribute ``rate`` holds plant_rhs(x0, u0),
        ``dropped`` the dropped coordinates. Where the result is not controllable, a warning names the
        states of the uncontrollable directions (``control.lqr`` on such a system leaves those
        closed-loop eigenvalues at zero without a word, or fails in its Riccati solver, depending on
        the point).
    """
    ct = _control()
    m = _plant_model(robot, "python")
    p = np.array(list(physical_values(m, robot, physical).values()))
    states = [*m.Q_NAMES, *m.NU_NAMES]
    x0 = np.asarray(x0, dtype=float).ravel()
    u0 = np.asarray(u0, dtype=float).ravel()
    if x0.size != len(states):
        raise InputError(f"{robot}: x0 has {x0.size} entries, expected {len(states)} ({', '.join(states)})")
    if u0.size != len(m.TAU_NAMES):
        raise InputError(f"{robot}: u0 has {u0.size} entries, expected {len(m.TAU_NAMES)} ({', '.join(m.TAU_NAMES)})")
    for what, v, names in (("x0", x0, states), ("u0", u0, m.TAU_NAMES)):
        bad = np.flatnonzero(~np.isfinite(v))
        if bad.size:
            raise InputError(f"{robot}: {what} entry '{names[bad[0]]}' is not a finite number ({v[bad[0]]})")
    if isinstance(keep, str):
        keep = (keep,)
    if keep and not minimal:
        raise InputError(f"{robot}: keep= names the coordinates minimal=True must not drop; without minimal nothing is dropped")
    if keep is not None:
        keep = tuple(keep)
        unknown = [str(k) for k in keep if k not in m.Q_NAMES]
        if unknown:
            raise InputError(f"{robot}: keep names '{unknown[0]}', not a coordinate (Q_NAMES: {', '.join(m.Q_NAMES)})")
    f = m.casadi("plant_rhs")
    x, u = ca.SX.sym("x", len(states)), ca.SX.sym("u", len(m.TAU_NAMES))
    out = f(x, u, p)
    jac = ca.Function("plant_linearization", [x, u], [out, ca.jacobian(out, x), ca.jacobian(out, u)])
    rate, A, B = (np.array(v, dtype=float) for v in jac(x0, u0))
    dropped: list[str] = []
    if minimal:
        from nhcodegen.runtime.linearization import redundant_coordinates

        drop = redundant_coordinates(A, B, states, len(m.Q_NAMES), (*m.POSE_NAMES, *(keep or ())))
        idx = [k for k in range(len(states)) if k not in drop]
        dropped = [states[k] for k in drop]
        A, B, states = A[np.ix_(idx, idx)], B[idx], [states[k] for k in idx]
    _warn_uncontrollable(robot, A, B, states, minimal, at_rest=not np.any(x0[len(m.Q_NAMES):]))
    n = len(states)
    sys = ct.ss(A, B, np.eye(n), np.zeros((n, len(m.TAU_NAMES))), inputs=list(m.TAU_NAMES), states=states,
                outputs=states, name=f"{robot}_linearized")
    sys.rate = rate.ravel()
    sys.dropped = tuple(dropped)
    return sys


def _warn_uncontrollable(robot: str, A, B, states, minimal: bool = False, at_rest: bool = False) -> None:
    """A warning naming the states of the directions [B, AB, ...] misses, if any; the remedy it names
    depends on whether the repeated coordinates are already dropped (``minimal``)."""
    import warnings

    from nhcodegen.runtime.linearization import uncontrollable_directions

    W = uncontrollable_directions(A, B)
    if W.shape[0] == 0:
        return
    names = sorted({states[int(np.argmax(np.abs(w)))] for w in W}
                   | {states[k] for w in W for k in np.flatnonzero(np.abs(w) > 0.1)})
    warnings.warn(f"{robot}: the linearization has controllability rank {A.shape[0] - W.shape[0]} of {A.shape[0]}: "
                  f"{W.shape[0]} uncontrollable mode(s) in {', '.join(names)} "
                  + ("(in the minimal coordinates: " + ("at rest a nonholonomic robot is not controllable to first order"
                                                        if at_rest else "not controllable to first order at this point")
                     + ", and a coordinate kept with keep= may repeat others)" if minimal
                     else "(linearize(..., minimal=True) drops coordinates that repeat others)"),
                  stacklevel=3)
