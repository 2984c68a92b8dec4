"""What the controller measures at each sample: the true (q, nu) through encoders (angles quantized to
``counts`` per revolution, their rates by differences, optionally low-pass filtered) and Gaussian noise.

Encoder angles are floor(theta counts / 2 pi) 2 pi / counts, as an incremental encoder's count gives;
the rate of an encoder coordinate at sample k is (theta_k - theta_{k-1}) / T (the first sample reads the
initial nu, there being no earlier count), then, with ``rate_filter`` = tau_f > 0, the first-order filter
y_k = y_{k-1} + T / (tau_f + T) (raw_k - y_{k-1}) (backward Euler of tau_f y' + y = raw). Noise is added
after quantization to the coordinates and nu the [sensors] noise table names.
"""

from __future__ import annotations

import math

import numpy as np

from nhcodegen.runtime.sampled.settings import SensorSettings


class Sensors:
    """measure(q, nu) -> (q_m, nu_m) at successive samples ``period`` s apart."""

    def __init__(self, settings: SensorSettings, mod, period: float) -> None:
        self.settings = settings
        self.period = float(period)
        q_names, nu_names = tuple(mod.Q_NAMES), tuple(mod.NU_NAMES)
        self._enc = np.array([q_names.index(e) for e in settings.encoders], dtype=int)
        nu_index = tuple(mod.NU_INDEX)
        # the nu entries measured by differences: those whose coordinate carries an encoder
        self._diff = [(j, i) for j, i in enumerate(nu_index) if q_names[i] in settings.encoders]
        self._q_std = np.array([settings.noise.get(n, 0.0) for n in q_names])
        self._nu_std = np.array([settings.noise.get(n, 0.0) for n in nu_names])
        self._rng = np.random.default_rng(settings.seed)
        self._prev_q: np.ndarray | None = None
        self._rate: np.ndarray | None = None

    @property
    def exact(self) -> bool:
        """True when the measurement is the true state."""
        s = self.settings
        return s.encoder_counts is None and not any(v > 0 for v in s.noise.values())

    def quantize(self, q: np.ndarray) -> np.ndarray:
        """q with every encoder coordinate rounded down to its last count."""
        counts = self.settings.encoder_counts
        if counts is None or not self._enc.size:
            return q
        out = q.copy()
        step = 2 * math.pi / counts
        out[self._enc] = np.floor(q[self._enc] / step) * step
        return out

    def measure(self, q, nu) -> tuple[np.ndarray, np.ndarray]:
        q, nu = np.asarray(q, dtype=float), np.asarray(nu, dtype=float)
        q_m = self.quantize(q)
        nu_m = nu.copy()
        if self._diff:
            if self._prev_q is None:
                raw = np.array([nu[j] for j, _ in self._diff])
            else:
                raw = np.array([(q_m[i] - self._prev_q[i]) / self.period for _, i in self._diff])
            tf = self.settings.rate_filter
            if tf > 0 and self._rate is not None:
                raw = self._rate + self.period / (tf + self.period) * (raw - self._rate)
            self._rate = raw
            for (j, _), v in zip(self._diff, raw, strict=True):
                nu_m[j] = v
        self._prev_q = q_m
        if self._q_std.any():
            q_m = q_m + self._q_std * self._rng.standard_normal(q_m.size)
        if self._nu_std.any():
            nu_m = nu_m + self._nu_std * self._rng.standard_normal(nu_m.size)
        return q_m, nu_m
