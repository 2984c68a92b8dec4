"""The scenario tables of sampled-data control, validated against the generated module's names:

    [control]     rate = <Hz> (required), delay = <s>, torque_limit = <N m> | [per input],
                  anti_windup = false, compensate = false, integrator = "euler" | "rk4",
                  q_dot = "differences" | "estimated", q_dot_filter = <time constant, s>,
                  q_dot_blend = "lowpass" | "complementary"
    [sensors]     encoder_counts = <per revolution>, encoders = [coordinates] (default: the coordinates
                  whose rates are nu, NU_INDEX), rate_filter = <time constant, s>,
                  noise = { <coordinate or nu> = <std> }, seed = <int>
    [adaptation]  enabled = true, leakage = <sigma> | { <estimate> = <sigma> },
                  leakage_to = { <estimate> = <prior> } (default: the initial estimate), dead_zone = <e0>,
                  bounds = { <estimate> = [lo, hi] }, domain_bounds = false (true: every estimate whose
                  true value's sign the declared domains imply is kept on that side of 0, ESTIMATE_SIGNS)

Every bad value is a one-line ScenarioError naming the key.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from nhcodegen.errors import ScenarioError
from nhcodegen.runtime.scenario_values import number, suggest

CONTROL_KEYS = ("rate", "delay", "torque_limit", "anti_windup", "compensate", "integrator", "q_dot",
                "q_dot_filter", "q_dot_blend")
Q_DOT_BLENDS = ("lowpass", "complementary")
Q_DOT_SOURCES = ("differences", "estimated")
MAX_ENCODER_COUNTS = 2**40  # counts per revolution: beyond this an encoder is exact in double anyway
SENSOR_KEYS = ("encoder_counts", "encoders", "rate_filter", "noise", "seed")
ADAPTATION_KEYS = ("enabled", "leakage", "leakage_to", "dead_zone", "bounds", "domain_bounds")
# the box an estimate is projected onto when [adaptation] domain_bounds = true: the half-line that its true
# value's sign (ESTIMATE_SIGNS, implied by the declared domains) gives
SIGN_BOUNDS = {"positive": (0.0, np.inf), "nonnegative": (0.0, np.inf), "negative": (-np.inf, 0.0),
               "nonpositive": (-np.inf, 0.0)}
INTEGRATORS = ("euler", "rk4")


@dataclass(frozen=True)
class ControlSettings:
    """[control]: the sample rate [Hz], the measurement-to-actuation delay [s], the symmetric limit of each
    input (None: unlimited), whether adaptation stops while an input saturates, whether the controller
    predicts over the delay, the integrator of its own states, and where q_dot comes from: backward
    differences of the measured q (the nu entries from the measured nu), or S(q, theta_hat) nu."""

    rate: float
    delay: float = 0.0
    torque_limit: tuple[float, ...] | None = None
    anti_windup: bool = False
    compensate: bool = False
    integrator: str = "euler"
    q_dot: str = "differences"
    q_dot_filter: float = 0.0
    q_dot_blend: str = "lowpass"

    @property
    def period(self) -> float:
        return 1.0 / self.rate


@dataclass(frozen=True)
class SensorSettings:
    """[sensors]: encoder resolution (None: exact angles), the coordinates with encoders, the rate filter's
    time constant (0: plain differences), the noise std per measured name, the noise seed."""

    encoder_counts: int | None = None
    encoders: tuple[str, ...] = ()
    rate_filter: float = 0.0
    noise: dict[str, float] = field(default_factory=dict)
    seed: int = 0


@dataclass(frozen=True)
class RobustSettings:
    """[adaptation]'s robust modifications (all off by default: the paper's laws): sigma per estimate
    (ESTIMATE_NAMES order), the dead zone's radius on the tracking errors, projection bounds per estimate,
    the prior each leakage pulls its estimate to (default: the estimate's initial value)."""

    leakage: tuple[float, ...] | None = None
    dead_zone: float = 0.0
    bounds: dict[str, tuple[float, float]] = field(default_factory=dict)
    leakage_to: dict[str, float] = field(default_factory=dict)

    @property
    def active(self) -> bool:
        return self.leakage is not None or self.dead_zone > 0 or bool(self.bounds)


def _table(spec, section: str, keys, where: str) -> dict:
    if not isinstance(spec, dict):
        raise ScenarioError(f"{where}: [{section}] must be a table")
    for k in spec:
        if k not in keys:
            raise ScenarioError(f"{where}: unknown key '{section}.{k}'{suggest(k, keys)}")
    return spec


def _flag(spec: dict, key: str, section: str, where: str) -> bool:
    v = spec.get(key, False)
    if not isinstance(v, bool):
        raise ScenarioError(f"{where}: key '{section}.{key}' must be true or false, got {v!r}")
    return v


def control_settings(spec, mod, where: str) -> ControlSettings | None:
    """[control] checked against the module (TAU_NAMES for a per-input limit); None without the table."""
    if spec is None:
        return None
    spec = _table(spec, "control", CONTROL_KEYS, where)
    if "rate" not in spec:
        raise ScenarioError(f"{where}: missing key 'control.rate' (the sample rate, Hz)")
    rate = number(spec["rate"], "control.rate", where, positive=True)
    delay = number(spec.get("delay", 0.0), "control.delay", where, nonnegative=True)
    limit = None
    if "torque_limit" in spec:
        raw = spec["torque_limit"]
        n = len(mod.TAU_NAMES)
        if isinstance(raw, list):
            if len(raw) != n:
                raise ScenarioError(f"{where}: key 'control.torque_limit' must be one number or {n} "
                                    f"({', '.join(mod.TAU_NAMES)}), got {len(raw)}")
            limit = tuple(number(v, f"control.torque_limit[{i}]", where, positive=True) for i, v in enumerate(raw))
        else:
            limit = (number(raw, "control.torque_limit", where, positive=True),) * n
    integrator = spec.get("integrator", "euler")
    if integrator not in INTEGRATORS:
        raise ScenarioError(f"{where}: key 'control.integrator' must be one of {', '.join(INTEGRATORS)}, "
                            f"got {integrator!r}")
    q_dot = spec.get("q_dot", "differences")
    if q_dot not in Q_DOT_SOURCES:
        raise ScenarioError(f"{where}: key 'control.q_dot' must be one of {', '.join(Q_DOT_SOURCES)}, got {q_dot!r}")
    q_dot_filter = number(spec.get("q_dot_filter", 0.0), "control.q_dot_filter", where, nonnegative=True)
    blend = spec.get("q_dot_blend", "lowpass")
    if blend not in Q_DOT_BLENDS:
        raise ScenarioError(f"{where}: key 'control.q_dot_blend' must be one of {', '.join(Q_DOT_BLENDS)}, got {blend!r}")
    if "q_dot_blend" in spec and q_dot_filter <= 0:
        raise ScenarioError(f"{where}: key 'control.q_dot_blend' needs a filter (control.q_dot_filter > 0)")
    if q_dot == "estimated" and q_dot_filter > 0:
        raise ScenarioError(f"{where}: key 'control.q_dot_filter' filters q_dot by differences; with "
                            "control.q_dot = \"estimated\" (S(q, theta_hat) nu) it would be ignored: remove one")
    compensate = _flag(spec, "compensate", "control", where)
    if compensate and delay == 0:
        raise ScenarioError(f"{where}: key 'control.compensate' needs a delay (control.delay > 0)")
    anti_windup = _flag(spec, "anti_windup", "control", where)
    if anti_windup and limit is None:
        raise ScenarioError(f"{where}: key 'control.anti_windup' needs a torque limit (control.torque_limit)")
    return ControlSettings(rate, delay, limit, anti_windup, compensate, integrator, q_dot, q_dot_filter, blend)


def sensor_settings(spec, mod, where: str) -> SensorSettings:
    """[sensors] checked against Q_NAMES and NU_NAMES; exact measurements without the table."""
    if spec is None:
        return SensorSettings()
    spec = _table(spec, "sensors", SENSOR_KEYS, where)
    counts = None
    if "encoder_counts" in spec:
        counts = int(number(spec["encoder_counts"], "sensors.encoder_counts", where, integer=True, low=1,
                            high=MAX_ENCODER_COUNTS))
    q_names = tuple(mod.Q_NAMES)
    default = tuple(q_names[i] for i in mod.NU_INDEX)
    encoders = spec.get("encoders", list(default))
    if not isinstance(encoders, list) or not all(isinstance(e, str) for e in encoders):
        raise ScenarioError(f"{where}: key 'sensors.encoders' must be a list of coordinate names")
    for e in encoders:
        if e not in q_names:
            raise ScenarioError(f"{where}: key 'sensors.encoders': '{e}' is not a coordinate{suggest(e, q_names)}")
    units = getattr(mod, "UNITS", {})
    for e in encoders:
        if units.get(e, "rad") != "rad":
            raise ScenarioError(f"{where}: key 'sensors.encoders': '{e}' is in {units[e]}, not an angle: an encoder "
                                "counts the revolutions of an angle")
    twice = sorted({e for e in encoders if encoders.count(e) > 1})
    if twice:
        raise ScenarioError(f"{where}: key 'sensors.encoders' names {', '.join(twice)} twice")
    if "encoders" in spec and counts is None:
        raise ScenarioError(f"{where}: key 'sensors.encoders' needs sensors.encoder_counts (the counts per revolution); "
                            "without it the angles are exact and the list would be ignored")
    if counts is not None and not encoders:
        raise ScenarioError(f"{where}: key 'sensors.encoder_counts': name the coordinates with encoders "
                            "(sensors.encoders); this robot's nu are not rates of coordinates")
    rate_filter = number(spec.get("rate_filter", 0.0), "sensors.rate_filter", where, nonnegative=True)
    if rate_filter > 0 and counts is None:
        raise ScenarioError(f"{where}: key 'sensors.rate_filter' filters the encoders' differenced rates: it needs "
                            "sensors.encoder_counts (without encoders the rates are measured, and it would be ignored)")
    noise_spec = spec.get("noise", {})
    if not isinstance(noise_spec, dict):
        raise ScenarioError(f"{where}: key 'sensors.noise' must be a table of name = std")
    measured = (*q_names, *mod.NU_NAMES)
    noise = {}
    for k, v in noise_spec.items():
        if k not in measured:
            raise ScenarioError(f"{where}: unknown key 'sensors.noise.{k}' (a coordinate or nu){suggest(k, measured)}")
        noise[k] = number(v, f"sensors.noise.{k}", where, nonnegative=True)
    seed = spec.get("seed", 0)
    if isinstance(seed, bool) or not isinstance(seed, int) or seed < 0:
        raise ScenarioError(f"{where}: key 'sensors.seed' must be a non-negative integer")
    return SensorSettings(counts, tuple(encoders) if counts is not None else (), rate_filter, noise, seed)


def robust_settings(spec: dict, mod, where: str) -> RobustSettings:
    """The robust keys of [adaptation] (``enabled`` is read by the scenario), against ESTIMATE_NAMES."""
    est = tuple(mod.ESTIMATE_NAMES)
    leakage = None
    if "leakage" in spec:
        raw = spec["leakage"]
        if isinstance(raw, dict):
            for k in raw:
                if k not in est:
                    raise ScenarioError(f"{where}: unknown key 'adaptation.leakage.{k}' (an estimate){suggest(k, est)}")
            leakage = tuple(number(raw.get(n, 0.0), f"adaptation.leakage.{n}", where, nonnegative=True) for n in est)
        else:
            leakage = (number(raw, "adaptation.leakage", where, nonnegative=True),) * len(est)
    dead_zone = number(spec.get("dead_zone", 0.0), "adaptation.dead_zone", where, nonnegative=True)
    bounds_spec = spec.get("bounds", {})
    if not isinstance(bounds_spec, dict):
        raise ScenarioError(f"{where}: key 'adaptation.bounds' must be a table of estimate = [lo, hi]")
    bounds = {}
    for k, v in bounds_spec.items():
        if k not in est:
            raise ScenarioError(f"{where}: unknown key 'adaptation.bounds.{k}' (an estimate){suggest(k, est)}")
        if not isinstance(v, list) or len(v) != 2:
            raise ScenarioError(f"{where}: key 'adaptation.bounds.{k}' must be [lo, hi]")
        lo, hi = (number(x, f"adaptation.bounds.{k}", where) for x in v)
        if not lo < hi:
            raise ScenarioError(f"{where}: key 'adaptation.bounds.{k}' needs lo < hi")
        bounds[k] = (lo, hi)
    domain_bounds = spec.get("domain_bounds", False)
    if not isinstance(domain_bounds, bool):
        raise ScenarioError(f"{where}: key 'adaptation.domain_bounds' must be true or false")
    if domain_bounds:
        signs = getattr(mod, "ESTIMATE_SIGNS", None)
        if signs is None:
            raise ScenarioError(f"{where}: key 'adaptation.domain_bounds': module '{mod.ROBOT}' declares no "
                                f"ESTIMATE_SIGNS; derive it again (nhcodegen derive {mod.ROBOT_NAME})")
        if not signs:
            raise ScenarioError(f"{where}: key 'adaptation.domain_bounds': the declared domains of '{mod.ROBOT}' "
                                "imply the sign of no estimate (declare domains=, or give adaptation.bounds)")
        for n in est:
            if n in signs and n not in bounds:
                bounds[n] = SIGN_BOUNDS[signs[n]]
    prior_spec = spec.get("leakage_to", {})
    if not isinstance(prior_spec, dict):
        raise ScenarioError(f"{where}: key 'adaptation.leakage_to' must be a table of estimate = prior")
    prior = {}
    for k, v in prior_spec.items():
        if k not in est:
            raise ScenarioError(f"{where}: unknown key 'adaptation.leakage_to.{k}' (an estimate){suggest(k, est)}")
        prior[k] = number(v, f"adaptation.leakage_to.{k}", where)
    if prior and leakage is None:
        raise ScenarioError(f"{where}: key 'adaptation.leakage_to' needs a leakage (adaptation.leakage)")
    return RobustSettings(leakage, dead_zone, bounds, prior)


def bounds_arrays(robust: RobustSettings, mod) -> tuple[np.ndarray, np.ndarray] | None:
    """Lower and upper bounds per estimate (ESTIMATE_NAMES order; +-inf where none), or None."""
    if not robust.bounds:
        return None
    est = tuple(mod.ESTIMATE_NAMES)
    lo = np.array([robust.bounds.get(n, (-np.inf, np.inf))[0] for n in est])
    hi = np.array([robust.bounds.get(n, (-np.inf, np.inf))[1] for n in est])
    return lo, hi
