"""The user's adaptive kinematic controller (Assumption III.1, eqs. 10-12).

It states the reference robot (its state q_r, inputs u_r and kinematics q_r_dot = f(q_r, u_r), e.g.
eq. 33), the estimates a_hat with the true values a they estimate, the control nu_c(q, q_r, a_hat, u_r)
(eq. 10), the update laws a_hat_dot = T(q, q_r, a_hat, u_r) (eq. 11), the Lyapunov function
V1(q, q_r, a_tilde) (eq. 12), its design gains, and named extra outputs (e.g. the errors of eq. 34).

``gains`` holds every design parameter in the order of the generated PARAM_NAMES, including those of
Theorem III.1: ``k_d`` (K_d = k_d I in eq. 13), ``gamma`` (Gamma = gamma I, eq. 16) and ``lambda_``
(Lambda_i = lambda I, eq. 15; named ``lambda`` in the generated code).

Declarations the runtime reads (nothing about a controller is written into shared code):

- ``name``: the controller's name; a robot may carry several (``controllers = [...]`` in its
  description), and a scenario picks one by name (``controller = "..."``).
- ``errors``: the name of the output group holding the tracking errors (default: the first group of
  ``outputs``); metrics, sweeps and figures report it.
- ``pose``: the reference robot's planar pose among ``q_r`` as (x, y, heading), when it has one; with
  the robot's own ``pose`` it gives the x-y figure, and when ``q_r_dot`` is the unicycle kinematics of
  that pose with ``u_r`` = (forward speed, turn rate), waypoint and planned-path references can drive it.
- ``domains``: the admissible values of the gains ("positive", "nonnegative", "nonzero" or (low,
  high)), e.g. the signs the controller's Lyapunov argument needs; Theorem III.1's own gains k_d,
  gamma and lambda_ are always positive. Entries of q_r and a_hat may be given too (e.g. a filter
  state of the reference that stays in [0, 1]): the Lyapunov check samples them there, and a scenario
  whose initial value lies outside is refused.
- ``projections``: estimate -> (threshold, bound) for estimates kept up by a projection (e.g. eq. 47):
  the projection acts where the estimate is at or below ``threshold`` and guarantees that it never
  falls below ``bound`` once it starts at or above it (e.g. eq. 51); both expressions of the gains.

What the Lyapunov check (nhcodegen/control/lyapunov.py) reads:

- ``dissipation``: W with the claim V1_dot = -W, W >= 0 along the kinematic closed loop (eq. 12);
  proved exactly where the check can, sampled always.
- ``assumes``: {gain: expression of the true parameters} that the claim holds under, e.g.
  ``{r_n: r}`` for a law given the kinematics as design gains; the check of V1 substitutes it.
- ``admissible``: {symbol: (low, high)} for the check's random points, for entries of q, q_r, u_r and
  a_hat whose admissible set is not the default; an estimate with a declared projection is sampled
  above its bound.

What the controller asks of its reference (rules as for ``domains``, plus "zero"; keys are entries of
u_r or their derivatives ``<u>_dot``), declared in the generated module and checked by every run:

- ``requires``: where the claim V1_dot <= 0 holds, e.g. {v_r: "nonnegative"} for a forward-only
  design. The Lyapunov check samples u_r there, and a run whose reference leaves it is refused.
- ``converges_if``: what the convergence result (e -> 0) asks of the reference eventually, e.g.
  {w_r: "zero", v_r: "positive"} for Theorem IV.1. A run whose reference does not satisfy it near its
  end (runtime/simulation/conditions.py says how "eventually" is judged) gets a note in its metrics and
  on the command line (not an error: the loop stays stable, the errors need not vanish).

How nu_c_dot is evaluated (optional): ``chain``, an :class:`ErrorChain`, writes nu_c through
intermediate coordinates z (e.g. the errors of eq. 34 and cos, sin of e3) whose time derivative is
known in a short closed form (the error dynamics). The generated nu_c_dot then applies the chain rule
through z, (d nu_c / d z) z_dot + the rest, instead of through the expressions of z in q and q_r: the
same exact derivative in fewer operations. ``make derive`` checks both claims at random points.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field

import sympy as sp

from nhcodegen.errors import ControllerError


@dataclass(frozen=True)
class ErrorChain:
    """nu_c = ``nu_c``(z, q, q_r, a_hat, u_r) with z = ``values``(q, q_r) bound to ``symbols``, and
    ``rates`` = dz/dt in z, q, q_dot, q_r and u_r: the exact chain rule (d z / d q) q_dot + (d z / d q_r)
    q_r_dot for any q_dot, with the controller's q_r_dot. Symbols of z should not be names of the
    robot or the controller (a leading underscore keeps them apart)."""

    symbols: tuple[sp.Symbol, ...]
    values: sp.Matrix
    rates: sp.Matrix
    nu_c: sp.Matrix
    T: sp.Matrix | None = None  # the update laws in z too: the closed loop then shares their terms with nu_c
    V1: sp.Expr | None = None  # V1 in z: dV1/dq S_hat of eqs. (13), (15) through z's rates
    # symbols the rates may use for expressions linear in q_dot (a pose's forward, sideways and turn
    # rates), bound to ``velocity_values`` before them; along the closed loop's q_dot = S(q) nu the
    # values are put in the trig normal form (the sideways rate of a unicycle's pose is then 0)
    velocity: tuple[sp.Symbol, ...] = ()
    velocity_values: sp.Matrix | None = None

    def full_rates(self) -> sp.Matrix:
        """The rates with the velocity symbols' values put in: in z, q, q_dot, q_r and u_r."""
        if self.velocity_values is None:
            return self.rates
        return self.rates.xreplace(dict(zip(self.velocity, self.velocity_values, strict=True)))

    def __post_init__(self) -> None:
        object.__setattr__(self, "symbols", tuple(self.symbols))
        for name in ("values", "rates", "nu_c", "T"):
            if getattr(self, name) is not None:
                object.__setattr__(self, name, sp.Matrix(getattr(self, name)))
        if self.V1 is not None:
            object.__setattr__(self, "V1", sp.sympify(self.V1))
        object.__setattr__(self, "velocity", tuple(self.velocity))
        if self.velocity_values is not None:
            object.__setattr__(self, "velocity_values", sp.Matrix(self.velocity_values))
        if len(self.velocity) != (self.velocity_values.rows if self.velocity_values is not None else 0):
            raise ControllerError("the error chain", f"{len(self.velocity)} velocity symbols need as many values")
        n = len(self.symbols)
        if self.values.shape != (n, 1) or self.rates.shape != (n, 1):
            raise ControllerError("the error chain", f"{n} symbols need {n} values and {n} rates, got "
                                  f"{self.values.rows} and {self.rates.rows}")


@dataclass
class KinematicController:
    q_r: Sequence[sp.Symbol]
    q_r_dot: sp.Matrix
    u_r: Sequence[sp.Symbol]
    a_hat: Sequence[sp.Symbol]
    a: Sequence[sp.Expr]
    nu_c: sp.Matrix
    T: sp.Matrix
    V1: sp.Expr
    gains: Mapping[sp.Symbol, float]
    outputs: Mapping[str, tuple[Sequence[str], sp.Matrix]] = field(default_factory=dict)
    equations: Mapping[str, str] = field(default_factory=dict)
    units: Mapping[str, str] = field(default_factory=dict)
    name: str = "default"
    errors: str | None = None
    pose: Sequence[sp.Symbol] | None = None
    description: str = ""
    projections: Mapping[sp.Symbol, tuple[sp.Expr, sp.Expr]] = field(default_factory=dict)
    domains: Mapping[sp.Symbol, object] = field(default_factory=dict)
    dissipation: sp.Expr | None = None
    assumes: Mapping[sp.Symbol, sp.Expr] = field(default_factory=dict)
    admissible: Mapping[sp.Symbol, tuple[float, float]] = field(default_factory=dict)
    requires: Mapping[sp.Symbol, object] = field(default_factory=dict)
    converges_if: Mapping[sp.Symbol, object] = field(default_factory=dict)
    chain: ErrorChain | None = None

    def __post_init__(self) -> None:
        if not str(self.name).isidentifier():
            raise ControllerError(f"controller {self.name!r}", "the name must be a Python identifier")
        self.q_r = tuple(self.q_r)
        self.u_r = tuple(self.u_r)
        self.a_hat = tuple(self.a_hat)
        self.a = tuple(sp.sympify(x) for x in self.a)
        self.q_r_dot = sp.Matrix(self.q_r_dot)
        self.nu_c = sp.Matrix(self.nu_c)
        self.T = sp.Matrix(self.T)
        self.V1 = sp.sympify(self.V1)
        self.gains = {sp.Symbol(str(k)): float(v) for k, v in dict(self.gains).items()}
        from nhcodegen.domains import check_domains

        public = {str(g): ("lambda" if str(g) == "lambda_" else str(g)) for g in self.gains}
        given = {public.get(str(k), str(k)): v for k, v in dict(self.domains).items()}
        theorem = ("k_d", "gamma", "lambda")
        given = {k: v for k, v in given.items() if k not in theorem or k in public.values()}
        states = [str(v) for v in (*self.q_r, *self.a_hat)]  # e.g. a filter state of the reference in [0, 1]
        used = {str(s) for e in (*self.nu_c, *self.T, self.V1) for s in sp.sympify(e).free_symbols}
        for k in given:
            if k not in public.values() and k not in states and k in used:
                raise ControllerError(f"controller '{self.name}'", f"'{k}' has a domain but no value in gains: give "
                                                                 f"gains={{{k}: ...}} (its default)")
        self.domains = check_domains(given, [*public.values(), *states], f"controller '{self.name}'")
        from nhcodegen.domains import describe, in_domain

        for g in theorem:  # Theorem III.1: K_d, Gamma, Lambda positive-definite
            if g in public.values():
                self.domains.setdefault(g, "positive")
        for g, v in self.gains.items():
            name = public.get(str(g), str(g))
            rule = self.domains.get(name)
            if rule and not in_domain(v, rule):
                raise ControllerError(f"controller '{self.name}'",
                                      f"gain '{name}' = {v:g} is outside its domain ({describe(rule)})")
        if self.dissipation is not None:
            self.dissipation = sp.sympify(self.dissipation)
        self.assumes = {sp.Symbol(str(k)): sp.sympify(v) for k, v in dict(self.assumes).items()}
        for k in self.assumes:
            if k not in self.gains:
                raise ControllerError(f"controller '{self.name}'", f"assumes relates '{k}', which is not one of its gains")
        self.admissible = {sp.Symbol(str(k)): (float(v[0]), float(v[1])) for k, v in dict(self.admissible).items()}
        from nhcodegen.domains import CONDITION_WORDS

        inputs = [str(u) for u in (*self.u_r, *self.u_r_dot)]
        where = f"controller '{self.name}'"
        self.requires = check_domains(self.requires, inputs, where, "requires", CONDITION_WORDS)
        self.converges_if = check_domains(self.converges_if, inputs, where, "converges_if", CONDITION_WORDS)
        if self.errors is None:
            self.errors = next(iter(self.outputs), None)
        elif self.errors not in self.outputs:
            raise ControllerError(f"controller '{self.name}'", f"errors = {self.errors!r} is not one of its outputs "
                                  f"({', '.join(self.outputs) or 'none'})")
        proj = {}
        for k, v in dict(self.projections).items():
            k = sp.Symbol(str(k))
            if k not in self.a_hat or not isinstance(v, tuple | list) or len(v) != 2:
                raise ControllerError(f"controller '{self.name}'", "projections maps an estimate a_hat to (threshold, bound)")
            proj[k] = (sp.sympify(v[0]), sp.sympify(v[1]))
        self.projections = proj
        if self.pose is not None:
            self.pose = tuple(sp.Symbol(str(p)) for p in self.pose)
            if len(self.pose) != 3 or any(p not in self.q_r for p in self.pose):
                raise ControllerError(f"controller '{self.name}'", "pose must name three entries of q_r (x, y, heading)")

    @property
    def u_r_dot(self) -> tuple[sp.Symbol, ...]:
        """The time derivatives of the reference inputs, named ``<u>_dot``."""
        return tuple(sp.Symbol(f"{u}_dot") for u in self.u_r)
