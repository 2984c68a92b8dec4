"""The numbers and figures of the README's section on the shipped closed-loop designs.

    .venv/bin/python examples/designs.py [OUT]      (default OUT = results/designs)

Runs every design's scenario with the generated C loop (RK4, 1 ms) through ``nhcodegen.simulate`` and
prints, from the run's metrics: p and theta, the RMS errors per declared segment, the final errors,
the largest V2 increase between samples and the final estimates beside their true values; then the
table comparing Kanayama's law with known kinematics against the paper's adaptive kinematic law on
the paper's reference. Writes OUT/tractor_trailer_path.png (the tractor and the trailer's axle) and
OUT/unicycle_figure8_path.png.
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np

import nhcodegen

DESIGNS = ("unicycle_circle", "unicycle_figure8", "kanayama_fukao2000", "diffdrive_offset", "tractor_trailer")


def _fmt(v: float) -> str:
    return f"{v:.4f}" if abs(v) >= 1e-4 or v == 0 else f"{v:.1e}"


def summary(res) -> str:
    m, model = res.metrics, nhcodegen.load(res.scenario.module_name)
    lines = [f"## {res.scenario.name}: robot {model.ROBOT_NAME}, controller {model.CONTROLLER}"]
    lines.append(f"p = ({', '.join(model.P_NAMES)}), theta = ({', '.join(model.THETA_NAMES) or 'empty'})")
    for label, seg in m["segments"].items():
        lines.append(f"RMS {label}: " + ", ".join(f"{k} {_fmt(v)}" for k, v in seg["rms"].items()))
    lines.append("final: " + ", ".join(f"{k} {v:+.2e}" for k, v in m["final"].items()))
    lines.append(f"V2 {m['V2']['initial']:.4g} -> {m['V2']['final']:.4g}, largest increase between samples "
                 f"{m['V2']['max_increase_between_samples']:.2g}")
    lines.append("estimates (true): " + ", ".join(f"{k} {v['final']:.4g} ({v['true']:.4g})"
                                                  for k, v in m["estimates"].items()))
    return "\n".join(lines)


def comparison(kan, fuk) -> str:
    rows = ["| controller | straight [0, 25) s | S-curve [25, 35) s | straight [35, 60] s | final estimates |",
            "|---|---|---|---|---|"]
    for label, res in (("Kanayama, r and b known (Fierro & Lewis)", kan), ("the paper's adaptive law (41), (46)", fuk)):
        segs = [", ".join(_fmt(v) for v in s["rms"].values()) for s in res.metrics["segments"].values()]
        est = ", ".join(f"{k.replace('_hat', '')} {v['final']:.3g}" for k, v in res.metrics["estimates"].items())
        rows.append(f"| {label} | {' | '.join(segs)} | {est} |")
    return "\n".join(rows)


def figures(runs: dict, out: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    res = runs["tractor_trailer"]
    ph = dict(zip(nhcodegen.load("tractor_trailer").PARAM_NAMES, res.params, strict=True))
    x, y, phi, phi1 = (res.state(n) for n in ("x", "y", "phi", "phi_1"))
    x1 = x - ph["h"] * np.cos(phi) - ph["L"] * np.cos(phi1)
    y1 = y - ph["h"] * np.sin(phi) - ph["L"] * np.sin(phi1)
    fig, (a, b) = plt.subplots(2, 1, figsize=(10, 6), gridspec_kw={"height_ratios": [1.3, 1]})
    a.plot(res.state("x_r"), res.state("y_r"), "k--", lw=1, label="reference robot")
    a.plot(x, y, lw=1.5, label="tractor (axle midpoint)")
    a.plot(x1, y1, lw=1.5, label="trailer (axle centre)")
    a.set_aspect("equal")
    a.set_ylim(-4.0, 1.0)
    a.set_xlabel("x [m]")
    a.set_ylabel("y [m]")
    a.legend(loc="upper right", fontsize=8)
    a.set_title("tractor_trailer: paths")
    b.plot(res.t, phi - phi1)
    b.axvspan(25, 35, color="0.9")
    b.set_xlabel("t [s]")
    b.set_ylabel("hitch angle phi - phi_1 [rad]")
    b.set_title("the trailer's own dynamics")
    fig.tight_layout()
    fig.savefig(out / "tractor_trailer_path.png", dpi=90)
    plt.close(fig)

    res = runs["unicycle_figure8"]
    fig, (a, b) = plt.subplots(1, 2, figsize=(11, 4), gridspec_kw={"width_ratios": [1, 1.4]})
    a.plot(res.state("x_r"), res.state("y_r"), "k--", lw=1, label="reference robot")
    a.plot(res.state("x"), res.state("y"), lw=1.2, label="unicycle")
    a.set_aspect("equal")
    a.legend(loc="lower right", fontsize=8)
    a.set_xlabel("x [m]")
    a.set_ylabel("y [m]")
    a.set_title("unicycle_figure8: path")
    for k, n in enumerate(res.metrics["final"]):
        b.semilogy(res.t, np.abs(res.e[:, k]) + 1e-12, lw=1, label=f"|{n}|")
    b.set_ylim(1e-6, 1)
    b.set_xlabel("t [s]")
    b.legend(fontsize=8)
    b.set_title("tracking errors")
    fig.tight_layout()
    fig.savefig(out / "unicycle_figure8_path.png", dpi=90)
    plt.close(fig)


def main(out: Path) -> None:
    out.mkdir(parents=True, exist_ok=True)
    runs = {name: nhcodegen.simulate(name, backend="c") for name in DESIGNS}
    for res in runs.values():
        print(summary(res), end="\n\n")
    print(comparison(runs["kanayama_fukao2000"], nhcodegen.simulate("fukao2000", backend="c")))
    figures(runs, out)
    print(f"\nfigures written to {out}/")


if __name__ == "__main__":
    main(Path(sys.argv[1]) if len(sys.argv) > 1 else Path("results/designs"))
