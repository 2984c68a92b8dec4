"""Compiling a generated C library on demand, cached by a hash of its sources and flags.

The library is never committed: it is built with the system compiler (``$CC``, default ``cc``) into
``$NHCODEGEN_CACHE`` (default ``~/.cache/nhcodegen``) under a key that changes whenever a source, the
flags or the compiler change. Builds go to a temporary file that is renamed into place, so
concurrent processes never load a half-written library; and one process builds a library while the
others that want it at the same time wait for it (a lock file beside it), so that it is compiled once.
"""

from __future__ import annotations

import contextlib
import hashlib
import os
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from nhcodegen.errors import NhcodegenError

# -fno-semantic-interposition lets the compiler inline the library's own exported functions into its
# loops (about 4 % of the simulation loop); the benchmarks build the hand-written baseline with the same flags.
# -ffp-contract=off everywhere: a * b + c is never fused into one rounding, whatever the compiler (clang
# contracts by default, GCC outside ISO C) and the machine (FMA under -march=native or on ARM), so the
# library, the extension, the batch loops and a compiled reference compute the same numbers as the Python
# backend and as each other
DEFAULT_FLAGS = ("-O2", "-std=c99", "-fPIC", "-shared", "-fno-semantic-interposition", "-ffp-contract=off")


class BuildError(NhcodegenError):
    pass


def cache_root() -> Path:
    """Where compiled libraries are cached: $NHCODEGEN_CACHE, else $XDG_CACHE_HOME/nhcodegen, else ~/.cache/nhcodegen."""
    env = os.environ.get("NHCODEGEN_CACHE")
    if env:
        if Path(env).exists() and not Path(env).is_dir():
            raise BuildError(f"NHCODEGEN_CACHE={env} is a file, not a folder for the compiled libraries")
        return Path(env)
    xdg = os.environ.get("XDG_CACHE_HOME")
    return (Path(xdg) if xdg else Path.home() / ".cache") / "nhcodegen"


def compiler() -> str:
    """The C compiler ($CC, default cc); BuildError when there is none."""
    cc = os.environ.get("CC", "cc")
    if shutil.which(cc) is None:
        raise BuildError(f"no C compiler '{cc}' found (set CC) to build the C backend")
    return cc


def build_key(sources: list[Path], flags: tuple[str, ...], cc: str) -> str:
    """A digest of the sources' names and contents, the flags and the compiler: the cache key of a build."""
    h = hashlib.sha256()
    for p in sorted(sources):
        h.update(p.name.encode())
        h.update(p.read_bytes())
    h.update(" ".join(flags).encode())
    h.update(cc.encode())
    return h.hexdigest()[:20]


def _cached_build(lib: Path, cc: str, flags: tuple[str, ...], main: Path, what: str) -> Path:
    """Compile ``main`` into ``lib`` unless it is there (see _cached)."""
    return _cached(lib, what, lambda out: [[[cc, *flags, "-o", str(out), str(main), "-lm"]]])


LOCK_WAIT_S = 900.0  # the longest a process waits for another's build of the same library, then builds it too


@contextlib.contextmanager
def _build_lock(lib: Path):
    """Held while ``lib`` is built: a second process that wants the same library waits here (at most
    LOCK_WAIT_S), then finds it built. Where there is no flock (or the lock file cannot be opened) it
    holds nothing: both build, and the rename keeps either whole."""
    try:
        import fcntl
    except ImportError:  # not POSIX
        fcntl = None  # type: ignore[assignment]
    path = lib.with_name(lib.name + ".lock")
    try:
        fh = open(path, "w") if fcntl is not None else None
    except OSError:
        fh = None
    if fh is None:
        yield
        return
    held = False
    try:
        deadline = time.monotonic() + LOCK_WAIT_S
        while not held and time.monotonic() <= deadline:
            try:
                fcntl.flock(fh, fcntl.LOCK_EX | fcntl.LOCK_NB)
                held = True
            except BlockingIOError:
                time.sleep(0.05)
        yield
    finally:
        if held:  # the cache keeps libraries only (a waiter on this file then finds the library, or builds)
            with contextlib.suppress(OSError):
                path.unlink()
        fh.close()  # releases the lock


def _cached(lib: Path, what: str, stages) -> Path:
    """``lib`` unless it is there: built in a fresh folder beside it, then renamed into place, by one
    process at a time (_build_lock). ``stages(out)`` gives the commands, stage by stage (the commands
    of a stage run side by side, each writing into the folder of ``out``); the last one writes ``out``.
    BuildError names the command that failed, with the compiler's message."""
    if lib.exists():
        return lib
    try:
        lib.parent.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise BuildError(f"{what}: cannot write in the build cache {lib.parent} ({exc.strerror or exc})") from None
    with _build_lock(lib):
        if lib.exists():  # built by the process that held the lock
            return lib
        return _build(lib, what, stages)


def _build(lib: Path, what: str, stages) -> Path:
    if sys.stderr.isatty():  # the first C run of a robot compiles it: say so, once
        sys.stderr.write(f"  compiling the {what} (once; cached in {cache_root()})\n")
    try:
        work = Path(tempfile.mkdtemp(dir=lib.parent))
    except OSError as exc:
        raise BuildError(f"{what}: cannot write in the build cache {lib.parent} ({exc.strerror or exc})") from None
    out = work / lib.name
    try:
        for stage in stages(out):
            procs = [(cmd, subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True))
                     for cmd in stage]
            for cmd, err, rc in [(cmd, p.communicate()[1], p.returncode) for cmd, p in procs]:
                if rc != 0:
                    raise BuildError(f"{what}: compiling failed:\n{' '.join(cmd)}\n{err.strip()}")
        os.replace(out, lib)
    finally:
        shutil.rmtree(work, ignore_errors=True)
    return lib


# the extension's wrappers (argument checks, batches, lists): -O2 is as fast as -O3 for them and compiles
# in half the time; the robot's functions beside them keep the library's flags
WRAPPER_FLAGS = ("-O2", "-std=c99", "-fPIC", "-fno-semantic-interposition", "-ffp-contract=off")


def build_extension(src_dir: Path, robot: str, flags: tuple[str, ...] | None = None) -> Path:
    """Build (cached) the CPython extension _<robot>_ext: <robot>_pymodule.c (the wrappers, WRAPPER_FLAGS)
    and the functions, with ``flags`` (None: the scalar library's, scalar_flags: -O3 -march=native under
    the machine's key, else portable), compiled side by side and linked into one shared object, which
    is the library too (ctypes opens it): the functions are compiled once. The functions come from
    <robot>_batch.c where the robot has one (it includes <robot>.c and adds the RK4 loop with a
    reference callback, <robot>_simulate_ref, so that loop needs no library of its own; its lane loops
    are left out, -DNHC_REF_ONLY), else from
    <robot>.c. Needs Python's headers and numpy's; raises BuildError when they or the compiler are
    missing."""
    import sysconfig

    import numpy

    src_dir = Path(src_dir)
    main = src_dir / f"{robot}_pymodule.c"
    if not main.exists():
        raise BuildError(f"{robot}: no {main.name}; run `make derive`")
    inc_py = sysconfig.get_paths()["include"]
    if not (Path(inc_py) / "Python.h").exists():
        raise BuildError(f"{robot}: Python's headers are not installed ({inc_py}/Python.h)")
    cc = compiler()
    tag, chosen = scalar_flags(cc) if flags is None else ("", tuple(flags))
    includes = (f"-I{inc_py}", f"-I{numpy.get_include()}", f"-I{src_dir}")
    batch = src_dir / f"{robot}_batch.c"
    functions = batch if batch.exists() else src_dir / f"{robot}.c"
    # the extension serves <robot>_simulate_ref from <robot>_batch.c, not its lane loops (the lane library
    # does, built for this machine): -DNHC_REF_ONLY leaves them out (0.1-1 s less per robot)
    ref_only = ("-DNHC_REF_ONLY",) if batch.exists() else ()
    objects = [(main, (*WRAPPER_FLAGS, *includes)),
               (functions, (*(f for f in chosen if f != "-shared"), *ref_only, f"-I{src_dir}"))]
    sources = [main, src_dir / f"{robot}.c", src_dir / f"{robot}.h", *([batch] if batch.exists() else [])]
    key = build_key(sources, (*objects[0][1], "+", *objects[1][1], tag, numpy.__version__,
                              sysconfig.get_config_var("EXT_SUFFIX") or ""), cc)
    folder = f"{robot}-ext-{tag + '-' if tag else ''}{key}"
    lib = cache_root() / folder / f"_{robot}_ext{sysconfig.get_config_var('EXT_SUFFIX') or '.so'}"

    def stages(out: Path) -> list[list[list[str]]]:  # the two objects side by side, then the link
        objs = [out.parent / f"{k}.o" for k in range(len(objects))]
        return [[[cc, *f, "-c", str(src), "-o", str(o)] for (src, f), o in zip(objects, objs, strict=True)],
                [[cc, "-shared", "-o", str(out), *map(str, objs), "-lm"]]]

    return _cached(lib, f"{robot} C backend", stages)


def scalar_flags(cc: str) -> tuple[str, tuple[str, ...]]:
    """The flags of the scalar library and of the loop with a reference callback: SCALAR_NATIVE_FLAGS
    where the compiler takes -march=native and $NHCODEGEN_NATIVE is not 0 (then the cache key names
    this machine: ("native-<machine id>", flags)), else the portable DEFAULT_FLAGS ("", flags)."""
    if native_flags(cc):
        return f"native-{machine_id()}", (*SCALAR_NATIVE_FLAGS, *GCC_SCALAR_FLAGS) if is_gcc(cc) else SCALAR_NATIVE_FLAGS
    return "", DEFAULT_FLAGS


def build_library(src_dir: Path, robot: str, flags: tuple[str, ...] | None = None, extra: tuple[str, ...] = ()) -> Path:
    """Return the path of lib<robot>.so built from src_dir/<robot>.c (cached); ``flags`` None: the
    machine's -O3 -march=native build where there is one, else the portable one (scalar_flags)."""
    src_dir = Path(src_dir)
    main = src_dir / f"{robot}.c"
    if not main.exists():
        raise BuildError(f"{robot}: no C source {main}; run `make derive`")
    sources = [main, src_dir / f"{robot}.h"]
    cc = compiler()
    tag, chosen = scalar_flags(cc) if flags is None else ("", tuple(flags))
    all_flags = tuple(chosen) + tuple(extra)
    key = build_key(sources, (*all_flags, tag), cc)
    folder = f"{robot}-{tag + '-' if tag else ''}{key}"
    return _cached_build(cache_root() / folder / f"lib{robot}.so", cc, all_flags, main, f"{robot} C backend")


# The batch translation unit (<robot>_batch.c): -O3 and OpenMP's simd pragmas (no OpenMP runtime) so that
# the lane loops vectorize; -fno-math-errno and -fno-trapping-math change no result, they let the compiler
# if-convert selections and call libmvec's vector sin/cos (NHC_LIBMVEC); -ffp-contract=off keeps a * b + c unfused.
BATCH_FLAGS = ("-O3", "-std=c99", "-fPIC", "-shared", "-fno-semantic-interposition", "-ffp-contract=off",
               "-fopenmp-simd", "-DNHC_SIMD_PRAGMAS", "-DNHC_LIBMVEC", "-fno-math-errno", "-fno-trapping-math")
NATIVE_FLAGS = ("-march=native", "-mprefer-vector-width=512")
# GCC's, for the lane loops: instructions scheduled before register allocation, with an eye on register
# pressure (off by default on x86), so that the hundreds of live vectors of the arithmetic loop spill less.
# The same operations in the same order. fukao2000's 200-robot sweep ran 6 % faster, the tractor-trailer's
# lanes 16 % (benchmarks/run.py --only 4; tests/runtime/simulation/test_fast_paths.py's problems); clang
# ignores the flags with a warning and zig's clang refuses them, so they go to GCC alone (batch_flags)
GCC_BATCH_FLAGS = ("-fschedule-insns", "-fsched-pressure")
_IS_GCC: dict[str, bool] = {}
# the scalar library: -O3 for this machine, without the batch's preference for 512-bit vectors (measured
# slower around libm's scalar sin/cos); unfused (-ffp-contract=off), so results equal the portable build's.
# -O3 since the loops rotate cos and sin between RK4 stages: fukao2000's 60 s C loop ran 4 % faster than
# at -O2 (40 interleaved runs of each; -O2 had been 4-8 % faster when every stage called libm), for
# 30 % more compile time (the paper robot's library: 1.1 s against 0.8 s)
SCALAR_NATIVE_FLAGS = ("-O3", "-std=c99", "-fPIC", "-shared", "-fno-semantic-interposition", "-ffp-contract=off",
                       "-march=native")
# GCC's, for the scalar library: no straight-line (SLP) vectorization. GCC 12 pairs the rotation's
# c * ch - s * sh and s * ch + c * sh into one vfmaddsub under -march=native despite -ffp-contract=off,
# so the native loop's states differed from the portable build's by an ulp (1410 of 2000 random
# rk4_step calls; 0 without it, tests/runtime/test_cbuild_flags.py); and fukao2000's loop runs 3 %
# faster without it. The loop vectorizer (the RK4 stages' element-wise loops) is kept. And, as for the
# lanes, instructions scheduled before register allocation with an eye on register pressure: the same
# operations in the same order, fukao2000's 60 s loop 3.5 % faster (40 interleaved runs of each), 17 % more
# compile time (the tractor-trailer's library: 2.1 s against 1.8 s)
GCC_SCALAR_FLAGS = ("-fno-tree-slp-vectorize", "-fschedule-insns", "-fsched-pressure")
_NATIVE_OK: dict[str, bool] = {}


def machine_id() -> str:
    """What a -march=native build depends on: the architecture, the CPU model and its feature flags."""
    import platform

    h = hashlib.sha256(platform.machine().encode())
    try:
        text = Path("/proc/cpuinfo").read_text()
        block = text.split("\n\n", 1)[0]
        for line in block.splitlines():
            if line.split(":")[0].strip() in ("model name", "flags", "Features", "CPU part", "vendor_id"):
                h.update(line.encode())
    except OSError:
        h.update(platform.processor().encode())
    return h.hexdigest()[:12]


def native_flags(cc: str) -> tuple[str, ...]:
    """NATIVE_FLAGS where the compiler takes them and $NHCODEGEN_NATIVE is not 0, else () (portable)."""
    if os.environ.get("NHCODEGEN_NATIVE", "1") == "0":
        return ()
    if cc not in _NATIVE_OK:
        with tempfile.TemporaryDirectory() as d:
            src = Path(d) / "t.c"
            src.write_text("int nhc_probe(void) { return 0; }\n")
            proc = subprocess.run([cc, *NATIVE_FLAGS, "-c", str(src), "-o", str(Path(d) / "t.o")], capture_output=True)
            _NATIVE_OK[cc] = proc.returncode == 0
    return NATIVE_FLAGS if _NATIVE_OK[cc] else ()


def is_gcc(cc: str) -> bool:
    """Whether ``cc`` is GCC (it defines __GNUC__ and not __clang__), asked once per compiler."""
    if cc not in _IS_GCC:
        try:
            proc = subprocess.run([cc, "-dM", "-E", "-x", "c", os.devnull], capture_output=True, text=True, timeout=60)
            macros = proc.stdout if proc.returncode == 0 else ""
        except (OSError, subprocess.TimeoutExpired):
            macros = ""
        _IS_GCC[cc] = "__GNUC__" in macros and "__clang__" not in macros
    return _IS_GCC[cc]


def batch_flags(cc: str) -> tuple[str, ...]:
    """BATCH_FLAGS, and GCC_BATCH_FLAGS where ``cc`` is GCC: the flags of the vectorized lane library."""
    return (*BATCH_FLAGS, *GCC_BATCH_FLAGS) if is_gcc(cc) else BATCH_FLAGS


def build_batch(src_dir: Path, robot: str, native: bool = True, real: str = "double") -> Path:
    """lib<robot>_batch.so from src_dir/<robot>_batch.c (cached); ``real`` "float": computed in float
    (-DNHCODEGEN_REAL=float: 16 robots per block in the lanes), a library of its own.

    ``native``: the lane loops vectorized for this machine (batch_flags and -march=native, under a key
    that names the machine, so that a shared cache never hands the library to another CPU); raises
    BuildError where the compiler has no -march=native. Otherwise the flags of the scalar library
    (scalar_flags: -O3 -march=native under the machine's key, else portable), for the scalar loop with
    a reference callback."""
    src_dir = Path(src_dir)
    main = src_dir / f"{robot}_batch.c"
    if not main.exists():
        raise BuildError(f"{robot}: no {main.name}; run `make derive`")
    if real not in ("double", "float"):
        raise BuildError(f"{robot}: the batch library computes in double or float, not {real!r}")
    cc = compiler()
    if native and os.environ.get("NHCODEGEN_NATIVE", "1") == "0":
        raise BuildError(f"{robot}: no -march=native build (NHCODEGEN_NATIVE=0)")
    flags: tuple[str, ...]
    precision = () if real == "double" else ("-DNHCODEGEN_REAL=float",)
    kind = "batch" if real == "double" else "batch-float"
    if native:
        # in double the lane library is loaded for its lane loop alone (CModel.batch_function("lanes")):
        # -DNHC_LANES_ONLY makes <robot>.c's functions static there, and the compiler leaves out what the
        # lanes do not call (half the build's time); the float library also serves the float scalar loop
        lanes_only = ("-DNHC_LANES_ONLY",) if real == "double" else ()
        flags = (*batch_flags(cc), *NATIVE_FLAGS, *precision, *lanes_only)
        key = build_key([main, src_dir / f"{robot}.c", src_dir / f"{robot}.h"], (*flags, machine_id()), cc)
        lib = cache_root() / f"{robot}-{kind}-native-{key}" / f"lib{robot}_batch.so"
    else:
        tag, flags = scalar_flags(cc)
        flags = (*flags, *precision)
        key = build_key([main, src_dir / f"{robot}.c", src_dir / f"{robot}.h"], (*flags, tag), cc)
        lib = cache_root() / f"{robot}-{kind}-{tag + '-' if tag else ''}{key}" / f"lib{robot}_batch.so"
    if native and not lib.exists() and not native_flags(cc):
        raise BuildError(f"{robot}: the compiler '{cc}' has no {' '.join(NATIVE_FLAGS)}")
    return _cached_build(lib, cc, flags, main, f"{robot} batch loops")


def build_source(source: str, name: str, flags: tuple[str, ...] = DEFAULT_FLAGS,
                 tag: str = "") -> Path:
    """A shared library from C text (e.g. a reference compiled at run time), cached by a hash of the text,
    the flags, the compiler and ``tag`` (the machine, for a -march=native build: scalar_flags)."""
    cc = compiler()
    h = hashlib.sha256(source.encode())
    h.update(" ".join(flags).encode())
    h.update(cc.encode())
    h.update(tag.encode())
    folder = cache_root() / f"{name}-{h.hexdigest()[:20]}"
    lib = folder / f"lib{name}.so"
    if lib.exists():
        return lib
    folder.mkdir(parents=True, exist_ok=True)
    src = folder / f"{name}.c"
    if not src.exists() or src.read_text() != source:
        fd, tmp = tempfile.mkstemp(suffix=".c", dir=folder)
        with os.fdopen(fd, "w") as fh:
            fh.write(source)
        os.replace(tmp, src)
    return _cached_build(lib, cc, flags, src, name)
