"""The ``nhcodegen plan`` command (and ``simulate`` of a planning scenario: plan, then track)."""

from __future__ import annotations

import json

from nhcodegen.commands.output_files import check_output, default_output, staged_output, write_path


def _label_file(label: str) -> str:
    return "path_" + label.replace(" ", "_").replace("=", "") + ".csv"


def plan_command(args) -> int:
    """`nhcodegen plan`: plan with every potential of the scenario; write the paths, outcome.json and
    field.png, print one line per run. Returns 0."""
    from nhcodegen.runtime.planner.plan_figures import plot_plans
    from nhcodegen.runtime.planner.plan_scenario import load_plan_scenario, run_plans

    sc = load_plan_scenario(args.scenario)
    out = check_output(args.out if args.out is not None else default_output(sc.name))
    results = run_plans(sc, args.backend)
    with staged_output(out) as tmp:
        for r in results:
            write_path(r.path, tmp / _label_file(r.label))
        outcome = {"scenario": sc.name, "runs": [r.summary() for r in results]}
        (tmp / "outcome.json").write_text(json.dumps(outcome, indent=2) + "\n")
        if not args.no_figures:
            plot_plans(sc, results, tmp)
        if getattr(args, "animate", False):
            from nhcodegen.runtime.planner.plan_animation import animate_plans

            animate_plans(sc, results, tmp)
    print(f"{sc.name}: {len(results)} run(s), written to {out}/")
    print(f"  {'potential':<12} {'outcome':<15} {'final distance [m]':>19} {'force evals':>12} {'min clearance [m]':>18}")
    for r in results:
        print(f"  {r.label:<12} {r.outcome:<15} {r.final_distance:>19.4f} {r.force_evaluations:>12d} {r.min_clearance:>18.3f}")
    return 0


def plan_track_command(args) -> int:
    """`nhcodegen simulate` of a plan-then-track scenario: plan, track the planned path with the dynamic
    robot, write the paths, trajectory, metrics and figures. Returns 0."""
    from nhcodegen.runtime.planner.plan_figures import plot_plan_track, plot_plans
    from nhcodegen.runtime.planner.plan_scenario import load_plan_scenario
    from nhcodegen.runtime.planner.track import plan_and_track
    from nhcodegen.runtime.simulation.simulate import DEFAULT_SAMPLE

    sc = load_plan_scenario(args.scenario)
    out = check_output(args.out if args.out is not None else default_output(sc.name))
    pt = plan_and_track(sc, backend=args.backend, sample=DEFAULT_SAMPLE if args.sample is None else args.sample)
    with staged_output(out) as tmp:
        write_path(pt.tracked_plan.path, tmp / "planned_path.csv")
        pt.simulation.to_csv(tmp / "trajectory.csv")
        (tmp / "metrics.json").write_text(json.dumps(pt.metrics(), indent=2) + "\n")
        if not args.no_figures:
            plot_plan_track(sc, pt, tmp)
            plot_plans(sc, pt.plans, tmp)
        if getattr(args, "animate", False):
            from nhcodegen.runtime.simulation.animate import animate_run

            animate_run(pt.simulation, tmp)
    m = pt.simulation.metrics
    ctrl = pt.simulation.scenario.module()
    worst = {n: max(v["max_abs"][n] for v in m["segments"].values()) for n in m["errors"]}
    print(f"{sc.name}: planned with '{pt.tracked_plan.label}' ({pt.tracked_plan.outcome}), "
          f"{pt.reference.length:.2f} m in {pt.reference.duration:.1f} s, tracked by {ctrl.ROBOT_NAME}'s controller "
          f"'{ctrl.CONTROLLER}'")
    print(f"  final distance to the goal {pt.final_distance_to_goal:.4f} m (tolerance {pt.goal_tolerance:g} m), "
          f"max |error| " + ", ".join(f"{k} {v:.3f}" for k, v in worst.items()))
    print(f"  written to {out}/")
    return 0
