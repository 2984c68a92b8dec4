"""The ``nhcodegen sweep`` command: many draws of the true robot, a table and a summary.

While the sweep runs, its rows appear in ``<out>.partial/sweep.csv`` (a sibling of ``--out``), one
chunk at a time as chunks finish. When every run is done the final table (in run order) and
summary.json are written there and that folder replaces ``--out`` whole, so a good ``--out`` is never
touched by a sweep that fails or is killed. A killed sweep leaves ``<out>.partial``; the same command
with ``--resume`` completes it without recomputing the finished chunks.
"""

from __future__ import annotations

import shutil
from pathlib import Path

from nhcodegen.commands.output_files import OutputError, check_output, default_output, install
from nhcodegen.runtime.progress import Progress

PARTIAL_SUFFIX = ".partial"


def partial_folder(out: Path) -> Path:
    """Where a sweep into ``out`` writes while it runs."""
    return out.with_name(out.name + PARTIAL_SUFFIX)


def sweep_command(args) -> int:
    """`nhcodegen sweep`: draw the true parameters, run them, write sweep.csv and summary.json, print the
    summary. Returns 0."""
    from nhcodegen.runtime.simulation.scenario_schema import load_scenario
    from nhcodegen.runtime.simulation.sweep import SweepResult, check_options, prepare, sweep
    from nhcodegen.runtime.simulation.sweep_store import LOCK, MANIFEST, TABLE, mismatch, read_manifest

    check_options(samples=args.samples, seed=args.seed, workers=args.workers, scheduler=args.scheduler,
                  chunk=args.chunk, connect_timeout=args.connect_timeout)
    sc = load_scenario(args.scenario)
    _, _, _, identity = prepare(sc, args.samples, args.seed, args.chunk)  # a plant, bad draws: one line now
    out = check_output(args.out if args.out is not None else default_output(sc.name, "_sweep"))
    partial = partial_folder(out)
    if partial.is_symlink():
        raise OutputError(f"{partial} is a symbolic link; a sweep's progress folder is never followed: remove the link")
    if partial.exists():
        if not partial.is_dir() or (any(f.name != LOCK for f in partial.iterdir()) and not (partial / MANIFEST).exists()):
            raise OutputError(f"{partial} exists and is not a sweep's progress folder; move it away")
        stored = read_manifest(partial)
        have = _rows_on_disk(partial / TABLE)
        if stored is not None and have and not args.resume:
            raise OutputError(f"an interrupted sweep is in {partial} ({have} of {stored.get('samples')} runs on disk); "
                              "add --resume to complete it, or remove that folder to start again")
    elif args.resume:
        done = read_manifest(out) if (out / MANIFEST).exists() else None
        if done is not None and done.get("complete") and mismatch(done, identity) is None:
            print(f"{sc.name}: the sweep in {out} is already complete; nothing to resume")
            return 0
        print(f"{sc.name}: no interrupted sweep in {partial}; starting it")
    print(f"  results appear in {partial / TABLE} as chunks finish")
    created = not partial.exists()
    bar = Progress(max(1, args.samples), enabled=True, label="sweeping", delay=0.0)
    try:
        res: SweepResult = sweep(sc, args.samples, seed=args.seed, workers=args.workers, scheduler=args.scheduler,
                                 chunk=args.chunk, progress=lambda done, total: bar(done), store=partial,
                                 resume=True, connect_timeout=args.connect_timeout)
    except BaseException:
        if created and _rows_on_disk(partial / TABLE) == 0:  # nothing finished: leave no progress folder behind
            shutil.rmtree(partial, ignore_errors=True)
        raise
    finally:
        bar.close()
    res.write(partial)
    install(partial, out)
    s = res.summary()
    resumed = f", {s['resumed']} read back from an interrupted run" if s["resumed"] else ""
    print(f"{s['scenario']}: {s['samples']} runs ({s['failed']} failed{resumed}) on {s['scheduler']} in "
          f"{s['wall_time_s']:.2f} s ({s['robot_seconds_per_wall_second']:.0f} robot-s per s)")
    for key in res.reported_keys():
        if key in s["metrics"]:
            v = s["metrics"][key]
            print(f"  {key:<12} median {v['median']:+.4f}  5-95 % [{v['p05']:+.4f}, {v['p95']:+.4f}]")
    for note in s.get("reference_conditions", {}).get("notes", ()):
        print(f"  note: {note}")
    print(f"  written to {out}/")
    return 0


def _rows_on_disk(table: Path) -> int:
    try:
        with table.open() as fh:
            return max(0, sum(1 for _ in fh) - 1)
    except OSError:
        return 0
