"""The ``nhcodegen sweep`` command: many draws of the true robot, a table and a summary."""

from __future__ import annotations

from pathlib import Path

from nhcodegen.runtime.commands.output import check_output, staged_output
from nhcodegen.runtime.progress import Progress


def sweep_command(args) -> int:
    from nhcodegen.runtime.simulation.scenario import load_scenario
    from nhcodegen.runtime.simulation.sweep import sweep

    sc = load_scenario(args.scenario)
    out = check_output(args.out if args.out is not None else Path("results") / f"{sc.name}_sweep")
    bar = Progress(max(1, args.samples), enabled=True, label="sweeping", delay=0.0)
    res = sweep(sc, args.samples, seed=args.seed, workers=args.workers, scheduler=args.scheduler,
                chunk=args.chunk, progress=lambda done, total: bar(done))
    bar.close()
    with staged_output(out) as tmp:
        res.write(tmp)
    s = res.summary()
    print(f"{s['scenario']}: {s['samples']} runs ({s['failed']} failed) on {s['scheduler']} in {s['wall_time_s']:.2f} s "
          f"({s['robot_seconds_per_wall_second']:.0f} robot-s per s)")
    for key in res.reported_keys():
        if key in s["metrics"]:
            v = s["metrics"][key]
            print(f"  {key:<12} median {v['median']:+.4f}  5-95 % [{v['p05']:+.4f}, {v['p95']:+.4f}]")
    print(f"  written to {out}/")
    return 0
