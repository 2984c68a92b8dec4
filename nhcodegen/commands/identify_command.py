"""`nhcodegen identify ROBOT LOG.csv [--out DIR]` and `--design-excitation`: the command around
nhcodegen.runtime.identification (the fit) and nhcodegen.runtime.simulation.excitation (the design)."""

from __future__ import annotations

import argparse
import json
import math
import sys
from pathlib import Path

from nhcodegen.commands.output_files import OutputError, not_a_file
from nhcodegen.errors import NhcodegenError
from nhcodegen.runtime.identification import identify, read_log


def _figure(path: Path, fit: dict, names) -> None:
    from nhcodegen.runtime.simulation.run_figures import pyplot, save_figure

    plt = pyplot()
    k = fit["measured"].shape[1]
    fig, axes = plt.subplots(k, 1, figsize=(8, 2.4 * k), sharex=True, squeeze=False)
    for i in range(k):
        ax = axes[i, 0]
        ax.plot(fit["t"], fit["measured"][:, i], lw=0.8, label="measured B_bar tau - Y0")
        ax.plot(fit["t"], fit["predicted"][:, i], lw=0.8, ls="--", label="predicted Y p")
        ax.set_ylabel(f"row {i + 1} ({names[i]})")
        ax.legend(loc="upper right", fontsize=8)
    axes[-1, 0].set_xlabel("t [s]")
    fig.suptitle("identification: measured against predicted torques (eq. 8)")
    save_figure(fig, path, dpi=100)


def _output_folder(out: Path) -> Path:
    """``out`` made (its files are written into it beside what it holds); OutputError when it is a file
    or cannot be made."""
    path = not_a_file(out)
    try:
        path.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise OutputError(f"--out {out}: cannot create it ({exc.strerror or exc})") from None
    return path


def identify_command(args: argparse.Namespace) -> int:
    """The CLI: load the module, read the log, fit, write identified.json and identified.png."""
    from nhcodegen.runtime.loader import load

    if args.design_excitation:
        return _excitation_command(args)
    if args.log is None:
        raise NhcodegenError("identify needs LOG.csv (or --design-excitation to propose a run)")
    if args.dt is not None:
        raise NhcodegenError("--dt goes with --design-excitation (a log's own times set the fit's steps)")
    model = load(args.robot, "python")
    names = [*model.PLANT_STATE_NAMES, *model.TAU_NAMES]
    log = read_log(Path(args.log), names)
    fit = identify(model, log, args.cutoff, args.torque)
    out = Path(args.out) if args.out else Path("results") / f"{args.robot}_identified"
    _output_folder(out)
    (out / "identified.json").write_text(json.dumps(fit["result"], indent=2, allow_nan=False) + "\n")
    if not args.no_figures:
        _figure(out / "identified.png", fit, list(model.NU_NAMES))
    for n, v in fit["result"]["p"].items():
        if v["value"] is None:
            print(f"  {n} = (not identifiable: the log does not determine it)")
        else:
            print(f"  {n} = {v['value']:.6g} " + ("(std not finite)" if v["std"] is None else f"+- {v['std']:.2g}"))
    r = fit["result"]
    cond = "inf" if r["condition_number"] is None else f"{r['condition_number']:.3g}"
    print(f"rank {r['rank']} of {len(r['p'])}, condition number {cond}, {r['samples']} samples "
          f"-> {out / 'identified.json'}")
    for w in fit["warnings"]:
        print(f"warning: {w}", file=sys.stderr)
    return 0


MAX_CANDIDATES = 200  # multi-sines --design-excitation may try (each is simulated and scored)
MAX_EXCITATION_S = 600.0  # the longest designed run, s


def _excitation_command(args: argparse.Namespace) -> int:
    """--design-excitation: write DIR/excitation.toml (see excitation.py)."""
    from nhcodegen.runtime.simulation.excitation import DT, design_excitation, to_toml

    if args.tau_max is None:
        raise NhcodegenError("--design-excitation needs --tau-max, the torque limit (largest |tau| of the run)")
    if not 1 <= args.candidates <= MAX_CANDIDATES:
        raise NhcodegenError(f"--candidates {args.candidates}: give 1 to {MAX_CANDIDATES} multi-sines to try")
    if not (math.isfinite(args.t_end) and 0 < args.t_end <= MAX_EXCITATION_S):
        raise NhcodegenError(f"--t-end {args.t_end:g}: the designed run must last more than 0 and at most "
                             f"{MAX_EXCITATION_S:g} s")
    dt = DT if args.dt is None else args.dt
    if not (math.isfinite(dt) and 0 < dt <= args.t_end / 10):
        raise NhcodegenError(f"--dt {dt:g}: the designed run's step must be more than 0 and at most a tenth of "
                             f"--t-end ({args.t_end:g} s)")
    if abs(args.t_end / dt - round(args.t_end / dt)) > 1e-9 * (args.t_end / dt):
        raise NhcodegenError(f"--dt {dt:g}: --t-end ({args.t_end:g} s) must be a whole number of steps")
    out = Path(args.out) if args.out else Path("results") / f"{args.robot}_excitation"
    not_a_file(out)  # before the candidates' runs
    scenario, scored = design_excitation(args.robot, args.tau_max, t_end=args.t_end, candidates=args.candidates,
                                         dt=dt)
    _output_folder(out)
    (out / "excitation.toml").write_text(to_toml(scenario))
    conds = ", ".join(f"{c.condition_number:.3g}" for c in scored)
    print(f"{len(scored)} candidates, condition numbers {conds}")
    print(f"{scenario['description']} -> {out / 'excitation.toml'}")
    # identify differentiates the log: samples as fine as the design's step keep that from biasing p
    run = f"{out}_run"
    print(f"next: nhcodegen simulate {out / 'excitation.toml'} --sample {dt:g} --out {run} && nhcodegen identify "
          f"{args.robot} {run}/trajectory.csv --torque sampled")
    return 0
