"""The table of docs/plants.md: the MuJoCo plant against the model plant in open loop, by contact
setting and wheel shape.

The same torque signal (held per 1 ms) drives the paper's robot for 10 s on the model plant and on
MuJoCo with each setting; printed per setting: the difference in final position and heading, the
largest longitudinal and lateral slip at a wheel contact and the largest residual of q_dot = S(q) nu.
The cylinder rows replace the shipped model's sphere wheels by cylinders of the same radius.

Run: `python examples/mujoco_contact.py` (after `make derive`; about a minute).
"""

from __future__ import annotations

import tempfile
from pathlib import Path

import numpy as np

from nhcodegen.runtime.generated_modules import generated_dir
from nhcodegen.runtime.plants import make_plant

T, DT = 10.0, 1e-3
SETTINGS = [(0.02, 2e-4), (0.005, 2e-4), (0.002, 2e-4), (0.001, 2e-4), (0.0005, 2e-4), (0.0005, 1e-4),
            (0.0005, 5e-5), (0.002, 1e-3), (0.02, 2e-3)]


def torque(t: float) -> np.ndarray:
    return np.array([0.8 + 0.5 * np.sin(1.3 * t), 0.8 - 0.5 * np.sin(0.7 * t)])


def run(table: dict | None, base: Path):
    plant = make_plant("diffdrive", table, backend="c", base_dir=base)
    plant.reset(np.zeros(5), np.zeros(2))
    for k in range(round(T / DT)):
        plant.advance(torque(k * DT), DT)
    return plant


def main() -> None:
    with tempfile.TemporaryDirectory() as tmp:
        base = Path(tmp)
        text = (generated_dir("diffdrive") / "diffdrive.xml").read_text()
        (base / "cylinders.xml").write_text(text.replace(
            'type="sphere" size="0.15" condim="3"', 'type="cylinder" size="0.15 0.025" euler="1.5707963 0 0" condim="3"'))
        q_model = run(None, base).state()[0]
        rows = [({"kind": "mujoco", "solref": tc, "timestep": ts}, f"sphere wheels, solref {tc:g} s, timestep {ts:g} s")
                for tc, ts in SETTINGS]
        rows += [({"kind": "mujoco", "model": "cylinders.xml", "solref": tc}, f"cylinder wheels, solref {tc:g} s, "
                  "timestep 2e-4 s") for tc in (0.0005, 0.02)]
        print("| MuJoCo plant | position | heading | longitudinal slip | lateral slip | residual of q_dot = S nu |")
        print("|---|---|---|---|---|---|")
        for table, label in rows:
            plant = run(table, base)
            q, d = plant.state()[0], plant.diagnostics()
            lon = max(s["longitudinal_max"] for s in d["slip"].values())
            lat = max(s["lateral_max"] for s in d["slip"].values())
            print(f"| {label} | {np.hypot(*(q[:2] - q_model[:2])):.1e} m | {abs(q[2] - q_model[2]):.1e} rad | "
                  f"{lon:.1e} m/s | {lat:.1e} m/s | {d['no_slip_residual_max']:.1e} |")


if __name__ == "__main__":
    main()
