"""From a planned path to a reference for the tracking controller.

The path (a polyline from the planner) is resampled by arc length and fitted by a smoothing quintic
B-spline (C^4, so curvature and its derivative are continuous). Along it the speed follows
sinusoidal ramps (v = v_cruise (1 - cos(pi t / T_a)) / 2, as in the paper's reference) up to a cruise
speed v_cruise <= v_max with peak acceleration <= a_max and lateral acceleration v_cruise^2 |kappa| <= a_lat_max,
and back down to rest at the end. Then, exactly, with s(t) the arc length travelled:

    v = ds/dt,   w = kappa(s) v,   v_dot = dv/dt,   w_dot = kappa'(s) v^2 + kappa(s) v_dot,

and the reference pose (x, y, heading) is the spline's point and tangent angle at s(t), so that a
reference robot with unicycle kinematics (eq. 33) driven by the speed v and turn rate w moves along
the curve.
"""

from __future__ import annotations

import numpy as np

from nhcodegen.errors import InputError


class PathReference:
    names: tuple[str, ...] = ()  # the reference inputs it drives (set by the scenario)

    def __init__(self, path, v_max: float, a_max: float, a_lat_max: float, smoothing: float = 0.03,
                 samples: int = 20001) -> None:
        """``smoothing``: the RMS distance (m) the smoothed curve may keep from the resampled path."""
        from scipy.interpolate import splev, splprep

        P = np.asarray(path, dtype=float)
        if P.ndim != 2 or P.shape[1] != 2:
            raise InputError("path reference: the path must be a list of points [x, y]")
        if not np.all(np.isfinite(P)):
            raise InputError("path reference: the path contains NaN or inf")
        if len(P) >= 2 and float(np.hypot(*np.diff(P, axis=0).T).sum()) <= 1e-6:
            raise InputError(f"path reference: the path has no length (its {len(P)} points coincide to 1e-6 m): "
                             "nothing to follow")
        if len(P) < 6:
            raise InputError("path reference: the path needs at least 6 points [x, y]")
        seg = np.hypot(*np.diff(P, axis=0).T)
        P = P[np.concatenate([[True], seg > 1e-9])]
        seg = np.hypot(*np.diff(P, axis=0).T)
        s = np.concatenate([[0.0], np.cumsum(seg)])
        # resample uniformly by arc length so that the spline sees evenly spaced points
        m = max(int(s[-1] / 0.02), 20)
        su = np.linspace(0, s[-1], m)
        Pu = np.column_stack([np.interp(su, s, P[:, 0]), np.interp(su, s, P[:, 1])])
        tck, _ = splprep(Pu.T, u=su / s[-1], k=5, s=m * smoothing**2)
        self._tck = tck
        u = np.linspace(0.0, 1.0, samples)
        d1 = np.array(splev(u, tck, der=1))
        d2 = np.array(splev(u, tck, der=2))
        d3 = np.array(splev(u, tck, der=3))
        speed = np.hypot(d1[0], d1[1])
        kappa = (d1[0] * d2[1] - d1[1] * d2[0]) / speed**3
        # d kappa / du, differentiated analytically
        cross = d1[0] * d2[1] - d1[1] * d2[0]
        dcross = d1[0] * d3[1] - d1[1] * d3[0]
        dspeed = (d1[0] * d2[0] + d1[1] * d2[1]) / speed
        dkappa_du = dcross / speed**3 - 3 * cross * dspeed / speed**4
        S = np.concatenate([[0.0], np.cumsum(0.5 * (speed[1:] + speed[:-1]) * np.diff(u))])
        self.u, self.S, self.kappa_u, self.dkappa_ds_u, self.length = u, S, kappa, dkappa_du / speed, float(S[-1])
        kmax = float(np.max(np.abs(kappa)))
        v_cruise = v_max if kmax == 0 else min(v_max, np.sqrt(a_lat_max / kmax))
        T_a = np.pi * v_cruise / (2 * a_max)  # the peak of dv/dt of a sinusoidal ramp is pi v_cruise / (2 T_a)
        if v_cruise * T_a > self.length:  # too short to reach v_cruise: ramp up and straight down again
            v_cruise = np.sqrt(2 * a_max * self.length / np.pi)
            T_a = np.pi * v_cruise / (2 * a_max)
        self.v_cruise, self.T_a = float(v_cruise), float(T_a)
        self.T_cruise = float((self.length - v_cruise * T_a) / v_cruise)
        self.duration = 2 * self.T_a + self.T_cruise
        self.limits = {"v_max": v_max, "a_max": a_max, "a_lat_max": a_lat_max}
        xy = np.array(splev(np.linspace(0, 1, 2000), tck)).T
        self.curve = xy
        self.max_deviation = float(np.max(np.min(np.hypot(xy[:, None, 0] - P[None, :, 0], xy[:, None, 1] - P[None, :, 1]),
                                                  axis=1)))

    # ---- the speed profile s(t), v(t), v_dot(t)
    def _profile(self, t):
        t = np.asarray(t, dtype=float)
        v_cruise, T_a, T_c = self.v_cruise, self.T_a, self.T_cruise
        w = np.pi / T_a
        s = np.empty_like(t)
        v = np.empty_like(t)
        a = np.empty_like(t)
        up = t < T_a
        s[up] = v_cruise / 2 * (t[up] - np.sin(w * t[up]) / w)
        v[up] = v_cruise / 2 * (1 - np.cos(w * t[up]))
        a[up] = v_cruise / 2 * w * np.sin(w * t[up])
        cr = (t >= T_a) & (t < T_a + T_c)
        s[cr] = v_cruise * T_a / 2 + v_cruise * (t[cr] - T_a)
        v[cr], a[cr] = v_cruise, 0.0
        dn = (t >= T_a + T_c) & (t < self.duration)
        tau = t[dn] - T_a - T_c
        s[dn] = v_cruise * T_a / 2 + v_cruise * T_c + v_cruise / 2 * (tau + np.sin(w * tau) / w)
        v[dn] = v_cruise / 2 * (1 + np.cos(w * tau))
        a[dn] = -v_cruise / 2 * w * np.sin(w * tau)
        end = t >= self.duration
        s[end], v[end], a[end] = self.length, 0.0, 0.0
        lo = t < 0
        s[lo], v[lo], a[lo] = 0.0, 0.0, 0.0
        return np.clip(s, 0.0, self.length), v, a

    def _u_of_s(self, s):
        return np.interp(s, self.S, self.u)

    def __call__(self, t):
        """(v, w, v_dot, w_dot) at t (scalar or array): speed, turn rate and their derivatives."""
        s, v, a = self._profile(np.atleast_1d(t))
        k = np.interp(s, self.S, self.kappa_u)
        dk = np.interp(s, self.S, self.dkappa_ds_u)
        out = np.stack([v, k * v, a, dk * v**2 + k * a], axis=-1)
        return out[0] if np.ndim(t) == 0 else out

    def pose(self, t):
        """The pose (x, y, heading; heading unwrapped) on the curve at t."""
        from scipy.interpolate import splev

        s, _, _ = self._profile(np.atleast_1d(t))
        u = self._u_of_s(s)
        x, y = splev(u, self._tck)
        dx, dy = splev(u, self._tck, der=1)
        heading = np.unwrap(np.arctan2(dy, dx))
        return np.column_stack([x, y, heading])

    @property
    def breakpoints(self) -> tuple[float, ...]:
        """The times where the speed profile changes form (end of the ramp up, start of the ramp down, end)."""
        return (self.T_a, self.T_a + self.T_cruise, self.duration)

    def summary(self) -> dict:
        """Length, duration, cruise speed, the largest speed, acceleration, lateral acceleration and deviation
        from the path reached, and the limits."""
        t = np.linspace(0, self.duration, 20001)
        r = self(t)
        return {
            "length_m": self.length, "duration_s": float(self.duration), "cruise_speed": self.v_cruise,
            "max_v": float(np.abs(r[:, 0]).max()), "max_acc": float(np.abs(r[:, 2]).max()),
            "max_lateral_acc": float(np.abs(r[:, 0] * r[:, 1]).max()), "max_deviation_from_path_m": self.max_deviation,
            **self.limits,
        }
