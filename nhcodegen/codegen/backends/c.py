"""The C backend: CasADi emits the bodies; templates/c/ renders the header, the typed entry points,
the batches, the RK4 step, the simulation loop, a Makefile, and a CMake package (CMakeLists.txt with a
pkg-config template) so that CMake consumers ``find_package(<robot>)``."""

from __future__ import annotations

import re
from dataclasses import dataclass

import casadi as ca

from nhcodegen.codegen.backends.c_batch import render_batch
from nhcodegen.codegen.hoist import split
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
    assume_nonnull: bool = True

    def __post_init__(self) -> None:
        if self.real not in ("double", "float"):
            raise ValueError(f"real must be double or float, got {self.real!r}")
        if self.prefix is not None and not str(self.prefix).isidentifier():
            raise ValueError(f"prefix must be a C identifier, got {self.prefix!r}")


_ARG = re.compile(r"arg\[(\d+)\]\? arg\[\1\]\[(\d+)\] : 0")
_RES = re.compile(r"if \(res\[(\d+)\]!=0\) ")


def _nonnull(src: str) -> str:
    """Drop CasADi's per-element NULL checks of arguments and results: the typed entry points of the
    generated library always pass every pointer (the checks cost about 12 % of the simulation loop)."""
    out = _RES.sub("", _ARG.sub(r"arg[\1][\2]", src))
    if "]? arg[" in out or "!=0) res[" in out:
        raise RuntimeError("CasADi's generated code changed shape: the NULL-check rewrite no longer applies")
    return out


def _doc(f) -> str:
    d = f.doc + (f" ({f.equation})" if f.equation else "")
    return d.replace("*/", "* /")


def render_c(spec: ModuleSpec, funcs: dict[str, ca.Function], config: CConfig = CConfig()) -> dict[str, str]:
    """The C files of one module: ``{file name: text}`` for the library, header, CasADi bodies, Python
    extension and build glue, from the module specification and its CasADi functions (name -> Function)."""
    prefix = config.prefix or spec.robot
    cg = ca.CodeGenerator(
        f"{spec.robot}_casadi",
        {"with_header": False, "casadi_real": config.real, "casadi_int": "long", "verbose": False},
    )
    ctx = []
    for f in spec.functions:
        cf = funcs[f.name]
        cname = f"{prefix}_cs_{f.name}"
        if cf.name() != cname:
            raise ValueError(f"CasADi function {cf.name()} should be named {cname}")
        cg.add(cf)
        rows, cols = f.shape
        ctx.append({
            "name": f.name,
            "casadi_name": cname,
            "inputs": f.inputs,
            "size": rows * cols,
            "sz_w": max(1, int(cf.sz_w())),
            "sz_iw": max(1, int(cf.sz_iw())),
            "rows": rows,
            "cols": cols,
            "doc_c": _doc(f),
            "returns": (f"[{', '.join(f.output_names)}]" if f.output_names
                        else (f"{rows} x {cols}, row-major" if cols > 1 else f"{rows} entries")),
        })
    has_cl = spec.closed_loop is not None
    hoist = None
    core = None
    if has_cl and config.hoist_parameters:
        cl0 = spec.closed_loop
        assert cl0 is not None
        pre, core, n_pre = split(spec.function(cl0.rhs), cl0.params, prefix)
        cg.add(pre)
        cg.add(core)
        hoist = {"n_pre": max(1, n_pre), "sz_w": max(1, int(pre.sz_w()), int(core.sz_w())),
                 "sz_iw": max(1, int(pre.sz_iw()), int(core.sz_iw()))}
    common = dict(
        robot=spec.robot,
        prefix=prefix,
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
    body = cg.dump()
    if config.assume_nonnull:
        body = _nonnull(body)
    casadi_src = (
        f"/* {spec.robot}_casadi.inc: generated by CasADi {ca.__version__} through nhcodegen; "  # type: ignore[attr-defined]  # not in casadi's stubs
        f"included by {spec.robot}.c. Do not edit."
        + (" Element NULL checks removed: call only through the typed entry points. */\n" if config.assume_nonnull
           else " */\n")
        + body
    )
    files = {
        f"{spec.robot}_casadi.inc": casadi_src,
        f"{spec.robot}.h": render("c", "header.h.j2", **common),
        f"{spec.robot}.c": render("c", "library.c.j2", **common),
        "Makefile": render("c", "Makefile.j2", **common),
        "CMakeLists.txt": render("c", "CMakeLists.txt.j2", **common),
        f"{spec.robot}.pc.in": render("c", "pc.in.j2", **common),
        f"{spec.robot}_pymodule.c": render("c", "pymodule.c.j2", **common),
    }
    if spec.closed_loop is not None:  # the vectorized batch loop and the loop with a reference callback (batch.c.j2)
        cl = spec.closed_loop
        files[f"{spec.robot}_batch.c"] = render_batch(common, core if core is not None else funcs[cl.rhs], funcs[cl.outputs],
                                                     hoist["n_pre"] if hoist else 0, config.real)
    return files
