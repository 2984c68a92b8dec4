"""The whole pipeline for one robot: description -> derivation -> control design -> code -> files.

``make derive`` runs :func:`derive_all` over derive/*.py. Each robot's files are written to a
temporary folder beside generated/<robot>/ and swapped in only when all of them are rendered, so
a failing derivation never leaves a half-written folder.
"""

from __future__ import annotations

import json
import os
import re
import shutil
import tempfile
from dataclasses import dataclass, field
from pathlib import Path

from nhcodegen.codegen.backends.c import CConfig, render_c
from nhcodegen.codegen.backends.casadi_json import serialized_files
from nhcodegen.codegen.backends.python import PythonConfig, render_python
from nhcodegen.control.backstepping import ControlDesign, backstepping
from nhcodegen.control.functions import module_spec
from nhcodegen.control.lyapunov import check_lyapunov
from nhcodegen.errors import ModelError, NhcodegenError, closest
from nhcodegen.model.controller import KinematicController
from nhcodegen.model.description import import_description, load_controllers, load_description, module_names, with_plant_model
from nhcodegen.model.robot import Robot
from nhcodegen.spec.digests import digest, inputs_digest
from nhcodegen.spec.module_spec import ModuleSpec
from nhcodegen.spec.to_casadi import casadi_function
from nhcodegen.symbolic.derivation import Derivation, derive, expr_string, matrix_strings, to_dict, to_markdown
from nhcodegen.symbolic.stages import Stages
from nhcodegen.template_files import GENERATED_INIT

__all__ = ["Result", "derive_all", "derive_file", "derive_urdf", "is_fresh", "load_controllers", "load_description",
           "render_all", "run", "write_atomic"]


@dataclass
class Result:
    derivation: Derivation | None
    design: ControlDesign | None
    spec: ModuleSpec
    files: dict[str, str]


def _controller_dict(C: ControlDesign) -> dict:
    s, mat = expr_string, matrix_strings
    K = C.controller
    return {
        "q_r": [str(x) for x in K.q_r],
        "u_r": [str(x) for x in K.u_r],
        "a_hat": [str(x) for x in K.a_hat],
        "a": [s(x) for x in K.a],
        "gains": {str(k): v for k, v in K.gains.items()},
        "q_r_dot": mat(K.q_r_dot),
        "nu_c": mat(K.nu_c),
        "T": mat(K.T),
        "V1": s(K.V1),
        "dV1_dq": mat(C.dV1_dq),
        "nu_c_dot": mat(C.nu_c_dot),
        "Y_c": mat(C.Y_c),
        "S_hat": mat(C.S_hat),
        "B_bar_tau": mat(C.tau_pre),
        "theta_hat_dot": mat(C.theta_hat_dot),
        "p_hat_dot": mat(C.p_hat_dot),
        "V2": s(C.V2),
    }


@dataclass(frozen=True)
class Backends:
    """The code generators' options: one config object per backend (see backends/python.py, c.py)."""

    python: PythonConfig = field(default_factory=PythonConfig)
    c: CConfig = field(default_factory=CConfig)


def backends_config(options, where: str) -> Backends:
    """A Backends from a description's ``codegen = {"c": {...}, "python": {...}}`` table or the CLI's
    ``--config c.real=float`` items (a dict or a list of "backend.key=value" strings); one-line errors."""
    import dataclasses

    if isinstance(options, list | tuple):
        table: dict = {}
        for item in options:
            key, eq, value = str(item).partition("=")
            backend, dot, name = key.partition(".")
            if not eq or not dot:
                raise ModelError(where, f"--config takes backend.key=value (e.g. c.real=float), got {item!r}")
            low = value.strip().lower()
            parsed = True if low == "true" else False if low == "false" else value.strip()
            table.setdefault(backend.strip(), {})[name.strip()] = parsed
        options = table
    if not isinstance(options, dict):
        raise ModelError(where, "codegen must be a table {\"c\": {...}, \"python\": {...}}")
    out = {}
    for backend, cls in (("python", PythonConfig), ("c", CConfig)):
        given = options.get(backend, {})
        if not isinstance(given, dict):
            raise ModelError(where, f"codegen.{backend} must be a table of options")
        fields = {f.name: f for f in dataclasses.fields(cls)}
        for k, v in given.items():
            if k not in fields:
                raise ModelError(where, f"codegen.{backend}: unknown option '{k}' (options: {', '.join(fields)})")
            default = getattr(cls(), k)
            if isinstance(default, bool) and not isinstance(v, bool):
                raise ModelError(where, f"codegen.{backend}.{k} must be true or false, got {v!r}")
        try:
            out[backend] = cls(**given)
        except (TypeError, ValueError) as exc:
            raise ModelError(where, f"codegen.{backend}: {exc}") from None
    for k in options:
        if k not in out:
            raise ModelError(where, f"codegen: unknown backend '{k}' (python, c)")
    return Backends(python=out["python"], c=out["c"])  # type: ignore[arg-type]


def render_all(spec: ModuleSpec, backends: Backends | None = None) -> dict[str, str]:
    """The Python module, the C library and the serialized CasADi functions of a ModuleSpec."""
    backends = backends or Backends()
    prefix = backends.c.prefix or spec.robot
    spec.constants["C_PREFIX"] = prefix  # the C library's symbol prefix, for the loader
    spec.constants["C_REAL"] = backends.c.real  # its number type (the Python loader needs double)
    funcs = {f.name: casadi_function(f, name=f"{prefix}_cs_{f.name}") for f in spec.functions}
    files: dict[str, str] = {}
    files.update(render_python(spec, funcs, backends.python))
    files.update(render_c(spec, funcs, backends.c))
    files.update(serialized_files(spec, funcs))
    return files


def run(robot: Robot, controller: KinematicController | None = None, source: str = "", *, module: str | None = None,
        controllers: dict[str, str] | None = None, derivation: Derivation | None = None,
        backends: Backends | None = None) -> Result:
    """Derive ``robot`` (or reuse ``derivation``), design ``controller`` by Theorem III.1, and render the
    files of one generated module (named ``module``, default the robot's name; ``controllers``: every
    controller of the robot and its module, declared in each module as CONTROLLERS)."""
    # the controller design needs the expanded derivation (substitution into Y and M_bar)
    D = derivation if derivation is not None else derive(robot, factor=False if controller is not None else None)
    C = backstepping(D, controller) if controller is not None else None
    check = check_lyapunov(D, controller) if controller is not None else None  # eq. 12, before synthesis
    st = Stages(robot.name)
    with st.stage("functions"):
        spec = module_spec(D, C, source, module=module, controllers=controllers)
    with st.stage("code (CasADi graphs, Python, C)"):
        files = render_all(spec, backends)
    with st.stage("derivation.json, derivation.md"):
        _write_derivation(D, C, check, spec, files)
    if robot.plant_model:  # the MuJoCo model the robot ships (PLANT_MODEL), beside the code
        model = Path(robot.plant_model)
        if not model.is_file():
            raise ModelError(robot.name, f"plant_model: no such file {model}")
        files[model.name] = model.read_text()
    return Result(D, C, spec, sealed(files))


_FILES = re.compile(r"^FILES = \(.*\)$", re.M)
_CONTENTS = re.compile(r'^CONTENTS = "([0-9a-f]*)"$', re.M)


def contents_digest(files: dict[str, str]) -> str:
    """sha256 (16 hex digits) of a module's files, names and texts, its __init__.py with CONTENTS empty."""
    parts = []
    for name in sorted(files):
        text = files[name]
        parts += [name, _CONTENTS.sub('CONTENTS = ""', text, count=1) if name == "__init__.py" else text]
    return digest(*parts)


def sealed(files: dict[str, str]) -> dict[str, str]:
    """``files`` with FILES (their names) and CONTENTS (:func:`contents_digest`) filled in __init__.py."""
    init = files.get("__init__.py")
    if init is None or not _CONTENTS.search(init):
        return files
    listed = "(" + ", ".join(f'"{n}"' for n in sorted(files)) + ("," if len(files) == 1 else "") + ")"
    files = {**files, "__init__.py": _FILES.sub(lambda _: f"FILES = {listed}", init, count=1)}
    value = contents_digest(files)
    files["__init__.py"] = _CONTENTS.sub(f'CONTENTS = "{value}"', files["__init__.py"], count=1)
    return files


def _contents_intact(folder: Path, init_text: str) -> bool:
    """Whether the files __init__.py lists are all there with the text derive wrote (CONTENTS)."""
    m, f = _CONTENTS.search(init_text), _FILES.search(init_text)
    if not m or not f:
        return False
    names = re.findall(r'"([^"/\\]+)"', f.group(0))
    files = {"__init__.py": init_text}
    for name in names:
        if name != "__init__.py":
            path = folder / name
            if not path.is_file() or path.is_symlink():
                return False
            try:
                files[name] = path.read_text()
            except (OSError, UnicodeDecodeError):
                return False
    return contents_digest(files) == m.group(1)


def _write_derivation(D: Derivation, C: ControlDesign | None, check, spec: ModuleSpec, files: dict[str, str]) -> None:
    """derivation.json and derivation.md of a module into ``files``."""
    data = to_dict(D)
    if C is not None:
        data["controller"] = _controller_dict(C)
        data["controller"]["lyapunov_check"] = check.to_dict()  # type: ignore[union-attr]  # checked with a controller
    data["digest"] = spec.inputs_digest
    files["derivation.json"] = json.dumps(data, indent=2, ensure_ascii=True) + "\n"
    extra: list = []
    if C is not None:
        K = C.controller
        extra = [
            ("Kinematic controller (Assumption III.1)", [("\\nu_c", K.nu_c), ("\\dot{\\hat a}", K.T), ("V_1", K.V1)]),
            ("Theorem III.1", [
                ("\\partial V_1 / \\partial q", C.dV1_dq),
                ("Y_c", C.Y_c),
                ("\\bar B \\tau", C.tau_pre),
                ("\\dot{\\hat\\theta}", C.theta_hat_dot),
                ("\\dot{\\hat p}", C.p_hat_dot),
            ]),
            ("Kinematic Lyapunov check (eq. 12)", check.markdown_lines()),  # type: ignore[union-attr]
        ]
    files["derivation.md"] = to_markdown(D, extra)


def _written_by_us(path: Path) -> bool:
    """A file whose first lines say nhcodegen generated it (one an older toolchain wrote, say)."""
    try:
        with open(path, "rb") as fh:
            return path.is_file() and not path.is_symlink() and b"nhcodegen" in fh.read(400)
    except OSError:
        return False


def _known_names(module: str) -> set[str]:
    """Files derive writes into generated/<module>/ that carry no 'nhcodegen' line of their own."""
    return {"CMakeLists.txt", "derivation.json", "derivation.md", "condition.json", f"{module}_casadi.json"}


def _build_products(module: str) -> set[str]:
    """What the folder's own Makefile builds there (`make -C generated/<module>`, Makefile.j2): replaced
    with the folder, as `make clean` would remove them (they were built from the sources replaced)."""
    return {f"lib{module}.so", f"lib{module}.a", f"{module}.o", f"{module}.real"}


def _declared_plant_model(init_text: str) -> set[str]:
    """The MuJoCo model file a derived folder declares (PLANT_MODEL = "<file>" in the text of its
    __init__.py), which derive copied there."""
    m = re.search(r'^PLANT_MODEL = "([^"/\\]+)"$', init_text, re.M)
    return {m.group(1)} if m else set()


def check_replaceable(folder: Path, files: dict[str, str] | None = None) -> None:
    """Before ``derive`` replaces ``folder`` (``--out DIR``'s ``DIR/<robot>/``): it may be missing, or a
    folder nhcodegen derived (its __init__.py carries the DIGEST line) holding only files it writes (and
    __pycache__); anything else (a symbolic link, a file, a file of one's own beside the generated ones)
    is a ModelError naming it, and nothing is written or deleted."""
    folder = Path(folder)
    if folder.is_symlink() or (folder.exists() and not folder.is_dir()):
        raise ModelError(folder.name, f"{folder} is {'a symbolic link' if folder.is_symlink() else 'a file'}, "
                                      "not a folder nhcodegen derived; move it away or choose another --out")
    if not folder.exists():
        return
    init = folder / "__init__.py"
    try:
        derived = init.is_file() and _DIGEST.search(init.read_text(errors="replace")) is not None
    except OSError:
        derived = False
    if not derived:
        raise ModelError(folder.name, f"{folder} exists and is not a folder nhcodegen derived (no __init__.py "
                                      "with its DIGEST); move it away or choose another --out")
    known = set(files) if files is not None else (_known_names(folder.name)
                                                  | _declared_plant_model(init.read_text(errors="replace")))
    known |= _build_products(folder.name)
    foreign = sorted(p.name for p in folder.iterdir()
                     if p.name not in known and p.name != "__pycache__" and not _written_by_us(p))
    if foreign:
        raise ModelError(folder.name, f"{folder} holds {foreign[0]!r}, which nhcodegen did not write "
                                      f"({len(foreign)} such file(s)); move them away, derive replaces the folder whole")


def write_atomic(folder: Path, files: dict[str, str]) -> None:
    """Replace ``folder`` by exactly ``files``, all or nothing: an error (a read-only file system, say) leaves
    the folder as it was and raises one line."""
    folder = Path(folder)
    try:
        folder.parent.mkdir(parents=True, exist_ok=True)
        tmp = Path(tempfile.mkdtemp(prefix=f".{folder.name}.", dir=folder.parent))
    except OSError as exc:
        raise NhcodegenError(f"cannot write {folder} ({exc.strerror or exc}); nothing was written") from None
    old = None
    try:
        tmp.chmod(0o755)
        for name, text in sorted(files.items()):
            (tmp / name).write_text(text)
        if folder.exists():
            old = folder.with_name(f".{folder.name}.old")
            if old.exists():
                shutil.rmtree(old)
            os.replace(folder, old)
        os.replace(tmp, folder)
    except BaseException as exc:
        shutil.rmtree(tmp, ignore_errors=True)
        if old is not None and old.exists() and not folder.exists():
            os.replace(old, folder)  # the previous files back in place
        if isinstance(exc, OSError):
            raise NhcodegenError(f"cannot write {folder} ({exc.strerror or exc}); it is as it was") from None
        raise
    if old is not None:
        shutil.rmtree(old)


def derive_file(path: Path, out_root: Path, config: list[str] | None = None) -> list[Result]:
    """Derive one description: a robot (``robot`` with its controllers, one module per controller) or a
    plain module (``module``, a ModuleSpec, with optional ``extra_files(spec) -> {name: text}``).

    Every module is rendered before any is written, so a failure leaves generated/ untouched."""
    mod = import_description(Path(path))
    # the backends' options: the description's `codegen` table, then the command line's --config items
    backends = backends_config(getattr(mod, "codegen", {}), Path(path).stem)
    if config:
        import dataclasses

        given = backends_config(list(config), Path(path).stem)

        def over(base, new):
            changed = {f.name: getattr(new, f.name) for f in dataclasses.fields(new)
                       if getattr(new, f.name) != getattr(type(new)(), f.name)}
            try:
                return dataclasses.replace(base, **changed)
            except (TypeError, ValueError) as exc:
                raise ModelError(Path(path).stem, f"--config: {exc}") from None

        backends = Backends(python=over(backends.python, given.python), c=over(backends.c, given.c))
    if isinstance(getattr(mod, "module", None), ModuleSpec):
        spec = mod.module
        spec.inputs_digest = inputs_digest(Path(path).read_text())
        files = render_all(spec, backends)
        extra = getattr(mod, "extra_files", None)
        if extra is not None:
            files.update(extra(spec))
        results = [Result(None, None, spec, sealed(files))]
    else:
        robot, controllers, source = load_controllers(path, mod)  # the module imported above: run once
        names = module_names(robot, controllers)
        taken = [n for n in names[1:] if (Path(path).parent / f"{n}.py").exists()]
        if taken:
            raise ModelError(robot.name, f"the module of a controller, '{taken[0]}', is also the name of a description "
                                         f"({Path(path).parent / (taken[0] + '.py')}); rename the controller")
        for n in names:  # before the derivation: a folder derive may not replace costs no work
            check_replaceable(Path(out_root) / n)
        table = {c.name: n for c, n in zip(controllers, names, strict=True)} if controllers else {}
        D = derive(robot, factor=False if controllers else None)
        pairs = list(zip(controllers, names, strict=True)) if controllers else [(None, robot.name)]
        results = [run(robot, c, source, module=n, controllers=table, derivation=D,
                       backends=_prefixed(backends, k, c)) for k, (c, n) in enumerate(pairs)]
    install_results(out_root, results)
    return results


def derive_urdf(path: Path, out_root: Path, *, name: str | None = None, unknown: list[str] | None = None,
                controllers: list[str] | None = None, passive: list[str] | None = None,
                wheel_radius: dict[str, float] | None = None, config: list[str] | None = None
                ) -> tuple[list[Result], list[str]]:
    """`nhcodegen derive --urdf`: the robot of a URDF file (nhcodegen/model/urdf.py) with the library's
    controllers named in ``controllers`` (nhcodegen/control/library.py), one module per controller
    as for a description; every module is rendered before any is written. Returns the results and the
    front end's notes (what was merged, which axes were taken as horizontal)."""
    from nhcodegen.control.library import by_name

    notes: list[str] = []
    robot = Robot.from_urdf(path, name=name, unknown=unknown, passive=passive or (), wheel_radius=wheel_radius,
                            notes=notes)
    ctls = by_name(robot, controllers or [])
    # the digest covers the file and every option that shapes the derivation
    source = Path(path).read_text() + f"\n<!-- nhcodegen derive --urdf: name={name} unknown={unknown} " \
                                      f"controllers={controllers} passive={passive} " \
                                      f"wheel_radius={sorted((wheel_radius or {}).items())} -->\n"
    backends = backends_config(list(config or []), robot.name)
    names = module_names(robot, ctls)
    table = {c.name: n for c, n in zip(ctls, names, strict=True)} if ctls else {}
    D = derive(robot, factor=False if ctls else None)
    pairs = list(zip(ctls, names, strict=True)) if ctls else [(None, robot.name)]
    results = [run(robot, c, source, module=n, controllers=table, derivation=D, backends=_prefixed(backends, k, c))
               for k, (c, n) in enumerate(pairs)]
    install_results(out_root, results)
    return results, notes


def install_results(out_root: Path, results: list[Result]) -> None:
    """Every module's folder checked as replaceable before any is written (check_replaceable: nothing of the
    user's is deleted), then each written whole, and the package's __init__.py where there is none."""
    for res in results:
        check_replaceable(Path(out_root) / res.spec.robot, res.files)
    for res in results:
        write_atomic(Path(out_root) / res.spec.robot, res.files)
    init = Path(out_root) / "__init__.py"
    if not init.exists():
        init.write_text(GENERATED_INIT)


def _prefixed(backends: Backends, k: int, controller) -> Backends:
    """With ``codegen.c.prefix`` and several controllers (one library each): the default controller's
    library takes the prefix, the others ``<prefix>_<controller>``, so their symbols never collide."""
    import dataclasses

    if not backends.c.prefix or k == 0:
        return backends
    return dataclasses.replace(backends, c=dataclasses.replace(backends.c, prefix=f"{backends.c.prefix}_{controller.name}"))


_DIGEST = re.compile(r'^DIGEST = "([0-9a-f]+)"$', re.M)
_CONTROLLERS = re.compile(r"^CONTROLLERS = \{(.*)\}$", re.M)


def is_fresh(path: Path, out_root: Path) -> bool:
    """Whether the generated module(s) of description ``path`` carry the digest of its text and of this
    toolchain (so that deriving again would write the same files); judged without deriving."""
    path = Path(path)
    init = Path(out_root) / path.stem / "__init__.py"
    if not init.is_file():
        return False
    text = init.read_text()
    source = path.read_text()
    for name in _declared_plant_model(text):  # its text joined the source (load_controllers)
        model = path.parent / name
        if not model.is_file():
            return False  # the model lies elsewhere: only deriving can tell
        source = with_plant_model(source, model)
    want = inputs_digest(source)
    if not _module_fresh(init.parent, text, want):
        return False
    c = _CONTROLLERS.search(text)
    for module in re.findall(r'"[^"]+": "([^"]+)"', c.group(1)) if c else ():
        other = Path(out_root) / module / "__init__.py"
        if not _module_fresh(other.parent, other.read_text() if other.is_file() else "", want):
            return False
    return True


def _module_fresh(folder: Path, init_text: str, want: str) -> bool:
    """A module folder carries the inputs digest ``want`` and every file derive wrote there, unedited."""
    m = _DIGEST.search(init_text)
    return m is not None and m.group(1) == want and _contents_intact(folder, init_text)


def derive_all(derive_dir: Path, out_root: Path, only: list[str] | None = None, if_stale: bool = False,
               config: list[str] | None = None) -> list[Result]:
    """Derive every description in ``derive_dir`` (or those named in ``only``) into ``out_root``; with
    ``if_stale``, skip those whose generated files are up to date (:func:`is_fresh`)."""
    paths = sorted(p for p in Path(derive_dir).glob("*.py") if not p.name.startswith("_"))
    if not paths:
        raise ModelError("derive", f"no robot descriptions (*.py) in {Path(derive_dir).absolute()}: run from the "
                                   "project's root, or pass --derive-dir")
    if only:
        missing = [o for o in only if not (Path(derive_dir) / f"{o}.py").exists()]
        if missing:
            names = [p.stem for p in paths]
            close = closest(missing[0], names)
            hint = f"did you mean '{close}'? " if close else ""
            raise ModelError(missing[0], f"no description {Path(derive_dir) / (missing[0] + '.py')} ({hint}the "
                                         f"descriptions there: {', '.join(names)})")
        paths = [p for p in paths if p.stem in only]
    if if_stale:
        paths = [p for p in paths if not is_fresh(p, out_root)]
    return [res for p in paths for res in derive_file(p, out_root, config)]
