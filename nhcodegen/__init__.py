"""nhcodegen: verified controller and simulator code for nonholonomic robots.

``load(robot, backend)`` gives a robot's generated functions; ``simulate(scenario, ...)`` runs a
scenario. Neither imports sympy: the symbolic pipeline (nhcodegen.pipeline) runs at `make derive`.
"""

from __future__ import annotations

from nhcodegen.version import __version__

__all__ = ["__version__", "load", "simulate"]


def load(robot: str, backend: str = "python"):
    """The generated functions of ``robot`` ("python" or "c" backend); see nhcodegen.runtime.loader."""
    from nhcodegen.runtime.loader import load as _load

    return _load(robot, backend)


def simulate(scenario, backend: str = "python", method: str = "rk4", **options):
    """Run a scenario (a shipped name, a TOML path or a Scenario); see nhcodegen.runtime.simulate."""
    from nhcodegen.runtime.simulation.simulate import simulate as _simulate

    return _simulate(scenario, backend=backend, method=method, **options)
