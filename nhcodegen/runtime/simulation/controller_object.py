"""The controller and the plant as separate objects, for use outside the fused closed loop (on a real
robot, or in a user's own simulator).

``AdaptiveController`` holds what the controller owns: the reference robot's state q_r and the
estimates a_hat, theta_hat, p_hat (Theorem III.1). It reads only measured q and q_dot and its design
gains, never the true parameters. ``Plant`` is the reduced dynamics (4)-(5) with the true parameters.
Both call the generated functions of either backend.
"""

from __future__ import annotations

import numpy as np

from nhcodegen.errors import InputError
from nhcodegen.runtime.loader import load
from nhcodegen.runtime.scenario_values import by_name


def _finite(name: str, v) -> np.ndarray:
    v = np.asarray(v, dtype=float)
    if not np.all(np.isfinite(v)):
        k = int(np.flatnonzero(~np.isfinite(v.ravel()))[0])
        raise InputError(f"{name} contains NaN or inf at index {k}")
    return v


class AdaptiveController:
    """tau = controller.torque(q, q_dot, u_r, u_r_dot); controller.step(dt, ...) advances its state.

    ``design``: the DESIGN_NAMES values (dict or array); ``q_r0``: the reference robot's initial
    state; ``estimates0``: initial a_hat, theta_hat, p_hat by name (ESTIMATE_NAMES)."""

    def __init__(self, robot: str, design, q_r0, estimates0, backend: str = "c", adaptation: bool = True) -> None:
        self.m = m = load(robot, backend)
        self.design = _finite("design", by_name("design", design, tuple(m.DESIGN_NAMES)))
        self.q_r = _finite("q_r0", q_r0).copy()
        est = [estimates0[n] for n in m.ESTIMATE_NAMES] if isinstance(estimates0, dict) else estimates0
        est = _finite("estimates0", est)
        na, nt = len(m.A_NAMES), len(m.THETA_NAMES)
        self.a_hat, self.theta_hat, self.p_hat = est[:na].copy(), est[na:na + nt].copy(), est[na + nt:].copy()
        self.adaptation = adaptation
        self._nu_index = list(m.NU_INDEX)

    def nu_of(self, q, q_dot) -> np.ndarray:
        """The measured reduced velocities: q_dot[NU_INDEX] (or the least-squares nu of q_dot = S nu)."""
        if self._nu_index:
            return np.asarray(q_dot, dtype=float)[self._nu_index]
        S = self.m.S(q, np.array(list(self.m.PHYSICAL_DEFAULTS.values())))
        return np.linalg.lstsq(S, q_dot, rcond=None)[0]

    def torque(self, q, q_dot, u_r, u_r_dot) -> np.ndarray:
        """tau of eq. (13) from measured q, q_dot and the reference inputs."""
        q, q_dot = _finite("q", q), _finite("q_dot", q_dot)
        nu = self.nu_of(q, q_dot)
        return self.m.tau(q, q_dot, nu, self.q_r, self.a_hat, self.theta_hat, self.p_hat, u_r, u_r_dot, self.design)

    def rates(self, q, q_dot, u_r, u_r_dot):
        """d/dt of (q_r, a_hat, theta_hat, p_hat): eqs. (33), (14)-(16)."""
        nu = self.nu_of(q, q_dot)
        m, d = self.m, self.design
        qr_dot = m.reference_rhs(self.q_r, u_r, d)
        if not self.adaptation:
            return qr_dot, 0 * self.a_hat, 0 * self.theta_hat, 0 * self.p_hat
        return (qr_dot, m.a_hat_dot(q, self.q_r, self.a_hat, u_r, d),
                m.theta_hat_dot(q, nu, self.q_r, self.a_hat, u_r, d),
                m.p_hat_dot(q, q_dot, nu, self.q_r, self.a_hat, u_r, u_r_dot, d))

    @property
    def state(self) -> np.ndarray:
        """The controller's own state: q_r, a_hat, theta_hat, p_hat, as one vector."""
        return np.concatenate([self.q_r, self.a_hat, self.theta_hat, self.p_hat])

    @state.setter
    def state(self, v) -> None:
        v = np.asarray(v, dtype=float)
        k = len(self.q_r)
        na, nt = len(self.a_hat), len(self.theta_hat)
        self.q_r, self.a_hat = v[:k].copy(), v[k:k + na].copy()
        self.theta_hat, self.p_hat = v[k + na:k + na + nt].copy(), v[k + na + nt:].copy()

    def step(self, dt: float, q, q_dot, u_r, u_r_dot) -> None:
        """Advance q_r and the estimates by dt (explicit Euler, measurements held over the step)."""
        self.state = self.state + dt * np.concatenate(self.rates(q, q_dot, u_r, u_r_dot))


class Plant:
    """The reduced dynamics with the true parameters: (q_dot, nu_dot) = rhs((q, nu), tau) (eqs. 4-5)."""

    def __init__(self, robot: str, physical, backend: str = "c") -> None:
        self.m = load(robot, backend)
        self.physical = _finite("physical", [physical[n] for n in self.m.PHYSICAL_NAMES]
                                if isinstance(physical, dict) else physical)
        self.n_q = len(self.m.Q_NAMES)

    def rhs(self, state, tau) -> np.ndarray:
        """(q_dot, nu_dot) of the plant with the true parameters under the inputs ``tau`` (eqs. 4-5)."""
        return self.m.plant_rhs(_finite("state", state), _finite("tau", tau), self.physical)

    def q_dot(self, state) -> np.ndarray:
        """The velocities a sensor would measure."""
        state = np.asarray(state, dtype=float)
        return self.m.S(state[: self.n_q], self.physical) @ state[self.n_q:]
