"""The paper's run (Section IV, fukao2000) from its initial guesses of p against the same run started
from p identified by `nhcodegen identify` (issue 20): RMS errors per segment and the transient of nu_tilde.

The identification log is a 40 s open-loop run of the generated plant under multi-sine torques (RK4,
the torque held from each sample to the next); p_hat then starts at the identified values through
``[initial] p_from = "identified.json"``.

    .venv/bin/python examples/identified_vs_paper.py [FOLDER]      # log and identified.json go to FOLDER
"""

from __future__ import annotations

import json
import sys
import tomllib
from itertools import pairwise
from pathlib import Path

import numpy as np

import nhcodegen
from nhcodegen.runtime.identification import identify
from nhcodegen.runtime.loader import load
from nhcodegen.runtime.simulation.scenario_files import shipped_scenarios
from nhcodegen.runtime.simulation.scenario_schema import from_dict

DT, T_END = 0.004, 40.0
CUTS = (0.0, 25.0, 35.0, 60.0)


def excitation_log(m) -> dict:
    phys = np.array([m.PHYSICAL_DEFAULTS[n] for n in m.PHYSICAL_NAMES])
    t = np.arange(round(T_END / DT) + 1) * DT
    U = 0.3 * np.column_stack([np.sin(2 * np.pi * 0.13 * t) + 0.6 * np.sin(2 * np.pi * 0.71 * t + 1),
                               np.sin(2 * np.pi * 0.17 * t + 2) + 0.6 * np.sin(2 * np.pi * 0.53 * t)])
    x, X, h = np.zeros(len(m.PLANT_STATE_NAMES)), [], DT / 2

    def f(x, u):
        return np.asarray(m.plant_rhs(x, u, phys), float).ravel()

    for k in range(len(t)):
        X.append(x)
        for _ in range(2):
            k1 = f(x, U[k])
            k2 = f(x + h / 2 * k1, U[k])
            k3 = f(x + h / 2 * k2, U[k])
            x = x + h / 6 * (k1 + 2 * k2 + 2 * k3 + f(x + h * k3, U[k]))
    X = np.array(X)
    return {"t": t, **{s: X[:, i] for i, s in enumerate(m.PLANT_STATE_NAMES)},
            **{s: U[:, i] for i, s in enumerate(m.TAU_NAMES)}}


def summary(name: str, res) -> str:
    cells = []
    for a, b in pairwise(CUTS):
        sel = (res.t >= a) & (res.t <= b)
        cells.append(", ".join(f"{x:.4f}" for x in np.sqrt(np.mean(res.e[sel] ** 2, axis=0))))
    nu_t = np.column_stack([res.state(n) for n in res.scenario.module().NU_NAMES]) - \
        np.column_stack([res.output(n) for n in ("nu1_c", "nu2_c")])
    early = np.abs(nu_t[res.t <= 5.0]).max()
    return f"| {name} | " + " | ".join(cells) + f" | {early:.3g} |"


def main(folder: Path) -> list[str]:
    folder.mkdir(parents=True, exist_ok=True)
    m = load("diffdrive", "python")
    fit = identify(m, excitation_log(m))
    (folder / "identified.json").write_text(json.dumps(fit["result"], indent=2) + "\n")
    data = tomllib.loads(shipped_scenarios()["fukao2000"].read_text())
    paper = from_dict(data, "fukao2000", shipped_scenarios()["fukao2000"].parent)
    kept = {k: v for k, v in data["initial"].items() if not (k.startswith("p") and k.endswith("_hat"))}
    data["initial"] = kept | {"p_from": "identified.json"}
    ident = from_dict(data, "fukao2000 (identified p)", folder)
    lines = ["RMS errors e1 [m], e2 [m], e3 [rad] per segment, and max |nu_tilde| [rad/s] over the first 5 s:", "",
             "| p_hat(0) | " + " | ".join(f"[{a:g}, {b:g}] s" for a, b in pairwise(CUTS)) + " | max abs nu_tilde, t < 5 s |",
             "|---|" + "---|" * len(CUTS)]
    for name, sc in (("paper's guesses", paper), ("identified", ident)):
        lines.append(summary(name, nhcodegen.simulate(sc, backend="c")))
    ident_p = ", ".join(f"{k} = {v['value']:.5g}" for k, v in fit["result"]["p"].items())
    lines += ["", f"identified: {ident_p} (condition number {fit['result']['condition_number']:.3g})"]
    print("\n".join(lines))
    return lines


if __name__ == "__main__":
    main(Path(sys.argv[1]) if len(sys.argv) > 1 else Path("results") / "identified_vs_paper")
