"""The errors that nhcodegen raises for bad input.

Every message names the model (or scenario) and the offending item, so that a user sees
"diffdrive: A(q) has rank 2, expected 3" rather than a deep sympy traceback.
"""

from __future__ import annotations


def closest(name: str, options) -> str | None:
    """The option nearest to a misspelled ``name`` (difflib's ratio at least 0.5), or None: what the
    "did you mean" of a message offers."""
    import difflib

    close = difflib.get_close_matches(name, sorted(options), n=1, cutoff=0.5)
    return close[0] if close else None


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


class Interrupted(NhcodegenError):
    """A long run stopped by Ctrl-C; the message says what was finished and where it is kept."""


class PlantDiverged(SimulationError):
    """A plant that became non-finite or unstable (a physics engine's warning): the run stops at ``t``.

    The message is one line naming the time; a loop records ``t`` and the message in metrics.json."""

    def __init__(self, t: float, message: str) -> None:
        self.t = float(t)
        self.reason = message
        super().__init__(f"the plant diverged at t = {self.t:.6g} s: {message}")
