"""The paper's adaptive kinematic design, the curved one and the scheduled one (derive/diffdrive.py)
side by side, on the paper's reference and on a circle: RMS and final errors per segment, final estimates against the true
values, and the figure of e2(t) on the circle (the README's section "Beyond Remark IV.1").

    .venv/bin/python examples/curved_vs_paper.py [FOLDER]      # the figure goes to FOLDER (default results/)
"""

from __future__ import annotations

import sys
from itertools import pairwise
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np

import nhcodegen

RUNS = {"the paper's reference": {"paper (Section IV-B)": "fukao2000", "curved": "curved_fukao2000",
                                  "scheduled": "scheduled_fukao2000"},
        "the circle": {"paper (Section IV-B)": "fukao2000_circle", "curved": "curved_circle",
                       "scheduled": "scheduled_circle"}}
SEGMENTS = {"the paper's reference": (0.0, 25.0, 35.0, 60.0), "the circle": (0.0, 30.0, 60.0)}


def table(where: str, runs: dict) -> list[str]:
    cuts = SEGMENTS[where]
    head = " | ".join(f"[{a:g}, {b:g}] s" for a, b in pairwise(cuts))
    lines = [f"On {where} — RMS (final) errors e1 [m], e2 [m], e3 [rad] per segment:", "",
             f"| design | {head} |", "|---|" + "---|" * (len(cuts) - 1)]
    for name, res in runs.items():
        cells = []
        for a, b in pairwise(cuts):
            sel = (res.t >= a) & (res.t <= b)
            rms = np.sqrt(np.mean(res.e[sel] ** 2, axis=0))
            fin = res.e[sel][-1]
            cells.append(", ".join(f"{x:.4f}" for x in rms) + " (" + ", ".join(f"{x:.1e}" for x in fin) + ")")
        lines.append(f"| {name} | " + " | ".join(cells) + " |")
    lines.append("")
    m = next(iter(runs.values())).scenario.module()
    true = dict(zip(m.A_NAMES if hasattr(m, "A_NAMES") else ("a1_hat", "a2_hat"),
                    np.ravel(m.a_true(next(iter(runs.values())).params[: len(m.PHYSICAL_NAMES)])), strict=False))
    est = "; ".join(f"{name}: " + ", ".join(f"{k} {res.state(k)[-1]:.3f}" for k in true) for name, res in runs.items())
    lines.append(f"Final estimates (true {', '.join(f'{k[:-4]} = {v:.3f}' for k, v in true.items())}): {est}.")
    v2 = "; ".join(f"{name}: largest increase of V2 between samples {np.diff(res.V2).max():.1e}" for name, res in runs.items())
    lines += ["", v2 + ".", ""]
    return lines


def main(folder: Path) -> None:
    circle = {}
    for where, names in RUNS.items():
        runs = {design: nhcodegen.simulate(name, backend="c") for design, name in names.items()}
        print("\n".join(table(where, runs)))
        if where == "the circle":
            circle = runs
    for design in ("curved", "scheduled"):
        res = circle[design]
        above = np.flatnonzero(np.abs(res.e).max(axis=1) > 1e-3)
        print(f"{design} on the circle: every |e_i| <= 1e-3 from t = {res.t[above[-1] + 1]:.2f} s on")
    folder.mkdir(parents=True, exist_ok=True)
    fig, ax = plt.subplots(figsize=(7, 3.2))
    for name, r in circle.items():
        ax.plot(r.t, r.output("e2"), label=name)
    ax.axhline(0.0, color="grey", lw=0.5)
    ax.set_xlabel("t [s]")
    ax.set_ylabel("e2 [m]")
    ax.set_title("lateral error on the circle (v_r = 0.4 m/s, w_r = 0.2 rad/s), r and b unknown")
    ax.legend()
    fig.tight_layout()
    fig.savefig(folder / "curved_circle_e2.png", dpi=110)
    print(f"figure: {folder / 'curved_circle_e2.png'}")


if __name__ == "__main__":
    main(Path(sys.argv[1]) if len(sys.argv) > 1 else Path("results"))
