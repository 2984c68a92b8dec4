"""``nhcodegen.load(robot, backend)``: the generated functions of a robot from Python or from C.

Generated modules are the package ``generated`` (the project's generated/ folder, installed with
it); folders of one's own (``nhcodegen derive --out DIR``) join it through the environment variable
``NHCODEGEN_GENERATED`` (folders separated by the path separator) or :func:`add_generated_path`.

Both backends expose the same names: the contract's constants (STATE_NAMES, REF_NAMES, PARAM_NAMES,
...), FUNCTIONS, and one callable per generated function with the same arguments and results. The C
backend compiles generated/<robot>/<robot>.c on first use (cached, see cbuild) and adds
``simulate``, the generated fixed-step RK4 loop.
"""

from __future__ import annotations

import ctypes
import importlib
import itertools
import math
import os
import sys
from importlib import resources
from pathlib import Path
from types import ModuleType

import numpy as np

from nhcodegen.errors import InputError, NhcodegenError, SimulationError
from nhcodegen.runtime.cbuild import BuildError, build_batch, build_extension, build_library
from nhcodegen.template_files import GENERATED_INIT

BACKENDS = ("python", "c")
_CACHE: dict[tuple, object] = {}


def _check_package_origin() -> None:
    """Before ``generated`` is first imported: where Python would import it from. The shipped package, or
    one whose __init__.py is empty or the shipped docstring (a folder ``nhcodegen derive`` wrote), with a
    one-line warning (its robots take the place of the shipped ones); any other __init__.py is code that
    nhcodegen did not write, and it is refused without being run."""
    import importlib.util
    import warnings

    if "generated" in sys.modules:
        return
    spec = importlib.util.find_spec("generated")
    if spec is None or not spec.origin:
        return
    origin = Path(spec.origin).resolve()
    shipped = (shipped_generated() / "__init__.py").resolve()
    if origin == shipped:
        return
    try:
        text = origin.read_text(errors="replace").strip()
    except OSError:
        text = None
    if text not in ("", GENERATED_INIT.strip()):
        raise NhcodegenError(f"the package 'generated' that Python finds first is {origin.parent}, whose __init__.py "
                             f"nhcodegen did not write: it is not run (a generated/ folder in the current folder "
                             "comes before the shipped robots under `python -m`; run from another folder, use the "
                             "`nhcodegen` command, or put your folders on NHCODEGEN_GENERATED)")
    warnings.warn(f"nhcodegen: the package 'generated' is imported from {origin.parent}, not the shipped "
                  f"{shipped.parent}: the shipped robots are hidden (folders of your own go on NHCODEGEN_GENERATED)",
                  stacklevel=3)


def generated_package() -> ModuleType:
    """The package ``generated``, its search path extended by the folders in NHCODEGEN_GENERATED."""
    _check_package_origin()
    pkg = importlib.import_module("generated")
    for d in os.environ.get("NHCODEGEN_GENERATED", "").split(os.pathsep):
        if not d.strip():
            continue
        folder = Path(d).expanduser().absolute()
        if not folder.is_dir():
            raise NhcodegenError(f"NHCODEGEN_GENERATED names {d!r}, which is not a folder of generated robots "
                                 "(make it with `nhcodegen derive --out FOLDER`, or unset the variable)")
        if str(folder) not in pkg.__path__:
            pkg.__path__.insert(0, str(folder))
    return pkg


def add_generated_path(folder) -> None:
    """Make the modules in ``folder`` (the output of ``nhcodegen derive --out folder``) loadable by name;
    they take precedence over the shipped ones of the same name."""
    folder = Path(folder).absolute()
    if not folder.is_dir():
        raise NhcodegenError(f"no folder {folder} of generated robots")
    pkg = generated_package()
    if str(folder) not in pkg.__path__:
        pkg.__path__.insert(0, str(folder))


def generated_module(robot: str) -> ModuleType:
    """The generated Python module ``generated.<robot>`` (the shipped folder or one of NHCODEGEN_GENERATED);
    NhcodegenError naming where it looked when there is none."""
    if not isinstance(robot, str) or not robot.isidentifier():
        raise NhcodegenError(f"robot name {robot!r} is not a Python identifier")
    if robot.startswith("_"):
        raise NhcodegenError(f"robot name {robot!r} starts with '_': no generated robot is named so")
    pkg = generated_package()
    try:
        mod = importlib.import_module(f"generated.{robot}")
    except ModuleNotFoundError as exc:
        if exc.name in (f"generated.{robot}", "generated"):
            where = ", ".join(str(p) for p in pkg.__path__)
            raise NhcodegenError(f"no generated robot '{robot}' in {where} (run `make derive`; is derive/{robot}.py "
                                 "there? folders of your own go in NHCODEGEN_GENERATED)") from None
        raise
    _report_shadowing(robot, mod)
    if not isinstance(getattr(mod, "DIGEST", None), str) or not hasattr(mod, "FUNCTIONS"):
        raise NhcodegenError(f"generated.{robot} ({getattr(mod, '__file__', '?')}) is not a module that nhcodegen "
                             "derived (no DIGEST and FUNCTIONS): remove it from the generated folders")
    return mod


def open_library(path: Path, build) -> ctypes.CDLL:
    """``ctypes.CDLL(path)``; a cached library that does not load (truncated, or not a library) is
    removed and built once more by ``build()`` (which returns the new path)."""
    try:
        return ctypes.CDLL(str(path))
    except OSError:
        Path(path).unlink(missing_ok=True)
        try:
            return ctypes.CDLL(str(build()))
        except OSError as exc:
            raise BuildError(f"the compiled library {path} does not load, even rebuilt: {exc}") from None


_REPORTED: set[str] = set()
_CHECKED: set[tuple] = set()


def shipped_generated() -> Path:
    """The folder of the shipped generated robots: the package ``generated`` installed beside nhcodegen."""
    return Path(__file__).resolve().parents[2] / "generated"


def _report_shadowing(robot: str, mod: ModuleType) -> None:
    """A one-line warning (once per robot) when ``generated.<robot>`` is not the shipped module although
    a shipped one of that name exists (a folder on NHCODEGEN_GENERATED, or a generated/ package in the
    current folder that Python found first): it is imported and run in its place."""
    import warnings

    key = (robot, getattr(mod, "__file__", None))
    if key in _CHECKED:  # once per module file: simulate() asks for its module many times
        return
    _CHECKED.add(key)
    where = Path(getattr(mod, "__file__", "") or "").resolve().parent
    shipped = shipped_generated() / robot
    if robot in _REPORTED or where == shipped.resolve() or not (shipped / "__init__.py").is_file():
        return
    _REPORTED.add(robot)
    warnings.warn(f"nhcodegen: generated.{robot} is imported from {where}, not the shipped {shipped}",
                  stacklevel=3)


def generated_dir(robot: str) -> Path:
    """The folder of the generated module ``robot`` (its C sources live there)."""
    return Path(str(resources.files(f"generated.{robot}")))


_P = ctypes.POINTER(ctypes.c_double)
MAX_STEPS = 10**9  # the most RK4 steps one call of the C loops takes (simulate's own budget is lower)


def _step(value, fname: str) -> float:
    """``dt`` as a positive finite float, or InputError naming the argument of ``fname``."""
    if isinstance(value, bool) or not isinstance(value, int | float | np.integer | np.floating):
        raise InputError(f"{fname}: argument 'dt' must be a number, got {value!r}")
    dt = float(value)
    if not (math.isfinite(dt) and dt > 0):
        raise InputError(f"{fname}: argument 'dt' = {dt!r} must be a positive finite number (s)")
    return dt


def _count(value, name: str, fname: str, low: int = 0, high: int = MAX_STEPS) -> int:
    """``value`` as an int in [low, high], or InputError naming the argument of ``fname`` (a count that
    reaches C is checked here and again in C, where a bad one returns an error code)."""
    if isinstance(value, bool) or not isinstance(value, int | np.integer):
        raise InputError(f"{fname}: argument '{name}' must be an integer, got {value!r}")
    if not low <= int(value) <= high:
        raise InputError(f"{fname}: argument '{name}' = {int(value)} must be in [{low}, {high}]")
    return int(value)


def _rows(a, rows: int, cols: int, fname: str, name: str) -> np.ndarray:
    """``a`` as a C-contiguous float64 array of exactly rows x cols entries (shape (rows, cols)), or
    InputError naming the argument: no reshape of a wrong size reaches a C loop."""
    try:
        arr = np.ascontiguousarray(a, dtype=np.float64)
    except (TypeError, ValueError):
        raise InputError(f"{fname}: argument '{name}' must be real numbers") from None
    if arr.size != rows * cols:
        raise InputError(f"{fname}: argument '{name}' has {arr.size} entries, expected {rows} x {cols} = {rows * cols}")
    return arr.reshape(rows, cols)


def _checked_arg(a, size: int, fname: str, gname: str) -> np.ndarray:
    """``a`` as float64 of shape (size,) or (N, size), or InputError in the words of the generated
    module and the extension (the same bad-value rules on every call interface)."""
    want = f"expected real numbers of shape ({size},) or (N, {size})"
    if a is None or isinstance(a, str | bytes):
        raise InputError(f"{fname}: argument '{gname}' is {'None' if a is None else 'a string'}, {want}")
    try:
        arr = np.asarray(a)
    except (ValueError, TypeError):
        raise InputError(f"{fname}: argument '{gname}' is not an array of numbers (ragged?), {want}") from None
    if arr.dtype.kind == "c":
        raise InputError(f"{fname}: argument '{gname}' has complex entries, {want}")
    if arr.dtype.kind not in "biuf":
        raise InputError(f"{fname}: argument '{gname}' has entries of type {arr.dtype}, {want}")
    if arr.ndim == 0:
        raise InputError(f"{fname}: argument '{gname}' is a scalar, {want}")
    if arr.ndim > 2 or arr.shape[-1] != size:
        raise InputError(f"{fname}: argument '{gname}' has shape {arr.shape}, {want}")
    return arr.astype(np.float64, copy=False)


class _CFunction:
    """A generated C function with the Python backend's calling convention (scalar or batch)."""

    def __init__(self, lib: ctypes.CDLL, prefix: str, name: str, groups, shape) -> None:
        self.name = name
        self.groups = tuple(groups)
        self.shape = tuple(shape)
        self.size = int(np.prod(shape))
        self._f = getattr(lib, f"{prefix}_{name}")
        self._f.restype = ctypes.c_int
        self._f.argtypes = [_P] * (len(self.groups) + 1)
        self._fb = getattr(lib, f"{prefix}_{name}_batch")
        self._fb.restype = ctypes.c_int
        self._fb.argtypes = [ctypes.c_long] + [_P, ctypes.c_long] * len(self.groups) + [_P]
        self._fs = getattr(lib, f"{prefix}_{name}_sum")
        self._fs.restype = ctypes.c_int
        self._fs.argtypes = self._fb.argtypes
        self.__doc__ = f"C backend of {name}; arguments {', '.join(g for g, _ in self.groups)}"

    def _prepare(self, args):
        if len(args) != len(self.groups):
            raise TypeError(f"{self.name}() takes {len(self.groups)} arguments ({len(args)} given)")
        arrs = []
        n = None
        for a, (g, size) in zip(args, self.groups, strict=True):
            a = np.ascontiguousarray(_checked_arg(a, size, self.name, g))
            if a.ndim == 2:
                if n is None:
                    n = a.shape[0]
                elif a.shape[0] != n:
                    raise InputError(f"{self.name}: argument '{g}' has {a.shape[0]} rows, expected {n} like the other "
                                     "batch arguments")
            arrs.append(a)
        return arrs, n

    def _strided(self, arrs, n):
        cargs: list = [n]
        for a, (_, size) in zip(arrs, self.groups, strict=True):
            cargs += [a.ctypes.data_as(_P), size if a.ndim == 2 else 0]
        return cargs

    def sum(self, *args) -> np.ndarray:
        """The sum over the rows of the (N, n) arguments, computed in C (e.g. the force of N obstacles)."""
        arrs, n = self._prepare(args)
        out = np.empty(self.size)
        self._fs(*self._strided(arrs, 1 if n is None else n), out.ctypes.data_as(_P))
        return out.reshape(self._shape())

    def __call__(self, *args):
        arrs, n = self._prepare(args)
        if n is None:
            out = np.empty(self.size)
            self._f(*[a.ctypes.data_as(_P) for a in arrs], out.ctypes.data_as(_P))
            return out.reshape(self._shape())
        out = np.empty((n, self.size))
        self._fb(*self._strided(arrs, n), out.ctypes.data_as(_P))
        return out.reshape((n, *self._shape()))

    def lists(self, *args) -> list:
        """Lists of floats in, a flat list out (row-major), like the extension's and the Python backend's."""
        return self(*args).ravel().tolist()

    def _shape(self):
        rows, cols = self.shape
        return (rows,) if cols == 1 else (rows, cols)


def _load_extension(robot: str):
    """The compiled CPython extension of a robot (about 1 us per call), or None if it cannot be built."""
    import importlib.machinery
    import importlib.util

    try:
        path = build_extension(generated_dir(robot), robot)
    except (BuildError, ImportError):
        return None
    name = f"_{robot}_ext"
    loader = importlib.machinery.ExtensionFileLoader(name, str(path))
    spec = importlib.util.spec_from_file_location(name, str(path), loader=loader)
    if spec is None:
        return None
    mod = importlib.util.module_from_spec(spec)
    loader.exec_module(mod)
    return mod


class CModel:
    """The C backend of one robot, with the Python module's names.

    Functions are called through a small compiled extension when Python's headers are available
    (``call_interface == "extension"``), else through ctypes (``"ctypes"``); both accept the same
    arguments. ``sum(name, *args)`` adds a function's rows in C (e.g. the force of many obstacles)."""

    backend = "c"
    # set from the generated module in __init__ (with every other constant of the contract)
    STATE_NAMES: tuple[str, ...]
    REF_NAMES: tuple[str, ...]
    PARAM_NAMES: tuple[str, ...]
    OUTPUT_NAMES: tuple[str, ...]

    def __init__(self, robot: str, flags: tuple[str, ...] | None = None, extension: bool = True) -> None:
        mod = generated_module(robot)
        self._module = mod
        if getattr(mod, "C_REAL", "double") != "double":
            raise NhcodegenError(f"the C library of '{robot}' computes in {mod.C_REAL}; loading it from Python needs "
                                 "double (derive with --config c.real=double; the float library is for C callers)")
        self.library_path = build_library(generated_dir(robot), robot, flags)
        self._lib = open_library(self.library_path, lambda: build_library(generated_dir(robot), robot, flags))
        for name in dir(mod):
            if name.isupper():
                setattr(self, name, getattr(mod, name))
        prefix = getattr(mod, "C_PREFIX", robot)  # the library's symbols (codegen.c.prefix, default the module)
        self._ctypes = {name: _CFunction(self._lib, prefix, name, groups, shape)
                        for name, (groups, shape, _eq) in mod.FUNCTIONS.items()}
        ext = _load_extension(robot) if extension else None
        self._ext = ext
        self.call_interface = "extension" if ext is not None else "ctypes"
        for name, fn in self._ctypes.items():
            setattr(self, name, getattr(ext, name) if ext is not None else fn)
        if "plant_rhs" in mod.FUNCTIONS and hasattr(self._lib, f"{prefix}_plant_advance"):
            self._plant = getattr(self._lib, f"{prefix}_plant_advance")
            self._plant.restype = ctypes.c_long
            self._plant.argtypes = [_P, _P, _P, ctypes.c_double, ctypes.c_long, _P]
            self.plant_advance = self._plant_advance  # only where the library has it
        if "closed_loop_rhs" in mod.FUNCTIONS and hasattr(mod, "STATE_NAMES"):
            self._sim = getattr(self._lib, f"{prefix}_simulate")
            self._sim.restype = ctypes.c_long
            self._sim.argtypes = [_P, _P, _P, ctypes.c_double, ctypes.c_long, ctypes.c_long, _P, _P]
            self._many = getattr(self._lib, f"{prefix}_simulate_many")
            self._many.restype = ctypes.c_long
            self._many.argtypes = [ctypes.c_long, _P, _P, _P, ctypes.c_double, ctypes.c_long, ctypes.c_long, _P,
                                   ctypes.c_double, _P, _P, ctypes.POINTER(ctypes.c_long)]

    def simulate_many(self, x0, ref_samples, params, dt: float, n_steps: int, stride: int = 10, hold=None,
                      bound: float = 1e6, threads: int = 1, lanes: bool = True) -> dict:
        """n robots (rows of x0 and params) over one reference, metrics computed as the run goes.

        Returns ``final`` (n, nx), ``metrics`` (n, n_outputs, 3: RMS, max |.|, last value of each of
        OUTPUT_NAMES, sampled every ``stride`` steps) and ``status`` (n: 0, k > 0 non-finite at step k,
        -k some |x| above ``bound`` at step k). ``threads`` > 1 splits the robots over threads (the C
        loop runs without the GIL). ``lanes``: several robots per instruction (<robot>_simulate_lanes of
        the batch library, W = 8 robots per block) where it is built, else one at a time
        (<robot>_simulate_many); a robot's results are the same either way to about 1e-13."""
        nx, nr, npar, nout = len(self.STATE_NAMES), len(self.REF_NAMES), len(self.PARAM_NAMES), len(self.OUTPUT_NAMES)
        n_steps = _count(n_steps, "n_steps", "simulate_many")
        dt = _step(dt, "simulate_many")
        stride = _count(stride, "stride", "simulate_many", low=1)
        threads = _count(threads, "threads", "simulate_many", low=1, high=1024)
        x0 = np.ascontiguousarray(np.atleast_2d(x0), dtype=np.float64)
        n = x0.shape[0]
        params = np.ascontiguousarray(np.broadcast_to(np.asarray(params, dtype=np.float64), (n, npar)))
        if x0.shape[1] != nx:
            raise InputError(f"simulate_many: x0 has {x0.shape[1]} columns, expected {nx}")
        ref = _rows(ref_samples, 2 * n_steps + 1, nr, "simulate_many", "ref_samples")
        hold_a = None if hold is None else _rows(hold, 1, nx, "simulate_many", "hold").reshape(nx)
        final = np.empty((n, nx))
        metrics = np.empty((n, nout, 3))
        status = np.zeros(n, dtype=np.int64)
        vec = self.batch_function("lanes") if lanes else None
        W = vec.lanes if vec is not None else 1

        def run(lo: int, hi: int) -> None:
            # whole blocks of W robots in lanes; a last partial block too unless it holds fewer than W / 3
            # robots (a block costs about W / 3 scalar runs), those through the scalar loop
            rem = (hi - lo) % W
            cut = hi - rem if rem * 3 < W else hi
            if vec is not None and cut > lo:
                one(vec, lo, cut)
            one(self._many, cut if vec is not None else lo, hi)

        def one(fn, lo: int, hi: int) -> None:
            if hi <= lo:
                return
            fn(hi - lo, x0[lo:hi].ctypes.data_as(_P), ref.ctypes.data_as(_P), params[lo:hi].ctypes.data_as(_P), float(dt),
               int(n_steps), max(1, int(stride)), None if hold_a is None else hold_a.ctypes.data_as(_P), float(bound),
               final[lo:hi].ctypes.data_as(_P), metrics[lo:hi].ctypes.data_as(_P),
               status[lo:hi].ctypes.data_as(ctypes.POINTER(ctypes.c_long)))

        if threads <= 1 or n < 2:
            run(0, n)
        else:
            from concurrent.futures import ThreadPoolExecutor

            edges = np.linspace(0, n, threads + 1).astype(int)
            with ThreadPoolExecutor(threads) as pool:
                list(pool.map(lambda ab: run(*ab), itertools.pairwise(edges)))
        return {"final": final, "metrics": metrics, "status": status}

    def batch_function(self, name: str):
        """An entry point of lib<robot>_batch.so (generated/<robot>/<robot>_batch.c, see cbuild.build_batch):
        "lanes" (<robot>_simulate_lanes, built for this machine) or "ref" (<robot>_simulate_ref, portable);
        None where the robot has no batch source or it cannot be built. Built on first use, cached."""
        cache = self.__dict__.setdefault("_batch_fns", {})
        if name not in cache:
            fn = None
            robot = self._module.__name__.rsplit(".", 1)[-1]
            if hasattr(self, "_sim") and (generated_dir(robot) / f"{robot}_batch.c").exists():
                try:
                    def build():
                        return build_batch(generated_dir(robot), robot, native=name == "lanes")
                    lib = open_library(build(), build)
                except (BuildError, OSError):
                    lib = None
                prefix = getattr(self._module, "C_PREFIX", robot)
                if lib is not None and name == "lanes":
                    fn = lib[f"{prefix}_simulate_lanes"]
                    fn.restype, fn.argtypes = self._many.restype, self._many.argtypes
                    fn.lanes = int(lib[f"{prefix}_batch_lanes"]())  # type: ignore[attr-defined]
                elif lib is not None:
                    fn = lib[f"{prefix}_simulate_ref"]
                    fn.restype = ctypes.c_long
                    fn.argtypes = [_P, ctypes.c_void_p, ctypes.c_void_p, ctypes.c_double, _P, ctypes.c_double,
                                   ctypes.c_long, ctypes.c_long, _P, _P, _P, _P]
            cache[name] = fn
        return cache[name]

    def simulate_ref(self, x0, ref_fn: int, ctx: int | None, params, dt: float, n_steps: int, stride: int = 1,
                     hold=None, t0: float = 0.0):
        """The RK4 loop of ``simulate`` with the reference computed in C by the function at address
        ``ref_fn`` (``int f(double t, double* out, void* ctx)``, REF_NAMES order) at every half step.
        Returns (states, reference, closed_loop_outputs) at every ``stride``-th step, or None where the
        batch library is not available."""
        fn = self.batch_function("ref")
        if fn is None:
            return None
        nx, nr, nout = len(self.STATE_NAMES), len(self.REF_NAMES), len(self.OUTPUT_NAMES)
        n_steps = _count(n_steps, "n_steps", "simulate_ref")
        dt = _step(dt, "simulate_ref")
        stride = _count(stride, "stride", "simulate_ref", low=1)
        x0 = _rows(x0, 1, nx, "simulate_ref", "x0").reshape(nx)
        params = _rows(params, 1, len(self.PARAM_NAMES), "simulate_ref", "params").reshape(-1)
        rows = n_steps // stride + 1
        out, ref_out, y_out = np.empty((rows, nx)), np.empty((rows, nr)), np.empty((rows, nout))
        hold_a = None if hold is None else _rows(hold, 1, nx, "simulate_ref", "hold").reshape(nx)
        rc = fn(x0.ctypes.data_as(_P), ref_fn, ctx, float(t0), params.ctypes.data_as(_P), float(dt), int(n_steps),
                stride, None if hold_a is None else hold_a.ctypes.data_as(_P), out.ctypes.data_as(_P),
                ref_out.ctypes.data_as(_P), y_out.ctypes.data_as(_P))
        if rc > 0:
            raise InputError("simulate_ref: the C loop refused its arguments (a bad count or buffer)")
        if rc < 0:
            raise SimulationError(f"the state became non-finite at step {-rc} (t = {-rc * dt:g} s)")
        return out, ref_out, y_out

    def casadi(self, name: str):
        """Generated function ``name`` as a ``casadi.Function``: the graph its code was emitted from,
        with the same input groups (see nhcodegen.runtime.casadi_functions)."""
        from nhcodegen.runtime.casadi_functions import of_module

        return of_module(self._module, name)

    def sum(self, name: str, *args) -> np.ndarray:
        """The sum over the rows of the (N, n) arguments of function ``name``, computed in C."""
        if self._ext is not None:
            return getattr(self._ext, f"{name}_sum")(*args)
        return self._ctypes[name].sum(*args)

    def _plant_advance(self, state, tau, physical, h: float, n_steps: int) -> tuple[np.ndarray, int]:
        """``n_steps`` RK4 steps of length ``h`` of plant_rhs with ``tau`` held, in C (<prefix>_plant_advance):
        the state after them and 0, or the non-finite state and k, the step it appeared at."""
        x = np.array(state, dtype=np.float64)
        tau = np.ascontiguousarray(tau, dtype=np.float64)
        physical = np.ascontiguousarray(physical, dtype=np.float64)
        rc = self._plant(x.ctypes.data_as(_P), tau.ctypes.data_as(_P), physical.ctypes.data_as(_P), float(h),
                         int(n_steps), x.ctypes.data_as(_P))
        return x, -int(rc)

    def simulate(self, x0, ref_samples, params, dt: float, n_steps: int, stride: int = 1, hold=None) -> np.ndarray:
        """The generated RK4 loop; ``ref_samples`` holds the reference at every half step (2 n + 1 rows).

        ``hold``: optional boolean mask of state entries kept at their initial value."""
        nx, nr = len(self.STATE_NAMES), len(self.REF_NAMES)
        n_steps = _count(n_steps, "n_steps", "simulate")
        dt = _step(dt, "simulate")
        stride = _count(stride, "stride", "simulate", low=1)
        x0 = _rows(x0, 1, nx, "simulate", "x0").reshape(nx)
        ref = _rows(ref_samples, 2 * n_steps + 1, nr, "simulate", "ref_samples")
        params = _rows(params, 1, len(self.PARAM_NAMES), "simulate", "params").reshape(-1)
        out = np.empty((n_steps // stride + 1, nx))
        hold_p = None
        if hold is not None:
            hold_a = _rows(hold, 1, nx, "simulate", "hold").reshape(nx)
            hold_p = hold_a.ctypes.data_as(_P)
        rc = self._sim(x0.ctypes.data_as(_P), ref.ctypes.data_as(_P), params.ctypes.data_as(_P), float(dt),
                       int(n_steps), stride, hold_p, out.ctypes.data_as(_P))
        if rc > 0:
            raise InputError("simulate: the C loop refused its arguments (a bad count or buffer)")
        if rc < 0:
            raise SimulationError(f"the state became non-finite at step {-rc} (t = {-rc * dt:g} s)")
        return out


    def controller(self, design, x0, tau_limit=None, leakage: float = 0.0, adaptation: bool = True):
        """The library's controller object (<prefix>_controller_init with ``design`` and ``x0`` = q_r,
        a_hat, theta_hat, p_hat; then ``tau_limit`` (per input or one number, 0: none), leakage
        ``leakage``, ``adaptation``); its ``step(q, q_dot, u_r, u_r_dot, dt)`` returns tau and advances
        it by one explicit Euler step (see nhcodegen.runtime.c_controller)."""
        from nhcodegen.runtime.c_controller import CController

        return CController(self._lib, getattr(self._module, "C_PREFIX", self._module.ROBOT_NAME), self._module,
                           design, x0, tau_limit, leakage, adaptation)


class PythonModel:
    """The Python backend of one robot: the generated module itself, with ``backend``."""

    backend = "python"

    def __init__(self, robot: str) -> None:
        self._module = generated_module(robot)

    def __getattr__(self, name: str):
        return getattr(self._module, name)

    def casadi(self, name: str):
        """Generated function ``name`` as a ``casadi.Function``: the graph its code was emitted from,
        with the same input groups (see nhcodegen.runtime.casadi_functions)."""
        from nhcodegen.runtime.casadi_functions import of_module

        return of_module(self._module, name)


def load(robot: str, backend: str = "python"):
    """The generated functions of ``robot`` for ``backend`` ("python" or "c")."""
    if not isinstance(robot, str):
        raise NhcodegenError(f"load: the robot must be a name (a string), got {type(robot).__name__} {robot!r}")
    if not isinstance(backend, str) or backend not in BACKENDS:
        raise NhcodegenError(f"unknown backend '{backend}', expected one of {', '.join(BACKENDS)}")
    key = (robot, backend)
    if key not in _CACHE:
        _CACHE[key] = PythonModel(robot) if backend == "python" else CModel(robot)
    return _CACHE[key]
