"""Theorem III.1: the adaptive torque controller (13)-(16) from an adaptive kinematic controller.

For any robot whose derivation satisfies Assumption II.1 and Property 2'' and whose kinematic
controller satisfies Assumptions III.1-III.3:

    tau           = B_bar^-1 (-K_d nu_tilde + Y_c p_hat + Y0_c - (dV1/dq S_hat)^T)  (13)
    a_hat_dot     = T(q, q_r, a_hat)                                              (14)
    theta_hat_dot = Lambda_i (dV1/dq sigma_i)^T nu_tilde_i                        (15)
    p_hat_dot     = -Gamma Y_c^T nu_tilde                                         (16)

with nu_tilde = nu - nu_c, Y_c = Y(q, q_dot, nu_c, nu_c_dot), S_hat = S(q, theta_hat), and nu_c_dot
the exact total derivative of nu_c. Y0_c is the known part of the dynamics (eq. 8 with Y p + Y0) at
(nu_c, nu_c_dot): feedforward, exact, never adapted; with every parameter known p is empty, (16) has
nothing to update and (13) is a computed-torque law. V2 of (17) is built too, for checking eq. (18) along runs.
"""

from __future__ import annotations

from dataclasses import dataclass

import sympy as sp

from nhcodegen.control.chain import along, check_chain
from nhcodegen.errors import ControllerError
from nhcodegen.model.controller import ErrorChain, KinematicController
from nhcodegen.symbolic.derivation import Derivation
from nhcodegen.symbolic.differentiate import Differentiator
from nhcodegen.symbolic.simplify import trig_normal

GAIN_NAMES = ("k_d", "gamma", "lambda_")


@dataclass(frozen=True)
class ControlDesign:
    derivation: Derivation
    controller: KinematicController
    k_d: sp.Symbol
    gamma: sp.Symbol
    lam: sp.Symbol
    theta_hat: tuple[tuple[sp.Symbol, ...], ...]
    p_hat: tuple[sp.Symbol, ...]
    nu_c_sym: tuple[sp.Symbol, ...]
    nu_c_dot_sym: tuple[sp.Symbol, ...]
    dV1_dq: sp.Matrix  # 1 x n
    nu_c_dot: sp.Matrix  # in terms of q, q_dot, q_r, a_hat, u_r, u_r_dot
    Y_c: sp.Matrix  # in terms of nu_c_sym, nu_c_dot_sym
    S_hat: sp.Matrix
    tau_pre: sp.Matrix  # B_bar tau, in terms of nu, nu_c_sym, nu_c_dot_sym
    theta_hat_dot: sp.Matrix  # flat, in terms of nu, nu_c_sym
    p_hat_dot: sp.Matrix  # in terms of nu, nu_c_sym, nu_c_dot_sym
    V2: sp.Expr  # in terms of nu, nu_c_sym and the true parameters
    chain: ErrorChain | None = None  # the controller's error chain where it holds for nu_c (and T, V1)
    tau_pre_z: sp.Matrix | None = None  # tau_pre with dV1/dq S_hat through the chain (in its z)
    theta_hat_dot_z: sp.Matrix | None = None  # theta_hat_dot likewise
    z_of: tuple = ()  # (tau_pre, theta_hat_dot) that the two are of: a design changed since uses its own

    def in_graph(self, name: str) -> sp.Matrix:
        """tau_pre, theta_hat_dot or the update laws T as the generated graph evaluates them: the form
        through the chain's z (its z bound first) where there is one and the design's own is still the
        one it was made of (check_chain compared the chain's T with the controller's)."""
        if name == "T":
            return self.chain.T if self.chain is not None and self.chain.T is not None else self.controller.T
        own = getattr(self, name)
        z_form = getattr(self, f"{name}_z")
        made_of = dict(zip(("tau_pre", "theta_hat_dot"), self.z_of)).get(name)
        if z_form is not None and made_of is not None and (made_of is own or made_of == own):
            return z_form
        return own

    @property
    def theta_hat_flat(self) -> tuple[sp.Symbol, ...]:
        """The estimates theta_hat of eq. (15), column by column, as one tuple."""
        return tuple(s for col in self.theta_hat for s in col)

    @property
    def design(self) -> tuple[sp.Symbol, ...]:
        """Known physical parameters, then the controller's gains: what the controller may read."""
        return (*self.derivation.robot.known, *self.controller.gains)


def _check_symbols(name: str, expr, allowed: set, robot) -> None:
    extra = sp.sympify(expr).free_symbols - allowed
    if not extra:
        return
    unknown = sorted(str(s) for s in extra & set(robot.unknown))
    if unknown:
        raise ControllerError(
            robot.name,
            f"{name} contains the unknown parameter(s) {', '.join(unknown)}; the controller cannot use them "
            "(Assumption III.1)",
        )
    raise ControllerError(robot.name, f"{name} contains undeclared symbol(s) {', '.join(sorted(map(str, extra)))} (a "
                                      "gain needs its value in the controller's gains, a parameter its value in the "
                                      "robot's parameters)")


def _check_design_names(r, K: KinematicController, theta_hat, p_hat, nu_c_sym, nu_c_dot_sym) -> None:
    """Every name of the design one thing, as the generated code and the scenario files name them (a
    trailing underscore dropped: k and k_ are one name): a parameter, gain, entry of nu or reference input
    named like another symbol of the design (a reference state or input, its rate, an estimate, nu_c, an
    output) would be one symbol with it, the generated code reading one where the design means the other
    (p1_hat as a parameter drove a run 12 m off; nu named like the reference inputs drove the reference
    robot with the wheel rates), so it is refused, naming both."""
    from nhcodegen.spec.module_spec import public_name

    outputs = [n for names, _ in K.outputs.values() for n in names]
    entries = (("a coordinate", r.q.q), ("a rate of a coordinate", r.q.dq), ("an entry of nu", r.nu),
               ("a rate of nu", r.nu_dot), ("an input", r.input_names), ("a physical parameter", r.parameters),
               ("a gain", K.gains), ("a reference state", K.q_r), ("a reference input", K.u_r),
               ("a rate of a reference input", K.u_r_dot),
               ("an estimate", (*K.a_hat, *(s for col in theta_hat for s in col), *p_hat)),
               ("a name the design gives nu_c", (*nu_c_sym, *nu_c_dot_sym)),
               ("an output of the controller", outputs), ("the closed loop's output V2", ("V2",)))
    seen: dict[str, tuple[str, str]] = {}  # public name -> (role, the name as given)
    for role, names in entries:
        for given in dict.fromkeys(str(x) for x in names):
            name = public_name(given)
            if name in seen and seen[name] != (role, given):
                first, was = seen[name]
                if was != given:
                    what = (f"'{was}' ({first}) and '{given}' ({role}) are one name once a trailing '_' is dropped; "
                            "rename one of them")
                elif "a gain" in (first, role):  # the design vector would carry the other's value, not the gain's
                    other = role if first == "a gain" else first
                    what = (f"gain '{given}' is also {other}{' of the robot' if other == 'a physical parameter' else ''}; "
                            "give the gain a name of its own")
                else:
                    what = f"'{given}' names both {first} and {role}; rename one of them"
                raise ControllerError(r.name, f"controller '{K.name}': {what}")
            seen.setdefault(name, (role, given))


def backstepping(D: Derivation, K: KinematicController) -> ControlDesign:
    """Theorem III.1 for the derivation ``D`` and kinematic controller ``K``: dV1/dq, the exact total
    derivative of nu_c, Y_c, tau of (13), the laws (15)-(16) and V2 of (17), as a ControlDesign.

    Raises ControllerError when the gains lack k_d, gamma or
    lambda_, shapes do not match, or an assumption fails: nu_c, T or q_r_dot uses an unknown parameter
    (Assumption III.1), or dV1/dq does (Assumption III.3)."""
    r = D.robot
    if D.factored is not None:  # Y, M_bar there are written in definitions that substitution cannot reach
        raise ControllerError(r.name, "the controller design needs the expanded derivation: derive(robot, factor=False)")
    n_nu = len(r.nu)
    dq = sp.Matrix(r.q.dq)
    _check_design_names(r, K, [[sp.Symbol(f"{nm}_hat") for nm in col] for col in D.kinematic.names],
                        [sp.Symbol(f"{nm}_hat") for nm in D.regressor.names],
                        [sp.Symbol(f"{s}_c") for s in r.nu_names], [sp.Symbol(f"{s}_c_dot") for s in r.nu_names])
    gains = {str(g): g for g in K.gains}
    for g in GAIN_NAMES:
        if g not in gains:
            raise ControllerError(r.name, f"the gains lack '{g}' (Theorem III.1 needs k_d, gamma and lambda_)")
    k_d, gamma, lam = (gains[g] for g in GAIN_NAMES)
    if K.nu_c.shape != (n_nu, 1):
        raise ControllerError(r.name, f"nu_c has shape {K.nu_c.shape}, expected ({n_nu}, 1)")
    if K.T.shape != (len(K.a_hat), 1):
        raise ControllerError(r.name, f"T has {K.T.rows} rows, expected one per estimate ({len(K.a_hat)})")
    if len(K.a) != len(K.a_hat):
        raise ControllerError(r.name, f"{len(K.a)} true values a for {len(K.a_hat)} estimates a_hat")
    if K.q_r_dot.shape != (len(K.q_r), 1):
        raise ControllerError(r.name, f"q_r_dot has {K.q_r_dot.rows} rows, expected {len(K.q_r)}")
    allowed = set(r.q.q) | set(K.q_r) | set(K.a_hat) | set(K.u_r) | set(K.gains) | set(r.known)
    _check_symbols("nu_c", K.nu_c, allowed, r)
    _check_symbols("the update law T", K.T, allowed, r)
    _check_symbols("q_r_dot", K.q_r_dot, set(K.q_r) | set(K.u_r) | set(K.gains) | set(r.known), r)
    _check_symbols("V1", K.V1, allowed | set(r.parameters), r)
    chain = check_chain(r, K, allowed)  # the part of K.chain that holds for K

    # Assumption III.3
    angles = (*r.q.q, *K.q_r)
    d = Differentiator()
    dV1_dq = sp.Matrix([[trig_normal(d(K.V1, qi), angles) for qi in r.q.q]])
    bad = sorted(str(s) for s in dV1_dq.free_symbols & set(r.unknown))
    if bad:
        raise ControllerError(
            r.name, f"dV1/dq contains the unknown parameter(s) {', '.join(bad)} (Assumption III.3)"
        )

    # the exact total derivative of nu_c (q_dot measured, reference kinematics, update laws)
    nu_c = K.nu_c

    def jac(syms, rates):
        if not syms:
            return sp.zeros(n_nu, 1)
        return d.jacobian(nu_c, syms) * sp.Matrix(rates)

    nu_c_dot = jac(r.q.q, dq) + jac(K.q_r, K.q_r_dot) + jac(K.a_hat, K.T) + jac(K.u_r, K.u_r_dot)
    nu_c_sym = tuple(sp.Symbol(f"{s}_c") for s in r.nu_names)
    nu_c_dot_sym = tuple(sp.Symbol(f"{s}_c_dot") for s in r.nu_names)
    sub = {**dict(zip(r.nu, nu_c_sym, strict=True)), **dict(zip(r.nu_dot, nu_c_dot_sym, strict=True))}
    Y_c = D.Y.xreplace(sub)
    Y0_c = D.regressor.feedforward.xreplace(sub)

    kin = D.kinematic
    theta_hat = tuple(tuple(sp.Symbol(f"{nm}_hat") for nm in col) for col in kin.names)
    p_hat = tuple(sp.Symbol(f"{nm}_hat") for nm in D.regressor.names)
    S_hat = kin.S_of(theta_hat)
    nu_tilde = sp.Matrix(r.nu) - sp.Matrix(nu_c_sym)
    p_col = sp.Matrix(p_hat) if p_hat else sp.zeros(0, 1)

    def laws(dV1_along):
        """tau of eq. (13) (times B_bar) and theta_hat_dot of eq. (15), with dV1_along(w) = dV1/dq w."""
        tau = -k_d * nu_tilde + Y_c * p_col + Y0_c - sp.Matrix([dV1_along(S_hat.col(j)) for j in range(S_hat.cols)])
        th = [lam * dV1_along(sp.Matrix(sig)) * nu_tilde[i] for i in range(len(kin.sigma)) for sig in kin.sigma[i]]
        return tau, sp.Matrix(th) if th else sp.zeros(0, 1)

    tau_pre, theta_hat_dot = laws(lambda w: (dV1_dq * w)[0, 0])
    # the same two laws through the chain's z (what the generated graph evaluates, z bound first)
    tau_pre_z = theta_hat_dot_z = None
    if chain is not None and chain.V1 is not None:
        tau_pre_z, theta_hat_dot_z = laws(lambda w: along(chain, r, w))
    p_hat_dot = -gamma * Y_c.T * nu_tilde

    # V2 of (17), with the true p and theta as expressions of the physical parameters
    p_tilde = p_col - (sp.Matrix(D.regressor.p) if p_hat else sp.zeros(0, 1))
    th_tilde = sp.Matrix([th - tv for col_h, col_t in zip(theta_hat, kin.theta, strict=True)
                          for th, tv in zip(col_h, col_t, strict=True)])
    V2 = (
        K.V1
        + (nu_tilde.T * D.M_bar * nu_tilde)[0, 0] / 2
        + (p_tilde.T * p_tilde)[0, 0] / (2 * gamma)
        + ((th_tilde.T * th_tilde)[0, 0] / (2 * lam) if th_tilde.rows else 0)
    )
    return ControlDesign(
        derivation=D, controller=K, k_d=k_d, gamma=gamma, lam=lam, theta_hat=theta_hat, p_hat=p_hat,
        nu_c_sym=nu_c_sym, nu_c_dot_sym=nu_c_dot_sym, dV1_dq=dV1_dq, nu_c_dot=nu_c_dot, Y_c=Y_c,
        S_hat=S_hat, tau_pre=tau_pre, theta_hat_dot=theta_hat_dot, p_hat_dot=p_hat_dot, V2=V2, chain=chain,
        tau_pre_z=tau_pre_z, theta_hat_dot_z=theta_hat_dot_z, z_of=(tau_pre, theta_hat_dot),
    )
