"""The arguments of a plant's advance(): the inputs tau held for a duration (shared by both plants)."""

from __future__ import annotations

import math

import numpy as np

from nhcodegen.errors import InputError


def held_inputs(m, tau, duration: float) -> np.ndarray:
    """tau as a TAU_NAMES vector for an interval of ``duration`` s, or InputError naming what is wrong."""
    if isinstance(duration, bool) or not isinstance(duration, int | float) or not math.isfinite(duration) \
            or duration <= 0:
        raise InputError(f"plant advance: the duration must be a positive number of seconds, got {duration!r}")
    out = np.asarray(tau, dtype=float).ravel()
    if out.shape != (len(m.TAU_NAMES),):
        raise InputError(f"plant advance: tau needs {len(m.TAU_NAMES)} entries ({', '.join(m.TAU_NAMES)}), "
                         f"got {out.size}")
    return out
