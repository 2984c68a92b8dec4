"""Reference inputs (v_r, w_r) with their exact time derivatives, for the reference robot of eq. (33).

A reference is any object with ``__call__(t) -> (v_r, w_r, v_r_dot, w_r_dot)`` accepting a scalar or
an array of times (rows of 4). Shipped: the paper's piecewise reference of Section IV-D, references
from Python functions, and references from sampled arrays (interpolated, with their derivatives).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from nhcodegen.errors import InputError

PI = np.pi


@dataclass(frozen=True)
class PaperReference:
    """Section IV-D: accelerate, 0.5 m/s straight, stop at 25 s, an S-curve of two quarter circles of
    radius 1.5 m (right, then left), stop at 35 s, accelerate into a straight line again."""

    radius: float = 1.5
    breakpoints: tuple[float, ...] = (5.0, 20.0, 25.0, 30.0, 35.0, 40.0)

    def __call__(self, t):
        t = np.asarray(t, dtype=float)
        v = np.zeros_like(t)
        vd = np.zeros_like(t)
        w = np.zeros_like(t)
        wd = np.zeros_like(t)
        a = PI * t / 5
        b = 2 * PI * t / 5
        s1 = t < 5
        v[s1], vd[s1] = 0.25 * (1 - np.cos(a[s1])), 0.25 * PI / 5 * np.sin(a[s1])
        s2 = (t >= 5) & (t < 20)
        v[s2] = 0.5
        s3 = ((t >= 20) & (t < 25)) | ((t >= 35) & (t < 40))
        v[s3], vd[s3] = 0.25 * (1 + np.cos(a[s3])), -0.25 * PI / 5 * np.sin(a[s3])
        s4 = (t >= 25) & (t < 35)
        v[s4], vd[s4] = 0.15 * PI * (1 - np.cos(b[s4])), 0.15 * PI * 2 * PI / 5 * np.sin(b[s4])
        sign = np.where(t < 30, -1.0, 1.0)
        w[s4], wd[s4] = sign[s4] * v[s4] / self.radius, sign[s4] * vd[s4] / self.radius
        s5 = t >= 40
        v[s5] = 0.5
        return np.stack([v, w, vd, wd], axis=-1)


@dataclass(frozen=True)
class ConstantReference:
    """Constant v_r, w_r (a straight line or a circle)."""

    v_r: float = 0.0
    w_r: float = 0.0

    def __call__(self, t):
        t = np.asarray(t, dtype=float)
        z = np.zeros_like(t)
        return np.stack([z + self.v_r, z + self.w_r, z, z], axis=-1)


@dataclass(frozen=True)
class FunctionReference:
    """v_r(t), w_r(t) and their derivatives from four Python callables (vectorized over t)."""

    v_r: Callable
    w_r: Callable
    v_r_dot: Callable
    w_r_dot: Callable

    def __call__(self, t):
        t = np.asarray(t, dtype=float)
        cols = [np.broadcast_to(np.asarray(f(t), dtype=float), t.shape) for f in
                (self.v_r, self.w_r, self.v_r_dot, self.w_r_dot)]
        return np.stack(cols, axis=-1)


class SampledReference:
    """A reference from sampled arrays: t, v_r, w_r and (optionally) their derivatives.

    Values are interpolated piecewise-cubically (Hermite, with the given or finite-difference
    derivatives), so that v_r_dot and w_r_dot are the derivatives of the v_r and w_r used.
    """

    def __init__(self, t, v_r, w_r, v_r_dot=None, w_r_dot=None) -> None:
        t = np.asarray(t, dtype=float)
        if t.ndim != 1 or t.size < 2 or np.any(np.diff(t) <= 0):
            raise InputError("sampled reference: t must be strictly increasing with at least 2 samples")
        arrs = []
        for name, a in (("v_r", v_r), ("w_r", w_r), ("v_r_dot", v_r_dot), ("w_r_dot", w_r_dot)):
            if a is None:
                arrs.append(None)
                continue
            a = np.asarray(a, dtype=float)
            if a.shape != t.shape:
                raise InputError(f"sampled reference: {name} has shape {a.shape}, expected {t.shape}")
            if not np.all(np.isfinite(a)):
                raise InputError(f"sampled reference: {name} contains NaN or inf at index {np.flatnonzero(~np.isfinite(a))[0]}")
            arrs.append(a)
        self.t = t
        self.v, self.w = arrs[0], arrs[1]
        self.vd = arrs[2] if arrs[2] is not None else np.gradient(self.v, t)
        self.wd = arrs[3] if arrs[3] is not None else np.gradient(self.w, t)

    def _hermite(self, y, dy, t):
        k = np.clip(np.searchsorted(self.t, t, side="right") - 1, 0, self.t.size - 2)
        t0, t1 = self.t[k], self.t[k + 1]
        h = t1 - t0
        s = np.clip((t - t0) / h, 0.0, 1.0)
        h00, h10, h01, h11 = 2 * s**3 - 3 * s**2 + 1, s**3 - 2 * s**2 + s, -2 * s**3 + 3 * s**2, s**3 - s**2
        val = h00 * y[k] + h10 * h * dy[k] + h01 * y[k + 1] + h11 * h * dy[k + 1]
        d00, d10, d01, d11 = 6 * s**2 - 6 * s, 3 * s**2 - 4 * s + 1, -6 * s**2 + 6 * s, 3 * s**2 - 2 * s
        der = (d00 * y[k] + d01 * y[k + 1]) / h + d10 * dy[k] + d11 * dy[k + 1]
        return val, der

    def __call__(self, t):
        t = np.asarray(t, dtype=float)
        v, vd = self._hermite(self.v, self.vd, t)
        w, wd = self._hermite(self.w, self.wd, t)
        return np.stack([v, w, vd, wd], axis=-1)


def half_step_samples(reference, t0: float, dt: float, n_steps: int) -> np.ndarray:
    """The reference at t0 + k dt / 2, k = 0 .. 2 n_steps: what an RK4 loop needs."""
    t = t0 + 0.5 * dt * np.arange(2 * n_steps + 1)
    return np.ascontiguousarray(reference(t), dtype=float)
