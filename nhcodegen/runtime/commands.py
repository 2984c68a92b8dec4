"""The ``nhcodegen simulate`` command: run, then write trajectory.csv, metrics.json and the figures.

All files are written to a temporary folder first and moved into --out only when every one of them
is complete, so a bad input or a failed run leaves no partial output.
"""

from __future__ import annotations

import json
import os
import shutil
import tempfile
from contextlib import contextmanager
from pathlib import Path

import numpy as np

from nhcodegen.runtime.metrics import true_estimates
from nhcodegen.runtime.scenario import Scenario, load_scenario
from nhcodegen.runtime.simulate import Progress, SimulationResult, simulate

COMPARE_SEGMENTS = ((0.0, 25.0, "straight [0, 25)"), (25.0, 35.0, "S-curve [25, 35)"), (35.0, None, "straight [35, end]"))


def comparison_runs(sc: Scenario, **kw) -> dict[str, SimulationResult]:
    """(a) exact parameters, adaptation off; (b) the initial (wrong) estimates, adaptation off; (c) adaptive."""
    from nhcodegen.runtime.loader import load

    model = load(sc.robot, "python")
    truth = true_estimates(model, sc.params())
    exact = sc.with_(initial={**sc.initial, **truth}, adaptation=False)
    return {
        "(a) exact parameters, adaptation off": simulate(exact, **kw),
        "(b) wrong parameters, adaptation off": simulate(sc.with_(adaptation=False), **kw),
        "(c) adaptive (the paper)": simulate(sc.with_(adaptation=True), **kw),
    }


def comparison_table(runs: dict[str, SimulationResult]) -> tuple[dict, str]:
    data: dict = {}
    for label, res in runs.items():
        row = {}
        for lo, hi, seg in COMPARE_SEGMENTS:
            hi_v = res.t[-1] if hi is None else hi
            sel = (res.t >= lo) & ((res.t <= hi_v) if hi is None else (res.t < hi_v))
            if sel.any():
                e = res.e[sel]
                row[seg] = {f"e{i + 1}": float(np.sqrt(np.mean(e[:, i] ** 2))) for i in range(3)}
        data[label] = row
    segs = [s for _, _, s in COMPARE_SEGMENTS if any(s in r for r in data.values())]
    head = "| run | " + " | ".join(f"RMS e1, e2, e3 on {s}" for s in segs) + " |"
    lines = [head, "|" + "---|" * (len(segs) + 1)]
    for label, row in data.items():
        cells = [", ".join(f"{row[s][k]:.4f}" for k in ("e1", "e2", "e3")) if s in row else "" for s in segs]
        lines.append(f"| {label} | " + " | ".join(cells) + " |")
    return data, "\n".join(lines) + "\n"


def _summary(res: SimulationResult, out: Path) -> str:
    m = res.metrics
    lines = [f"{res.scenario.name}: {res.t[-1]:g} s simulated ({res.backend}, {res.method}) in {res.wall_time:.3f} s",
             f"  final errors      e1 = {m['final']['e1']:+.2e} m, e2 = {m['final']['e2']:+.2e} m, "
             f"e3 = {m['final']['e3']:+.2e} rad"]
    for seg, v in m["segments"].items():
        lines.append(f"  RMS on {seg:<9}  e1 = {v['rms']['e1']:.4f}, e2 = {v['rms']['e2']:.4f}, e3 = {v['rms']['e3']:.4f}")
    lines.append(f"  V2                {m['V2']['initial']:.4g} -> {m['V2']['final']:.4g}, "
                 f"largest increase between samples {m['V2']['max_increase_between_samples']:.2e}")
    if "a2_hat" in m:
        a = m["a2_hat"]
        verdict = "holds" if a["holds"] else "VIOLATED"
        lines.append(f"  min a2_hat        {a['min']:.4f} (eq. 51 bound {a['bound_eq51']:.4f}: {verdict})")
    est = ", ".join(f"{k} {v['final']:.4g} ({v['true']:.4g})" for k, v in m["estimates"].items())
    lines.append(f"  estimates (true)  {est}")
    lines.append(f"  written to {out}/")
    return "\n".join(lines)


@contextmanager
def staged_output(out: Path):
    """A temporary folder beside ``out`` to write into; its files move into ``out`` only when the block
    finishes without an error, so a failure leaves no partial output."""
    parent = out.parent if out.parent.exists() else Path(".")
    tmp = Path(tempfile.mkdtemp(prefix=".nhcodegen-", dir=parent))
    try:
        yield tmp
        out.mkdir(parents=True, exist_ok=True)
        for f in sorted(tmp.iterdir()):
            os.replace(f, out / f.name)
    finally:
        shutil.rmtree(tmp, ignore_errors=True)


def simulate_command(args) -> int:
    from nhcodegen.runtime.plan_scenario import is_plan_scenario

    if is_plan_scenario(args.scenario):
        return plan_track_command(args)
    sc = load_scenario(args.scenario)
    out = Path(args.out)
    kw = dict(backend=args.backend, method=args.method, t_end=args.t_end, dt=args.dt, sample=args.sample,
              progress=True)
    res = simulate(sc, **kw)
    with staged_output(out) as tmp:
        res.to_csv(tmp / "trajectory.csv")
        metrics = dict(res.metrics)
        if args.compare:
            runs = comparison_runs(sc, **{**kw, "progress": False})
            data, table = comparison_table(runs)
            metrics["comparison"] = data
            (tmp / "comparison.md").write_text(
                "# What adaptation buys\n\nRMS tracking errors (m, m, rad) of the same scenario:\n\n" + table)
        (tmp / "metrics.json").write_text(json.dumps(metrics, indent=2) + "\n")
        if not args.no_figures:
            res.plot(tmp)
    print(_summary(res, out))
    if args.compare:
        print("\nWhat adaptation buys (RMS errors):\n" + table)
    return 0


def _label_file(label: str) -> str:
    return "path_" + label.replace(" ", "_").replace("=", "") + ".csv"


def _write_path(path_arr, dest: Path) -> Path:
    np.savetxt(dest, path_arr, delimiter=",", header="x,y", comments="", fmt="%.10g")
    return dest


def plan_command(args) -> int:
    from nhcodegen.runtime.plan_plots import plot_plans
    from nhcodegen.runtime.plan_scenario import load_plan_scenario, run_plans

    sc = load_plan_scenario(args.scenario)
    results = run_plans(sc, args.backend)
    out = Path(args.out)
    with staged_output(out) as tmp:
        for r in results:
            _write_path(r.path, tmp / _label_file(r.label))
        outcome = {"scenario": sc.name, "runs": [r.summary() for r in results]}
        (tmp / "outcome.json").write_text(json.dumps(outcome, indent=2) + "\n")
        if not args.no_figures:
            plot_plans(sc, results, tmp)
    print(f"{sc.name}: {len(results)} run(s), written to {out}/")
    print(f"  {'potential':<12} {'outcome':<15} {'final distance [m]':>19} {'force evals':>12} {'min clearance [m]':>18}")
    for r in results:
        print(f"  {r.label:<12} {r.outcome:<15} {r.final_distance:>19.4f} {r.force_evaluations:>12d} {r.min_clearance:>18.3f}")
    return 0


def plan_track_command(args) -> int:
    from nhcodegen.runtime.plan_plots import plot_plan_track, plot_plans
    from nhcodegen.runtime.plan_scenario import load_plan_scenario
    from nhcodegen.runtime.plan_track import plan_and_track

    sc = load_plan_scenario(args.scenario)
    pt = plan_and_track(sc, backend=args.backend, sample=args.sample)
    out = Path(args.out)
    with staged_output(out) as tmp:
        _write_path(pt.tracked_plan.path, tmp / "planned_path.csv")
        pt.simulation.to_csv(tmp / "trajectory.csv")
        (tmp / "metrics.json").write_text(json.dumps(pt.metrics(), indent=2) + "\n")
        if not args.no_figures:
            plot_plan_track(sc, pt, tmp)
            plot_plans(sc, pt.plans, tmp)
    m = pt.simulation.metrics
    print(f"{sc.name}: planned with '{pt.tracked_plan.label}' ({pt.tracked_plan.outcome}), "
          f"{pt.reference.length:.2f} m in {pt.reference.duration:.1f} s, tracked by the adaptive controller")
    print(f"  final distance to the goal {pt.final_distance_to_goal:.4f} m (tolerance {pt.goal_tolerance:g} m), "
          f"max |e| {max(v['max_abs']['e1'] for v in m['segments'].values()):.3f} m along track")
    print(f"  written to {out}/")
    return 0


def sweep_command(args) -> int:
    from nhcodegen.runtime.sweep import sweep

    bar = Progress(max(1, args.samples), enabled=True, label="sweeping", delay=0.0)
    res = sweep(args.scenario, args.samples, seed=args.seed, workers=args.workers, scheduler=args.scheduler,
                chunk=args.chunk, progress=lambda done, total: bar(done))
    bar.close()
    out = Path(args.out)
    with staged_output(out) as tmp:
        res.write(tmp)
    s = res.summary()
    print(f"{s['scenario']}: {s['samples']} runs ({s['failed']} failed) on {s['scheduler']} in {s['wall_time_s']:.2f} s "
          f"({s['robot_seconds_per_wall_second']:.0f} robot-s per s)")
    for key in ("rms_e1", "rms_e2", "rms_e3", "final_e1", "final_e2"):
        if key in s["metrics"]:
            v = s["metrics"][key]
            print(f"  {key:<9} median {v['median']:+.4f}  5-95 % [{v['p05']:+.4f}, {v['p95']:+.4f}]")
    print(f"  written to {out}/")
    return 0
