"""The C controller object (<prefix>_controller_init / _step of the generated library) from Python.

``CModel.controller(design, x0)`` returns a :class:`CController`: the same struct, the same step a
firmware runs -- tau of eq. (13) from one measurement (q, q_dot), then one explicit Euler step of
q_r (eq. 33) and the estimates (eqs. 14-16) with the measurement held -- so that a sampled-data loop
in Python runs the code that would run on the robot.
"""

from __future__ import annotations

import ctypes
import math

import numpy as np

from nhcodegen.errors import InputError
from nhcodegen.runtime.scenario_values import by_name

_LAWS = (("q_r", "reference_rhs"), ("a_hat", "a_hat_dot"), ("theta_hat", "theta_hat_dot"), ("p_hat", "p_hat_dot"))


def _vector(name: str, v, size: int) -> np.ndarray:
    a = np.ascontiguousarray(v, dtype=np.float64).reshape(-1)
    if a.size != size:
        raise InputError(f"{name} has {a.size} entries, expected {size}")
    if not np.isfinite(a).all():
        raise InputError(f"{name} contains NaN or inf at index {int(np.flatnonzero(~np.isfinite(a))[0])}")
    return a


def layout(module) -> dict[str, int]:
    """The sizes of the struct's arrays, read from the generated module's FUNCTIONS."""
    fns = module.FUNCTIONS
    if "tau" not in fns or not all(law in fns for _, law in _LAWS) or not tuple(module.NU_INDEX):
        raise InputError(f"'{module.ROBOT_NAME}' has no C controller object (it needs tau, the update laws and "
                         "NU_INDEX)")
    groups = dict(fns["tau"][0])
    return {"design": groups["design"], **{g: groups[g] for g, _ in _LAWS}, "q": groups["q"],
            "u_r": groups["u_r"], "tau": int(np.prod(fns["tau"][1]))}


class CController:
    """One <prefix>_controller struct of the C library ``lib`` (a ctypes CDLL) and its step."""

    def __init__(self, lib, prefix: str, module, design, x0, tau_limit=None, leakage: float = 0.0,
                 adaptation: bool = True) -> None:
        n = self.sizes = layout(module)
        d = ctypes.c_double
        n_est = n["a_hat"] + n["theta_hat"] + n["p_hat"]
        self.n_state = n["q_r"] + n_est

        def arr(k: int):  # the header's arrays have at least one entry (C99 has no empty arrays)
            return d * max(1, k)

        class Struct(ctypes.Structure):
            _fields_ = [("design", arr(n["design"])), *((g, arr(n[g])) for g, _ in _LAWS),
                        ("estimate0", arr(n_est)), ("tau_limit", arr(n["tau"])), ("leakage", d),
                        ("adaptation", ctypes.c_int), ("compensation", arr(n["q_r"] + n_est))]

        self._struct = Struct()
        p = ctypes.POINTER(d)
        self._init = getattr(lib, f"{prefix}_controller_init")
        self._init.argtypes = [ctypes.c_void_p, p, p]
        self._init.restype = ctypes.c_int
        self._step = getattr(lib, f"{prefix}_controller_step")
        self._step.argtypes = [ctypes.c_void_p, p, p, p, d, p]
        self._step.restype = ctypes.c_int
        design = _vector("design", by_name("design", design, tuple(module.DESIGN_NAMES)), n["design"])
        x0 = _vector("x0 (q_r, a_hat, theta_hat, p_hat)", x0, self.n_state)
        self._init(ctypes.byref(self._struct), design.ctypes.data_as(p), x0.ctypes.data_as(p))
        if tau_limit is not None:
            lim = np.asarray(tau_limit, dtype=float).reshape(-1)
            if lim.size not in (1, n["tau"]):
                raise InputError(f"tau_limit has {lim.size} entries, expected 1 or {n['tau']} (one per input)")
            lim = _vector("tau_limit", np.broadcast_to(lim, (n["tau"],)), n["tau"])
            if np.any(lim < 0):
                raise InputError("tau_limit must be >= 0 (0: no limit)")
            self._struct.tau_limit[:n["tau"]] = list(lim)
        if not (np.isfinite(leakage) and leakage >= 0):
            raise InputError(f"leakage (σ-modification) must be a finite number >= 0, got {leakage!r}")
        self._struct.leakage = float(leakage)
        self._struct.adaptation = 1 if adaptation else 0
        self._p = p
        # the step's arguments: buffers allocated once, with their pointers (a pointer costs more than the
        # copy into its buffer), and views of the struct's state arrays
        self._meas, self._ur, self._urd, self._tau = (np.zeros(k) for k in (2 * n["q"], n["u_r"], n["u_r"], n["tau"]))
        self._ptrs = tuple(b.ctypes.data_as(p) for b in (self._meas, self._ur, self._urd, self._tau))
        self._views = [np.ctypeslib.as_array(getattr(self._struct, g))[:n[g]] for g, _ in _LAWS]
        self._self = ctypes.byref(self._struct)

    @property
    def state(self) -> np.ndarray:
        """q_r, a_hat, theta_hat, p_hat as one vector (a copy)."""
        return np.concatenate(self._views)

    def step(self, q, q_dot, u_r, u_r_dot, dt: float, *, strict: bool = True) -> np.ndarray:
        """tau for the measurement (q, q_dot) and the reference inputs at this sample; advances the
        controller's state by dt (explicit Euler). InputError when tau or the state is not finite, unless
        ``strict`` is False: then tau is returned as the C step wrote it (a sampled-data loop reports the
        divergence with its time)."""
        n, nq = self.sizes, self.sizes["q"]
        if isinstance(dt, bool) or not (isinstance(dt, (int, float, np.floating, np.integer)) and math.isfinite(dt) and dt > 0):
            raise InputError(f"dt must be a finite number of seconds > 0, got {dt!r} (the controller is not advanced)")
        self._meas[:nq] = _vector("q", q, nq)
        self._meas[nq:] = _vector("q_dot", q_dot, nq)
        self._ur[:] = _vector("u_r", u_r, n["u_r"])
        self._urd[:] = _vector("u_r_dot", u_r_dot, n["u_r"])
        meas, ur, urd, tau = self._ptrs
        rc = self._step(self._self, meas, ur, urd, float(dt), tau)
        if rc != 0 and strict:
            raise InputError("the controller's torque or state is not finite")
        return self._tau.copy()
