"""The C backend of one robot (CModel): the generated library compiled on first use (cached, see
cbuild), its functions through the compiled extension or ctypes, the fixed-step RK4 loops
(``simulate``, ``simulate_many``, ``simulate_ref``), the plant's own loop and the controller object.
"""

from __future__ import annotations

import ctypes
import itertools
from pathlib import Path
from typing import Any

import numpy as np

from nhcodegen.errors import InputError, NhcodegenError, SimulationError
from nhcodegen.runtime.c_function import DOUBLE_P, CFunction, check_count, check_rows, check_step
from nhcodegen.runtime.cbuild import BuildError, build_batch, build_extension, build_library
from nhcodegen.runtime.generated_modules import generated_dir, generated_module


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


def _import_extension(robot: str, path: Path):
    """The compiled CPython extension _<robot>_ext at ``path`` (about 1 us per call), or None."""
    import importlib.machinery
    import importlib.util

    name = f"_{robot}_ext"
    loader = importlib.machinery.ExtensionFileLoader(name, str(path))
    spec = importlib.util.spec_from_file_location(name, str(path), loader=loader)
    if spec is None:
        return None
    mod = importlib.util.module_from_spec(spec)
    loader.exec_module(mod)
    return mod


def _table(a, cols: int, name: str, what: str) -> np.ndarray:
    """``a`` (one row or an (n, cols) table of real numbers) as a C-contiguous float64 (n, cols) array, or
    InputError naming the argument of simulate_many."""
    try:
        arr = np.asarray(a, dtype=np.float64)
    except (TypeError, ValueError):
        raise InputError(f"simulate_many: argument '{name}' must be real numbers") from None
    if arr.ndim not in (1, 2) or arr.shape[-1] != cols:
        raise InputError(f"simulate_many: argument '{name}' has shape {arr.shape}, expected ({cols},) or (n, {cols}): "
                         f"{what} per row")
    return np.ascontiguousarray(np.atleast_2d(arr))


def _many_signature(fn, real):
    """<prefix>_simulate_many (or _simulate_lanes, the same contract) with its ctypes signature in the
    library's number type ``real`` (c_double, or c_float for the float batch library)."""
    P = ctypes.POINTER(real)
    fn.restype = ctypes.c_long
    fn.argtypes = [ctypes.c_long, P, P, P, real, ctypes.c_long, ctypes.c_long, P, real, P, P, ctypes.POINTER(ctypes.c_long)]
    return fn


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
        # one compile of the robot's functions: the extension links them beside its wrappers, so its shared
        # object is the library too (ctypes opens it); the library alone where the extension cannot be built
        # (no Python headers) or is not wanted
        built_extension = False

        def build() -> Path:
            nonlocal built_extension
            if extension:
                try:
                    path = build_extension(generated_dir(robot), robot, flags)
                    built_extension = True
                    return path
                except (BuildError, ImportError):
                    pass
            return build_library(generated_dir(robot), robot, flags)

        self.library_path = build()
        self._lib = open_library(self.library_path, build)
        for name in dir(mod):
            if name.isupper():
                setattr(self, name, getattr(mod, name))
        prefix = getattr(mod, "C_PREFIX", robot)  # the library's symbols (codegen.c.prefix, default the module)
        self._robot, self._prefix = robot, prefix
        self._ctypes = {name: CFunction(self._lib, prefix, name, groups, shape)
                        for name, (groups, shape, _eq) in mod.FUNCTIONS.items()}
        ext = _import_extension(robot, self.library_path) if built_extension else None
        self._ext = ext
        self.call_interface = "extension" if ext is not None else "ctypes"
        for name, fn in self._ctypes.items():
            setattr(self, name, getattr(ext, name) if ext is not None else fn)
        if "plant_rhs" in mod.FUNCTIONS and hasattr(self._lib, f"{prefix}_plant_advance"):
            self._plant = getattr(self._lib, f"{prefix}_plant_advance")
            self._plant.restype = ctypes.c_long
            # addresses (ndarray.ctypes.data) rather than typed pointers: half the cost of data_as per call
            self._plant.argtypes = [ctypes.c_void_p, ctypes.c_void_p, ctypes.c_void_p, ctypes.c_double, ctypes.c_long,
                                    ctypes.c_void_p]
            self._plant_sizes = (("state", len(mod.Q_NAMES) + len(mod.NU_NAMES)), ("tau", len(mod.TAU_NAMES)),
                                 ("physical", len(mod.PHYSICAL_NAMES)))
            self.plant_advance = self._plant_advance  # only where the library has it
        if "closed_loop_rhs" in mod.FUNCTIONS and hasattr(mod, "STATE_NAMES"):
            self._sim = getattr(self._lib, f"{prefix}_simulate")
            self._sim.restype = ctypes.c_long
            self._sim.argtypes = [DOUBLE_P, DOUBLE_P, DOUBLE_P, ctypes.c_double, ctypes.c_long, ctypes.c_long, DOUBLE_P, DOUBLE_P]
            self._many = _many_signature(getattr(self._lib, f"{prefix}_simulate_many"), ctypes.c_double)

    def _closed_loop(self, fname: str) -> None:
        """InputError unless this module has the closed loop the RK4 loops integrate."""
        if not hasattr(self, "_sim"):
            raise InputError(f"{fname}: '{self._robot}' has no closed loop (a robot derived without a controller: its "
                             "plant is stepped by plant_advance)")

    def simulate_many(self, x0, ref_samples, params, dt: float, n_steps: int, stride: int = 10, hold=None,
                      bound: float = 1e6, threads: int = 1, lanes: bool = True, real: str = "double") -> dict:
        """n robots (rows of x0 and params) over one reference, metrics computed as the run goes.

        Returns ``final`` (n, nx), ``metrics`` (n, n_outputs, 3: RMS, max |.|, last value of each of
        OUTPUT_NAMES, sampled every ``stride`` steps), ``status`` (n: 0, k > 0 non-finite at step k,
        -k some |x| above ``bound`` at step k) and ``lanes`` (the robots per instruction block, 1 for
        the scalar loop). ``threads`` > 1 splits the robots over threads (the C loop runs without the
        GIL). ``lanes``: several robots per instruction (<robot>_simulate_lanes of the batch library,
        W = 8 robots per block) where it is built, else one at a time (<robot>_simulate_many); a
        robot's results are the same either way to about 1e-13. ``real`` "float": computed in float by
        the batch library built with -DNHCODEGEN_REAL=float (16 robots per block in the lanes; the
        arguments rounded to float, ``bound`` at most float's largest, the results returned as
        float64), for sweeps whose metrics need no more than float's 7 digits (there a robot's results
        also depend, to float's precision, on whether it ran in a block or in the scalar loop: libmvec's
        sinf/cosf against libm's)."""
        self._closed_loop("simulate_many")
        nx, nr, npar, nout = len(self.STATE_NAMES), len(self.REF_NAMES), len(self.PARAM_NAMES), len(self.OUTPUT_NAMES)
        n_steps = check_count(n_steps, "n_steps", "simulate_many")
        dt = check_step(dt, "simulate_many")
        stride = check_count(stride, "stride", "simulate_many", low=1)
        threads = check_count(threads, "threads", "simulate_many", low=1, high=1024)
        if real not in ("double", "float"):
            raise InputError(f"simulate_many: real must be 'double' or 'float', got {real!r}")
        x0 = _table(x0, nx, "x0", "a state")
        n = x0.shape[0]
        params = _table(params, npar, "params", "a parameter vector")
        if params.shape[0] == 1:
            params = np.ascontiguousarray(np.broadcast_to(params, (n, npar)))
        elif params.shape[0] != n:
            raise InputError(f"simulate_many: argument 'params' has {params.shape[0]} rows, expected 1 or {n} "
                             "(one per row of x0)")
        ref = check_rows(ref_samples, 2 * n_steps + 1, nr, "simulate_many", "ref_samples")
        hold_a = None if hold is None else check_rows(hold, 1, nx, "simulate_many", "hold").reshape(nx)
        try:
            bound = float(bound)
        except (TypeError, ValueError):
            raise InputError(f"simulate_many: argument 'bound' must be a number, got {bound!r}") from None
        P: Any
        dtype: Any
        if real == "float":
            scalar, vec, W = self._float_batch()
            if not lanes:
                vec, W = None, 1
            P, dtype = ctypes.POINTER(ctypes.c_float), np.float32
            fmax = float(np.finfo(np.float32).max)
            bound = min(bound, fmax) if bound > 0 else bound
            with np.errstate(over="ignore"):  # a number beyond float's range becomes inf: its run reports it
                x0, ref, params = (np.ascontiguousarray(v, dtype=dtype) for v in (x0, ref, params))
                hold_a = None if hold_a is None else np.ascontiguousarray(hold_a, dtype=dtype)
        else:
            P, dtype = DOUBLE_P, np.float64
            scalar = self._many
            vec = self.batch_function("lanes") if lanes else None
            W = vec.lanes if vec is not None else 1
        final = np.empty((n, nx), dtype=dtype)
        metrics = np.empty((n, nout, 3), dtype=dtype)
        status = np.zeros(n, dtype=np.int64)

        def run(lo: int, hi: int) -> None:
            # whole blocks of W robots in lanes; a last partial block too unless it holds fewer than W / 3
            # robots (a block costs about W / 3 scalar runs), those through the scalar loop
            rem = (hi - lo) % W
            cut = hi - rem if rem * 3 < W else hi
            if vec is not None and cut > lo:
                one(vec, lo, cut)
            one(scalar, cut if vec is not None else lo, hi)

        def one(fn, lo: int, hi: int) -> None:
            if hi <= lo:
                return
            fn(hi - lo, x0[lo:hi].ctypes.data_as(P), ref.ctypes.data_as(P), params[lo:hi].ctypes.data_as(P),
               dt, int(n_steps), max(1, int(stride)), None if hold_a is None else hold_a.ctypes.data_as(P), bound,
               final[lo:hi].ctypes.data_as(P), metrics[lo:hi].ctypes.data_as(P),
               status[lo:hi].ctypes.data_as(ctypes.POINTER(ctypes.c_long)))

        if threads <= 1 or n < 2:
            run(0, n)
        else:
            from concurrent.futures import ThreadPoolExecutor

            edges = np.linspace(0, n, threads + 1).astype(int)
            with ThreadPoolExecutor(threads) as pool:
                list(pool.map(lambda ab: run(*ab), itertools.pairwise(edges)))
        return {"final": final.astype(np.float64, copy=False), "metrics": metrics.astype(np.float64, copy=False),
                "status": status, "lanes": W}

    def _float_batch(self):
        """The scalar and the lane loop of lib<robot>_batch.so computed in float (vectorized for this
        machine where it can be) with their signatures, and its lanes per block; built once, cached."""
        if "_float_batch_fns" not in self.__dict__:
            robot = self._robot
            if not (generated_dir(robot) / f"{robot}_batch.c").exists():
                raise BuildError(f"simulate_many: '{robot}' has no {robot}_batch.c; run `make derive`")

            def build():
                try:
                    return build_batch(generated_dir(robot), robot, native=True, real="float")
                except BuildError:  # no -march=native: the plain C99 build, one robot per instruction
                    return build_batch(generated_dir(robot), robot, native=False, real="float")

            lib = open_library(build(), build)
            # the header's functions carry _float in a float library (<robot>.h); the batch file's do not
            self._float_batch_fns = (_many_signature(lib[f"{self._prefix}_simulate_many_float"], ctypes.c_float),
                                     _many_signature(lib[f"{self._prefix}_simulate_lanes"], ctypes.c_float),
                                     int(lib[f"{self._prefix}_batch_lanes"]()))
        return self._float_batch_fns

    def batch_function(self, name: str):
        """An entry point of lib<robot>_batch.so (generated/<robot>/<robot>_batch.c, see cbuild.build_batch):
        "lanes" (<robot>_simulate_lanes, built for this machine) or "ref" (<robot>_simulate_ref, with
        the library's flags: the extension's shared object has it where it was built from the batch
        source); None where the robot has no batch source or it cannot be built. Built on first use,
        cached."""
        cache = self.__dict__.setdefault("_batch_fns", {})
        robot, prefix = self._robot, self._prefix
        if name == "ref" and name not in cache and hasattr(self._lib, f"{prefix}_simulate_ref"):
            cache[name] = self._ref_function(self._lib[f"{prefix}_simulate_ref"])
        if name not in cache:
            fn = None
            if hasattr(self, "_sim") and (generated_dir(robot) / f"{robot}_batch.c").exists():
                try:
                    def build():
                        return build_batch(generated_dir(robot), robot, native=name == "lanes")
                    lib = open_library(build(), build)
                except (BuildError, OSError):
                    lib = None
                if lib is not None and name == "lanes":
                    fn = _many_signature(lib[f"{prefix}_simulate_lanes"], ctypes.c_double)
                    fn.lanes = int(lib[f"{prefix}_batch_lanes"]())  # type: ignore[attr-defined]
                elif lib is not None:
                    fn = self._ref_function(lib[f"{prefix}_simulate_ref"])
            cache[name] = fn
        return cache[name]

    @staticmethod
    def _ref_function(fn):
        """<robot>_simulate_ref with its ctypes signature."""
        fn.restype = ctypes.c_long
        fn.argtypes = [DOUBLE_P, ctypes.c_void_p, ctypes.c_void_p, ctypes.c_double, DOUBLE_P, ctypes.c_double,
                       ctypes.c_long, ctypes.c_long, DOUBLE_P, DOUBLE_P, DOUBLE_P, DOUBLE_P]
        return fn

    def simulate_ref(self, x0, ref_fn: int, ctx: int | None, params, dt: float, n_steps: int, stride: int = 1,
                     hold=None, t0: float = 0.0, *, step0: int = 0):
        """The RK4 loop of ``simulate`` with the reference computed in C by the function at address
        ``ref_fn`` (``int f(double t, double* out, void* ctx)``, REF_NAMES order) at every half step
        from ``t0``. Returns (states, reference, closed_loop_outputs) at every ``stride``-th step, or None
        where the batch library is not available. ``step0``: the number of the first step (a part of a
        longer run), in the message of a state that became non-finite."""
        fn = self.batch_function("ref")
        if fn is None:
            return None
        nx, nr, nout = len(self.STATE_NAMES), len(self.REF_NAMES), len(self.OUTPUT_NAMES)
        n_steps = check_count(n_steps, "n_steps", "simulate_ref")
        dt = check_step(dt, "simulate_ref")
        stride = check_count(stride, "stride", "simulate_ref", low=1)
        x0 = check_rows(x0, 1, nx, "simulate_ref", "x0").reshape(nx)
        params = check_rows(params, 1, len(self.PARAM_NAMES), "simulate_ref", "params").reshape(-1)
        rows = n_steps // stride + 1
        out, ref_out, y_out = np.empty((rows, nx)), np.empty((rows, nr)), np.empty((rows, nout))
        hold_a = None if hold is None else check_rows(hold, 1, nx, "simulate_ref", "hold").reshape(nx)
        rc = fn(x0.ctypes.data_as(DOUBLE_P), ref_fn, ctx, float(t0), params.ctypes.data_as(DOUBLE_P), float(dt), int(n_steps),
                stride, None if hold_a is None else hold_a.ctypes.data_as(DOUBLE_P), out.ctypes.data_as(DOUBLE_P),
                ref_out.ctypes.data_as(DOUBLE_P), y_out.ctypes.data_as(DOUBLE_P))
        if rc > 0:
            raise InputError("simulate_ref: the C loop refused its arguments (a bad count or buffer)")
        if rc < 0:
            raise SimulationError(self._non_finite(out[-rc // stride], step0 - rc, t0 + -rc * dt))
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
        x = np.array(state, dtype=np.float64).reshape(-1)
        tau = np.ascontiguousarray(tau, dtype=np.float64).reshape(-1)
        physical = np.ascontiguousarray(physical, dtype=np.float64).reshape(-1)
        for a, (name, n) in zip((x, tau, physical), self._plant_sizes, strict=True):
            if a.size != n:
                raise InputError(f"plant_advance: {name} has {a.size} entries, expected {n}")
        at = x.ctypes.data
        rc = self._plant(at, tau.ctypes.data, physical.ctypes.data, float(h), int(n_steps), at)
        return x, -int(rc)

    def simulate(self, x0, ref_samples, params, dt: float, n_steps: int, stride: int = 1, hold=None, *,
                 step0: int = 0) -> np.ndarray:
        """The generated RK4 loop; ``ref_samples`` holds the reference at every half step (2 n + 1 rows).

        ``hold``: optional boolean mask of state entries kept at their initial value; ``step0``: the
        number of the first step (a part of a longer run), in the message of a non-finite state."""
        self._closed_loop("simulate")
        nx, nr = len(self.STATE_NAMES), len(self.REF_NAMES)
        n_steps = check_count(n_steps, "n_steps", "simulate")
        dt = check_step(dt, "simulate")
        stride = check_count(stride, "stride", "simulate", low=1)
        x0 = check_rows(x0, 1, nx, "simulate", "x0").reshape(nx)
        ref = check_rows(ref_samples, 2 * n_steps + 1, nr, "simulate", "ref_samples")
        params = check_rows(params, 1, len(self.PARAM_NAMES), "simulate", "params").reshape(-1)
        out = np.empty((n_steps // stride + 1, nx))
        hold_p = None
        if hold is not None:
            hold_a = check_rows(hold, 1, nx, "simulate", "hold").reshape(nx)
            hold_p = hold_a.ctypes.data_as(DOUBLE_P)
        rc = self._sim(x0.ctypes.data_as(DOUBLE_P), ref.ctypes.data_as(DOUBLE_P), params.ctypes.data_as(DOUBLE_P), float(dt),
                       int(n_steps), stride, hold_p, out.ctypes.data_as(DOUBLE_P))
        if rc > 0:
            raise InputError("simulate: the C loop refused its arguments (a bad count or buffer)")
        if rc < 0:
            raise SimulationError(self._non_finite(out[-rc // stride], step0 - rc, (step0 - rc) * dt))
        return out

    def _non_finite(self, x: np.ndarray, step: int, t: float) -> str:
        """The message of a state non-finite at ``step`` (the C loop wrote it as its last row): the words
        of the Python loop, with the first entry that is."""
        bad = np.flatnonzero(~np.isfinite(x))
        where = f"; first at entry {int(bad[0])}, {self.STATE_NAMES[int(bad[0])]}" if bad.size else ""
        return f"the state became non-finite at step {step} (t = {t:g} s{where})"


    def controller(self, design, x0, tau_limit=None, leakage: float = 0.0, adaptation: bool = True):
        """The library's controller object (<prefix>_controller_init with ``design`` and ``x0`` = q_r,
        a_hat, theta_hat, p_hat; then ``tau_limit`` (per input or one number, 0: none), leakage
        ``leakage``, ``adaptation``); its ``step(q, q_dot, u_r, u_r_dot, dt)`` returns tau and advances
        it by one explicit Euler step (see nhcodegen.runtime.c_controller)."""
        from nhcodegen.runtime.c_controller import CController

        return CController(self._lib, self._prefix, self._module, design, x0, tau_limit, leakage, adaptation)
