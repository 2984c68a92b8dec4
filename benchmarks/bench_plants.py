"""Section 7 of `make bench`: the plants (nhcodegen/runtime/plants) under a sampled-data controller.

The paper's 60 s run (fukao2000) with the controller at 1 kHz: each period the controller reads the
plant's true (q, nu), computes tau (eq. 52) and advances its own states by Euler (AdaptiveController),
and the plant runs 1 ms with tau held. The same loop drives the model plant (RK4 on plant_rhs, 1 ms
steps; C backend: one <prefix>_plant_advance call per period) and the MuJoCo plant (its default
settings: timestep 2e-4 s, contact time constant 5e-4 s; one mj_step call of 5 steps per period).
Target: MuJoCo at most 3x the model plant's time (issue 19). The final tracking errors of both runs
are printed beside the times (they should agree to about 1e-4 m).

Run alone: `python benchmarks/bench_plants.py [--repeats N] [--backend c|python]`.
"""

from __future__ import annotations

import argparse
import statistics
import time
from pathlib import Path

import numpy as np

from nhcodegen.runtime.loader import load
from nhcodegen.runtime.plants import make_plant
from nhcodegen.runtime.simulation.controller_object import AdaptiveController
from nhcodegen.runtime.simulation.scenario_schema import load_scenario

RATE = 1000.0  # Hz


def closed_loop(table: dict | None, backend: str, t_end: float = 60.0):
    """Wall time, final errors (ERROR_NAMES), the plant's diagnostics and the torques of the sampled-data run."""
    sc = load_scenario("fukao2000")
    m = load(sc.module_name, backend)
    x0 = dict(zip(m.STATE_NAMES, sc.x0(), strict=True))
    physical = np.array([sc.robot_params[n] for n in m.PHYSICAL_NAMES])
    design = sc.design()
    groups = m.STATE_GROUPS
    ctl = AdaptiveController(sc.module_name, design, [x0[n] for n in groups["q_r"]],
                             {n: x0[n] for n in m.ESTIMATE_NAMES}, backend=backend)
    plant = make_plant(sc.module_name, table, backend=backend, base_dir=Path("."), physical=physical)
    plant.reset(np.array([x0[n] for n in m.Q_NAMES]), np.array([x0[n] for n in m.NU_NAMES]))
    dt = 1.0 / RATE
    d_vec = np.array([design[n] for n in m.DESIGN_NAMES])
    taus = []
    t0 = time.perf_counter()
    for k in range(round(t_end * RATE)):
        ref = sc.reference(k * dt)
        u_r, u_r_dot = ref[: len(ref) // 2], ref[len(ref) // 2:]
        q, nu = plant.state()
        q_dot = m.S(q, physical) @ nu
        tau = ctl.torque(q, q_dot, u_r, u_r_dot)
        ctl.step(dt, q, q_dot, u_r, u_r_dot)
        plant.advance(tau, dt)
        taus.append(tau)
    wall = time.perf_counter() - t0
    q, _ = plant.state()
    return wall, np.asarray(m.errors(q, ctl.q_r, d_vec)), plant.diagnostics(), np.array(taus)


def open_loop(table: dict | None, backend: str, taus: np.ndarray) -> float:
    """Wall time of the plant alone: reset, then one advance() per recorded torque (1 ms each)."""
    sc = load_scenario("fukao2000")
    m = load(sc.module_name, backend)
    x0 = dict(zip(m.STATE_NAMES, sc.x0(), strict=True))
    plant = make_plant(sc.module_name, table, backend=backend, base_dir=Path("."))
    plant.reset(np.array([x0[n] for n in m.Q_NAMES]), np.array([x0[n] for n in m.NU_NAMES]))
    dt = 1.0 / RATE
    t0 = time.perf_counter()
    for tau in taus:
        plant.advance(tau, dt)
        plant.state()
    return time.perf_counter() - t0


def bench_plants(row, repeats: int, backend: str = "c") -> None:
    """Rows 'plants': the closed loop on the model plant, then on MuJoCo (ratio, target <= 3x); then the
    plants alone under the model run's recorded torques (the physics' own cost, no controller)."""
    runs: dict[str, list] = {"model": [], "mujoco": []}
    alone: dict[str, list] = {"model": [], "mujoco": []}
    tables = (("model", None), ("mujoco", {"kind": "mujoco"}))
    for _ in range(repeats):  # interleaved: the machine's load hits both alike
        for kind, table in tables:
            runs[kind].append(closed_loop(table, backend))
    taus = runs["model"][0][3]
    for _ in range(repeats):
        for kind, table in tables:
            alone[kind].append(open_loop(table, backend, taus))
    what = f"fukao2000 60 s, controller at 1 kHz ({backend} backend, Euler), "
    e_m = runs["model"][0][1]
    row("plants", what + "model plant (RK4 1 ms)", [r[0] for r in runs["model"]],
        note="final e = " + ", ".join(f"{v:.2e}" for v in e_m))
    e_j = runs["mujoco"][0][1]
    slip = max(s["lateral_max"] for s in runs["mujoco"][0][2]["slip"].values())
    row("plants", what + "MuJoCo plant (2e-4 s, solref 5e-4 s)", [r[0] for r in runs["mujoco"]],
        baseline=what + "model plant (RK4 1 ms)", target=3.0,
        note="final e = " + ", ".join(f"{v:.2e}" for v in e_j) + f"; largest lateral slip {slip:.1e} m/s")
    base = f"the plant alone, 60 000 advance() of 1 ms ({backend} backend), "
    row("plants", base + "model plant", alone["model"])
    row("plants", base + "MuJoCo plant", alone["mujoco"], baseline=base + "model plant",
        note="the physics' own cost beside RK4 on plant_rhs (no target)")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--backend", default="c", choices=("c", "python"))
    args = ap.parse_args()
    rows: list[dict] = []

    def row(section, what, times, baseline=None, note="", target=None, unit="s"):
        med = statistics.median(times)
        ratio = med / next(r["median"] for r in rows if r["what"] == baseline) if baseline else None
        rows.append({"what": what, "median": med})
        verdict = f"; target <= {target:g}x: {'met' if ratio <= target else 'NOT met'}" if ratio and target else ""
        print(f"{what}: median {med:.2f} s of {len(times)} (min {min(times):.2f}, max {max(times):.2f})"
              + (f", ratio {ratio:.2f}{verdict}" if ratio else "") + f"; {note}")

    bench_plants(row, args.repeats, args.backend)


if __name__ == "__main__":
    main()
