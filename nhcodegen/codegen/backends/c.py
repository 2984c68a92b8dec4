"""The C backend: nhcodegen.codegen.c_printer prints the bodies from CasADi's instruction lists;
templates/c/ renders the header, the typed entry points, the batches, the RK4 step, the simulation
loops, the controller object, a Makefile, and a CMake package (CMakeLists.txt with a
pkg-config template) so that CMake consumers ``find_package(<robot>)``."""

from __future__ import annotations

from dataclasses import dataclass

import casadi as ca

from nhcodegen.codegen.backends.c_batch import render_batch
from nhcodegen.codegen.c_printer import CStyle, c_body, c_program_body, real_constant
from nhcodegen.codegen.hoist import split
from nhcodegen.codegen.program import LIBM, Program, angle_inputs, program, trig_as_inputs
from nhcodegen.codegen.templates import render
from nhcodegen.spec.module_spec import ModuleSpec
from nhcodegen.version import __version__


@dataclass(frozen=True)
class CConfig:
    """Options of the C backend. ``real`` is the default of the ``<prefix>_real`` type; with
    ``hoist_parameters`` the simulation loop evaluates the parts of the closed loop that depend on
    the parameters only once per run instead of four times per step (see codegen/hoist.py)."""

    real: str = "double"
    prefix: str | None = None
    hoist_parameters: bool = True

    def __post_init__(self) -> None:
        if self.real not in ("double", "float"):
            raise ValueError(f"real must be double or float, got {self.real!r}")
        if self.prefix is not None and not str(self.prefix).isidentifier():
            raise ValueError(f"prefix must be a C identifier, got {self.prefix!r}")


def _doc(f) -> str:
    d = f.doc + (f" ({f.equation})" if f.equation else "")
    return d.replace("*/", "* /")


def c_style(prefix: str) -> CStyle:
    """The printing of the library's bodies: <prefix>_real temporaries, NHC_K constants and the
    nhc_<f> libm macros that <robot>.c defines for the precision it is built in."""
    real = f"{prefix}_real"
    return CStyle(real=real, fn=lambda f: f"nhc_{f}", const=real_constant("NHC_K", real))


def _body(f: ca.Function, groups: list[str], entries: list[list[str]], style: CStyle) -> tuple[str, int]:
    lines, ops = c_body(f, groups, entries, style)
    return "\n".join(lines), ops


def _core_program(core: ca.Function) -> tuple[Program, tuple[int, ...]]:
    """The hoisted closed loop's program with cos and sin of its angles (the state entries it takes
    them of) read from its input trig, and those entries: the RK4 loops compute them once a step and
    rotate them between the stages (templates/c/library.c.j2, nhc_rotate)."""
    prog = program(core, by_arrival=True)
    angles = angle_inputs(prog)
    return (trig_as_inputs(prog, angles) if angles else prog), angles


CONTROLLER_LAWS = (("q_r", "reference_rhs"), ("a_hat", "a_hat_dot"), ("theta_hat", "theta_hat_dot"),
                   ("p_hat", "p_hat_dot"))


def controller_layout(spec: ModuleSpec) -> dict | None:
    """What the C controller object needs: the sizes of its own states (q_r and the estimates, each
    advanced by its law), of q, tau and design, and NU_INDEX; None when the module has no controller
    or its nu are not rates of q (then nu cannot be read from a measured q_dot)."""
    names = {f.name for f in spec.functions}
    nu_index = tuple(spec.constants.get("NU_INDEX", ()))
    if "tau" not in names or not nu_index or not all(law in names for _, law in CONTROLLER_LAWS):
        return None
    tau = spec.function("tau")
    size = {g.name: g.size for g in tau.inputs}
    states = [{"name": g, "law": law, "size": size[g],
               "inputs": [i.name for i in spec.function(law).inputs]} for g, law in CONTROLLER_LAWS]
    return {"states": states, "nq": size["q"], "ntau": tau.shape[0] * tau.shape[1], "ndesign": size["design"],
            "nu_index": nu_index, "tau_inputs": [g.name for g in tau.inputs],
            "nstate": sum(s["size"] for s in states), "nest": sum(s["size"] for s in states[1:])}


def _check_closed_loop(spec: ModuleSpec) -> None:
    """The C loops (templates/c/library.c.j2, batch.c.j2) call the closed loop as the contract writes
    it: rhs and outputs of (x, ref, params), x of STATE_NAMES' size (ValueError naming what differs)."""
    cl = spec.closed_loop
    if cl is None:
        return
    nx = len(spec.constants.get("STATE_NAMES", ()))
    for role, name in (("rhs", cl.rhs), ("outputs", cl.outputs)):
        groups = spec.function(name).inputs
        if cl.params != "params" or [g.name for g in groups] != ["x", "ref", "params"] or groups[0].size != nx:
            shape = ", ".join(f"{g.name}[{g.size}]" for g in groups)
            raise ValueError(f"{spec.robot}: the closed loop's {role} {name}({shape}) must take (x[{nx}], ref, params) "
                             "for the C loops")


def render_c(spec: ModuleSpec, funcs: dict[str, ca.Function], config: CConfig = CConfig()) -> dict[str, str]:
    """The C files of one module: ``{file name: text}`` for the library, header, Python extension and
    build glue, from the module specification and its CasADi functions (name -> Function): every
    function's instruction list printed by nhcodegen.codegen.c_printer."""
    _check_closed_loop(spec)
    prefix = config.prefix or spec.robot
    style = c_style(prefix)
    ctx = []
    for f in spec.functions:
        cf = funcs[f.name]
        cname = f"{prefix}_cs_{f.name}"
        if cf.name() != cname:
            raise ValueError(f"CasADi function {cf.name()} should be named {cname}")
        rows, cols = f.shape
        body, ops = _body(cf, [g.name for g in f.inputs], [list(g.names) for g in f.inputs], style)
        ctx.append({
            "name": f.name,
            "inputs": f.inputs,
            "size": rows * cols,
            "rows": rows,
            "cols": cols,
            "doc_c": _doc(f),
            "body": body,
            "ops": ops,
            "returns": (f"[{', '.join(f.output_names)}]" if f.output_names
                        else (f"{rows} x {cols}, row-major" if cols > 1 else f"{rows} {'entry' if rows == 1 else 'entries'}")),
        })
    has_cl = spec.closed_loop is not None
    hoist = None
    n_pre = 0
    core = None
    if has_cl and config.hoist_parameters:
        cl0 = spec.closed_loop
        assert cl0 is not None
        pre, core, n_pre = split(spec.function(cl0.rhs), cl0.params, prefix)
        rhs_groups = spec.function(cl0.rhs).inputs
        pre_names = [f"pre_{k}" for k in range(n_pre)]
        params_group = next(g for g in rhs_groups if g.name == cl0.params)
        pre_body, pre_ops = _body(pre, [cl0.params], [list(params_group.names)], style)
        core_prog, angles = _core_program(core)
        x_names = list(rhs_groups[0].names)
        trig_group = (["trig"], [[f"{fn}_{x_names[a]}" for a in angles for fn in ("cos", "sin")]]) if angles else ([], [])
        lines, core_ops = c_program_body(core_prog, [g.name for g in rhs_groups] + ["pre", *trig_group[0]],
                                         [list(g.names) for g in rhs_groups] + [pre_names, *trig_group[1]], style)
        hoist = {"n_pre": max(1, n_pre), "pre_body": pre_body, "pre_ops": pre_ops,
                 "core_body": "\n".join(lines), "core_ops": core_ops,
                 "angles": [{"index": a, "name": x_names[a], "slot": 2 * j} for j, a in enumerate(angles)]}
    common = dict(
        controller=controller_layout(spec),
        robot=spec.robot,
        prefix=prefix,
        P=prefix.upper(),
        libm=sorted(set(LIBM.values())),
        description=spec.description.replace("*/", "* /"),
        digest=spec.inputs_digest,
        functions=ctx,
        constants=[(k, v) for k, v in spec.constants.items() if k.endswith("_NAMES") and isinstance(v, tuple)],
        units=spec.units,
        guard=f"{prefix.upper()}_H_",
        closed_loop=has_cl,
        real=config.real,
        cl_rhs=spec.closed_loop.rhs if spec.closed_loop else "",
        cl_out=spec.closed_loop.outputs if spec.closed_loop else "",
        hoist=hoist,
        nparam=len(spec.constants.get("PARAM_NAMES", ())),
        nout=len(spec.constants.get("OUTPUT_NAMES", ())),
        nx=len(spec.constants.get("STATE_NAMES", ())),
        nref=len(spec.constants.get("REF_NAMES", ())),
        version=__version__,
        description_pc=" ".join(spec.description.split()),
        # the plant stepper (<prefix>_plant_advance): the sizes of plant_rhs's state, tau and physical
        plant=({"n": len(spec.constants["PLANT_STATE_NAMES"]), "ntau": len(spec.constants["TAU_NAMES"]),
                "nphys": len(spec.constants["PHYSICAL_NAMES"])}
               if any(f.name == "plant_rhs" for f in spec.functions) else None),
    )
    files = {
        f"{spec.robot}.h": render("c", "header.h.j2", **common),
        f"{spec.robot}.c": render("c", "library.c.j2", **common),
        "Makefile": render("c", "Makefile.j2", **common),
        "CMakeLists.txt": render("c", "CMakeLists.txt.j2", **common),
        f"{spec.robot}.pc.in": render("c", "pc.in.j2", **common),
        f"{spec.robot}_pymodule.c": render("c", "pymodule.c.j2", **common),
    }
    if spec.closed_loop is not None:  # the vectorized batch loop and the loop with a reference callback (batch.c.j2)
        cl = spec.closed_loop
        n_pre_in = core.numel_in(3) if core is not None else 0
        rhs_entries = [list(g.names) for g in spec.function(cl.rhs).inputs] + [[f"pre_{k}" for k in range(n_pre_in)]]
        out_entries = [list(g.names) for g in spec.function(cl.outputs).inputs]
        # the lanes compute cos and sin at every stage: libmvec's vector calls cost about what the rotation does
        files[f"{spec.robot}_batch.c"] = render_batch(common, core if core is not None else funcs[cl.rhs], funcs[cl.outputs],
                                                     n_pre if hoist else 0, rhs_entries, out_entries)
    return files
