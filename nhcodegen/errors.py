"""The errors that nhcodegen raises for bad input.

Every message names the model (or scenario) and the offending item, so that a user sees
"diffdrive: A(q) has rank 2, expected 3" rather than a deep sympy traceback.
"""

from __future__ import annotations


class NhcodegenError(Exception):
    """Base class of every error the toolchain raises on purpose."""


class ModelError(NhcodegenError):
    """A robot description that violates an assumption of the derivation (eqs. 1-8)."""

    def __init__(self, model: str, message: str) -> None:
        self.model = model
        super().__init__(f"{model}: {message}")


class ControllerError(ModelError):
    """A kinematic controller description that violates Assumptions III.1-III.3."""


class ScenarioError(NhcodegenError):
    """A scenario file or object with a missing, misspelled or invalid entry."""


class InputError(NhcodegenError, ValueError):
    """A numeric input of the wrong shape, or with NaN/inf entries."""


class SimulationError(NhcodegenError, FloatingPointError):
    """A run whose state became non-finite (the message names the time and the state entry)."""


class PlantDiverged(SimulationError):
    """A plant whose state became non-finite (or whose engine reported an instability) at time ``t``."""

    def __init__(self, t: float, what: str) -> None:
        self.t = float(t)
        super().__init__(f"the plant diverged at t = {t:g} s ({what})")


class Interrupted(NhcodegenError):
    """A long run stopped by Ctrl-C; the message says what was finished and where it is kept."""
