"""Kinematic controllers by name, for any robot whose pose moves as a unicycle (REF_UNICYCLE).

Each function here returns a :class:`KinematicController` for a given :class:`Robot` with a declared
``pose`` (x, y, heading) whose reduced velocities nu map to the pose's forward speed v and turn rate w
through the robot's own kinematics: with q_dot = S(q) nu, (v, w) = J nu where J = [[cos, sin, 0],
[0, 0, 1]] S_pose must be free of q (:func:`unicycle_map` finds J and nu = N (v, w), N = J^-1). The
reference robot is the unicycle of eq. (33), the errors those of eq. (34).

- :func:`paper`: Fukao et al.'s adaptive law (eqs. 35, 41, 44, 46-47 with the projection (47)). It
  needs N = [a1 n_v, a2 n_w] with constant vectors n_v, n_w (for the paper's robot a1 = 1/r, a2 = b/r
  of eq. 40, n_v = (1, 1), n_w = (1, -1)) and estimates a1, a2.
- :func:`kanayama`: Kanayama et al. (1990) with the kinematics known (eq. 35 through N); an unknown
  parameter in N is given to the law as a design gain ``<p>_n`` (nominal: the parameter's value) with
  ``assumes={<p>_n: p}``.
- :func:`curved` and :func:`scheduled`: the two adaptive laws of issue 12 (heading backstepping after
  Jiang & Nijmeijer 1997, and the paper's law scheduled on the reference's turn rate), N as for ``paper``.
- :func:`samson`: Samson's law with the kinematics known, V1 = (e1^2 + e2^2)/2 + e3^2/(2 K2),
  W = K1 e1^2 + (K3/K2) e3^2.

Every law keeps its V1, W, requires / converges_if, domains and gains, and goes through the
Lyapunov check of ``make derive`` as a hand-written one does. ``gains={...}`` overrides defaults by
name; ``name`` and ``description`` rename.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from dataclasses import dataclass

import sympy as sp

from nhcodegen.errors import ControllerError
from nhcodegen.model.controller import ErrorChain, KinematicController
from nhcodegen.model.robot import Robot
from nhcodegen.symbolic.checks import check_constraints
from nhcodegen.symbolic.reduction import null_space_S

__all__ = ["LAWS", "UnicycleMap", "by_name", "curved", "kanayama", "paper", "samson", "scheduled", "unicycle_map"]

REF_UNITS = {"x_r": "m", "y_r": "m", "phi_r": "rad", "v_r": "m/s", "w_r": "rad/s", "v_r_dot": "m/s^2",
             "w_r_dot": "rad/s^2"}
ERROR_UNITS = {"e1": "m", "e2": "m", "e3": "rad"}
SINC_TAYLOR = 1e-6  # e3^2 below which Samson's sin(e3)/e3 is its Taylor polynomial (error < e3^6/5040)


@dataclass(frozen=True)
class UnicycleMap:
    """nu = N (v, w) for a robot whose pose point moves as a unicycle; ``a``/``n`` the column factors
    N = [a[0] n[0], a[1] n[1]] when each column is a scalar times a constant vector (else None)."""

    N: sp.Matrix
    a: tuple[sp.Expr, sp.Expr] | None
    n: tuple[tuple[sp.Expr, ...], tuple[sp.Expr, ...]] | None


def _fail(robot: Robot, law: str, message: str) -> ControllerError:
    return ControllerError(robot.name, f"controller '{law}': {message}")


def unicycle_map(robot: Robot, law: str = "library") -> UnicycleMap:
    """N with nu = N (v, w), from S(q) (explicit, or solved from A(q) as eq. 4); one-line errors when the
    pose is missing, slides sideways, or (v, w) -> nu depends on q."""
    if robot.pose is None:
        raise _fail(robot, law, "the robot declares no pose (x, y, heading) for a unicycle reference")
    if len(robot.nu) != 2:
        raise _fail(robot, law, f"nu has {len(robot.nu)} entries; a unicycle reference needs 2 (v, w)")
    q = list(robot.q.q)
    if robot.S is not None:
        S = robot.S
    else:
        check_constraints(robot)  # dependent rows of A(q) say so, before the null space is sought
        S = null_space_S(robot.A, q, [q.index(c) for c in robot.independent_velocities or ()], robot.name)
    x, y, phi = robot.pose
    c, s = sp.cos(phi), sp.sin(phi)
    rows = [S.row(q.index(v)) for v in (x, y, phi)]
    J = sp.Matrix.vstack(c * rows[0] + s * rows[1], rows[2]).applyfunc(lambda e: sp.simplify(sp.trigsimp(e)))
    lateral = (-s * rows[0] + c * rows[1]).applyfunc(lambda e: sp.simplify(sp.trigsimp(e)))
    if any(e != 0 for e in lateral):
        raise _fail(robot, law, f"the pose point ({x}, {y}) has a sideways velocity ({sp.sstr(lateral.tolist())}): "
                                "it does not move as a unicycle")
    if J.free_symbols & set(q) or J.det() == 0:
        raise _fail(robot, law, f"(v, w) = J nu with J = {sp.sstr(J.tolist())} depending on q or singular")
    N = J.inv().applyfunc(sp.simplify)
    a, n = [], []
    for j in range(2):
        col = N.col(j)
        first = next((e for e in col if e != 0), None)
        vec = tuple(sp.simplify(e / first) for e in col) if first is not None else ()
        if first is None or not all(v.is_number for v in vec):
            return UnicycleMap(N, None, None)
        if sp.sign(first.subs(robot.parameters)) < 0:
            first, vec = -first, tuple(-v for v in vec)
        a.append(first)
        n.append(vec)
    return UnicycleMap(N, (a[0], a[1]), (n[0], n[1]))


class _Frame:
    """The symbols every law shares: the reference robot (eq. 33), the errors (eq. 34), the gains.

    A law is written in the error symbols ``E`` (e1, e2, e3 as symbols); :meth:`controller` puts the
    errors' expressions ``e`` into every expression the controller states and hands nu_c, written in
    the symbols, to the generated nu_c_dot as an :class:`ErrorChain` through the error dynamics
    (Kanayama et al. 1990) of a pose that moves as a unicycle, exact for any q_dot:

        e1_dot = w e2 - v + v_r cos e3,   e2_dot = -w e1 + v_r sin e3 - v_lat,   e3_dot = w_r - w,

    with v = cos(phi) x_dot + sin(phi) y_dot, v_lat = -sin(phi) x_dot + cos(phi) y_dot, w = phi_dot
    (v_lat is 0 along q_dot = S(q) nu, which unicycle_map checked), and d cos e3 = -sin e3 de3,
    d sin e3 = cos e3 de3."""

    def __init__(self, robot: Robot) -> None:
        x, y, phi = robot.pose  # type: ignore[misc]  # unicycle_map checked it
        self.x_r, self.y_r, self.phi_r = sp.symbols("x_r y_r phi_r")
        self.v_r, self.w_r = sp.symbols("v_r w_r")
        c, s = sp.cos(phi), sp.sin(phi)
        self.e = sp.Matrix([[c, s, 0], [-s, c, 0], [0, 0, 1]]) * sp.Matrix(
            [self.x_r - x, self.y_r - y, self.phi_r - phi])
        self.q_r_dot = sp.Matrix([self.v_r * sp.cos(self.phi_r), self.v_r * sp.sin(self.phi_r), self.w_r])
        self.a1_hat, self.a2_hat = sp.symbols("a1_hat a2_hat")
        self.E = sp.symbols("_e1 _e2 _e3")  # underscored: apart from every name of a robot or a law
        self._cs = sp.symbols("_cos_e3 _sin_e3")
        q = list(robot.q.q)
        x_dot, y_dot, phi_dot = (robot.q.dq[q.index(v)] for v in (x, y, phi))
        self._velocity = sp.symbols("_v _v_lat")  # the pose's forward and sideways rates
        self._velocity_values = sp.Matrix([c * x_dot + s * y_dot, -s * x_dot + c * y_dot])
        (v, v_lat), w = self._velocity, phi_dot
        E1, E2, _ = self.E
        # cos e3 and sin e3 as the symbols' values in sympy's sign: sin(phi_r - phi) is -sin(phi - phi_r),
        # the symbol stands for sin(phi - phi_r) and sin e3 for its negative, as in every other
        # expression of the law (so that the generated graph computes it once)
        self._trig: dict[sp.Expr, sp.Expr] = {}
        signs, values = [], []
        for f, z in zip((sp.cos, sp.sin), self._cs, strict=True):
            val = f(self.e[2])
            signs.append(-1 if val.could_extract_minus_sign() else 1)
            values.append(signs[-1] * val)
            self._trig[f(self.E[2])] = signs[-1] * z
        C3, S3 = self._trig[sp.cos(self.E[2])], self._trig[sp.sin(self.E[2])]  # cos e3, sin e3 in the symbols
        e3_dot = self.w_r - w
        self._rates = sp.Matrix([w * E2 + self.v_r * C3 - v, -w * E1 + self.v_r * S3 - v_lat, e3_dot,
                                 -signs[0] * S3 * e3_dot, signs[1] * C3 * e3_dot])
        self._values = sp.Matrix([*self.e, *values])

    def controller(self, **fields) -> KinematicController:
        """The KinematicController of ``fields`` written in the error symbols E: the errors' expressions
        put into nu_c, T, V1 and dissipation, and nu_c, T and V1 in E (cos e3, sin e3 as symbols) as the chain."""
        sub = dict(zip(self.E, self.e, strict=True))
        in_E = {k: sp.Matrix(fields[k]).xreplace(self._trig) for k in ("nu_c", "T")}
        V1_E = sp.sympify(fields["V1"]).xreplace(self._trig)
        for k in ("nu_c", "T", "V1", "dissipation"):
            if fields.get(k) is not None:
                fields[k] = fields[k].xreplace(sub)
        chain = ErrorChain((*self.E, *self._cs), self._values, self._rates, in_E["nu_c"], in_E["T"], V1_E,
                           self._velocity, self._velocity_values)
        return KinematicController(chain=chain, **fields)


def _gains(defaults: dict[str, float], given: Mapping | None, robot: Robot, law: str) -> dict[sp.Symbol, float]:
    out = {sp.Symbol(k): float(v) for k, v in defaults.items()}
    for k, v in dict(given or {}).items():
        key = "lambda_" if str(k) == "lambda" else str(k)
        if sp.Symbol(key) not in out:
            raise _fail(robot, law, f"unknown gain '{k}' (gains: {', '.join(str(g) for g in out)})")
        out[sp.Symbol(key)] = float(v)
    return out


def _adaptive_map(robot: Robot, law: str) -> UnicycleMap:
    um = unicycle_map(robot, law)
    if um.a is None:
        raise _fail(robot, law, f"nu = N (v, w) with N = {sp.sstr(um.N.tolist())}: the adaptive laws need each column of N "
                                "to be one parameter expression times a constant vector (a1 n_v, a2 n_w), as two wheels "
                                "of one radius give; the laws without a_hat (kanayama, samson) take this robot")
    return um


def _N_hat(um: UnicycleMap, a1_hat: sp.Symbol, a2_hat: sp.Symbol) -> sp.Matrix:
    """N with its column factors replaced by the estimates (eq. 41 for the paper's robot)."""
    n_v, n_w = um.n  # type: ignore[misc]
    return sp.Matrix([[a1_hat * n_v[i], a2_hat * n_w[i]] for i in range(2)])


def _known_kinematics(robot: Robot, um: UnicycleMap) -> tuple[sp.Matrix, dict, dict, dict, dict]:
    """N with each unknown parameter replaced by a design gain ``<p>_n`` (first appearance first):
    N_n, its gains' defaults, ``assumes``, domains and units."""
    unknown = set(robot.unknown)
    order: list[sp.Symbol] = []
    for e in um.N:
        for p in sorted(e.free_symbols & unknown, key=lambda s: robot.q.q.index(s) if s in robot.q.q else 0):
            if p not in order:
                order.append(p)
    # the order in which the entries name them (row by row, as a reader scans N)
    order = sorted(order, key=lambda p: min(k for k, e in enumerate(um.N) if p in e.free_symbols))
    sub = {p: sp.Symbol(f"{p}_n") for p in order}
    gains = {f"{p}_n": robot.parameters[p] for p in order}
    doms = {sub[p]: robot.domains[str(p)] for p in order if str(p) in robot.domains}
    units = {f"{p}_n": robot.units[str(p)] for p in order if str(p) in robot.units}
    return um.N.xreplace(sub), gains, dict(zip(sub.values(), sub.keys(), strict=True)), doms, units


def _nu_known(N_n: sp.Matrix, v: sp.Expr, w: sp.Expr) -> sp.Matrix:
    return (N_n * sp.Matrix([v, w])).applyfunc(sp.together)


THEOREM_GAINS = {"k_d": 5.0, "gamma": 5.0, "lambda_": 5.0}  # eqs. 13, 15, 16


def paper(robot: Robot, *, gains: Mapping | None = None, name: str = "fukao", description: str = "") -> KinematicController:
    """Fukao et al.'s adaptive kinematic controller (Section IV-B): v_f, w_f of eq. (35), nu_c of eq. (41),
    a_hat laws (46)-(47) with the projection (47) keeping a2_hat above (2 - sqrt 2)/2 delta (eq. 51),
    V1 of eq. (44), W of eq. (38). Converges when v_r stays positive and w_r tends to zero (Thm. IV.1)."""
    um = _adaptive_map(robot, name)
    F = _Frame(robot)
    e1, e2, e3 = F.E
    a1_hat, a2_hat, v_r, w_r = F.a1_hat, F.a2_hat, F.v_r, F.w_r
    K1, K2, K3, gamma1, gamma2, delta = sp.symbols("K1 K2 K3 gamma1 gamma2 delta")
    v_f = v_r * sp.cos(e3) + K1 * e1  # eq. (35)
    w_f = w_r + v_r * K2 * e2 + K3 * sp.sin(e3)
    a1, a2 = um.a  # type: ignore[misc]  # eq. (40)
    f0 = gamma2 * w_f * sp.sin(e3) / K2
    projection = sp.Piecewise((0, a2_hat > delta), ((1 - a2_hat / delta) ** 2 * (f0**2 + 1), True))  # eq. (47)
    return F.controller(
        name=name, description=description, pose=(F.x_r, F.y_r, F.phi_r), q_r=(F.x_r, F.y_r, F.phi_r),
        q_r_dot=F.q_r_dot, u_r=(v_r, w_r), a_hat=(a1_hat, a2_hat), a=(a1, a2),
        nu_c=_N_hat(um, a1_hat, a2_hat) * sp.Matrix([v_f, w_f]),  # eq. (41)
        T=sp.Matrix([gamma1 * e1 * v_f, f0 + projection]),  # eqs. (46)-(47)
        V1=(e1**2 + e2**2) / 2 + (1 - sp.cos(e3)) / K2  # eqs. (37), (44)
        + (a1_hat - a1) ** 2 / (2 * gamma1 * a1) + (a2_hat - a2) ** 2 / (2 * gamma2 * a2),
        gains=_gains({"K1": 5.0, "K2": 5.0, "K3": 5.0, "k_d": 5.0, "gamma1": 5.0, "gamma2": 5.0, "gamma": 5.0,
                      "lambda_": 5.0, "delta": 0.5}, gains, robot, name),
        dissipation=K1 * e1**2 + K3 * sp.sin(e3) ** 2 / K2,  # eq. (38); plus the projection term of eq. (48)
        outputs={"errors": (("e1", "e2", "e3"), F.e)},
        projections={a2_hat: (delta, (2 - sp.sqrt(2)) / 2 * delta)},  # eqs. (47), (51)
        converges_if={w_r: "zero", v_r: "positive"},  # Theorem IV.1, Remark IV.1
        domains={K1: "positive", K2: "positive", K3: "positive", gamma1: "positive", gamma2: "positive",
                 delta: "positive"},
        equations={"projection_bounds": "eqs. 47, 51", "errors": "eq. 34", "nu_c": "eq. 41", "a_hat_dot": "eqs. 46-47",
                   "V1": "eq. 44", "tau": "eqs. 13, 52", "theta_hat_dot": "eqs. 15, 54-55", "p_hat_dot": "eqs. 16, 53",
                   "dV1_dq": "after eq. 55", "a": "eq. 40"},
        units={**ERROR_UNITS, **REF_UNITS},
    )


def kanayama(robot: Robot, *, gains: Mapping | None = None, name: str = "kanayama",
             description: str = "Kanayama et al. (1990) with the kinematics known to the designer "
                                "(Fierro & Lewis 1997).") -> KinematicController:
    """Kanayama et al. (1990): (v_c, w_c) of eq. (35) mapped to nu through N (with ``<p>_n`` gains for the
    unknown parameters in N); V1 of eq. (37), W of eq. (38)."""
    um = unicycle_map(robot, name)
    F = _Frame(robot)
    e1, e2, e3 = F.E
    v_r, w_r = F.v_r, F.w_r
    K1, K2, K3 = sp.symbols("K1 K2 K3")
    N_n, nominal, assumes, doms, units = _known_kinematics(robot, um)
    v_c = v_r * sp.cos(e3) + K1 * e1  # eq. (35)
    w_c = w_r + v_r * K2 * e2 + K3 * sp.sin(e3)
    return F.controller(
        name=name, description=description, pose=(F.x_r, F.y_r, F.phi_r), q_r=(F.x_r, F.y_r, F.phi_r),
        q_r_dot=F.q_r_dot, u_r=(v_r, w_r), a_hat=(), a=(), nu_c=_nu_known(N_n, v_c, w_c), T=sp.zeros(0, 1),
        V1=(e1**2 + e2**2) / 2 + (1 - sp.cos(e3)) / K2,  # eq. (37)
        gains=_gains({"K1": 5.0, "K2": 5.0, "K3": 5.0, **THEOREM_GAINS, **nominal}, gains, robot, name),
        dissipation=K1 * e1**2 + K3 * sp.sin(e3) ** 2 / K2,  # eq. (38) with exact kinematics
        assumes=assumes,
        domains={K1: "positive", K2: "positive", K3: "positive", **doms},
        outputs={"errors": (("e1", "e2", "e3"), F.e)},
        equations={"errors": "eq. 34", "nu_c": "eq. 35 (Kanayama), nu = N (v, w)", "V1": "eq. 37",
                   "tau": "eq. 13", "theta_hat_dot": "eq. 15", "p_hat_dot": "eq. 16"},
        units={**ERROR_UNITS, **REF_UNITS, **units},
    )


def samson(robot: Robot, *, gains: Mapping | None = None, name: str = "samson",
           description: str = "Samson's law with the kinematics known: w = w_r + K2 v_r e2 sin(e3)/e3 + K3 e3."
           ) -> KinematicController:
    """Samson's tracking law, v_c = v_r cos e3 + K1 e1, w_c = w_r + K2 v_r e2 sin(e3)/e3 + K3 e3, with
    V1 = (e1^2 + e2^2)/2 + e3^2/(2 K2) and V1_dot = -W, W = K1 e1^2 + (K3/K2) e3^2 (e3 not wrapped)."""
    um = unicycle_map(robot, name)
    F = _Frame(robot)
    e1, e2, e3 = F.E
    v_r, w_r = F.v_r, F.w_r
    K1, K2, K3 = sp.symbols("K1 K2 K3")
    N_n, nominal, assumes, doms, units = _known_kinematics(robot, um)
    sinc = sp.Piecewise((1 - e3**2 / 6 + e3**4 / 120, e3**2 < SINC_TAYLOR), (sp.sin(e3) / e3, True))
    v_c = v_r * sp.cos(e3) + K1 * e1
    w_c = w_r + K2 * v_r * e2 * sinc + K3 * e3
    return F.controller(
        name=name, description=description, pose=(F.x_r, F.y_r, F.phi_r), q_r=(F.x_r, F.y_r, F.phi_r),
        q_r_dot=F.q_r_dot, u_r=(v_r, w_r), a_hat=(), a=(), nu_c=_nu_known(N_n, v_c, w_c), T=sp.zeros(0, 1),
        V1=(e1**2 + e2**2) / 2 + e3**2 / (2 * K2),
        gains=_gains({"K1": 2.0, "K2": 5.0, "K3": 3.0, **THEOREM_GAINS, **nominal}, gains, robot, name),
        dissipation=K1 * e1**2 + K3 / K2 * e3**2,
        assumes=assumes,
        domains={K1: "positive", K2: "positive", K3: "positive", **doms},
        outputs={"errors": (("e1", "e2", "e3"), F.e)},
        equations={"errors": "eq. 34", "tau": "eq. 13", "theta_hat_dot": "eq. 15", "p_hat_dot": "eq. 16"},
        units={**ERROR_UNITS, **REF_UNITS, **units},
    )


def curved(robot: Robot, *, gains: Mapping | None = None, name: str = "curved",
           description: str = "Adaptive backstepping on the heading (after Jiang & Nijmeijer 1997): converges on "
                              "curved references with r and b unknown.") -> KinematicController:
    """Adaptive heading backstepping (issue 12; README "Beyond Remark IV.1"): alpha = -2 atan(K4 e2),
    V1 = (e1^2 + e2^2)/2 + 4 (1 - cos(z/2))/K2 + sum a~^2/(2 gamma_i a_i), W = K1 e1^2 / a1
    + 2 K4 v_r e2^2/(1 + K4^2 e2^2) + (4 K3/K2) sin^2(z/2), for v_r >= 0."""
    # Adaptive backstepping on the heading (Jiang & Nijmeijer, "Tracking control of mobile robots: a case
    # study in backstepping", Automatica 33(7), 1997, with the virtual heading error alpha(e2)), made
    # adaptive in the paper's way (estimates of a1 = 1/r, a2 = b/r multiplying the commands, eq. 41) with
    # the Lyapunov function and the cancellations derived here (README, "Beyond Remark IV.1"):
    #
    #   alpha = -2 atan(K4 e2)                      the heading error that steers e2 to zero
    #   z     = e3 - alpha                          V1 = (e1^2 + e2^2)/2 + 4 (1 - cos(z/2))/K2 + sum a~^2/(2 gamma_i a_i)
    #   w_f   = w_r - alpha' v_r sin e3 + K2 v_r e2 cos((e3 + alpha)/2) + 2 K3 sin(z/2)
    #   A     = v_r cos e3 + (2/K2) sin(z/2) alpha' w_f,   nu1 + nu2 = 2 (a1_hat A + K1 e1),  nu1 - nu2 = 2 a2_hat w_f
    #   a1_hat_dot = gamma1 e1 A,   a2_hat_dot = gamma2 (2/K2) sin(z/2) (1 - alpha' e1) w_f
    #
    # along the kinematic loop V1_dot = -W with W = K1 r e1^2 + 2 K4 v_r e2^2/(1 + K4^2 e2^2)
    # + (4 K3/K2) sin^2(z/2) >= 0 whenever v_r >= 0; W vanishes only at e = 0 when v_r > 0, so e -> 0 for
    # any bounded reference with v_r >= v_min > 0 and bounded derivatives (w_r need not go to zero), without
    # projection and without assuming persistent excitation; on a curve e -> 0 forces a2_hat -> b/r, so the
    # errors vanish as fast as a2_hat learns (README, "What converging on curves costs, measured").
    um = _adaptive_map(robot, name)
    F = _Frame(robot)
    e1, e2, e3 = F.E
    a1_hat, a2_hat, v_r, w_r = F.a1_hat, F.a2_hat, F.v_r, F.w_r
    K1, K2, K3, K4, gamma1, gamma2 = sp.symbols("K1 K2 K3 K4 gamma1 gamma2")
    a1, a2 = um.a  # type: ignore[misc]
    n_v = sp.Matrix(um.n[0])  # type: ignore[index]
    atan_e2 = sp.atan(K4 * e2)
    alpha = -2 * atan_e2
    alpha_p = -2 * K4 / (1 + K4**2 * e2**2)  # d alpha / d e2
    z_half = e3 / 2 + atan_e2  # (e3 - alpha)/2
    w_c = w_r - alpha_p * v_r * sp.sin(e3) + K2 * v_r * e2 * sp.cos(e3 / 2 - atan_e2) + 2 * K3 * sp.sin(z_half)
    A_c = v_r * sp.cos(e3) + 2 / K2 * sp.sin(z_half) * alpha_p * w_c
    return F.controller(
        name=name, description=description, pose=(F.x_r, F.y_r, F.phi_r), q_r=(F.x_r, F.y_r, F.phi_r),
        q_r_dot=F.q_r_dot, u_r=(v_r, w_r), a_hat=(a1_hat, a2_hat), a=(a1, a2),
        nu_c=_N_hat(um, a1_hat, a2_hat) * sp.Matrix([A_c, w_c]) + K1 * e1 * n_v,
        T=sp.Matrix([gamma1 * e1 * A_c, gamma2 * 2 / K2 * sp.sin(z_half) * (1 - alpha_p * e1) * w_c]),
        V1=(e1**2 + e2**2) / 2 + 4 * (1 - sp.cos(z_half)) / K2
        + (a1_hat - a1) ** 2 / (2 * gamma1 * a1) + (a2_hat - a2) ** 2 / (2 * gamma2 * a2),
        gains=_gains({"K1": 5.0, "K2": 5.0, "K3": 5.0, "K4": 4.0, "k_d": 5.0, "gamma1": 5.0, "gamma2": 5.0,
                      "gamma": 5.0, "lambda_": 5.0}, gains, robot, name),
        dissipation=K1 / a1 * e1**2 - v_r * e2 * sp.sin(alpha) + 4 * K3 / K2 * sp.sin(z_half) ** 2,
        requires={v_r: "nonnegative"}, converges_if={v_r: "positive"},
        domains={K1: "positive", K2: "positive", K3: "positive", K4: "positive", gamma1: "positive",
                 gamma2: "positive"},
        outputs={"errors": (("e1", "e2", "e3"), F.e)},
        equations={"errors": "eq. 34", "tau": "eqs. 13, 52", "theta_hat_dot": "eqs. 15, 54-55",
                   "p_hat_dot": "eqs. 16, 53", "a": "eq. 40"},
        units={**ERROR_UNITS, **REF_UNITS},
    )


def scheduled(robot: Robot, *, gains: Mapping | None = None, name: str = "scheduled",
              description: str = "The paper's law on straight references, heading backstepping on curved ones "
                                 "(scheduled on the reference's turn rate): converges on curves with r and b "
                                 "unknown.") -> KinematicController:
    """The paper's law scheduled on the reference's turn rate (issue 12; README "Beyond Remark IV.1"): a
    filter state sigma in [0, 1] of the reference, alpha = -2 atan(K4 sigma e2); where sigma = 0 every
    term is the paper's (eqs. 35, 41, 44, 46-47)."""
    # Gain scheduling on the reference's turn rate. A filter state of the reference, sigma in [0, 1),
    # follows w_r^2 / (w_r^2 + omega_0^2) at the rate k_sigma; the virtual heading error of the curved law above is scaled by
    # it, alpha = -2 atan(K4 sigma e2), and the heading term of V1 is the paper's (1 - cos z)/K2 with
    # z = e3 - alpha. Where sigma = 0 (a straight reference, w_r = 0 since the start) every term below is
    # the paper's: v_f, w_f of eq. (35), nu_c of (41), the laws (46)-(47) and V1 of (44). Where sigma > 0
    # the cross term e2 v_r sin e3 is cancelled exactly, as in the curved law (Jiang & Nijmeijer 1997),
    # using sin e3 = sin z cos alpha + sin alpha - sin alpha tan(z/2) sin z (defined while |z| < pi):
    #
    #   w_f = w_r - alpha_e2 v_r sin e3 - alpha_sigma sigma_dot + K2 v_r e2 (cos alpha - sin alpha tan(z/2)) + K3 sin z
    #   A   = v_r cos e3 + (sin z / K2) alpha_e2 w_f,   v_f = A + K1 e1 / (1 + K5 sigma),   nu_c = eq. (41) with v_f, w_f
    #   a1_hat_dot = gamma1 e1 v_f,   a2_hat_dot = gamma2 (1 - alpha_e2 e1) w_f sin z / K2 + f   (f: eq. 47)
    #
    # along the kinematic loop V1_dot = -W, W = K1 e1^2/(1 + K5 sigma) + 2 K4 sigma v_r e2^2/(1 + K4^2 sigma^2 e2^2)
    # + (K3/K2) sin^2 z >= 0 whenever v_r >= 0 (the projection adds eq. 48's non-positive term). So e -> 0 when
    # v_r >= v_min > 0 with bounded derivatives and w_r either tends to zero (then sigma -> 0 and Theorem
    # IV.1's argument applies) or stays away from zero (then W holds e2 as in the curved law). The forward
    # gain is lowered on curves (K5) so that a1_hat learns at the rate the turn needs (README, "Beyond
    # Remark IV.1"). A scenario starts sigma at its rest value for the reference at t = 0,
    # w_r(0)^2 / (w_r(0)^2 + omega_0^2): 0 for the paper's reference.
    um = _adaptive_map(robot, name)
    F = _Frame(robot)
    e1, e2, e3 = F.E
    a1_hat, a2_hat, v_r, w_r = F.a1_hat, F.a2_hat, F.v_r, F.w_r
    K1, K2, K3, K4, K5, gamma1, gamma2, delta = sp.symbols("K1 K2 K3 K4 K5 gamma1 gamma2 delta")
    k_sigma, omega_0, sigma = sp.symbols("k_sigma omega_0 sigma")
    a1, a2 = um.a  # type: ignore[misc]
    sigma_dot = k_sigma * (w_r**2 / (w_r**2 + omega_0**2) - sigma)
    u_s = K4 * sigma * e2
    alpha_s = -2 * sp.atan(u_s)
    alpha_e2 = -2 * K4 * sigma / (1 + u_s**2)  # d alpha / d e2
    alpha_sigma = -2 * K4 * e2 / (1 + u_s**2)  # d alpha / d sigma
    z_s = e3 - alpha_s
    z_s_half = e3 / 2 + sp.atan(u_s)
    w_fs = (w_r - alpha_e2 * v_r * sp.sin(e3) - alpha_sigma * sigma_dot
            + K2 * v_r * e2 * (sp.cos(alpha_s) - sp.sin(alpha_s) * sp.sin(z_s_half) / sp.cos(z_s_half))
            + K3 * sp.sin(z_s))
    v_fs = v_r * sp.cos(e3) + sp.sin(z_s) / K2 * alpha_e2 * w_fs + K1 * e1 / (1 + K5 * sigma)
    f0_s = gamma2 * (1 - alpha_e2 * e1) * w_fs * sp.sin(z_s) / K2
    projection = sp.Piecewise((0, a2_hat > delta), ((1 - a2_hat / delta) ** 2 * (f0_s**2 + 1), True))  # eq. (47)
    return F.controller(
        name=name, description=description, pose=(F.x_r, F.y_r, F.phi_r), q_r=(F.x_r, F.y_r, F.phi_r, sigma),
        q_r_dot=sp.Matrix.vstack(F.q_r_dot, sp.Matrix([sigma_dot])), u_r=(v_r, w_r), a_hat=(a1_hat, a2_hat),
        a=(a1, a2), nu_c=_N_hat(um, a1_hat, a2_hat) * sp.Matrix([v_fs, w_fs]),  # eq. (41)
        T=sp.Matrix([gamma1 * e1 * v_fs, f0_s + projection]),  # eqs. (46)-(47) where sigma = 0
        V1=(e1**2 + e2**2) / 2 + (1 - sp.cos(z_s)) / K2
        + (a1_hat - a1) ** 2 / (2 * gamma1 * a1) + (a2_hat - a2) ** 2 / (2 * gamma2 * a2),
        gains=_gains({"K1": 5.0, "K2": 5.0, "K3": 5.0, "K4": 4.0, "K5": 3.0, "k_sigma": 1.0, "omega_0": 0.05,
                      "k_d": 5.0, "gamma1": 5.0, "gamma2": 5.0, "gamma": 5.0, "lambda_": 5.0, "delta": 0.5},
                     gains, robot, name),
        dissipation=K1 * e1**2 / (1 + K5 * sigma) - v_r * e2 * sp.sin(alpha_s) + K3 * sp.sin(z_s) ** 2 / K2,
        projections={a2_hat: (delta, (2 - sp.sqrt(2)) / 2 * delta)},  # eqs. (47), (51)
        requires={v_r: "nonnegative"}, converges_if={v_r: "positive"},
        domains={K1: "positive", K2: "positive", K3: "positive", K4: "positive", K5: "nonnegative",
                 k_sigma: "positive", omega_0: "positive", gamma1: "positive", gamma2: "positive",
                 delta: "positive", sigma: (0.0, 1.0)},
        outputs={"errors": (("e1", "e2", "e3"), F.e)},
        equations={"projection_bounds": "eqs. 47, 51", "errors": "eq. 34", "nu_c": "eq. 41",
                   "a_hat_dot": "eqs. 46-47 where sigma = 0", "V1": "eq. 44 where sigma = 0", "tau": "eqs. 13, 52",
                   "theta_hat_dot": "eqs. 15, 54-55", "p_hat_dot": "eqs. 16, 53", "a": "eq. 40"},
        units={**ERROR_UNITS, **REF_UNITS, "sigma": "1", "k_sigma": "1/s", "omega_0": "rad/s"},
    )


LAWS: dict[str, Callable[..., KinematicController]] = {
    "paper": paper, "kanayama": kanayama, "curved": curved, "scheduled": scheduled, "samson": samson}


def by_name(robot: Robot, names: str | list[str]) -> list[KinematicController]:
    """The library's laws named in ``names`` ("kanayama,paper" or a list), in that order; 'paper' keeps
    its own name, 'fukao'. One-line error for a name not in the library."""
    if isinstance(names, str):
        names = [n.strip() for n in names.split(",") if n.strip()]
    dup = sorted({n for n in names if names.count(n) > 1})
    if dup:
        raise ControllerError(robot.name, f"the controller '{dup[0]}' is named twice")
    out = []
    for n in names:
        law = LAWS.get("paper" if n == "fukao" else n)
        if law is None:
            raise ControllerError(robot.name, f"no controller '{n}' in the library ({', '.join(LAWS)})")
        out.append(law(robot))
    return out
