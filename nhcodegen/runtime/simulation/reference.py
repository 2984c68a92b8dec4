"""Reference inputs u_r(t) with their exact time derivatives, for the controller's reference robot.

A reference is any object with ``names`` (the controller's reference inputs u_r, e.g. ("v_r", "w_r"))
and ``__call__(t)``, which takes a scalar or an array of times and returns rows of
(u_r..., u_r_dot...) — the order of the generated module's REF_NAMES. ``breakpoints`` (optional)
lists the times where the reference has a kink, so that adaptive integrators stop there.

Shipped: constant values, expressions of t (scenario text, parsed safely, derivatives exact),
sampled arrays (interpolated with their derivatives), Python callables, and smoothed waypoint paths
(planning.path_reference).
"""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
from functools import lru_cache

import numpy as np

from nhcodegen.errors import InputError
from nhcodegen.runtime.simulation.expression import Vectorized, parse_signals, signal_function


class ConstantReference:
    """Constant reference inputs (a straight line or a circle for a unicycle-like reference robot)."""

    def __init__(self, values: Mapping[str, float]) -> None:
        self.names = tuple(values)
        self.values = np.array([float(v) for v in values.values()])
        self.breakpoints: tuple[float, ...] = ()

    def __call__(self, t):
        t = np.asarray(t, dtype=float)
        row = np.concatenate([self.values, np.zeros_like(self.values)])
        return np.broadcast_to(row, (*t.shape, row.size)).copy()

    def __repr__(self) -> str:
        return f"ConstantReference({dict(zip(self.names, self.values.tolist(), strict=True))})"


@lru_cache(maxsize=128)
def _compiled_signals(exprs: tuple, constants: tuple, where: str):
    """(CasADi function t -> [u_r, u_r_dot], breakpoints, its numpy evaluator) of the texts, parsed once per
    process (parsing and differentiating cost more than the C simulation itself)."""
    names = tuple(k for k, _ in exprs)
    t, sx, breakpoints = parse_signals(dict(exprs), where, dict(constants))
    f = signal_function(names, sx, t, derivatives=True)
    return f, breakpoints, Vectorized(f)


class ExpressionReference:
    """u_r(t) from expressions of t (see expression.py), u_r_dot by exact differentiation."""

    def __init__(self, exprs: Mapping[str, str], constants: Mapping[str, float] | None = None,
                 where: str = "reference") -> None:
        self.names = tuple(exprs)
        self.exprs = dict(exprs)
        self.constants = dict(constants or {})
        self.where = where
        key = (tuple(self.exprs.items()), tuple(self.constants.items()), where)
        try:
            hash(key)
        except TypeError:  # not text (a list, a table): parsed uncached, for the parser's one-line error
            self.function, self.breakpoints, self._eval = _compiled_signals.__wrapped__(*key)
        else:
            self.function, self.breakpoints, self._eval = _compiled_signals(*key)

    def __call__(self, t):
        return self._eval(t)

    def __reduce__(self):  # rebuilt from its text in another process (sweeps)
        return (ExpressionReference, (self.exprs, self.constants, self.where))

    def __repr__(self) -> str:
        return f"ExpressionReference({self.exprs}, constants={self.constants})"


class FunctionReference:
    """u_r(t) and u_r_dot(t) from Python callables (vectorized over t), one pair per name."""

    def __init__(self, names: Sequence[str], values: Sequence[Callable], derivatives: Sequence[Callable],
                 breakpoints: Sequence[float] = ()) -> None:
        if not (len(names) == len(values) == len(derivatives)):
            raise InputError("function reference: give one value and one derivative callable per name")
        self.names = tuple(names)
        self.fns = (*values, *derivatives)
        self.breakpoints = tuple(breakpoints)

    def __call__(self, t):
        t = np.asarray(t, dtype=float)
        cols = [np.broadcast_to(np.asarray(f(t), dtype=float), t.shape) for f in self.fns]
        return np.stack(cols, axis=-1)


class SampledReference:
    """A reference from sampled arrays: t, each input and (optionally) its derivative.

    Values are interpolated piecewise-cubically (Hermite, with the given or finite-difference
    derivatives), so that the derivatives are those of the values used. ``t_end`` of a run must lie
    within the samples (checked by :meth:`check_horizon`); nothing is extrapolated.
    """

    def __init__(self, t, values: Mapping[str, object], derivatives: Mapping[str, object] | None = None,
                 where: str = "sampled reference") -> None:
        t = np.asarray(t, dtype=float)
        if t.ndim != 1 or t.size < 2:
            raise InputError(f"{where}: t must have at least 2 samples")
        if not np.all(np.isfinite(t)):
            raise InputError(f"{where}: t contains NaN or inf at index {int(np.flatnonzero(~np.isfinite(t))[0])}")
        if np.any(np.diff(t) <= 0):
            raise InputError(f"{where}: t must be strictly increasing (row {int(np.flatnonzero(np.diff(t) <= 0)[0]) + 2})")
        derivatives = dict(derivatives or {})
        self.names = tuple(values)
        self.t = t
        self.where = where
        self.v, self.d = [], []
        for name in self.names:
            a = self._column(name, values[name])
            self.v.append(a)
            d = derivatives.get(name)
            self.d.append(self._column(f"{name}_dot", d) if d is not None else np.gradient(a, t))
        self.breakpoints: tuple[float, ...] = ()

    def _column(self, name, a) -> np.ndarray:
        a = np.asarray(a, dtype=float)
        if a.shape != self.t.shape:
            raise InputError(f"{self.where}: {name} has shape {a.shape}, expected {self.t.shape}")
        if not np.all(np.isfinite(a)):
            raise InputError(f"{self.where}: {name} contains NaN or inf at index {np.flatnonzero(~np.isfinite(a))[0]}")
        return a

    def check_horizon(self, t_end: float) -> None:
        """InputError unless the samples cover [0, t_end]."""
        if t_end > self.t[-1] * (1 + 1e-12) or self.t[0] > 0:
            raise InputError(f"{self.where}: the samples cover [{self.t[0]:g}, {self.t[-1]:g}] s, "
                             f"shorter than the run [0, {t_end:g}] s")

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
        pairs = [self._hermite(y, dy, t) for y, dy in zip(self.v, self.d, strict=True)]
        return np.stack([p[0] for p in pairs] + [p[1] for p in pairs], axis=-1)


def check_names(reference, names: Sequence[str], where: str) -> None:
    """The signal must give exactly ``names`` (the controller's u_r, or the plant's inputs)."""
    want = tuple(names)
    got = tuple(getattr(reference, "names", want))
    if got != want:
        raise InputError(f"{where}: the reference gives ({', '.join(got)}), the controller takes ({', '.join(want)})")


def half_step_samples(reference, t0: float, dt: float, n_steps: int) -> np.ndarray:
    """The reference at t0 + k dt / 2, k = 0 .. 2 n_steps: what an RK4 loop needs."""
    t = t0 + 0.5 * dt * np.arange(2 * n_steps + 1)
    return np.ascontiguousarray(reference(t), dtype=float)
