"""The list of functions to emit for one robot: the plant's objects, the controller's and the closed loop.

This is the hand-off between the symbolic side and the code generators (a ModuleSpec): names,
named input groups, outputs, bindings and docstrings with equation numbers.
"""

from __future__ import annotations

import dataclasses
from pathlib import Path

import sympy as sp

from nhcodegen.control.backstepping import ControlDesign
from nhcodegen.control.chain import on_the_loop
from nhcodegen.domains import interval
from nhcodegen.spec.angle_sums import share_angle_sums
from nhcodegen.spec.digests import inputs_digest
from nhcodegen.spec.module_spec import (
    Binding,
    ClosedLoop,
    FunctionSpec,
    Group,
    ModuleSpec,
    Solve,
    TotalDerivative,
    function_name_clash,
    public_name,
)
from nhcodegen.symbolic.derivation import Derivation


def _units(names, units) -> tuple[str, ...]:
    return tuple(units.get(n, "") for n in names)


def _col(syms) -> sp.Matrix:
    return sp.Matrix(list(syms)) if syms else sp.zeros(0, 1)


def module_spec(D: Derivation, C: ControlDesign | None = None, source: str = "", module: str | None = None,
                controllers: dict[str, str] | None = None) -> ModuleSpec:
    """The functions and declarations of one generated module: the robot's plant and, with ``C``, one
    controller's closed loop. ``module`` names the module (default: the robot's name); ``controllers``
    maps every controller of the robot to its module, default first (declared as CONTROLLERS)."""
    r = D.robot
    units = dict(r.units)
    if C is not None:
        units.update(C.controller.units)

    def group(name, syms, doc):
        syms = tuple(syms)
        return Group(name, syms, doc, _units([public_name(s) for s in syms], units))

    q = group("q", r.q.q, "generalized coordinates (eq. 20)")
    q_dot = group("q_dot", r.q.dq, "measured rates of q")
    nu = group("nu", r.nu, "reduced velocities, q_dot = S nu (eq. 4)")
    nu_dot = group("nu_dot", r.nu_dot, "time derivative of nu")
    tau_syms = tuple(sp.Symbol(n) for n in r.input_names)
    tau = group("tau", tau_syms, "inputs (eq. 1)")
    physical = group("physical", r.parameters, "true physical parameters")
    design_syms = tuple(C.design) if C is not None else r.known
    design = group("design", design_syms, "known parameters and design gains (never the unknown ones)")

    M_bar, V_bar, G_bar, B_bar = D.M_bar, D.V_bar, D.G_bar, D.B_bar
    nu_v = _col(r.nu)
    nu_dot_syms = tuple(sp.Symbol(f"{s}_acc") for s in r.nu_names)

    F = D.factored
    S_out = D.S if F is None else F.S_sym  # factored: S by its recursive definitions

    def forward(tau_v) -> list[Binding]:
        """q_dot = S nu (eq. 4); nu_dot from M_bar nu_dot = B_bar tau - V_bar nu - G_bar (eq. 5), solved."""
        solve = Binding(nu_dot_syms, Solve(M_bar, B_bar * tau_v - V_bar * nu_v - G_bar, spd=True))
        if F is None:
            return [Binding(r.q.dq, (D.S * nu_v).applyfunc(sp.factor_terms)), solve]  # r cos(phi) (nu1 + nu2) / 2
        # factored: S's definitions, q_dot = S nu, then S_dot's (along that q_dot), then the solve
        pre = _needed(D.definitions, [F.S_sym])
        post = _needed(D.definitions, [M_bar, V_bar], pre)
        return [*pre, Binding(r.q.dq, F.S_sym * nu_v), *post, solve]

    fns = _plant_functions(D, group, q, q_dot, nu, nu_dot, tau, physical, design, forward, S_out, tau_syms)
    constants: dict = {
        "ROBOT_NAME": r.name,
        "CONTROLLER": C.controller.name if C is not None else "",
        "CONTROLLERS": dict(controllers or ({C.controller.name: r.name} if C is not None else {})),
        "POSE_NAMES": tuple(str(p) for p in r.pose) if r.pose else (),
        "DRAWING": dict(r.drawing),
        "PLANT_MODEL": Path(r.plant_model).name if r.plant_model else "",
        "PLANT_STATE_NAMES": (*q.names, *nu.names),
        "DOMAINS": {**r.domains, **(C.controller.domains if C is not None else {})},
        "Q_NAMES": q.names,
        "NU_NAMES": nu.names,
        "TAU_NAMES": tau.names,
        "PHYSICAL_NAMES": physical.names,
        "UNKNOWN_NAMES": tuple(str(u) for u in r.unknown),
        "DESIGN_NAMES": design.names,
        "P_NAMES": D.regressor.names,
        "THETA_NAMES": tuple(D.theta),
    }
    nu_index = (tuple(r.q.q.index(c) for c in r.independent_velocities) if r.independent_velocities is not None
                else ())
    constants["NU_INDEX"] = nu_index  # nu = q_dot[NU_INDEX] when nu are independent rates of q
    values = {"PHYSICAL_DEFAULTS": {str(k): v for k, v in r.parameters.items()}}
    if C is not None:
        fns += _controller_functions(D, C, group, q, q_dot, nu, design, physical, forward, tau_syms)
        K = C.controller
        constants.update({
            "STATE_NAMES": tuple(public_name(s) for s in _state(D, C)),
            "REF_NAMES": tuple(public_name(s) for s in (*K.u_r, *K.u_r_dot)),
            "PARAM_NAMES": tuple(public_name(s) for s in _params(D, C)),
            "A_NAMES": tuple(str(s) for s in K.a_hat),
            "ESTIMATE_NAMES": tuple(str(s) for s in (*K.a_hat, *C.theta_hat_flat, *C.p_hat)),
            "OUTPUT_NAMES": _output_names(D, C),
            "ESTIMATE_SIGNS": _estimate_signs(D, C),
            **_declarations(D, C),
        })
        values["DESIGN_DEFAULTS"] = {public_name(k): v for k, v in K.gains.items()}
    if C is not None:
        _check_output_names(C.controller, fns, {*constants, *values})
    if D.definitions:
        fns = [_with_definitions(D, f) for f in fns]
    fns = [share_angle_sums(f) for f in fns]
    return ModuleSpec(
        closed_loop=ClosedLoop("closed_loop_rhs", "closed_loop_outputs", "params") if C is not None else None,
        robot=module or r.name,
        description=r.description,
        functions=fns,
        constants=constants,
        values=values,
        units=units,
        inputs_digest=inputs_digest(source),
    )


def _sign_assumption(rule: str) -> dict[str, bool]:
    """The sympy assumption a declared domain gives (none for an interval that straddles 0)."""
    if rule in ("positive", "nonnegative", "nonzero"):
        return {rule: True}
    lo, hi = interval(rule)
    for holds, word in ((lo > 0, "positive"), (lo >= 0, "nonnegative"), (hi < 0, "negative"), (hi <= 0, "nonpositive")):
        if holds:
            return {word: True}
    return {}


def _estimate_signs(D: Derivation, C: ControlDesign) -> dict[str, str]:
    """The sign of each estimate's true value (a of eq. 10, theta of eq. 7, p of eq. 8) that the declared
    domains of the physical parameters imply: estimate name -> "positive" | "nonnegative" | "negative" |
    "nonpositive", for the estimates whose sign sympy decides from those assumptions alone (a sum of
    positive terms, 1/r, ...). The projection of ``[adaptation] domain_bounds`` keeps each estimate there."""
    r, K = D.robot, C.controller
    subs = {}
    for s in r.parameters:
        assumption = _sign_assumption(str(r.domains[str(s)])) if str(s) in r.domains else {}
        if assumption:
            subs[s] = sp.Symbol(str(s), real=True, **assumption)
    truths = [*zip(K.a_hat, K.a, strict=True), *zip(C.theta_hat_flat, D.theta.values(), strict=True),
              *zip(C.p_hat, D.regressor.p, strict=True)]
    out = {}
    for name, value in truths:
        value = sp.sympify(value)
        if value.free_symbols - set(subs):
            continue  # a parameter without a declared sign decides nothing
        e = value.xreplace(subs)
        for word in ("positive", "negative", "nonnegative", "nonpositive"):
            if getattr(e, f"is_{word}"):
                out[str(name)] = word
                break
    return out


def _declarations(D: Derivation, C: ControlDesign) -> dict:
    """What the runtime needs to know of a controller without a name written into shared code: its
    output groups, its tracking errors, the state's groups, the reference robot's pose and whether the
    reference robot is a unicycle in that pose (so that path references can drive it)."""
    r, K = D.robot, C.controller
    groups = {name: tuple(names) for name, (names, _) in K.outputs.items()}
    groups.update({"nu_c": tuple(str(s) for s in C.nu_c_sym), "tau": tuple(r.input_names), "V2": ("V2",)})
    state_groups = {
        "q": tuple(str(s) for s in r.q.q), "nu": tuple(r.nu_names), "q_r": tuple(str(s) for s in K.q_r),
        "a_hat": tuple(str(s) for s in K.a_hat), "theta_hat": tuple(str(s) for s in C.theta_hat_flat),
        "p_hat": tuple(str(s) for s in C.p_hat),
    }
    pose = K.pose or ()
    unicycle = False
    if pose and len(K.u_r) == 2:
        xr, yr, hr = pose
        v, w = K.u_r
        want = {xr: v * sp.cos(hr), yr: v * sp.sin(hr), hr: w}
        rates = dict(zip(K.q_r, K.q_r_dot, strict=True))
        unicycle = all(sp.simplify(rates[k] - e) == 0 for k, e in want.items())
    return {
        "OUTPUT_GROUPS": groups,
        "ERROR_NAMES": groups.get(K.errors, ()) if K.errors else (),
        "STATE_GROUPS": state_groups,
        "REF_POSE_NAMES": tuple(str(p) for p in pose),
        "REF_UNICYCLE": unicycle,
        "EQUATIONS": {k: str(v) for k, v in sorted(K.equations.items())},
        "CONTROLLER_DESCRIPTION": K.description,
        "PROJECTION_NAMES": tuple(str(a) for a in K.projections),
        "REFERENCE_REQUIRES": dict(K.requires),
        "REFERENCE_CONVERGES_IF": dict(K.converges_if),
    }


def _symbols(m) -> set:
    """The free symbols of a matrix's entries, each distinct subexpression visited once (sympy's
    free_symbols walks shared subtrees again and again: slow on a large model's definitions)."""
    seen: set = set()
    out: set = set()
    stack = list(sp.Matrix(m))
    while stack:
        x = stack.pop()
        if x in seen:
            continue
        seen.add(x)
        if x.is_Symbol:
            out.add(x)
        else:
            stack.extend(x.args)
    return out


def _value_symbols(v) -> set:
    if isinstance(v, Solve):
        return _symbols(v.A) | _symbols(v.b)
    if isinstance(v, TotalDerivative):
        return _symbols(v.expr) | _symbols(v.rates) | set(v.wrt)
    return _symbols(v)


def _needed(defs, exprs, already=()) -> list[Binding]:
    """The definitions (in order) that ``exprs`` use, directly or through other definitions, less those
    bound ``already``."""
    have = {s for b in already for s in b.symbols}
    need = set().union(*(_symbols(e) if not isinstance(e, Binding) else _value_symbols(e.value)
                         for e in exprs)) if exprs else set()
    chosen = []
    for b in reversed(defs):
        if set(b.symbols) & need and not set(b.symbols) <= have:
            chosen.append(b)
            need |= _value_symbols(b.value)
    return [b for b in reversed(chosen)]


def _with_definitions(D: Derivation, f: FunctionSpec) -> FunctionSpec:
    """f with the definitions of a factored derivation that it uses bound first."""
    pre = _needed(D.definitions, [f.output, *f.bindings], f.bindings)
    return dataclasses.replace(f, bindings=(*pre, *f.bindings)) if pre else f


def _state(D: Derivation, C: ControlDesign):
    K = C.controller
    return (*D.robot.q.q, *D.robot.nu, *K.q_r, *K.a_hat, *C.theta_hat_flat, *C.p_hat)


def _params(D: Derivation, C: ControlDesign):
    return (*D.robot.parameters, *C.controller.gains)


def _output_names(D: Derivation, C: ControlDesign) -> tuple[str, ...]:
    K = C.controller
    names = [n for out_names, _ in K.outputs.values() for n in out_names]
    return (*names, *(str(s) for s in C.nu_c_sym), *D.robot.input_names, "V2")


def _plant_functions(D, group, q, q_dot, nu, nu_dot, tau, physical, design, forward, S_out, tau_syms) -> list[FunctionSpec]:
    """The plant's functions (eqs. 4-8): S, M_bar, V_bar, G_bar, B_bar, the regressor, p and theta of the
    true robot, and plant_rhs, the reduced dynamics with the true parameters."""
    r = D.robot
    M_bar, V_bar, G_bar, B_bar = D.M_bar, D.V_bar, D.G_bar, D.B_bar
    dq_v = _col(r.q.dq)
    nu_dot_syms = tuple(sp.Symbol(f"{s}_acc") for s in r.nu_names)
    fns: list[FunctionSpec] = [
        FunctionSpec("S", (q, physical), S_out, "S(q) spanning the null space of A(q), true parameters", "eq. 4"),
        FunctionSpec("M_bar", (q, physical), M_bar, "reduced inertia M_bar = S^T M S", "eq. 5"),
        FunctionSpec("V_bar", (q, q_dot, physical), V_bar, "reduced Coriolis V_bar = S^T (M S_dot + V S)", "eq. 5"),
        FunctionSpec("G_bar", (q, physical), G_bar, "reduced gravity G_bar = S^T G", "eq. 5"),
        FunctionSpec("B_bar", (q, physical), B_bar, "reduced input matrix B_bar = S^T B", "eq. 5"),
        FunctionSpec(
            "regressor", (q, q_dot, nu, nu_dot, design), D.Y,
            "regressor Y with M_bar nu_dot + V_bar nu + G_bar = Y p", "eq. 8",
        ),
        *([FunctionSpec(
            "feedforward", (q, q_dot, nu, nu_dot, design), D.regressor.feedforward,
            "the known part Y0 of the dynamics, M_bar nu_dot + V_bar nu + G_bar = Y p + Y0", "eq. 8",
        )] if D.regressor.Y0 is not None else []),
        FunctionSpec(
            "p_true", (physical,), _col(D.regressor.p), "the parameter vector p of eq. (8) from the physical parameters",
            "eq. 8", output_names=D.regressor.names,
        ),
        FunctionSpec(
            "theta_true", (physical,), _col(D.theta.values()), "the kinematic parameters theta of eq. (7)",
            "eq. 7", output_names=tuple(D.theta),
        ),
    ]
    if r.holonomic:
        fns.append(FunctionSpec(
            "holonomic", (q, physical), _col(r.holonomic),
            "the holonomic constraints f(q) (zero on a consistent state; their gradients are rows of A)", "eq. 2",
        ))
    state = group("state", (*r.q.q, *r.nu), "plant state (q, nu)")
    fns.append(FunctionSpec(
        "plant_rhs", (state, tau, physical), sp.Matrix.vstack(dq_v, _col(nu_dot_syms)),
        "the reduced plant: (q_dot, nu_dot) from (q, nu) and tau", "eqs. 4-5",
        bindings=tuple(forward(_col(tau_syms))),
    ))
    return fns


def _check_output_names(K, fns: list[FunctionSpec], module_names: set[str]) -> None:
    """A controller's outputs become functions of their own names: refused (one line, naming the output)
    where such a function would collide with another or overwrite a name the module or its C defines."""
    from nhcodegen.errors import ControllerError

    for name in K.outputs:
        others = [f.name for f in fns]
        others.remove(name)  # the output's own function; a second one of that name is a clash
        why = function_name_clash(str(name), others, module_names)
        if why is not None:
            raise ControllerError(f"controller '{K.name}'", f"output '{name}' {why}: rename the output")


def _controller_functions(D, C: ControlDesign, group, q, q_dot, nu, design, physical, forward, tau_syms):
    """The controller's functions: its outputs (e.g. the errors), nu_c, nu_c_dot, dV1/dq, the laws of
    a_hat, theta_hat and p_hat, tau of eq. (13), the reference kinematics, a and V1, the projections'
    bounds; then the closed loop's."""
    r, K = D.robot, C.controller
    eq = dict(K.equations)
    q_r = group("q_r", K.q_r, "reference robot state")
    a_hat = group("a_hat", K.a_hat, "estimates of the kinematic controller (eq. 10)")
    theta_hat = group("theta_hat", C.theta_hat_flat, "estimates of theta (eq. 15)")
    p_hat = group("p_hat", C.p_hat, "estimates of p (eq. 16)")
    u_r = group("u_r", K.u_r, "reference inputs")
    u_r_dot = group("u_r_dot", K.u_r_dot, "time derivatives of the reference inputs")

    # nu_c_dot: the same total derivative as C.nu_c_dot, evaluated by the chain rule in the graph; through
    # the controller's error chain where it has one (z bound first, z_dot in closed form: fewer operations)
    chain = C.chain
    T = C.in_graph("T")
    rates = sp.Matrix.vstack(_col(r.q.dq), K.q_r_dot, T if K.a_hat else sp.zeros(0, 1), _col(K.u_r_dot))
    wrt = (*r.q.q, *K.q_r, *K.a_hat, *K.u_r)
    z_b: tuple[Binding, ...] = ()
    u_b: tuple[Binding, ...] = ()  # the velocity symbols of the chain's rates, bound before nu_c_dot
    if chain is not None:
        z_b = (Binding(chain.symbols, chain.values),)
        if chain.velocity:
            u_b = (Binding(chain.velocity, chain.velocity_values),)
        b_nu_c = Binding(C.nu_c_sym, chain.nu_c)
        total = TotalDerivative(chain.nu_c, (*chain.symbols, *wrt), sp.Matrix.vstack(chain.rates, rates))
    else:
        b_nu_c = Binding(C.nu_c_sym, K.nu_c)
        total = TotalDerivative(K.nu_c, wrt, rates)
    dot_b = (*u_b, Binding(C.nu_c_dot_sym, total))
    identity_B = D.B_bar == sp.eye(D.B_bar.rows)
    tau_pre = C.in_graph("tau_pre")  # z_b binds the chain's z before it
    b_tau = Binding(tau_syms, tau_pre if identity_B else Solve(D.B_bar, tau_pre))
    tau_col = _col(tau_syms)
    fns: list[FunctionSpec] = []
    for name, (names, expr) in K.outputs.items():
        fns.append(FunctionSpec(
            name, (q, q_r, design), sp.Matrix(expr), f"{name} of the kinematic controller",
            eq.get(name, ""), output_names=tuple(names),
        ))
    ctl_in = (q, q_r, a_hat, u_r, design)
    fns += [
        FunctionSpec("nu_c", ctl_in, K.nu_c, "the kinematic control nu_c", eq.get("nu_c", "eq. 10"),
                     output_names=tuple(str(s) for s in C.nu_c_sym)),
        FunctionSpec("nu_c_dot", (q, q_dot, q_r, a_hat, u_r, u_r_dot, design), _col(C.nu_c_dot_sym),
                     "exact total derivative of nu_c (q_dot measured, reference kinematics, update laws)",
                     "Theorem III.1", bindings=(*z_b, *dot_b)),
        FunctionSpec("dV1_dq", (q, q_r, design), C.dV1_dq.T, "gradient of V1 in q (Assumption III.3)",
                     eq.get("dV1_dq", "Assumption III.3")),
        FunctionSpec("a_hat_dot", ctl_in, K.T, "update laws of a_hat", eq.get("a_hat_dot", "eqs. 11, 14"),
                     output_names=tuple(f"{s}_dot" for s in K.a_hat)),
        FunctionSpec(
            "tau", (q, q_dot, nu, q_r, a_hat, theta_hat, p_hat, u_r, u_r_dot, design), tau_col,
            "the adaptive torque controller", eq.get("tau", "eq. 13"),
            bindings=(*z_b, b_nu_c, *dot_b, b_tau), output_names=tuple(r.input_names),
        ),
        FunctionSpec(
            "theta_hat_dot", (q, nu, q_r, a_hat, u_r, design), C.in_graph("theta_hat_dot"),
            "update laws of theta_hat", eq.get("theta_hat_dot", "eq. 15"), bindings=(*z_b, b_nu_c),
            output_names=tuple(f"{s}_dot" for s in C.theta_hat_flat),
        ),
        FunctionSpec(
            "p_hat_dot", (q, q_dot, nu, q_r, a_hat, u_r, u_r_dot, design), C.p_hat_dot,
            "update law of p_hat", eq.get("p_hat_dot", "eq. 16"), bindings=(*z_b, b_nu_c, *dot_b),
            output_names=tuple(f"{s}_dot" for s in C.p_hat),
        ),
        FunctionSpec("S_hat", (q, theta_hat, design), C.S_hat, "S(q, theta_hat): the kinematics with the estimated theta "
                     "(what a controller may compute q_dot = S_hat nu from)", "eq. 7"),
        FunctionSpec("reference_rhs", (q_r, u_r, design), K.q_r_dot, "kinematics of the reference robot",
                     eq.get("reference_rhs", "eq. 33")),
        FunctionSpec("a_true", (physical,), _col(K.a), "the true values a that a_hat estimates", eq.get("a", "eq. 10"),
                     output_names=tuple(str(s) for s in K.a_hat)),
        FunctionSpec("V1", (q, q_r, a_hat, physical, design), sp.Matrix([K.V1]),
                     "Lyapunov function of the kinematic controller (needs the true parameters)", eq.get("V1", "eq. 12")),
    ]
    if K.projections:
        allowed = set(design.symbols)
        for a, (th, bound) in K.projections.items():
            extra = (sp.sympify(th).free_symbols | sp.sympify(bound).free_symbols) - allowed
            if extra:
                from nhcodegen.errors import ControllerError

                raise ControllerError(r.name, f"the projection of {a} uses {', '.join(sorted(map(str, extra)))}, "
                                              "which are not design parameters")
        names = tuple(str(a) for a in K.projections)
        fns.append(FunctionSpec(
            "projection_bounds", (design,),
            sp.Matrix([*(th for th, _ in K.projections.values()), *(b for _, b in K.projections.values())]),
            "thresholds below which each projection acts, then the bounds it guarantees",
            eq.get("projection_bounds", "eq. 11"),
            output_names=(*(f"{n}_threshold" for n in names), *(f"{n}_bound" for n in names)),
        ))
    return fns + _closed_loop_functions(D, C, group, forward, (z_b, b_nu_c, dot_b, b_tau), tau_syms)


def _closed_loop_functions(D, C: ControlDesign, group, forward, controller_bindings, tau_syms) -> list[FunctionSpec]:
    """The fused closed loop (plant with the true parameters, reference robot, controller and update laws,
    eqs. 4-5, 13-16), its signals (the controller's outputs, nu_c, tau, V2) and V2 of eq. (17)."""
    r, K = D.robot, C.controller
    z_b, b_nu_c, dot_b, b_tau = controller_bindings
    tau_col = _col(tau_syms)
    fns: list[FunctionSpec] = []
    x = group("x", _state(D, C), "closed-loop state")
    ref = group("ref", (*K.u_r, *K.u_r_dot), "reference inputs and their time derivatives")
    params = group("params", _params(D, C), "true physical parameters, then the design parameters")
    nu_dot_syms = forward(tau_col)[1].symbols
    chain = C.chain
    if chain is not None and chain.velocity and D.factored is None:  # along q_dot = S nu, simplified
        dot_b = (Binding(chain.velocity, on_the_loop(chain, r, D.S, r.nu)), dot_b[-1])
    rhs = sp.Matrix.vstack(
        _col(r.q.dq), _col(nu_dot_syms), K.q_r_dot, C.in_graph("T"), C.in_graph("theta_hat_dot"), C.p_hat_dot,
    )
    fwd = forward(tau_col)
    cl_bind = (fwd[0], *z_b, b_nu_c, *dot_b, b_tau, fwd[1])
    fns.append(FunctionSpec(
        "closed_loop_rhs", (x, ref, params), rhs,
        "the whole closed loop: plant with the true parameters, reference robot, controller and all update laws",
        "eqs. 4-5, 13-16", bindings=cl_bind,
    ))
    outputs = [sp.Matrix(expr) for _, expr in K.outputs.values()]
    out = sp.Matrix.vstack(*outputs, _col(C.nu_c_sym), tau_col, sp.Matrix([C.V2]))
    fns.append(FunctionSpec(
        "closed_loop_outputs", (x, ref, params), out,
        "signals along the closed loop: the controller's outputs, nu_c, tau and V2", "eqs. 13, 17",
        bindings=cl_bind[:-1], output_names=_output_names(D, C),
    ))
    fns.append(FunctionSpec(
        "V2", (x, ref, params), sp.Matrix([C.V2]), "Lyapunov function of the closed loop", "eq. 17",
        bindings=(*z_b, b_nu_c),
    ))
    return fns
