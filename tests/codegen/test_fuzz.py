"""Fuzzed generated code: every generated function of every robot, both backends, fed random and
extreme values (+-1e300, +-0, subnormals, NaN, +-inf), one call, batches (zero-length and large ones)
and .lists: nothing raises, nothing crashes, and Python and C agree.

Agreement rule (README, "How it is verified"): two results agree entry by entry when both are
non-finite (NaN or inf), or both are finite with |a - b| <= 1e-9 max(|a|, |b|). Both backends run
CasADi's operations in CasADi's order, so finite results are in fact equal bit for bit unless the
Python scalar code fell back to numpy (non-finite intermediates), whose sin, cos, ... may differ from
the C library's in the last bit.

The C library is also built under AddressSanitizer and UndefinedBehaviorSanitizer with a driver
(generated here from each module's FUNCTIONS) that calls every function's scalar, batch and sum
entry points, and the RK4 step and loops, with such values: no sanitizer report.
"""

from __future__ import annotations

import shutil
import subprocess

import numpy as np
import pytest
from conftest import ROBOTS, ROOT
from hypothesis import HealthCheck, Phase, given, settings
from hypothesis import strategies as st

import nhcodegen

MODULES = [*ROBOTS, "potentials"]
SPECIAL = [1e300, -1e300, 0.0, -0.0, 5e-324, -5e-324, 2.2250738585072014e-308, np.nan, np.inf, -np.inf, 1.0, -1.0,
           0.5, 3.0, 1e-300, 1e150]
RTOL = 1e-9

value = st.one_of(st.sampled_from(SPECIAL), st.floats(allow_nan=True, allow_infinity=True, allow_subnormal=True),
                  st.floats(-10.0, 10.0))
# no shrinking: a failure is reported as found, so that even a failing run stays short
FUZZ = settings(max_examples=400, deadline=None, derandomize=True, database=None,
                phases=[Phase.explicit, Phase.generate],
                suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large])


def agree(a, b) -> bool:
    """The agreement rule of the module docstring, for every entry."""
    a, b = np.asarray(a, dtype=float), np.asarray(b, dtype=float)
    if a.shape != b.shape:
        return False
    both_bad = ~np.isfinite(a) & ~np.isfinite(b)
    with np.errstate(all="ignore"):
        close = np.abs(a - b) <= RTOL * np.maximum(np.abs(a), np.abs(b))
    return bool(np.all(both_bad | (np.isfinite(a) & np.isfinite(b) & close)))


def _functions(robot):
    return [(robot, f, groups) for f, (groups, _s, _e) in nhcodegen.load(robot).FUNCTIONS.items()]


CASES = [c for r in MODULES for c in _functions(r)]


def _check(robot, fname, args):
    py, c = nhcodegen.load(robot, "python"), nhcodegen.load(robot, "c")
    fp, fc = getattr(py, fname), getattr(c, fname)
    with np.errstate(all="raise"):  # nothing may leak a floating-point warning either
        a = fp(*args)
        b = fc(*args)
    assert agree(a, b), (robot, fname, args, a, b)
    if all(x.shape[0] > 0 for x in args if x.ndim == 2):  # (a list cannot hold an empty batch's width)
        la = fp.lists(*[x.tolist() for x in args])
        lb = fc.lists(*[x.tolist() for x in args])
        assert agree(la, a.ravel()) and agree(lb, b.ravel()), (robot, fname, args)
    assert agree(c._ctypes[fname](*args), b), (robot, fname, "ctypes")
    return a, b


@FUZZ
@given(data=st.data())
def test_one_call_agrees_on_extreme_values(data):
    robot, fname, groups = data.draw(st.sampled_from(CASES), label="function")
    args = [np.array(data.draw(st.lists(value, min_size=s, max_size=s), label=g), dtype=float) for g, s in groups]
    _check(robot, fname, args)


@FUZZ
@given(data=st.data())
def test_batches_agree_with_one_call_on_extreme_values(data):
    robot, fname, groups = data.draw(st.sampled_from(CASES), label="function")
    n = data.draw(st.sampled_from([0, 1, 2, 5, 17]), label="rows")
    args = []
    for g, s in groups:
        if data.draw(st.booleans(), label=f"{g} batched"):
            rows = data.draw(st.lists(st.lists(value, min_size=s, max_size=s), min_size=n, max_size=n), label=g)
            args.append(np.array(rows, dtype=float).reshape(n, s))
        else:
            args.append(np.array(data.draw(st.lists(value, min_size=s, max_size=s), label=g), dtype=float))
    if not any(a.ndim == 2 for a in args):
        return  # no batch argument: covered by the one-call test
    a, b = _check(robot, fname, args)
    assert a.shape[0] == b.shape[0] == n
    py, c = nhcodegen.load(robot, "python"), nhcodegen.load(robot, "c")
    for k in range(n):  # each row equals the call on that row alone
        row = [x[k] if x.ndim == 2 else x for x in args]
        assert agree(getattr(py, fname)(*row), a[k]), (robot, fname, k, "python")
        assert agree(getattr(c, fname)(*row), b[k]), (robot, fname, k, "c")


def test_a_large_batch_of_extreme_values():
    """200 000 rows of the closed loop, 1-D arguments broadcast (about 60 MB in all)."""
    rng = np.random.default_rng(3)
    py, c = nhcodegen.load("diffdrive", "python"), nhcodegen.load("diffdrive", "c")
    n = 200_000
    x = rng.choice(np.array(SPECIAL), (n, 19))
    x[: n // 2] = rng.uniform(-2, 2, (n // 2, 19))
    ref = np.array([0.3, 0.1, 0.0, 0.0])
    p = np.array([*py.PHYSICAL_DEFAULTS.values(), *py.DESIGN_DEFAULTS.values()])
    a, b = py.closed_loop_rhs(x, ref, p), c.closed_loop_rhs(x, ref, p)
    assert a.shape == b.shape == (n, 19)
    assert agree(a, b)
    assert np.isfinite(a[: n // 2]).all()
    for k in (0, n // 2 - 1, n // 2, n - 1):
        assert agree(py.closed_loop_rhs(x[k], ref, p), a[k])


# ------------------------------------------------------------------------------ C under sanitizers
CC = shutil.which("cc") or shutil.which("gcc")


def _driver(robot: str) -> str:
    """A C program calling every entry point of lib<robot> with extreme values (row by row, batches
    with stride 0 and full strides, sums, zero rows) and, where the robot has a closed loop, the RK4
    step and the two loops; it prints a checksum of the finite outputs."""
    mod = nhcodegen.load(robot)
    vals = ", ".join(repr(v) if np.isfinite(v) else ("NAN" if np.isnan(v) else ("INFINITY" if v > 0 else "-INFINITY"))
                     for v in SPECIAL)
    lines = ["#include <math.h>", "#include <stdio.h>", "#include <stdlib.h>", f'#include "{robot}.h"',
             f"static const double V[] = {{{vals}}};", f"#define NV {len(SPECIAL)}",
             "static double sum;", "static void fill(double* a, long n, long seed) {",
             "  long i; for (i = 0; i < n; ++i) a[i] = V[(i * 7 + seed * 3) % NV];", "}",
             "static void eat(const double* a, long n) {",
             "  long i; for (i = 0; i < n; ++i) if (isfinite(a[i])) sum += a[i] != 0;", "}",
             "int main(void) {", "  long seed;", "  for (seed = 0; seed < 3 * NV; ++seed) {"]
    rows = 5
    for fname, (groups, shape, _eq) in mod.FUNCTIONS.items():
        size = shape[0] * shape[1]
        decl = []
        for g, s in groups:
            decl.append(f"double* {g} = malloc(sizeof(double) * {max(1, s * rows)});")
            decl.append(f"fill({g}, {s * rows}, seed + {len(decl)});")
        decl.append(f"double* out = malloc(sizeof(double) * {size * rows});")
        one = ", ".join(g for g, _ in groups)
        full = ", ".join(f"{g}, {s}" for g, s in groups)
        zero = ", ".join(f"{g}, 0" for g, _ in groups)
        sep = ", " if groups else ""
        calls = [f"{robot}_{fname}({one}{sep}out); eat(out, {size});",
                 f"{robot}_{fname}_batch({rows}, {full}{sep}out); eat(out, {size * rows});",
                 f"{robot}_{fname}_batch({rows}, {zero}{sep}out); eat(out, {size * rows});",
                 f"{robot}_{fname}_batch(0, {full}{sep}out);",
                 f"{robot}_{fname}_sum({rows}, {full}{sep}out); eat(out, {size});",
                 f"{robot}_{fname}_sum(0, {zero}{sep}out); eat(out, {size});"]
        frees = [f"free({g});" for g, _ in groups] + ["free(out);"]
        lines.append("    {")
        lines += ["      " + x for x in decl + calls + frees]
        lines.append("    }")
    if "closed_loop_rhs" in mod.FUNCTIONS and hasattr(mod, "STATE_NAMES"):
        nx, nr, npar = len(mod.STATE_NAMES), len(mod.REF_NAMES), len(mod.PARAM_NAMES)
        nout = len(mod.OUTPUT_NAMES)
        steps = 4
        lines += ["    {",
                  f"      double x[{nx}], xn[{nx}], r[{nr * (2 * steps + 1)}], p[{npar * 2}], hold[{nx}];",
                  f"      double traj[{nx * (steps + 1)}], fin[{nx * 2}], met[{2 * 3 * nout}]; long st[2];",
                  f"      fill(x, {nx}, seed); fill(r, {nr * (2 * steps + 1)}, seed + 1); fill(p, {npar * 2}, seed + 2);",
                  f"      fill(hold, {nx}, seed + 3);",
                  f"      {robot}_rk4_step(x, r, r + {nr}, r + {2 * nr}, p, 1e-3, NULL, xn); eat(xn, {nx});",
                  f"      {robot}_rk4_step(x, r, r + {nr}, r + {2 * nr}, p, 1e-3, hold, xn); eat(xn, {nx});",
                  f"      {robot}_simulate(x, r, p, 1e-3, {steps}, 1, NULL, traj); eat(traj, {nx});",
                  f"      {robot}_simulate(x, r, p, 1e-3, {steps}, 3, hold, traj); eat(traj, {nx});",
                  f"      {{ double x2[{2 * nx}]; fill(x2, {2 * nx}, seed + 4);",
                  f"        {robot}_simulate_many(2, x2, r, p, 1e-3, {steps}, 2, NULL, 1e6, fin, met, st);",
                  f"        eat(fin, {2 * nx}); eat(met, {2 * 3 * nout}); }}",
                  f"      {robot}_simulate_many(0, x, r, p, 1e-3, {steps}, 2, NULL, 1e6, fin, met, st);",
                  # bad counts (issue 22): an error code, nothing written into a one-entry heap buffer
                  "      { double* one = malloc(sizeof(double)); long* one_st = malloc(sizeof(long));",
                  f"        if ({robot}_simulate(x, r, p, 1e-3, -1, 1, NULL, one) != 1) return 3;",
                  f"        if ({robot}_simulate(x, r, p, 1e-3, {steps}, 1, NULL, NULL) != 1) return 3;",
                  f"        if ({robot}_simulate_many(-1, x, r, p, 1e-3, {steps}, 2, NULL, 1e6, one, one, one_st) != -1)"
                  " return 4;",
                  f"        if ({robot}_simulate_many(2, x, r, p, 1e-3, -1, 2, NULL, 1e6, one, one, one_st) != -1)"
                  " return 4;",
                  f"        if ({robot}_simulate_many(2, x, r, p, 1e-3, {steps}, 0, NULL, 1e6, one, one, one_st) != -1)"
                  " return 4;",
                  "        free(one); free(one_st); }",
                  "    }"]
    lines += ["  }", '  printf("ok %.0f\\n", sum);', "  return 0;", "}"]
    return "\n".join(lines) + "\n"


@pytest.mark.slow
@pytest.mark.skipif(CC is None, reason="no C compiler")
@pytest.mark.parametrize("robot", MODULES)
def test_every_entry_point_runs_clean_under_sanitizers(robot, tmp_path):
    d = ROOT / "generated" / robot
    main = tmp_path / "fuzz_main.c"
    main.write_text(_driver(robot))
    exe = tmp_path / "fuzz"
    flags = ["-std=c99", "-O0", "-g", "-fsanitize=address,undefined", "-fno-sanitize-recover=all",
             "-fno-omit-frame-pointer"]
    proc = subprocess.run([CC, *flags, f"-I{d}", str(main), str(d / f"{robot}.c"), "-lm", "-o", str(exe)],
                          capture_output=True, text=True)
    assert proc.returncode == 0, proc.stderr
    run = subprocess.run([str(exe)], capture_output=True, text=True, timeout=120,
                         env={"ASAN_OPTIONS": "detect_leaks=1:abort_on_error=0", "UBSAN_OPTIONS": "halt_on_error=1"})
    assert run.returncode == 0, run.stdout + run.stderr
    assert run.stdout.startswith("ok "), run.stdout
    assert "runtime error" not in run.stderr and "AddressSanitizer" not in run.stderr, run.stderr
