"""The validators of values read from scenario and planning files (numbers, table keys): every bad
value ends in one line naming the file, the key and the rule; and of vectors given by name."""

from __future__ import annotations

import math
from collections.abc import Mapping

from nhcodegen.errors import InputError, ScenarioError, closest


def by_name(what: str, values, names) -> object:
    """``values`` in the order of ``names`` when it is a mapping of them (as Scenario.design() gives the
    design), else ``values`` itself; InputError naming what is missing or unknown."""
    if not isinstance(values, Mapping):
        return values
    missing = [n for n in names if n not in values]
    extra = sorted(str(k) for k in values if k not in set(names))
    if missing or extra:
        raise InputError(f"{what} " + "; ".join(([f"lacks {', '.join(repr(n) for n in missing)}"] if missing else [])
                                                + ([f"has unknown {', '.join(extra)}"] if extra else []))
                         + f" (expected {', '.join(names)})")
    return [values[n] for n in names]


def number(value, key: str, where: str, *, positive: bool = False, nonnegative: bool = False, integer: bool = False,
           low: float | None = None, high: float | None = None) -> float:
    """``value`` as a finite float (an int when ``integer``), or a ScenarioError "<where>: key '<key>' ..."."""
    if isinstance(value, bool) or not isinstance(value, int | float):
        raise ScenarioError(f"{where}: key '{key}' must be a number, got {value!r}")
    if integer and (not float(value).is_integer() or (isinstance(value, float) and not math.isfinite(value))):
        raise ScenarioError(f"{where}: key '{key}' must be an integer, got {value!r}")
    try:
        v = float(value)
    except OverflowError:
        raise ScenarioError(f"{where}: key '{key}' is too large ({len(str(abs(value)))} digits)") from None
    if not math.isfinite(v):
        raise ScenarioError(f"{where}: key '{key}' is not a finite number ({v})")
    if positive and v <= 0:
        raise ScenarioError(f"{where}: key '{key}' must be positive, got {v:g}")
    if nonnegative and v < 0:
        raise ScenarioError(f"{where}: key '{key}' must not be negative, got {v:g}")
    if low is not None and v < low:
        raise ScenarioError(f"{where}: key '{key}' must be at least {low:g}, got {v:g}")
    if high is not None and v > high:
        raise ScenarioError(f"{where}: key '{key}' must be at most {high:g}, got {v:g}")
    return int(v) if integer else v


def suggest(key: str, options) -> str:
    """' (did you mean 'x'?)' for a misspelled key, or ''."""
    close = closest(key, options)
    return f" (did you mean '{close}'?)" if close else ""


def check_keys(table: dict, allowed, section: str, where: str) -> None:
    """A ScenarioError "<where>: unknown key '<section>.<k>'" (with a suggestion) for a key not in ``allowed``."""
    for k in table:
        if k not in allowed:
            raise ScenarioError(f"{where}: unknown key '{section}.{k}'{suggest(k, allowed)}")


def physical_values(mod, robot: str, physical) -> dict[str, float]:
    """The physical parameters of the generated module ``mod``: PHYSICAL_DEFAULTS updated by ``physical``
    (None, a mapping by name, or a vector in PHYSICAL_NAMES order, of anything float() takes: numpy and
    sympy numbers, "0.75"); each value finite and inside the domain the description declares (DOMAINS),
    else one InputError naming it."""
    import numpy as np

    from nhcodegen.domains import describe, in_domain

    values = {k: float(v) for k, v in dict(mod.PHYSICAL_DEFAULTS).items()}
    if physical is None:
        return values
    if isinstance(physical, Mapping):
        unknown = [str(k) for k in physical if k not in values]
        if unknown:
            raise InputError(f"{robot}: no physical parameter '{unknown[0]}'{suggest(unknown[0], values)} "
                             f"(PHYSICAL_NAMES: {', '.join(values)})")
        given = dict(physical)
    else:
        try:
            entries = list(np.asarray(physical, dtype=object).ravel())
        except TypeError:
            raise InputError(f"{robot}: physical must be a dict by name or a vector in PHYSICAL_NAMES order, "
                             f"got {physical!r}") from None
        if len(entries) != len(values):
            raise InputError(f"{robot}: physical has {len(entries)} entries, expected {len(values)} ({', '.join(values)})")
        given = dict(zip(values, entries, strict=True))
    domains = dict(getattr(mod, "DOMAINS", {}))
    for k, v in given.items():
        try:
            x = float(v)
        except (TypeError, ValueError, OverflowError):
            raise InputError(f"{robot}: physical parameter '{k}' must be a number, got {v!r}") from None
        if not math.isfinite(x):
            raise InputError(f"{robot}: physical parameter '{k}' is not a finite number ({x})")
        rule = domains.get(k)
        if rule and not in_domain(x, rule):
            raise InputError(f"{robot}: physical parameter '{k}' = {x:g} must be {describe(rule)} "
                             f"(the domain {robot} declares)")
        values[k] = x
    return values
