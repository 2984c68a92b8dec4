"""`make bench`: the benchmark suite. Prints one table and writes results/bench.json.

Every figure is a median over repeated runs in this script, next to the baseline it is compared
with, measured in the same run (this machine is shared and noisy). Sections:

1. derivation, each in a fresh process, against sympy.physics.mechanics (KanesMethod);
2. one closed-loop right-hand side called from Python;
3. the whole 60 s fukao2000 run at dt = 1 ms;
4. batches of robots (1 and 2 threads), robot-seconds per wall second and peak memory;
5. growth with model size: the two-wheeled robot pulling N on-axle trailers (N = 0..8), beside the
   expanded derivation forced (N = 0..3), with the targets N = 4 in 10 s, N = 6 in 60 s, quadratic ops;
6. planning: the shipped scenarios end to end, and the force of many obstacles;
7. plants: the paper's run under a 1 kHz sampled-data controller on the model plant and on MuJoCo
   (bench_plants.py; target: MuJoCo at most 3x), and the plants alone;
8. docs/embedded.md: code size and stack per function of every library on a Cortex-M4F (embedded.py);
9. the Whipple bicycle: `nhcodegen derive bicycle` (derivation, Python + C, files) beside sympy's own
   benchmark bicycle, test_kane3's test_bicycle (KanesMethod, kanes_equations and linearize), each in
   a fresh process of the same run.

Options: --quick (fewer repeats, smaller batches and family; for a smoke test).
"""

from __future__ import annotations

import argparse
import ctypes
import json
import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
ROOT = HERE.parent
sys.path.insert(0, str(HERE))
PY = sys.executable
ROWS: list[dict] = []


def row(section, what, times, baseline=None, unit="s", note="", target=None):
    """One table row; ``target`` (a ratio to the baseline, at most) adds "target <= x: met / not met"."""
    med = statistics.median(times)
    spread = (max(times) - min(times)) if len(times) > 1 else 0.0
    r = {"section": section, "what": what, "median": med, "spread": spread, "unit": unit, "runs": len(times),
         "baseline": baseline, "ratio": None, "note": note}
    if baseline is not None:
        base = next(x for x in ROWS if x["what"] == baseline)
        r["ratio"] = med / base["median"]
    if target is not None:
        r["target"], r["met"] = target, r["ratio"] is not None and r["ratio"] <= target
        verdict = f"target <= {target:g}x: {'met' if r['met'] else 'NOT met'}"
        r["note"] = f"{verdict}; {note}" if note else verdict
    ROWS.append(r)
    return med


def fresh(code: str, repeats: int) -> list[float]:
    """Wall time of ``code`` in fresh interpreters (import included)."""
    out = []
    for _ in range(repeats):
        t = time.perf_counter()
        subprocess.run([PY, "-c", code], cwd=ROOT, check=True, capture_output=True)
        out.append(time.perf_counter() - t)
    return out


def per_call(f, args, n: int, repeats: int) -> list[float]:
    f(*args)
    out = []
    for _ in range(repeats):
        t = time.perf_counter()
        for _ in range(n):
            f(*args)
        out.append((time.perf_counter() - t) / n)
    return out


# --------------------------------------------------------------------------------------------- 1
def bench_derivation(repeats: int) -> None:
    tmp = tempfile.mkdtemp()
    kane = fresh(f"import runpy, sys; sys.argv = ['k']; runpy.run_path({str(ROOT / 'tests' / 'kane_diffdrive.py')!r}, "
                 "run_name='__main__')", repeats)
    row("1 derivation", "sympy.physics.mechanics KanesMethod: EoM + lambdify (diffdrive)", kane)
    eom = ("from pathlib import Path; from nhcodegen.model.description import load_description;"
           "from nhcodegen.symbolic.derivation import derive;"
           "r, c, s = load_description(Path('derive/diffdrive.py')); derive(r)")
    row("1 derivation", "nhcodegen: EoM only (S, M_bar, V_bar, Y p, theta) (diffdrive)", fresh(eom, repeats),
        "sympy.physics.mechanics KanesMethod: EoM + lambdify (diffdrive)")
    for robot in ("diffdrive", "diffdrive_incline", "unicycle", "potentials"):
        t = fresh(f"from nhcodegen.cli import main; main(['derive', '-q', '{robot}', '--out', {tmp!r}])", repeats)
        row("1 derivation", f"make derive {robot} (derivation, control, Python + C, files)", t,
            "sympy.physics.mechanics KanesMethod: EoM + lambdify (diffdrive)" if robot == "diffdrive" else None)


# --------------------------------------------------------------------------------------------- 2
def lambdified_closed_loop():
    """sympy.lambdify(cse=True) of the closed loop's expressions, bindings substituted."""
    import sympy as sp

    from nhcodegen.pipeline import load_description, run

    res = run(*load_description(ROOT / "derive" / "diffdrive.py"))
    D, C = res.derivation, res.design
    r, K = D.robot, C.controller
    f = res.spec.function("closed_loop_rhs")
    sub = {}
    q_dot = D.S * sp.Matrix(r.nu)
    sub.update(dict(zip(r.q.dq, q_dot, strict=True)))
    nu_c = K.nu_c
    nu_c_dot = C.nu_c_dot.xreplace(sub)
    sub.update(dict(zip(C.nu_c_sym, nu_c, strict=True)))
    sub.update(dict(zip(C.nu_c_dot_sym, nu_c_dot, strict=True)))
    tau = C.tau_pre.xreplace(sub)
    nu_dot = D.M_bar.LUsolve(tau - D.V_bar.xreplace(sub) * sp.Matrix(r.nu))
    rhs = sp.Matrix.vstack(q_dot, nu_dot, K.q_r_dot, K.T.xreplace(sub), C.theta_hat_dot.xreplace(sub),
                           C.p_hat_dot.xreplace(sub))
    groups = [list(g.symbols) for g in f.inputs]
    return sp.lambdify(groups, list(rhs), modules="math", cse=True)


def bench_rhs(repeats: int, n: int) -> None:
    import casadi as ca
    import handwritten

    import nhcodegen
    from nhcodegen.pipeline import load_description, run
    from nhcodegen.runtime.simulation.scenario_schema import load_scenario
    from nhcodegen.spec.to_casadi import casadi_function

    sc = load_scenario("fukao2000")
    x, p = sc.x0(), sc.params()
    x[5:7] = [0.3, -0.2]
    ref = np.array([0.3, 0.1, 0.05, 0.0])
    py = nhcodegen.load("diffdrive", "python")
    c = nhcodegen.load("diffdrive", "c")
    xl, rl, pl = x.tolist(), ref.tolist(), p.tolist()
    base = "hand-written pure Python closed loop"
    row("2 one rhs", base, per_call(handwritten.closed_loop_rhs, (xl, rl, pl), n, repeats), unit="s/call")
    row("2 one rhs", "generated Python", per_call(py.closed_loop_rhs, (x, ref, p), n, repeats), base, "s/call")
    row("2 one rhs", "generated Python, lists in and out (.lists)", per_call(py.closed_loop_rhs.lists, (xl, rl, pl), n,
                                                                            repeats), base, "s/call")
    row("2 one rhs", "generated C, extension", per_call(c.closed_loop_rhs, (x, ref, p), n, repeats), base, "s/call")
    row("2 one rhs", "generated C, extension, lists in and out (.lists)",
        per_call(c.closed_loop_rhs.lists, (xl, rl, pl), n, repeats), base, "s/call")
    # the parameter-only part is cached per parameter vector: its worst case, new parameters every call
    ps = [p * (1 + 1e-9 * k) for k in range(64)]
    it = iter(range(10**9))
    row("2 one rhs", "generated Python (numpy), parameters changing every call",
        per_call(lambda: py.closed_loop_rhs(x, ref, ps[next(it) & 63]), (), n, repeats), base, "s/call")
    row("2 one rhs", "generated C, ctypes", per_call(c._ctypes["closed_loop_rhs"], (x, ref, p), n // 5, repeats),
        base, "s/call")
    row("2 one rhs", "hand-written numpy closed loop", per_call(handwritten.closed_loop_rhs_numpy, (x, ref, p),
                                                                n // 5, repeats), base, "s/call")
    lam = lambdified_closed_loop()
    row("2 one rhs", "sympy.lambdify(cse=True)", per_call(lam, (xl, rl, pl), n // 5, repeats), base, "s/call")
    spec = run(*load_description(ROOT / "derive" / "diffdrive.py")).spec
    cf = casadi_function(spec.function("closed_loop_rhs"))
    row("2 one rhs", "CasADi Function call", per_call(cf, (x, ref, p), n // 5, repeats), base, "s/call")
    ops = py.OPERATION_COUNTS["closed_loop_rhs"]
    ROWS[-1]["note"] = f"closed loop after CSE: {ops} operations"
    globals()["_cf"] = cf
    globals()["_ca"] = ca


# --------------------------------------------------------------------------------------------- 3
def hand_flags() -> tuple[str, ...]:
    """The hand-written baselines' flags: -O3 -march=native with the generated library's other flags
    (cbuild.scalar_flags, -O3 too) where the compiler has -march=native, so that a ratio compares
    code against code at the same optimization level, not a fused multiply-add against none."""
    from nhcodegen.runtime.cbuild import compiler, native_flags, scalar_flags

    if not native_flags(compiler()):
        return ("-O3", "-std=c99", "-fPIC", "-shared")
    return ("-O3", *(f for f in scalar_flags(compiler())[1] if not f.startswith("-O")))


def plain_flags() -> tuple[str, ...]:
    """-O3 -march=native and nothing else, as a user builds a hand-written loop: GCC's default (GNU C,
    not ISO) then contracts a * b + c into one fused multiply-add, which the generated code never does."""
    from nhcodegen.runtime.cbuild import compiler, native_flags

    return ("-O3", "-march=native", "-fPIC", "-shared") if native_flags(compiler()) else ("-O3", "-fPIC", "-shared")


def _plain_label() -> str:
    """plain_flags() as the rows name them: -O3 -march=native, or -O3 where the compiler has no native flags."""
    return " ".join(f for f in plain_flags() if f not in ("-fPIC", "-shared"))


def ours_flags() -> str:
    from nhcodegen.runtime.cbuild import compiler, scalar_flags

    return " ".join(scalar_flags(compiler())[1])


def expert_loop(tmp: Path):
    """expert_simulate of handwritten_expert.c (the stronger hand-written baseline), built with plain
    -O3 -march=native (its fastest), its ctypes signature set."""
    P = ctypes.POINTER(ctypes.c_double)
    fn = _compile(HERE / "handwritten_expert.c", tmp / "expert.so", flags=plain_flags()).expert_simulate
    fn.restype, fn.argtypes = ctypes.c_long, [P, P, P, ctypes.c_double, ctypes.c_long, ctypes.c_long, P]
    return fn


def _compile(src: Path, out: Path, extra=(), flags: tuple[str, ...] | None = None) -> ctypes.CDLL:
    from nhcodegen.runtime.cbuild import compiler

    subprocess.run([compiler(), *(hand_flags() if flags is None else flags), *extra, "-o", str(out), str(src), "-lm"],
                   check=True, capture_output=True)
    return ctypes.CDLL(str(out))


def casadi_mapaccum(cf, n_steps: int, dt: float, tmp: Path):
    """CasADi's own RK4 step, mapaccum'ed over the run and generated to C (same flags)."""
    import casadi as ca

    x = ca.SX.sym("x", 19)
    r = ca.SX.sym("r", 12)
    p = ca.SX.sym("p", 17)
    r0, r1, r2 = r[0:4], r[4:8], r[8:12]
    k1 = cf(x, r0, p)
    k2 = cf(x + dt / 2 * k1, r1, p)
    k3 = cf(x + dt / 2 * k2, r1, p)
    k4 = cf(x + dt * k3, r2, p)
    step = ca.Function("rk4", [x, r, p], [x + dt / 6 * (k1 + 2 * k2 + 2 * k3 + k4)])
    F = step.mapaccum("rk4_run", n_steps)
    src = tmp / "rk4_run.c"
    cg = ca.CodeGenerator(str(src.name), {"with_header": False})
    cg.add(F)
    cg.generate(str(tmp) + "/")
    lib = _compile(src, tmp / "rk4_run.so")
    fn = lib.rk4_run
    fn.restype = ctypes.c_int
    return F, fn


def bench_run(repeats: int) -> None:
    import handwritten

    import nhcodegen
    from nhcodegen.runtime.simulation.budget import Budget
    from nhcodegen.runtime.simulation.reference import half_step_samples
    from nhcodegen.runtime.simulation.scenario_schema import load_scenario
    from nhcodegen.runtime.simulation.simulate import _rk4

    sc = load_scenario("fukao2000")
    x0, p, dt = sc.x0(), sc.params(), sc.dt
    n = round(sc.t_end / dt)
    R = half_step_samples(sc.reference, 0.0, dt, n)
    c = nhcodegen.load("diffdrive", "c")
    tmp = Path(tempfile.mkdtemp())
    hw = _compile(HERE / "handwritten_loop.c", tmp / "hw.so")
    hw_plain = _compile(HERE / "handwritten_loop.c", tmp / "hw_plain.so", flags=plain_flags())
    ex = expert_loop(tmp)
    P = ctypes.POINTER(ctypes.c_double)
    for lib in (hw, hw_plain):
        lib.handwritten_simulate.argtypes = [P, P, P, ctypes.c_double, ctypes.c_long, ctypes.c_long, P]
    out = np.empty((n // 10 + 1, 19))

    def hand(lib=hw):
        lib.handwritten_simulate(x0.ctypes.data_as(P), R.ctypes.data_as(P), p.ctypes.data_as(P), dt, n, 10,
                                 out.ctypes.data_as(P))

    def expert():
        ex(x0.ctypes.data_as(P), R.ctypes.data_as(P), p.ctypes.data_as(P), dt, n, 10, out.ctypes.data_as(P))

    def gen():
        c.simulate(x0, R, p, dt, n, 10)

    th, tp, tx, tg = [], [], [], []
    for _ in range(repeats):  # interleaved, so that all see the same machine load
        for fn, times in ((hand, th), (lambda: hand(hw_plain), tp), (expert, tx), (gen, tg)):
            t = time.perf_counter()
            fn()
            times.append(time.perf_counter() - t)
    base, plain = "hand-written C RK4 loop", f"hand-written C RK4 loop, plain {_plain_label()}"
    stronger = "the restructured hand-written C RK4 loop (handwritten_expert.c)"
    row("3 60 s run", base, th, note=f"flags: {' '.join(hand_flags())} (the generated library's own, at -O3)")
    row("3 60 s run", plain, tp, note=f"flags: {' '.join(plain_flags())} (GCC fuses a * b + c)")
    row("3 60 s run", stronger, tx, note=f"flags: {' '.join(plain_flags())}; sum/difference coordinates, sin and cos "
        "rotated between RK4 stages")
    row("3 60 s run", "generated C simulation loop", tg, base, target=1.0, note=f"flags: {ours_flags()}")
    row("3 60 s run", f"generated C simulation loop, against the plain {_plain_label()} loop", tg, plain, target=1.0)
    row("3 60 s run", "generated C simulation loop, against the restructured hand-written loop", tg, stronger,
        target=1.0)
    expert()
    ex_out = out.copy()
    hand()
    ref_out = out.copy()
    gen_out = c.simulate(x0, R, p, dt, n, 10)
    ROWS[-3]["note"] += f"; max |generated - hand-written| state difference {np.abs(gen_out - ref_out).max():.1e}"
    ROWS[-1]["note"] = f"max |generated - restructured| state difference {np.abs(gen_out - ex_out).max():.1e}"
    # CasADi RK4 + mapaccum, generated to C
    cf = globals().get("_cf")
    if cf is not None:
        F, fn = casadi_mapaccum(cf, n, dt, tmp)
        # CasADi is column-major: a 12 x n input is n contiguous columns, i.e. a C-ordered (n, 12) array
        rr = np.ascontiguousarray(np.stack([R[0:-1:2], R[1::2], R[2::2]], axis=1).reshape(n, 12))
        pp = np.ascontiguousarray(np.tile(p, (n, 1)))
        res = np.empty((n, 19))
        iw = (ctypes.c_longlong * max(1, F.sz_iw()))()
        w = (ctypes.c_double * max(1, F.sz_w()))()
        args = (ctypes.c_void_p * max(3, F.sz_arg()))(x0.ctypes.data, rr.ctypes.data, pp.ctypes.data)
        ress = (ctypes.c_void_p * max(1, F.sz_res()))(res.ctypes.data)
        tc = []
        for _ in range(repeats):
            t = time.perf_counter()
            fn(args, ress, iw, w, 0)
            tc.append(time.perf_counter() - t)
        row("3 60 s run", "CasADi RK4 step + mapaccum, generated C", tc, "generated C simulation loop",
            note=f"final state differs from ours by {np.abs(res[-1] - gen_out[-1]).max():.1e}")
    # scipy solve_ivp with a numpy right-hand side
    from scipy.integrate import solve_ivp

    def ivp():
        return solve_ivp(lambda t, x: handwritten.closed_loop_rhs_numpy(x, sc.reference(t), p), (0, sc.t_end), x0,
                         method="RK45", rtol=1e-8, atol=1e-8)

    t = time.perf_counter()
    sol = ivp()
    row("3 60 s run", "scipy solve_ivp (RK45, rtol 1e-8) with a numpy rhs", [time.perf_counter() - t],
        "generated C simulation loop", note=f"{sol.nfev} rhs evaluations")
    py = nhcodegen.load("diffdrive", "python")
    t = time.perf_counter()

    def noop(k):
        return None

    _rk4(lambda x, r: py.closed_loop_rhs(x, r, p), x0, R, dt, n, 10, py.STATE_NAMES, noop, Budget().start())
    row("3 60 s run", "Python RK4 with the generated Python rhs", [time.perf_counter() - t],
        "generated C simulation loop")


# -------------------------------------------------------------------------------------------- 3b
def bench_end_to_end(repeats: int) -> None:
    """The API end to end (scenario, reference, C loop, outputs, metrics) against the whole experiment
    written by hand in C (handwritten_run: the paper's reference, the loop, the same metrics)."""
    import nhcodegen
    import nhcodegen.runtime.simulation.simulate as simulate_mod
    from nhcodegen.runtime.cbuild import compiler
    from nhcodegen.runtime.simulation.scenario_schema import load_scenario

    sc = load_scenario("fukao2000")
    x0, p, dt = sc.x0(), sc.params(), sc.dt
    n = round(sc.t_end / dt)
    tmp = Path(tempfile.mkdtemp())
    hw = _compile(HERE / "handwritten_loop.c", tmp / "hw_e2e.so")
    hw_plain = _compile(HERE / "handwritten_loop.c", tmp / "hw_e2e_plain.so", flags=plain_flags())
    hw_own = _compile(HERE / "handwritten_loop.c", tmp / "hw_e2e_own.so", flags=tuple(ours_flags().split()))
    # the restructured loop (handwritten_expert.c) inside the same experiment, both files in one library
    both = tmp / "hw_e2e_expert.so"
    subprocess.run([compiler(), *plain_flags(), "-o", str(both), str(HERE / "handwritten_loop.c"),
                    str(HERE / "handwritten_expert.c"), "-lm"], check=True, capture_output=True)
    hx = ctypes.CDLL(str(both))
    P = ctypes.POINTER(ctypes.c_double)
    for lib in (hw, hw_plain, hw_own):
        lib.handwritten_run.restype = ctypes.c_long
        lib.handwritten_run.argtypes = [P, P, ctypes.c_double, ctypes.c_long, ctypes.c_long, P, P]
    hx.handwritten_run_with.restype = ctypes.c_long
    hx.handwritten_run_with.argtypes = [ctypes.c_void_p, P, P, ctypes.c_double, ctypes.c_long, ctypes.c_long, P, P, P]
    expert_fn = ctypes.cast(hx.expert_simulate, ctypes.c_void_p).value
    out, m, mx = np.empty((n // 10 + 1, 19)), np.zeros(24), np.zeros(24)
    ref_buf, out_x = np.empty((2 * n + 1, 4)), np.empty((n // 10 + 1, 19))

    def hand(lib=hw):
        lib.handwritten_run(x0.ctypes.data_as(P), p.ctypes.data_as(P), dt, n, 10, out.ctypes.data_as(P),
                            m.ctypes.data_as(P))

    def hand_expert():
        rows = hx.handwritten_run_with(expert_fn, x0.ctypes.data_as(P), p.ctypes.data_as(P), dt, n, 10,
                                       ref_buf.ctypes.data_as(P), out_x.ctypes.data_as(P), mx.ctypes.data_as(P))
        assert rows == n // 10 + 1, rows

    def ours():
        return nhcodegen.simulate("fukao2000", backend="c", method="rk4")

    fast = simulate_mod.has_c_loop

    def before():  # the reference sampled in numpy at every half step and handed over as an array
        simulate_mod.has_c_loop = lambda *a, **k: False
        try:
            return ours()
        finally:
            simulate_mod.has_c_loop = fast

    res, old = ours(), before()
    th, tp, to, tg, tb, tx = [], [], [], [], [], []
    for _ in range(repeats):  # interleaved, so that all see the same machine load
        t = time.perf_counter()
        hand_expert()
        tx.append(time.perf_counter() - t)
        t = time.perf_counter()
        hand(hw_plain)
        tp.append(time.perf_counter() - t)
        t = time.perf_counter()
        hand(hw_own)
        to.append(time.perf_counter() - t)
        t = time.perf_counter()
        hand()
        th.append(time.perf_counter() - t)
        t = time.perf_counter()
        ours()
        tg.append(time.perf_counter() - t)
        t = time.perf_counter()
        before()
        tb.append(time.perf_counter() - t)
    seg = res.metrics["segments"]
    mine = [seg[k][w][e] for w in ("rms", "max_abs") for k in seg for e in res.error_names]
    base = "hand-written C: paper reference, RK4 loop, metrics (60 s at 1 ms, stored every 10 ms)"
    row("3b end to end", base, th, note=f"flags: {' '.join(hand_flags())}; its state vs ours: max difference "
                                         f"{np.abs(out - res.states).max():.1e}; "
                                         f"segment RMS/max {np.abs(np.array(mine) - m[:18]).max():.1e}")
    plain = f"the same hand-written C, plain {_plain_label()}"
    row("3b end to end", plain, tp, note=f"flags: {' '.join(plain_flags())} (GCC fuses a * b + c)")
    row("3b end to end", "nhcodegen.simulate('fukao2000', backend='c', method='rk4')", tg, base, target=1.0,
        note=f"flags: {ours_flags()}; reference in C inside the loop; results vs the numpy-sampled path: max difference "
             f"{max(np.abs(res.states - old.states).max(), np.abs(res.outputs - old.outputs).max()):.1e}")
    row("3b end to end", f"nhcodegen.simulate, against the plain {_plain_label()} hand-written C", tg, plain,
        target=1.0)
    own = "the same hand-written C, built with the generated library's own flags"
    row("3b end to end", own, to, note=f"flags: {ours_flags()}")
    row("3b end to end", "nhcodegen.simulate, against the hand-written C at the library's own flags", tg, own)
    row("3b end to end", "the same with the reference sampled in numpy (the path before)", tb, base)
    stronger = "the restructured hand-written loop (handwritten_expert.c) in the same experiment"
    mine_x = np.abs(np.array(mine) - mx[:18]).max()
    row("3b end to end", stronger, tx, note=f"flags: {' '.join(plain_flags())}; handwritten_run_with(expert_simulate): "
        f"the reference sampled first, then the loop, then the metrics; segment RMS/max vs ours {mine_x:.1e}")
    row("3b end to end", "nhcodegen.simulate, against the restructured hand-written experiment", tg, stronger,
        target=1.0)


# --------------------------------------------------------------------------------------------- 4
BATCH = r"""
import json, resource, sys, time
import numpy as np
import nhcodegen
from nhcodegen.runtime.simulation.reference import half_step_samples
from nhcodegen.runtime.simulation.scenario_schema import load_scenario
from nhcodegen.runtime.simulation.sweep import draw_parameters
n_robots, threads = int(sys.argv[1]), int(sys.argv[2])
sc = load_scenario("fukao2000")
c = nhcodegen.load("diffdrive", "c")
n = round(sc.t_end / sc.dt)
R = half_step_samples(sc.reference, 0.0, sc.dt, n)
P = draw_parameters(sc, n_robots, seed=1)
X0 = np.tile(sc.x0(), (n_robots, 1))
lanes = c.batch_function("lanes") is not None  # built (or found in the cache) before the clock starts
t = time.perf_counter()
out = c.simulate_many(X0, R, P, sc.dt, n, 10, threads=threads)
wall = time.perf_counter() - t
print(json.dumps({"wall": wall, "failed": int((out["status"] != 0).sum()), "lanes": lanes,
                  "peak_mb": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024}))
"""


def bench_batch(sizes) -> None:
    for threads in (1, 2):
        for N in sizes:
            proc = subprocess.run([PY, "-c", BATCH, str(N), str(threads)], cwd=ROOT, check=True, capture_output=True,
                                  text=True)
            d = json.loads(proc.stdout.strip().splitlines()[-1])
            note = f"{N * 60 / d['wall']:.0f} robot-s per s, peak {d['peak_mb']:.0f} MB, {d['failed']} failed"
            note += ", 8 lanes" if d["lanes"] else ", scalar loop"
            if N == 1000 and threads == 2:
                note = f"target < 3 s: {'met' if d['wall'] < 3.0 else 'NOT met'}; " + note
            row("4 batch", f"{N} robots x 60 s, {threads} thread(s)", [d["wall"]], unit="s", note=note)
            ROWS[-1]["robot_seconds_per_second"] = N * 60 / d["wall"]
            ROWS[-1]["peak_mb"] = d["peak_mb"]


# -------------------------------------------------------------------------------------------- 4b
def bench_sweep(samples: int, repeats: int) -> None:
    """`nhcodegen sweep fukao2000 --samples N --workers 1` (the vectorized batch loop, 8 robots per
    instruction) against N runs of the scalar hand-written loop, and the scalar batch loop."""
    import nhcodegen
    from nhcodegen.cli import main as cli
    from nhcodegen.runtime.cbuild import NATIVE_FLAGS, batch_flags, compiler, native_flags
    from nhcodegen.runtime.simulation.reference import half_step_samples
    from nhcodegen.runtime.simulation.scenario_schema import load_scenario
    from nhcodegen.runtime.simulation.sweep import draw_parameters

    sc = load_scenario("fukao2000")
    x0, dt = sc.x0(), sc.dt
    n = round(sc.t_end / dt)
    R = half_step_samples(sc.reference, 0.0, dt, n)
    tmp = Path(tempfile.mkdtemp())
    hw = _compile(HERE / "handwritten_loop.c", tmp / "hw_sweep.so")
    P = ctypes.POINTER(ctypes.c_double)
    hw.handwritten_simulate.argtypes = [P, P, P, ctypes.c_double, ctypes.c_long, ctypes.c_long, P]
    ex = expert_loop(tmp)
    out = np.empty((n // 10 + 1, 19))
    params = draw_parameters(sc, samples)
    c = nhcodegen.load("diffdrive", "c")
    X0 = np.tile(x0, (samples, 1))
    ex_final = np.empty((samples, 19))

    def hand():
        for k in range(samples):
            hw.handwritten_simulate(x0.ctypes.data_as(P), R.ctypes.data_as(P), params[k].ctypes.data_as(P), dt, n, 10,
                                    out.ctypes.data_as(P))

    def expert():
        for k in range(samples):
            ex(x0.ctypes.data_as(P), R.ctypes.data_as(P), params[k].ctypes.data_as(P), dt, n, 10, out.ctypes.data_as(P))
            ex_final[k] = out[-1]

    def sweep_cli():
        with open(os.devnull, "w") as devnull:
            old = sys.stdout, sys.stderr
            sys.stdout = sys.stderr = devnull
            try:
                cli(["sweep", "fukao2000", "--samples", str(samples), "--workers", "1", "--out", str(tmp / "sweep")])
            finally:
                sys.stdout, sys.stderr = old

    sweep_cli()  # builds the batch library once (cached)
    th, tx, ts, tl, tv, tf, t2 = [], [], [], [], [], [], []
    c.simulate_many(X0[:1], R, params[:1], dt, n, 10)  # builds the lane library (cached)
    c.simulate_many(X0[:1], R, params[:1], dt, n, 10, real="float")  # and the float one
    for _ in range(repeats):
        t = time.perf_counter()
        hand()
        th.append(time.perf_counter() - t)
        t = time.perf_counter()
        expert()
        tx.append(time.perf_counter() - t)
        t = time.perf_counter()
        sweep_cli()
        ts.append(time.perf_counter() - t)
        t = time.perf_counter()
        scalar = c.simulate_many(X0, R, params, dt, n, 10, lanes=False)
        tl.append(time.perf_counter() - t)
        t = time.perf_counter()
        lanes = c.simulate_many(X0, R, params, dt, n, 10)
        tv.append(time.perf_counter() - t)
        t = time.perf_counter()
        single = c.simulate_many(X0, R, params, dt, n, 10, real="float")
        tf.append(time.perf_counter() - t)
        t = time.perf_counter()
        c.simulate_many(X0, R, params, dt, n, 10, threads=2)
        t2.append(time.perf_counter() - t)
    diff = np.abs(lanes["metrics"] - scalar["metrics"]) / np.maximum(1.0, np.abs(scalar["metrics"]))
    # float against double: RMS and largest |value| of each output, relative to that output's largest over the runs
    fdiff = max(float((np.abs(single["metrics"][:, :, k] - lanes["metrics"][:, :, k]).max(axis=0)
                       / np.abs(lanes["metrics"][:, :, k]).max(axis=0)).max()) for k in (0, 1))
    isa = " ".join(native_flags(compiler())) or "portable (no -march=native: scalar loop)"
    base = f"{samples} runs of the scalar hand-written C loop (60 s at 1 ms each)"
    row("4b sweep", base, th, note=f"flags: {' '.join(hand_flags())}")
    row("4b sweep", f"{samples} robots through the lane loop (simulate_many, per-run compute, no start-up)", tv, base,
        target=0.20, note=f"flags: {' '.join(batch_flags(compiler()) + NATIVE_FLAGS)}")
    row("4b sweep", f"{samples} robots through the float lanes (simulate_many(real='float'), 16 per block)", tf, base,
        target=0.20, note=f"flags: {' '.join(batch_flags(compiler()) + NATIVE_FLAGS)} -DNHCODEGEN_REAL=float; RMS and largest "
        f"|value| of each output within {fdiff:.1e} of the double lanes' (of that output's largest)")
    row("4b sweep", f"{samples} robots through the double lanes on 2 threads (simulate_many(threads=2))", t2, base,
        note="both cores: wall time per run")
    row("4b sweep", f"nhcodegen sweep fukao2000 --samples {samples} --workers 1 (8 lanes)", ts, base, target=0.40,
        note=f"batch library built with {isa}; metrics vs the scalar loop: max relative difference {diff.max():.1e}")
    row("4b sweep", f"{samples} robots through the scalar batch loop (simulate_many(lanes=False))", tl, base)
    stronger = f"{samples} runs of the restructured hand-written C loop (handwritten_expert.c)"
    row("4b sweep", stronger, tx, note=f"flags: {' '.join(plain_flags())}; final states within "
        f"{float(np.abs(ex_final - scalar['final']).max() / np.abs(scalar['final']).max()):.1e} of the scalar batch "
        "loop's (of the largest)")
    row("4b sweep", f"{samples} robots through the lane loop, against the restructured hand-written loop", tv, stronger,
        target=0.20)
    row("4b sweep", f"{samples} robots through the float lanes, against the restructured hand-written loop", tf,
        stronger, target=0.20)


# --------------------------------------------------------------------------------------------- 5
FAMILY = r"""
import json, re, sys, time
t0 = time.perf_counter()
sys.path.insert(0, "benchmarks")
from trailers import trailer_robot
N, mode = int(sys.argv[1]), sys.argv[2]
if mode == "default":  # what a user gets: nhcodegen.pipeline.run, the path chosen by the model's size
    from nhcodegen.pipeline import run
    res = run(trailer_robot(N))
    D, files = res.derivation, res.files
else:  # the baseline in the same run: the expanded derivation forced, then the same steps as run()
    from nhcodegen.control.functions import module_spec
    from nhcodegen.pipeline import render_all
    from nhcodegen.symbolic.derivation import derive, to_dict, to_markdown
    D = derive(trailer_robot(N), factor=False)
    files = render_all(module_spec(D))
    json.dumps(to_dict(D)), to_markdown(D)
t_derive = time.perf_counter() - t0
import resource
ru = resource.getrusage(resource.RUSAGE_SELF)
cpu = ru.ru_utime + ru.ru_stime  # this process's CPU time: steadier than wall time on a loaded machine
ns = {}
exec(compile(files["__init__.py"], "trailers", "exec"), ns)
import numpy as np
x = np.random.default_rng(0).uniform(-1, 1, len(ns["Q_NAMES"]) + 2)
tau = np.array([0.1, -0.1])
phys = np.array(list(ns["PHYSICAL_DEFAULTS"].values()))
f = ns["plant_rhs"]
f(x, tau, phys)
t = time.perf_counter()
for _ in range(2000):
    f(x, tau, phys)
print(json.dumps({"derive": t_derive, "cpu": cpu,
                  "ops": ns["OPERATION_COUNTS"]["plant_rhs"], "rhs_s": (time.perf_counter() - t) / 2000,
                  "p": len(D.p), "n": len(ns["Q_NAMES"]), "factored": D.factored is not None}))
"""


def _family_run(N: int, mode: str, timeout: float) -> dict | None:
    try:
        proc = subprocess.run([PY, "-c", FAMILY, str(N), mode], cwd=ROOT, check=True, capture_output=True, text=True,
                              timeout=timeout)
    except subprocess.TimeoutExpired:
        return None
    return json.loads(proc.stdout.strip().splitlines()[-1])


def bench_family(Ns, baseline_Ns, timeout: float) -> None:
    """The growth table: pipeline.run(trailer_robot(N)) in a fresh process for each N, beside the
    expanded derivation forced (the pre-factored core) for the smaller N, measured in this run."""
    base = {}
    for N in baseline_Ns:
        t = time.perf_counter()
        d = _family_run(N, "expanded", timeout)
        what = f"{N} trailers: expanded derivation + codegen (baseline)"
        if d is None:
            row("5 growth", what, [time.perf_counter() - t], note=f"stopped after {timeout:.0f} s (did not finish)")
            break
        base[N] = what
        row("5 growth", what, [d["derive"]], note=f"CPU {d['cpu']:.2f} s; {d['ops']} operations in plant_rhs after CSE, "
                                                  f"{d['rhs_s'] * 1e6:.1f} us per generated-Python rhs")
        ROWS[-1].update({"ops": d["ops"], "rhs_s": d["rhs_s"], "N": N, "path": "expanded", "cpu_s": d["cpu"]})
    table = {}
    for N in Ns:
        t = time.perf_counter()
        d = _family_run(N, "default", timeout)
        if d is None:
            row("5 growth", f"{N} trailers: derivation + codegen", [time.perf_counter() - t],
                note=f"stopped after {timeout:.0f} s (did not finish)")
            break
        table[N] = d
        path = "factored" if d["factored"] else "expanded"
        row("5 growth", f"{N} trailers (n = {d['n']}): derivation + codegen ({path})", [d["derive"]], base.get(N),
            note=f"CPU {d['cpu']:.2f} s; {d['ops']} operations in plant_rhs after CSE, {d['p']} parameters in p, "
                 f"{d['rhs_s'] * 1e6:.1f} us per generated-Python rhs")
        ROWS[-1].update({"ops": d["ops"], "rhs_s": d["rhs_s"], "N": N, "path": path, "cpu_s": d["cpu"]})
    for N, limit in ((4, 10.0), (6, 60.0)):
        if N in table:
            t = table[N]["derive"]
            row("5 growth", f"target: {N} trailers derived in <= {limit:.0f} s", [t],
                note=f"{'met' if t <= limit else 'NOT met'} ({t / limit:.2f} of the limit)")
    ks = sorted(table)
    if len(ks) >= 5:
        # at most quadratic: doubling N at most quadruples the operations, and the third differences
        # of the operation counts (zero for a quadratic) stay small against the second ones
        ops = np.array([table[k]["ops"] for k in ks], dtype=float)
        hi = ks[-1]
        lo = hi // 2 if hi // 2 in table else ks[len(ks) // 2]
        ratio = table[hi]["ops"] / table[lo]["ops"]
        bound = ((hi + 1) / (lo + 1)) ** 2
        d2, d3 = np.diff(ops[2:], 2), np.diff(ops[2:], 3)
        row("5 growth", f"target: operations after CSE at most quadratic in N ({ks[0]}..{hi})", [ratio], unit="x",
            note=f"{'met' if ratio <= bound else 'NOT met'}: ops({hi}) / ops({lo}) = {ratio:.2f} "
                 f"(quadratic in N + 1: {bound:.2f}); second differences {d2.astype(int).tolist()}, "
                 f"third {d3.astype(int).tolist()}")
    GROWTH.update(table)


GROWTH: dict = {}


def print_growth_table(table: dict) -> None:
    if not table:
        return
    print("\ngrowth table: tractor + N on-axle trailers, pipeline.run in a fresh process")
    print(f"{'N':>3} {'n':>3} {'path':>9} {'derivation + codegen [s]':>25} {'(CPU [s])':>10} {'ops after CSE':>14}"
          f" {'us per rhs':>11} {'p':>3}")
    for N, d in sorted(table.items()):
        print(f"{N:>3} {d['n']:>3} {'factored' if d['factored'] else 'expanded':>9} {d['derive']:>25.2f} "
              f"{d['cpu']:>10.2f} {d['ops']:>14} {d['rhs_s'] * 1e6:>11.1f} {d['p']:>3}")


# --------------------------------------------------------------------------------------------- 6
def bench_planning(repeats: int) -> None:
    import nhcodegen
    from nhcodegen.runtime.planner.plan_scenario import load_plan_scenario, run_plans

    for name in ("gnron_circle", "gnron_wall", "plan_track"):
        sc = load_plan_scenario(name)
        times, evals = [], 0
        for _ in range(repeats):
            t = time.perf_counter()
            res = run_plans(sc, "c")
            times.append(time.perf_counter() - t)
            evals = sum(r.force_evaluations for r in res)
        row("6 planning", f"plan {name}: all {len(res)} potentials, end to end (C)", times,
            note=f"{evals} force evaluations; " + ", ".join(f"{r.label} {r.outcome}" for r in res))
    c, py = nhcodegen.load("potentials", "c"), nhcodegen.load("potentials", "python")
    rng = np.random.default_rng(1)
    circles = np.column_stack([rng.uniform(-5, 5, (100, 2)), rng.uniform(0, 0.3, 100)])
    q, goal, rep = np.array([0.05, 0.1]), np.array([2.0, 1.0]), np.array([1.0, 2.0, 2.0])
    base = "force of 100 circles at one point: Python backend, batched numpy"
    row("6 planning", base, per_call(lambda: py.F_new_circle(q, goal, circles, rep).sum(axis=0), (), 2000, repeats),
        unit="s/call")
    row("6 planning", "force of 100 circles at one point: C backend (_sum, extension)",
        per_call(lambda: c.sum("F_new_circle", q, goal, circles, rep), (), 20000, repeats), base, "s/call")
    row("6 planning", "force of 1 circle at one point: C backend (call overhead)",
        per_call(lambda: c.sum("F_new_circle", q, goal, circles[:1], rep), (), 20000, repeats), base, "s/call")


# --------------------------------------------------------------------------------------------- 7
def bench_bicycle(repeats: int) -> None:
    tmp = tempfile.mkdtemp()
    kane = fresh("from sympy.physics.mechanics.tests.test_kane3 import test_bicycle; test_bicycle()", repeats)
    base = "sympy test_kane3 test_bicycle: KanesMethod + kanes_equations + linearize (Whipple bicycle)"
    row("7 bicycle", base, kane)
    t = fresh(f"from nhcodegen.cli import main; main(['derive', '-q', 'bicycle', '--out', {tmp!r}])", repeats)
    row("7 bicycle", "nhcodegen derive bicycle (derivation, Python + C, files)", t, base, target=1.0,
        note="then each steady_linearization (AD of the generated graph) takes about 0.06 s")
    # dM/dq of V's Christoffel form (eq. 1): sympy's diff walks each entry as a tree, the Differentiator
    # differentiates each distinct subexpression once (the same expressions, tests/symbolic/test_differentiate.py)
    import sympy as sp

    from nhcodegen.model.description import load_description
    from nhcodegen.symbolic.differentiate import Differentiator
    from nhcodegen.symbolic.dynamics import mass_matrix

    r = load_description(ROOT / "derive" / "bicycle.py")[0]
    q = list(r.q.q)
    M = mass_matrix(r.T, list(r.q.dq), q)

    def timed(f) -> float:
        sp.core.cache.clear_cache()  # each side starts from sympy's empty cache
        t0 = time.perf_counter()
        f()
        return time.perf_counter() - t0

    base = "sympy Matrix.diff: dM/dq_k of the bicycle's 8x8 M, every k"
    row("7 bicycle", base, [timed(lambda: [M.diff(v) for v in q]) for _ in range(3)])

    def memoized() -> None:
        d = Differentiator()
        for v in q:
            d.matrix(M, v)

    row("7 bicycle", "nhcodegen Differentiator: the same dM/dq_k (one memo)", [timed(memoized) for _ in range(3)], base)


def print_table() -> None:
    def fmt(v, unit):
        if unit == "s/call":
            return f"{v * 1e6:9.2f} us"
        if unit == "x":
            return f"{v:9.2f} x "
        return f"{v:9.4f} s " if v < 10 else f"{v:9.2f} s "

    print(f"\n{'section':<12} {'what':<72} {'median':>12} {'spread':>12} {'ratio':>8}  note")
    for r in ROWS:
        ratio = f"{r['ratio']:8.3f}" if r["ratio"] is not None else " " * 8
        print(f"{r['section']:<12} {r['what'][:72]:<72} {fmt(r['median'], r['unit'])} {fmt(r['spread'], r['unit'])} "
              f"{ratio}  {r['note']}")
    print("\nratio = median / median of the row it is compared with (below 1: faster).")


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="a smoke test: fewer repeats, small batches")
    ap.add_argument("--out", default=str(ROOT / "results" / "bench.json"))
    ap.add_argument("--only", default="1,2,3,4,5,6,7,8,9", help="the sections to run, e.g. --only 2,3")
    args = ap.parse_args()
    q = args.quick
    only = set(args.only.split(","))
    t0 = time.perf_counter()
    if "1" in only:
        bench_derivation(2 if q else 5)
    if "2" in only:
        bench_rhs(3 if q else 7, 2000 if q else 20000)
    if "3" in only:
        bench_run(3 if q else 9)
        bench_end_to_end(5 if q else 21)
    if "4" in only:
        bench_batch((1, 10) if q else (1, 10, 100, 1000))
        bench_sweep(40 if q else 200, 2 if q else 3)
    if "5" in only:
        bench_family((0, 1, 2) if q else tuple(range(9)), (0, 1) if q else (0, 1, 2, 3), 60 if q else 300)
    if "6" in only:
        bench_planning(3 if q else 7)
    if "7" in only:
        from bench_plants import bench_plants

        bench_plants(row, 1 if q else 3)
    if "8" in only:  # the Cortex-M4F table of docs/embedded.md (code size and stack per function)
        subprocess.run([sys.executable, str(ROOT / "benchmarks" / "embedded.py")], check=True)
    if "9" in only:
        bench_bicycle(1)
    print_table()
    print_growth_table(GROWTH)
    out = Path(args.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    meta = {"machine": {"cpus": os.cpu_count(), "python": sys.version.split()[0]}, "wall_time_s": time.perf_counter() - t0,
            "quick": q}
    out.write_text(json.dumps({"meta": meta, "rows": ROWS}, indent=2) + "\n")
    print(f"written to {out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
