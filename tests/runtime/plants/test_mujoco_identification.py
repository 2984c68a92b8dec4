"""`nhcodegen identify` (issue 20) on a log of the MuJoCo plant, a plant the regressor was not derived
from: 40 s of multi-sine torques held per 4 ms sample, the chassis on MuJoCo's contact. The recovered
p is compared with p_true of the model file's parameters (eq. 8, Section IV's values, which
derive/diffdrive.xml encodes): within 2 % per entry from the exact log, within 5 % when the wheel
angles are 4096-count encoder readings and the wheel rates their backward differences (what a
robot's encoders give), with the documented zero-phase low-pass (``--cutoff``)."""

from __future__ import annotations

import csv
import json
from pathlib import Path

import numpy as np
import pytest

from nhcodegen.cli import main
from nhcodegen.runtime.loader import load
from nhcodegen.runtime.plants import make_plant

DT, T_END, COUNTS = 0.004, 40.0, 4096


def multisine(t: float) -> np.ndarray:
    """Three sines per wheel (0.13-2.3 Hz), at most 0.57 N m: drives, turns both ways, accelerates."""
    w = 2 * np.pi
    return 0.3 * np.array([np.sin(w * 0.13 * t) + 0.6 * np.sin(w * 0.71 * t + 1) + 0.3 * np.sin(w * 1.9 * t),
                           np.sin(w * 0.17 * t + 2) + 0.6 * np.sin(w * 0.53 * t) + 0.3 * np.sin(w * 2.3 * t + .5)])


@pytest.fixture(scope="module")
def mujoco_log():
    """The true (q, nu) of the MuJoCo plant at each sample and the torque held from it to the next."""
    m = load("diffdrive", "python")
    plant = make_plant("diffdrive", {"kind": "mujoco"}, backend="python", base_dir=Path("."))
    plant.reset(np.zeros(len(m.Q_NAMES)), np.zeros(len(m.NU_NAMES)))
    n = round(T_END / DT)
    t = np.arange(n + 1) * DT
    U = np.array([multisine(tk) for tk in t])
    Q, N = [], []
    for k in range(n + 1):
        q, nu = plant.state()
        Q.append(q)
        N.append(nu)
        if k < n:
            plant.advance(U[k], DT)
    Q, N = np.array(Q), np.array(N)
    log = {"t": t, **{s: Q[:, i] for i, s in enumerate(m.Q_NAMES)}, **{s: N[:, i] for i, s in enumerate(m.NU_NAMES)},
           **{s: U[:, i] for i, s in enumerate(m.TAU_NAMES)}}
    phys = np.array([m.PHYSICAL_DEFAULTS[n] for n in m.PHYSICAL_NAMES])
    return m, log, np.asarray(m.p_true(phys), float).ravel(), plant.diagnostics()


def _identify(tmp_path: Path, log: dict, *extra: str) -> np.ndarray:
    """`nhcodegen identify diffdrive LOG.csv` on ``log``: the identified p, in P_NAMES order."""
    tmp_path.mkdir(parents=True, exist_ok=True)
    path = tmp_path / "log.csv"
    with path.open("w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(list(log))
        for row in zip(*log.values(), strict=True):
            w.writerow([repr(float(v)) for v in row])
    out = tmp_path / "id"
    assert main(["identify", "diffdrive", str(path), "--out", str(out), *extra]) == 0
    d = json.loads((out / "identified.json").read_text())
    return np.array([v["value"] for v in d["p"].values()])


def test_identify_recovers_p_from_a_mujoco_log_within_2_percent(mujoco_log, tmp_path, capsys):
    m, log, p_true, diag = mujoco_log
    assert diag["plant"] == "mujoco" and diag["no_slip_residual_max"] < 1e-3  # the wheels rolled
    err = np.abs(_identify(tmp_path, log) / p_true - 1)
    assert np.all(err < 0.02), dict(zip(m.P_NAMES, err, strict=True))
    assert "warning" not in capsys.readouterr().err  # another engine's log: q and nu agree, the fit explains it


def test_identify_from_mujoco_encoder_readings_within_5_percent(mujoco_log, tmp_path, capsys):
    """Wheel angles floored to 4096 counts per revolution, wheel rates their backward differences."""
    m, log, p_true, _ = mujoco_log
    count = 2 * np.pi / COUNTS
    enc = dict(log)
    for th, nu in zip(("theta_r", "theta_l"), m.NU_NAMES, strict=True):
        enc[th] = np.floor(log[th] / count) * count
        enc[nu] = np.r_[0.0, np.diff(enc[th]) / DT]
    assert np.max(np.abs(enc["nu1"] - log["nu1"])) > 0.1  # the differences are coarse: 1 count in 4 ms = 0.38 rad/s
    err = np.abs(_identify(tmp_path, enc, "--cutoff", "2") / p_true - 1)
    assert np.all(err < 0.05), dict(zip(m.P_NAMES, err, strict=True))
    assert "warning" not in capsys.readouterr().err
    raw = np.abs(_identify(tmp_path / "raw", enc) / p_true - 1)  # without the filter the differences dominate
    assert np.max(raw) > 0.5
    said = capsys.readouterr().err  # and the fit says it is not to be trusted
    assert "unexplained" in said, said  # (p3 = -0.02 +- 0.013: within noise of 0, so no sign warning)
