"""The new designs' shipped scenarios as Scenario objects, whatever the runtime of this checkout reads.

The scenario files use the optional keys `controller`, `[metrics]` and `[reference] kind = "expression"`;
where the runtime does not read them yet, they are mapped here onto today's Scenario (the controller's
generated module as the robot, an expression reference as a FunctionReference, parsed with sympy: the
text is ours). Returns the scenario and its metric segment boundaries.
"""

from __future__ import annotations

import numpy as np
import sympy as sp

from nhcodegen.errors import ScenarioError
from nhcodegen.runtime.loader import generated_module
from nhcodegen.runtime.reference import FunctionReference
from nhcodegen.runtime.scenario import from_dict, read_toml

NEW_KEYS = ("controller", "metrics")


def _expression_reference(spec: dict) -> FunctionReference:
    t = sp.Symbol("t")
    v, w = (sp.sympify(spec.get(k, "0"), locals={"t": t}) for k in ("v_r", "w_r"))
    f = [sp.lambdify(t, e, "numpy") for e in (v, w, sp.diff(v, t), sp.diff(w, t))]
    return FunctionReference(*(lambda tt, g=g: np.broadcast_to(g(tt), np.shape(tt)) for g in f))


def load(name: str):
    """(Scenario, segment boundaries) of the shipped scenario ``name``."""
    data, path = read_toml(name)
    segments = tuple(data.get("metrics", {}).get("segments", ()))
    try:
        return from_dict(data, src=path.name, base=path.parent), segments
    except ScenarioError:
        pass
    data = {k: v for k, v in data.items() if k not in NEW_KEYS}
    raw = read_toml(name)[0]
    if "controller" in raw:
        data["robot"] = generated_module(raw["robot"]).CONTROLLERS[raw["controller"]]
    ref = data.get("reference", {})
    expr = ref.get("kind") == "expression"
    if expr:
        data.pop("reference")
    sc = from_dict(data, src=path.name, base=path.parent)
    if expr:
        sc = sc.with_(reference=_expression_reference(ref))
    return sc, segments
