"""The generated controller as a sampled-data object (the successor of ``AdaptiveController``):

    tau = ctl.step(t, q_m, nu_m, reference)

reads the measurement (q_m, nu_m) taken at t, returns the torque to hold until the next sample and
advances its own state x_c = (q_r, a_hat, theta_hat, p_hat) by one period T. One step:

1. q_dot from the measurements only, never from the true parameters: ``differences`` (the default),
   (q_m(t) - q_m(t - T)) / T with the entries NU_INDEX names read from nu_m (S(q_m, theta_hat) nu_m at the
   first sample); with ``q_dot_filter`` = tau_f > 0 either low-passed (``q_dot_blend = "lowpass"``:
   y_k = y_{k-1} + T / (tau_f + T) (raw_k - y_{k-1}); the entries read from nu_m are not filtered) or
   through a complementary filter (``"complementary"``: S_hat nu_m carries the fast part and the
   differences' departure from it, low-passed the same way, its bias);
   or ``estimated``, S(q_m, theta_hat) nu_m (eq. 7, ``S_hat``, the estimated kinematics);
2. with ``compensate`` and a delay D: (q, nu) predicted to t + D by the controller's nominal model (q_dot =
   S_hat nu plus the difference between the measured q_dot and S_hat nu_m at t, held; nu_dot of eq. (5)
   with the known parameters and the description's nominal values of the unknown ones, PHYSICAL_DEFAULTS:
   the estimate p_hat starts far from p and M(p_hat) need not be positive definite) under the torques sent
   that act in [t, t + D]; the controller then runs D ahead (a Smith-predictor step): its q_r is advanced
   to t + D once (eq. 33), u_r is read at t + D, and steps 3-4 take the predicted state as the measurement;
3. tau_cmd = tau(...) of eq. (13); tau = clip(tau_cmd, -limit, limit) per input;
4. x_c advanced over [t, t + T] by explicit Euler with the measurement held (``euler``), or by classical RK4
   with q extrapolated as q_m + (s - t) q_dot and nu_m held (``rk4``), from the rates
   q_r_dot (eq. 33), a_hat_dot (eqs. 11, 14), theta_hat_dot (15), p_hat_dot (16), modified by
   - anti-windup: every estimate's rate is zero at a sample where some |tau_cmd_i| > limit_i
     (conditional integration: the laws never integrate what saturation caused);
   - the dead zone: every estimate's rate is zero while |e| < e0 (e: the declared ERROR_NAMES);
   - leakage (sigma-modification): rate_i - sigma_i (hat_i - prior_i), the prior the initial estimate
     unless ``leakage_to`` names one;
   then each estimate clipped into its declared bounds (projection).

On the C backend, where the settings are within what the library's controller object does (Euler, no
predictor, anti-windup, dead zone or bounds, one leakage gain for every estimate pulling towards the
initial estimates), steps 3-4 are one call of ``<prefix>_controller_step`` (nhcodegen.runtime.c_controller),
the code a firmware runs; the torque limit is applied here, to the torque it returns (``runs_on`` says
which path a controller takes). Otherwise the same steps run through the module's generated functions.

The update laws (14)-(16) take no torque argument: they see neither the commanded nor the saturated
torque; saturation reaches them only through the anti-windup gate. Without a limit, delay, robust
setting or noise, ``euler`` is the same step as AdaptiveController.step.
"""

from __future__ import annotations

import itertools
from collections.abc import Callable

import numpy as np

from nhcodegen.errors import InputError, NhcodegenError
from nhcodegen.runtime.rk4 import rk4_step
from nhcodegen.runtime.sampled.settings import ControlSettings, RobustSettings, bounds_arrays
from nhcodegen.runtime.scenario_values import by_name


class DigitalController:
    """The controller of module ``mod`` (a loaded generated module, either backend) run every ``period``."""

    def __init__(self, mod, design, x_c0, control: ControlSettings, robust: RobustSettings | None = None,
                 adaptation: bool = True) -> None:
        if not hasattr(mod, "S_hat"):
            raise NhcodegenError(f"module '{mod.ROBOT}' has no S_hat (eq. 7): re-derive it (nhcodegen derive "
                                 f"{getattr(mod, 'ROBOT_NAME', mod.ROBOT)}) for sampled-data control")
        self.m = mod
        self.control = control
        self.robust = robust or RobustSettings()
        self.design = np.asarray(by_name("design", design, tuple(mod.DESIGN_NAMES)), dtype=float)
        self.x_c = np.asarray(x_c0, dtype=float).copy()
        groups = mod.STATE_GROUPS
        self.n_qr = len(groups["q_r"])
        na, nt = len(groups["a_hat"]), len(groups["theta_hat"])
        self._slices = (slice(0, self.n_qr), slice(self.n_qr, self.n_qr + na),
                        slice(self.n_qr + na, self.n_qr + na + nt), slice(self.n_qr + na + nt, None))
        self.est0 = self.x_c[self.n_qr:].copy()  # the leakage's prior: the initial estimates, or leakage_to
        for i, n in enumerate(mod.ESTIMATE_NAMES):
            if n in self.robust.leakage_to:
                self.est0[i] = self.robust.leakage_to[n]
        self.adaptation = adaptation
        self.limit = None if control.torque_limit is None else np.asarray(control.torque_limit, dtype=float)
        self._leak = None if self.robust.leakage is None else np.asarray(self.robust.leakage, dtype=float)
        self._bounds = bounds_arrays(self.robust, mod)
        self._n_ref = len(mod.REF_NAMES) // 2
        # the torques sent and when each takes effect (for the predictor)
        self._sent: list[tuple[float, np.ndarray]] = []
        self.tau_cmd = np.zeros(len(mod.TAU_NAMES))
        self.saturated = np.zeros(len(mod.TAU_NAMES), dtype=bool)
        self.frozen = False
        self._prev_q: np.ndarray | None = None
        self._q_dot_lp: np.ndarray | None = None
        self._ahead = False
        self._q_r0 = self.q_r.copy()
        self._q_r_now: tuple[np.ndarray, int] | None = None
        self._c = self._c_object()
        self.runs_on = "c_controller_object" if self._c is not None else "generated_functions"

    def _c_object(self):
        """The library's controller object when the backend is C and these settings are what it does."""
        c, r = self.control, self.robust
        leak = None if r.leakage is None else np.asarray(r.leakage, dtype=float)
        if (getattr(self.m, "backend", None) != "c" or not hasattr(self.m, "controller") or c.integrator != "euler"
                or (c.compensate and c.delay > 0) or c.anti_windup or r.dead_zone > 0 or r.bounds or r.leakage_to
                or (leak is not None and leak.size and not np.all(leak == leak.flat[0]))):
            return None
        try:
            return self.m.controller(self.design, self.x_c, tau_limit=None,
                                     leakage=float(leak.flat[0]) if leak is not None and leak.size else 0.0,
                                     adaptation=self.adaptation)
        except (InputError, AttributeError):  # a library without the controller object (derived before it)
            return None

    # --- the parts of x_c
    @property
    def q_r(self) -> np.ndarray:
        return self.x_c[self._slices[0]]

    def _parts(self, x_c):
        s = self._slices
        return x_c[s[0]], x_c[s[1]], x_c[s[2]], x_c[s[3]]

    def q_dot_hat(self, q, nu, theta_hat) -> np.ndarray:
        """q_dot = S(q, theta_hat) nu (eq. 7) with the estimated kinematics."""
        return np.asarray(self.m.S_hat(q, theta_hat, self.design)).reshape(len(q), -1) @ nu

    def measured_q_dot(self, q, nu, theta_hat) -> np.ndarray:
        """q_dot as step 1 of the module doc says (``control.q_dot``, ``control.q_dot_filter``)."""
        prev = self._prev_q
        self._prev_q = q.copy()
        est = self.q_dot_hat(q, nu, theta_hat)
        if self.control.q_dot == "estimated" or prev is None:
            return est
        raw = (q - prev) / self.control.period
        idx = list(self.m.NU_INDEX)
        if idx:
            raw[idx] = nu
        tf = self.control.q_dot_filter
        if tf <= 0:
            return raw
        if self.control.q_dot_blend == "complementary":
            # S_hat nu carries the fast part, the low-passed departure of the differences from it its bias
            corr = raw - est
            b = self._q_dot_lp
            self._q_dot_lp = corr if b is None else b + self.control.period / (tf + self.control.period) * (corr - b)
            return est + self._q_dot_lp
        # first-order low-pass, y_k = y_{k-1} + T / (tau_f + T) (raw_k - y_{k-1}), on the differences only
        lp = raw if self._q_dot_lp is None else self._q_dot_lp + self.control.period / (tf + self.control.period) * (
            raw - self._q_dot_lp)
        if idx:
            lp[idx] = nu
        self._q_dot_lp = lp
        return lp.copy()

    def _ref(self, reference: Callable, t: float) -> tuple[np.ndarray, np.ndarray]:
        r = np.asarray(reference(t), dtype=float).ravel()
        return r[: self._n_ref], r[self._n_ref:]

    # --- the step
    def step(self, t: float, q, nu, reference: Callable) -> np.ndarray:
        """The torque for the measurement (q, nu) taken at ``t``; advances x_c to t + T (see the module doc)."""
        q, nu = np.asarray(q, dtype=float), np.asarray(nu, dtype=float)
        if not (np.isfinite(q).all() and np.isfinite(nu).all()):
            raise InputError(f"the measurement at t = {t:g} s is not finite")
        q_r, a_hat, theta_hat, p_hat = self._parts(self.x_c)
        q_dot = self.measured_q_dot(q, nu, theta_hat)
        c = self.control
        if c.compensate and c.delay > 0:
            # the controller runs D ahead: it controls the plant predicted to t + D, with q_r and u_r at t + D
            if not self._ahead:
                self.x_c[self._slices[0]] = self._reference_over(self.q_r, t, c.delay, reference)
                self._ahead = True
            q_r = self.q_r
            q, nu, q_dot = self._predict(t, q, nu, q_dot, reference)
            t_c = t + c.delay
        else:
            t_c = t
        u_r, u_r_dot = self._ref(reference, t_c)
        if self._c is not None:  # tau and the Euler step of x_c in one call of the C library
            tau = self._c.step(q, q_dot, u_r, u_r_dot, c.period, strict=False)
        else:
            tau = self.m.tau(q, q_dot, nu, q_r, a_hat, theta_hat, p_hat, u_r, u_r_dot, self.design)
        tau = np.asarray(tau, dtype=float).ravel()
        self.tau_cmd = tau
        if self.limit is not None:
            self.saturated = np.abs(tau) > self.limit
            tau = np.clip(tau, -self.limit, self.limit)
        self.frozen = bool(c.anti_windup and self.saturated.any())
        if self._c is not None:
            self.x_c = self._c.state
        else:
            self._advance(t_c, q, q_dot, nu, reference)
        # keep the torque in effect now and those still to act
        now = [i for i, (ta, _) in enumerate(self._sent) if ta <= t + 1e-12]
        if now:
            del self._sent[: now[-1]]
        self._sent.append((t + c.delay, tau))
        return tau

    def rates(self, x_c, q, q_dot, nu, u_r, u_r_dot) -> np.ndarray:
        """d/dt x_c: eqs. (33), (14)-(16) with the robust modifications of the module doc."""
        m, d = self.m, self.design
        q_r, a_hat, _, _ = self._parts(x_c)
        qr_dot = np.asarray(m.reference_rhs(q_r, u_r, d)).ravel()
        n_est = x_c.size - self.n_qr
        if not self.adaptation or self.frozen:
            return np.concatenate([qr_dot, np.zeros(n_est)])
        est_dot = np.concatenate([np.asarray(m.a_hat_dot(q, q_r, a_hat, u_r, d)).ravel() if a_hat.size else
                                  np.zeros(0),
                                  np.asarray(m.theta_hat_dot(q, nu, q_r, a_hat, u_r, d)).ravel(),
                                  np.asarray(m.p_hat_dot(q, q_dot, nu, q_r, a_hat, u_r, u_r_dot, d)).ravel()])
        r = self.robust
        if r.dead_zone > 0:
            if np.linalg.norm(self._errors(q, q_r)) < r.dead_zone:
                est_dot = np.zeros(n_est)
        if self._leak is not None:
            est_dot = est_dot - self._leak * (x_c[self.n_qr:] - self.est0)
        return np.concatenate([qr_dot, est_dot])

    def _errors(self, q, q_r) -> np.ndarray:
        """The declared tracking errors (ERROR_NAMES: the controller's output group of that name)."""
        names = tuple(self.m.ERROR_NAMES)
        for group, members in self.m.OUTPUT_GROUPS.items():
            if tuple(members) == names and hasattr(self.m, group):
                return np.asarray(getattr(self.m, group)(q, q_r, self.design)).ravel()
        raise NhcodegenError(f"module '{self.m.ROBOT}': no function gives its errors {', '.join(names)}")

    def _advance(self, t, q, q_dot, nu, reference) -> None:
        T = self.control.period
        x = self.x_c
        if self.control.integrator == "euler":
            u_r, u_r_dot = self._ref(reference, t)
            x = x + T * self.rates(x, q, q_dot, nu, u_r, u_r_dot)
        else:  # RK4 over the interval, q extrapolated by the measured q_dot, nu held
            def f(xs, s):
                u_r, u_r_dot = self._ref(reference, t + s)
                return self.rates(xs, q + s * q_dot, q_dot, nu, u_r, u_r_dot)

            x = rk4_step(f, x, T, 0.0, T / 2, T)
        if self._bounds is not None:
            lo, hi = self._bounds
            x[self.n_qr:] = np.clip(x[self.n_qr:], lo, hi)
        self.x_c = x

    # --- the predictor (compensate = true)
    def _torque_at(self, s: float) -> np.ndarray:
        """The torque acting on the plant at time s: the last one sent whose delay has passed (0 before any)."""
        tau = np.zeros(len(self.m.TAU_NAMES))
        for ta, tv in self._sent:
            if ta <= s + 1e-12:
                tau = tv
            else:
                break
        return tau

    def _nominal_physical(self) -> np.ndarray:
        """The physical parameters the controller may assume: the known ones from the design, the description's
        nominal values (PHYSICAL_DEFAULTS) for the unknown ones: the predictor's model."""
        if not hasattr(self, "_phys"):
            known = dict(zip(self.m.DESIGN_NAMES, self.design, strict=True))
            self._phys = np.array([known.get(n, self.m.PHYSICAL_DEFAULTS[n]) for n in self.m.PHYSICAL_NAMES],
                                  dtype=float)
        return self._phys

    def _predict(self, t, q, nu, q_dot, reference):
        """(q, nu) at t + D by RK4 of the controller's model under the torques in effect, and q_r at t + D."""
        D = self.control.delay
        theta_hat = self._parts(self.x_c)[2]
        edges = sorted({t, t + D, *(ta for ta, _ in self._sent if t < ta < t + D)})
        x = np.concatenate([q, nu])
        n_q = q.size
        bias = q_dot - self.q_dot_hat(q, nu, theta_hat)

        phys = self._nominal_physical()

        def f(xs, tau):
            rhs = np.asarray(self.m.plant_rhs(xs, tau, phys)).ravel()
            rhs[:n_q] = self.q_dot_hat(xs[:n_q], xs[n_q:], theta_hat) + bias
            return rhs

        h_max = min(self.control.period, 5e-3)
        for a, b in itertools.pairwise(edges):
            tau = self._torque_at(a)
            n = max(1, int(np.ceil((b - a) / h_max - 1e-9)))
            h = (b - a) / n
            for _ in range(n):
                x = rk4_step(f, x, h, tau, tau, tau)
        qp, nup = x[:n_q], x[n_q:]
        return qp, nup, self.q_dot_hat(qp, nup, theta_hat) + bias

    def _reference_over(self, q_r, t: float, duration: float, reference) -> np.ndarray:
        """q_r advanced from t over ``duration`` by Euler substeps of at most 1 ms (eq. 33)."""
        n = max(1, int(np.ceil(duration / 1e-3 - 1e-9)))
        h = duration / n
        for i in range(n):
            u_r, _ = self._ref(reference, t + i * h)
            q_r = q_r + h * np.asarray(self.m.reference_rhs(q_r, u_r, self.design)).ravel()
        return q_r

    def reported_q_r(self, t: float, reference) -> np.ndarray:
        """q_r at t, for the true errors in metrics. The controller's own q_r, except when it compensates
        (its q_r is then at t + D): then q_r from q_r(0) by the controller's own scheme, one step of its
        integrator (Euler or RK4 of eq. 33) per control period, so that the errors are measured against the
        path an uncompensated run reports (the same path as D -> 0), not one integrated more finely."""
        if not self._ahead:
            return self.q_r.copy()
        if self._q_r_now is None:
            self._q_r_now = (self._q_r0.copy(), 0)
        q_r, k = self._q_r_now
        T = self.control.period
        def rate(x, s):  # eq. (33) at k T + s
            return np.asarray(self.m.reference_rhs(x, self._ref(reference, k * T + s)[0], self.design)).ravel()

        while k < round(t / T):  # the samples are at k T; the controller's integrator (q_r's rate is its own)
            q_r = q_r + T * rate(q_r, 0.0) if self.control.integrator == "euler" else rk4_step(rate, q_r, T, 0.0, T / 2, T)
            k += 1
        self._q_r_now = (q_r, k)
        return q_r.copy()
