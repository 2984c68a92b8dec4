"""What sampling, delay, sensors and saturating motors do to tracking, measured (the README's
"Sampled-data control" tables and figure): for the paper's design, Kanayama's and `curved`, on the
shipped 60 s runs at 100 Hz, the largest delay, pose noise, encoder coarseness and the smallest torque
limit at which the final tracking error stays below 1 cm, with and without each remedy (delay
compensation, anti-windup, leakage), and a figure of the final error against the delay.

    .venv/bin/python examples/robustness.py                  # all three designs, the model plant (~10 min)
    .venv/bin/python examples/robustness.py --designs fukao2000 --plant mujoco --out /tmp/robust

A run "holds" when it completes and max |e_i| at its end is below TOL. Scans stop at the first value
that fails (the quantities are swept from benign to harsh).
"""

from __future__ import annotations

import argparse
import math
from pathlib import Path

import numpy as np

import nhcodegen
from nhcodegen.runtime.simulation.scenario_files import read_toml
from nhcodegen.runtime.simulation.scenario_schema import from_dict

TOL = 0.01  # m or rad: the final error a run must stay below
RATE = 100.0
DESIGNS = {"paper": "fukao2000", "Kanayama": "kanayama_fukao2000", "curved": "curved_fukao2000"}
DELAYS = (0.0, 0.01, 0.02, 0.03, 0.05)
NOISES = (1e-5, 1e-4, 1e-3)
COUNTS = (4096, 1024, 256, 64)
LIMITS = (2.0, 1.0, 0.5)


def scenario(name: str, plant: str, **tables):
    data, path = read_toml(name)
    data = {**data, "plant": {"kind": plant}, "control": {"rate": RATE}}
    for key, table in tables.items():
        data[key] = {**data.get(key, {}), **table}
    return from_dict(data, src=path.name, base=path.parent)


def leakage(name: str) -> dict:
    mod = nhcodegen.load(scenario(name, "model").module_name, "python")
    sigma = {n: (0.1 if n in mod.A_NAMES else 1.0) for n in mod.ESTIMATE_NAMES}
    return {"leakage": sigma}


def final_error(name: str, plant: str, **tables) -> float:
    """max_i |e_i| at the end of the run (inf when it diverged)."""
    res = nhcodegen.simulate(scenario(name, plant, **tables), backend="c")
    if res.metrics.get("diverged"):
        return math.inf
    return float(max(abs(v) for v in res.metrics["final"].values()))


def largest(values, err) -> tuple[str, list[float]]:
    """The last value of the scan that holds (scanned in order), and every error measured."""
    best, errs = "none", []
    for v in values:
        e = err(v)
        print(f"  {v:g}: final max |e| = {e:.3g}", flush=True)
        errs.append(e)
        if not e < TOL:
            break
        best = f"{v:g}"
    return best, errs


def study(name: str, plant: str) -> tuple[dict, dict]:
    leak = leakage(name)
    row: dict[str, str] = {}
    curves: dict[str, list[float]] = {}
    for label, extra in (("plain", {}), ("compensated", {"compensate": True})):
        best, errs = largest(DELAYS, lambda d, x=extra: final_error(
            name, plant, control={"delay": d, **(x if d > 0 else {})}))
        row[f"delay [s], {label}"] = best
        print(f"{name}: delay [s], {label}: {best}", flush=True)
        curves[label] = errs
    best, errs = largest(DELAYS, lambda d: final_error(name, plant, control={"delay": d, **({"compensate": True} if d else {})},
                                                        adaptation=leak))
    row["delay [s], compensated + leakage"] = best
    curves["compensated + leakage"] = errs
    for label, extra in (("plain", {}), ("leakage", {"adaptation": leak, "control": {"q_dot_filter": 0.05}})):
        row[f"pose noise std [m, rad], {label}"] = largest(NOISES, lambda s, x=extra: final_error(
            name, plant, sensors={"noise": {"x": s, "y": s, "phi": s}}, **x))[0]
    for label, extra in (("plain", {}), ("leakage", {"adaptation": leak})):
        row[f"encoder counts, {label}"] = largest(COUNTS, lambda c, x=extra: final_error(
            name, plant, sensors={"encoder_counts": c}, **x))[0]
    for label, extra in (("plain", {}), ("anti-windup", {"anti_windup": True})):
        row[f"torque limit [N m], {label}"] = largest(LIMITS, lambda lim, x=extra: final_error(
            name, plant, control={"torque_limit": lim, **x}))[0]
    return row, curves


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--designs", default=",".join(DESIGNS.values()), help="shipped scenarios, comma-separated")
    ap.add_argument("--plant", default="model", choices=("model", "mujoco"))
    ap.add_argument("--out", default=".", help="folder of the figure error_vs_delay.png")
    args = ap.parse_args(argv)
    names = [n for n in args.designs.split(",") if n]
    rows, curves = {}, {}
    for n in names:
        rows[n], curves[n] = study(n, args.plant)
    keys = list(next(iter(rows.values())))
    print(f"| {args.plant} plant, {RATE:g} Hz, final error < {TOL:g} | " + " | ".join(names) + " |")
    print("|---|" + "---|" * len(names))
    for k in keys:
        print(f"| {k} | " + " | ".join(rows[n][k] for n in names) + " |")
    from nhcodegen.runtime.simulation.run_figures import pyplot, save_figure

    plt = pyplot()
    fig, ax = plt.subplots(figsize=(7.4, 4.2))
    for i, n in enumerate(names):
        for j, (label, errs) in enumerate(curves[n].items()):
            e = np.array(errs, dtype=float)
            ax.semilogy(DELAYS[: e.size], np.where(np.isfinite(e), e, np.nan), marker="ox^"[j], color=f"C{i}",
                        ls=("-", "--", ":")[j], label=f"{n}, {label}")
    ax.axhline(TOL, color="0.3", lw=1, ls="--")
    ax.set(xlabel="delay [s]", ylabel="final max |e| (missing: diverged)")
    ax.set_title(f"final tracking error against the delay ({args.plant} plant, {RATE:g} Hz)", fontsize="medium")
    ax.legend(fontsize="x-small", loc="upper left", bbox_to_anchor=(1.01, 1.0), frameon=False)
    ax.grid(alpha=0.3, which="both")
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    print(f"figure: {save_figure(fig, out / 'error_vs_delay.png')}")


if __name__ == "__main__":
    main()
