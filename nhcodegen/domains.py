"""Admissible values of parameters and gains, declared in a description (``domains=``) and checked by
the runtime before a run (no sympy here: the runtime imports it)."""

from __future__ import annotations

import math

from nhcodegen.errors import ModelError

DOMAIN_WORDS = ("positive", "nonnegative", "nonzero")
CONDITION_WORDS = (*DOMAIN_WORDS, "zero")  # a controller's conditions on its reference may also ask for zero


def check_domains(domains, names, model: str, what: str = "domain",
                  words: tuple[str, ...] = DOMAIN_WORDS) -> dict[str, str]:
    """Domains as the generated module declares them: name -> "positive" | "nonnegative" | "nonzero" | "[lo, hi]"
    (``words`` may add "zero", for the conditions a controller puts on its reference)."""
    known = {str(n) for n in names}
    out = {}
    allowed = f"one of {', '.join(words)} or (low, high)"
    if not hasattr(domains, "items"):
        raise ModelError(model, f"{what} must be a dict {{name: rule}}, got {domains!r}")
    for k, rule in dict(domains).items():
        k = str(k)
        if k not in known:
            raise ModelError(model, f"{what} given for '{k}', which is not among {', '.join(sorted(known))}")
        if isinstance(rule, str) and rule.startswith("[") and rule.endswith("]"):  # as written here before
            try:
                rule = interval(rule)
            except ValueError:
                raise ModelError(model, f"{what} of '{k}' must be {allowed}") from None
        if isinstance(rule, str):
            if rule not in words:
                raise ModelError(model, f"{what} of '{k}' must be {allowed}")
            out[k] = rule
        elif isinstance(rule, tuple | list) and len(rule) == 2 and all(isinstance(x, int | float) for x in rule):
            lo, hi = (float(x) for x in rule)
            if not (math.isfinite(lo) and math.isfinite(hi)) or not lo < hi:
                raise ModelError(model, f"{what} of '{k}': (low, high) must be finite with low < high, got {tuple(rule)}")
            out[k] = f"[{lo!r}, {hi!r}]"
        else:
            raise ModelError(model, f"{what} of '{k}' must be {allowed}")
    return out


def in_domain(value: float, rule: str) -> bool:
    """Whether ``value`` satisfies a declared domain (see check_domains)."""
    if rule == "positive":
        return value > 0
    if rule == "nonnegative":
        return value >= 0
    if rule == "nonzero":
        return value != 0
    lo, hi = interval(rule)
    return lo <= value <= hi


def interval(rule: str) -> tuple[float, float]:
    """The bounds of an interval rule "[lo, hi]" (as check_domains writes it)."""
    lo, hi = (float(x) for x in rule.strip("[]").split(","))
    return lo, hi


def describe(rule: str) -> str:
    """The rule in words, for messages: 'positive', 'in [-1.5, 1.5]'."""
    return rule if not rule.startswith("[") else f"in {rule}"
