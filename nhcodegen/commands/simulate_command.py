"""The ``nhcodegen simulate`` command: run, then write trajectory.csv, metrics.json and the figures;
``--compare`` adds the same scenario with exact and with wrong parameters, adaptation off."""

from __future__ import annotations

import json
from pathlib import Path

from nhcodegen.commands.output_files import check_output, default_output, staged_output
from nhcodegen.runtime.simulation.metrics import segment_table, true_estimates
from nhcodegen.runtime.simulation.scenario import Scenario
from nhcodegen.runtime.simulation.scenario_schema import load_scenario
from nhcodegen.runtime.simulation.simulate import DEFAULT_SAMPLE, SimulationResult, simulate

COMPARE_LABELS = ("(a) exact parameters, adaptation off", "(b) wrong parameters, adaptation off", "(c) adaptive")


def comparison_runs(sc: Scenario, **kw) -> dict[str, SimulationResult]:
    """(a) exact parameters, adaptation off; (b) the initial (wrong) estimates, adaptation off; (c) adaptive."""
    from nhcodegen.runtime.loader import load

    model = load(sc.module_name, "python")
    truth = true_estimates(model, sc.params())
    exact = sc.with_(initial={**sc.initial, **truth}, adaptation=False)
    runs = (exact, sc.with_(adaptation=False), sc.with_(adaptation=True))
    return {label: simulate(s, **kw) for label, s in zip(COMPARE_LABELS, runs, strict=True)}


def comparison_table(runs: dict[str, SimulationResult]) -> tuple[dict, str]:
    """RMS of the declared errors per declared segment, for every run; and the same as a markdown table."""
    data: dict = {}
    names: tuple[str, ...] = ()
    for label, res in runs.items():
        names = res.error_names
        data[label] = {seg: v["rms"] for seg, v in segment_table(res, res.e, names).items()}
    segs = list(dict.fromkeys(s for row in data.values() for s in row))
    head = "| run | " + " | ".join(f"RMS {', '.join(names)} on {s}" for s in segs) + " |"
    lines = [head, "|" + "---|" * (len(segs) + 1)]
    for label, row in data.items():
        cells = [", ".join(f"{row[s][k]:.4f}" for k in names) if s in row else "" for s in segs]
        lines.append(f"| {label} | " + " | ".join(cells) + " |")
    return data, "\n".join(lines) + "\n"


def _fmt(values: dict, units: dict) -> str:
    return ", ".join(f"{k} = {v:+.2e}{' ' + units[k] if units.get(k) else ''}" for k, v in values.items())


def summary(res: SimulationResult, out: Path) -> str:
    """The one-screen summary the command prints."""
    m = res.metrics
    units = dict(res.scenario.module().UNITS)
    lines = [f"{res.scenario.name}: {res.t[-1]:g} s simulated ({res.backend}, {res.method}) in {res.wall_time:.3f} s"]
    if not res.closed_loop:
        lines.append(f"  final state       {_fmt(m['final_state'], units)}")
        lines.append(f"  written to {out}/")
        return "\n".join(lines)
    if "plant" in m:  # a sampled-data run
        c = m["control"]
        lines.append(f"  sampled           {c['rate']:g} Hz, delay {c['delay']:g} s on the {m['plant']} plant; saturated "
                     + ", ".join(f"{k} {100 * v:.1f} %" for k, v in m["saturation"].items()) + " of the samples")
        if m["diverged"]:
            lines.append(f"  DIVERGED          {m['diverged']} (the run stops there)")
    if m["final"]:
        lines.append(f"  final errors      {_fmt(m['final'], units)}")
    for seg, v in m["segments"].items():
        lines.append(f"  RMS on {seg:<9}  " + ", ".join(f"{k} = {x:.4f}" if abs(x) < 1e4 else f"{k} = {x:.3e}"
                                                    for k, x in v["rms"].items()))
    lines.append(f"  V2                {m['V2']['initial']:.4g} -> {m['V2']['final']:.4g}, "
                 f"largest increase between samples {m['V2']['max_increase_between_samples']:.2e}"
                 + (f" at t = {m['V2']['max_increase_at_t']:g} s" + (
                     " (sampled, measured, late: Theorem III.1's V2 <= 0 is not claimed)" if "plant" in m else
                     " (V2 should not increase: is the reference or its derivative discontinuous there?)")
                    if m["V2"]["max_increase_between_samples"] > 1e-9 * max(1.0, abs(m["V2"]["initial"])) else ""))
    for name, p in m.get("projections", {}).items():
        verdict = "holds" if p["holds"] else "VIOLATED"
        lines.append(f"  min {name:<13} {p['min']:.4f} (guaranteed bound {p['bound']:.4f}: {verdict})")
    est = ", ".join(f"{k} {v['final']:.4g} ({v['true']:.4g})" for k, v in m["estimates"].items())
    lines.append(f"  estimates (true)  {est}")
    lines += [f"  note: {n}" for n in m.get("reference_conditions", {}).get("notes", ())]
    past = m.get("segments_past_end", ())
    if past:
        lines.append(f"  note: [metrics] segment boundaries at {', '.join(f'{b:g}' for b in past)} s lie at or past the "
                     f"run's end ({m['t_end']:g} s): those segments are left out, with their labels")
    lines.append(f"  written to {out}/")
    return "\n".join(lines)


def simulate_command(args) -> int:
    """`nhcodegen simulate`: run the scenario, write trajectory.csv, metrics.json and the figures (and
    comparison.md with --compare) into the output folder, print the summary. Returns 0, or 1 when a
    sampled-data run diverged (what it ran up to there is written, and one line on stderr says so)."""
    sc = load_scenario(args.scenario)
    out = check_output(args.out if args.out is not None else default_output(sc.name))
    kw = dict(backend=args.backend, method=args.method, t_end=args.t_end, dt=args.dt,
              sample=DEFAULT_SAMPLE if args.sample is None else args.sample, progress=True)
    control = getattr(sc, "control", None)
    if args.sample is not None and control is not None:
        import warnings

        warnings.warn(f"scenario {sc.source}: --sample {args.sample:g} is left aside: a [control] run writes one "
                      f"row per control period (1/{control.rate:g} s)", stacklevel=2)
    res = simulate(sc, **kw)
    table = ""
    with staged_output(out) as tmp:
        res.to_csv(tmp / "trajectory.csv")
        metrics = dict(res.metrics)
        if args.compare:
            if not res.closed_loop:
                from nhcodegen.errors import ScenarioError

                raise ScenarioError(f"--compare needs a controller; '{sc.module_name}' is a plant")
            runs = comparison_runs(sc, **{**kw, "progress": False})
            data, table = comparison_table(runs)
            metrics["comparison"] = data
            (tmp / "comparison.md").write_text(
                "# What adaptation buys\n\nRMS tracking errors of the same scenario:\n\n" + table)
        (tmp / "metrics.json").write_text(json.dumps(metrics, indent=2) + "\n")
        if not args.no_figures:
            res.plot(tmp)
        if getattr(args, "animate", False):
            from nhcodegen.runtime.simulation.animate import animate_run

            animate_run(res, tmp)
    print(summary(res, out))
    if args.compare:
        print("\nWhat adaptation buys (RMS errors):\n" + table)
    diverged = res.metrics.get("diverged") if "plant" in res.metrics else None
    if diverged:  # the run is kept (it shows how it blew up), but a script must not take it for a success
        import sys

        print(f"nhcodegen: error: scenario {sc.source}: {diverged}; the run stopped there, and what it ran is "
              f"written to {out}/", file=sys.stderr)
        return 1
    return 0
