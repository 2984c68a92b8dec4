"""Cross-compiling every generated library for a Cortex-M4F with zig cc (``python -m ziglang cc``),
reading the objects' symbols (a small ELF32 reader: no binutils for ARM needed) and the compiler's
-fstack-usage files: what the tests check (no double in float, no allocation or I/O) and the table
of code size and stack per function that ``make bench`` writes to docs/embedded.md.

    python benchmarks/embedded.py [--out docs/embedded.md]
"""

from __future__ import annotations

import argparse
import re
import struct
import subprocess
import sys
from dataclasses import dataclass
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
TARGET = ("-target", "thumb-linux-musleabihf", "-mcpu=cortex_m4+vfp4d16sp", "-mfloat-abi=hard")
# musl's headers give math.h; the object is bare Cortex-M4F code either way (compiled, not linked)
FLAGS = ("-std=c99", "-Wall", "-Wextra", "-Werror", "-Wdouble-promotion", "-Wfloat-conversion", "-Os",
         "-ffunction-sections", "-fno-unwind-tables", "-fno-asynchronous-unwind-tables")
LIBM = ("sin", "cos", "tan", "exp", "log", "sqrt", "asin", "acos", "atan", "sinh", "cosh", "tanh", "asinh", "acosh",
        "atanh", "expm1", "log1p", "fabs", "floor", "ceil", "erf", "pow", "atan2", "fmin", "fmax", "fmod", "hypot",
        "copysign", "sincos")
FORBIDDEN = re.compile(r"^(malloc|calloc|realloc|free|printf|fprintf|sprintf|snprintf|puts|putchar|fputs|fopen|"
                       r"fclose|fread|fwrite|fflush|fseek|open|read|write|close|exit|abort|__assert.*)$")
# double arithmetic and conversions of the ARM run-time ABI and of compiler-rt / libgcc
DOUBLE_HELPER = re.compile(r"^(__aeabi_d\w+|__aeabi_[fil]2d|__aeabi_[ul]?l?2d|__aeabi_d2\w+|__\w+df\d?|__extendsfdf2|"
                           r"__truncdfsf2)$")


def zig_cc() -> list[str]:
    return [sys.executable, "-m", "ziglang", "cc"]


def zig_runs() -> str | None:
    """None when zig cc runs here, else why not."""
    try:
        import ziglang  # noqa: F401
    except ImportError:
        return "ziglang is not installed (pip install ziglang)"
    try:
        proc = subprocess.run([sys.executable, "-m", "ziglang", "version"], capture_output=True, text=True, timeout=120)
    except (OSError, subprocess.TimeoutExpired) as exc:
        return f"zig cannot run: {exc}"
    return None if proc.returncode == 0 else f"zig cannot run: {proc.stderr.strip()[:200]}"


@dataclass
class Object:
    undefined: list[str]
    sizes: dict[str, int]  # function -> bytes of code
    stack: dict[str, int]  # function -> bytes of stack (-fstack-usage)
    exported: set[str]  # the functions of global binding (the library's API; static helpers are local)


def elf_symbols(path: Path) -> tuple[list[str], dict[str, int], set[str]]:
    """(undefined symbols, {defined function: size}, the defined functions of global binding) of a
    32-bit little-endian ELF object."""
    data = path.read_bytes()
    if data[:4] != b"\x7fELF" or data[4] != 1 or data[5] != 1:
        raise ValueError(f"{path}: not a 32-bit little-endian ELF object")
    shoff, = struct.unpack_from("<I", data, 0x20)
    shentsize, shnum = struct.unpack_from("<HH", data, 0x2E)
    sections = [struct.unpack_from("<IIIIIIIIII", data, shoff + k * shentsize) for k in range(shnum)]
    undefined, funcs, exported = [], {}, set()
    for sh in sections:
        if sh[1] != 2:  # SHT_SYMTAB
            continue
        strtab = sections[sh[6]]
        names = data[strtab[4]:strtab[4] + strtab[5]]
        for off in range(sh[4], sh[4] + sh[5], 16):
            st_name, _value, size, info, _other, shndx = struct.unpack_from("<IIIBBH", data, off)
            name = names[st_name:names.index(b"\0", st_name)].decode()
            if not name:
                continue
            if shndx == 0:
                undefined.append(name)
            elif info & 0xF == 2:  # STT_FUNC
                funcs[name] = size
                if info >> 4 == 1:  # STB_GLOBAL
                    exported.add(name)
    return sorted(undefined), funcs, exported


def cross_compile(robot: str, real: str, out: Path, gen: Path = ROOT / "generated", optimize: str = "-Os") -> Object:
    """generated/<robot>/<robot>.c for the Cortex-M4F in ``real`` (at ``optimize`` instead of FLAGS'
    -Os); CalledProcessError with the compiler's message when it does not build warning-free."""
    out.mkdir(parents=True, exist_ok=True)
    obj = out / f"{robot}_{real}.o"
    su = obj.with_suffix(".su")
    # -fstack-usage as clang's front end spells it (zig cc 0.17 does not pass the driver flag on)
    flags = [optimize if f == "-Os" else f for f in FLAGS]
    cmd = [*zig_cc(), *TARGET, *flags, "-Xclang", "-stack-usage-file", "-Xclang", str(su),
           f"-DNHCODEGEN_REAL={real}", "-c", str(gen / robot / f"{robot}.c"), "-o", str(obj)]
    proc = subprocess.run(cmd, capture_output=True, text=True, cwd=out)
    if proc.returncode != 0:
        raise subprocess.CalledProcessError(proc.returncode, cmd, proc.stdout, proc.stderr)
    undefined, sizes, exported = elf_symbols(obj)
    stack = {}
    if su.exists():
        for line in su.read_text().splitlines():
            where, n, _kind = line.rsplit("\t", 2)
            stack[where.rsplit(":", 1)[-1]] = int(n)
    return Object(undefined, sizes, stack, exported)


def robots(gen: Path = ROOT / "generated") -> list[str]:
    return sorted(p.parent.name for p in gen.glob("*/*.c") if p.stem == p.parent.name)


def table(out: Path) -> str:
    """docs/embedded.md: per robot and precision the code size and worst-case stack of the functions
    a controller firmware calls, and of the whole object."""
    lines = ["# The generated C on a Cortex-M4F", "",
             "Written by `make bench` (benchmarks/embedded.py): every generated library `generated/<robot>/<robot>.c` "
             "compiled, in both precisions, by", "",
             f"    python -m ziglang cc {' '.join(TARGET)} \\", f"        {' '.join(FLAGS)} \\",
             "        -DNHCODEGEN_REAL=float -c generated/<robot>/<robot>.c", "",
             "(and -fstack-usage; the musl target only lends its `math.h`: the object is bare Cortex-M4F code, "
             "compiled, not linked; a firmware links it with its own libc's libm, e.g. arm-none-eabi-gcc with newlib). "
             "Code: bytes of Thumb-2 code (the ELF symbol size; in float the symbols carry `_float`, the names "
             "below are the API); stack: the compiler's -fstack-usage figure for the function itself (the called "
             "library functions' own frames add to the controller step's). In float the objects call only float "
             "libm functions (sinf, cosf, sqrtf, ...) and no double helper; no object calls malloc, printf or "
             "file I/O (tests/codegen/test_cross_compile.py). `<robot>_batch.c` is not for a firmware: it is the "
             "host's fast loops, and its loop with a reference callback keeps time in double in both precisions.",
             "",
             "For a firmware build:", "",
             "- `-ffast-math` is safe for the checks: the library tests finiteness on the bits, which the compiler "
             "cannot fold as it folds `isfinite` under `-ffinite-math-only`, so `<robot>_controller_step` still "
             "returns 1 on a non-finite τ or state (tests/codegen/test_c_build.py); it changes the arithmetic, "
             "though (results then differ from the Python backend's in the last bits), and in float it undoes the "
             "compensated sum below;",
             "- a float and a double build install under the same names (`lib<robot>.a`, `<robot>.pc`, ...): "
             "install each precision into a prefix of its own;",
             "- in float the controller object integrates q_r in absolute coordinates, where a float's spacing is "
             "not small against one tick's increment (at 2 m it is 2.4e-7 m, against 4e-4 m per tick at 1 kHz), so "
             "it sums each of its states compensated (Kahan's way): 60 s at 1 kHz on a 2 m circle end within 1e-6 m "
             "of the double build, where the plain float sum drifted 1.1 cm (tests/codegen/test_c_build.py). "
             "`examples/c_control_loop` (100 Hz, 60 s) ends 2.64 mm from the reference in double and 2.75 mm in "
             "float.",
             ""]
    shown = ("tau", "controller_step", "closed_loop_rhs", "rk4_step", "plant_rhs", "M_bar")
    for robot in robots():
        objs = {r: cross_compile(robot, r, out) for r in ("float", "double")}
        lines += [f"## {robot}", "", "| function | code float [B] | stack float [B] | code double [B] | stack double [B] |",
                  "|---|---:|---:|---:|---:|"]
        for name in shown:
            fn, ff = f"{robot}_{name}", f"{robot}_{name}_float"  # a float library's symbols carry _float
            if ff not in objs["float"].sizes:
                continue
            lines.append(f"| `{fn}` | {objs['float'].sizes[ff]} | {objs['float'].stack.get(ff, '?')} | "
                         f"{objs['double'].sizes[fn]} | {objs['double'].stack.get(fn, '?')} |")
        tot = {r: sum(o.sizes.values()) for r, o in objs.items()}
        worst = {r: max(o.stack.values(), default=0) for r, o in objs.items()}
        lines += [f"| all {len(objs['float'].sizes)} functions (code) / the largest frame (stack) | {tot['float']} | "
                  f"{worst['float']} | {tot['double']} | {worst['double']} |", ""]
    return "\n".join(lines) + "\n"


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--out", default=str(ROOT / "docs" / "embedded.md"))
    args = ap.parse_args()
    why = zig_runs()
    if why:
        print(f"embedded: skipped ({why})")
        return 0
    import tempfile

    with tempfile.TemporaryDirectory() as d:
        text = table(Path(d))
    Path(args.out).write_text(text)
    print(f"embedded: wrote {args.out}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
