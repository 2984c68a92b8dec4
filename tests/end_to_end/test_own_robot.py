"""A user's own robot and controller, written fresh into a temporary folder (names unlike the paper's:
no x, phi, e1 or v_r anywhere), taken through derive -> simulate (both backends, figures) -> sweep from
the command line, exactly as a user outside the shipped robots would."""

import csv
import json
import os
import subprocess
import sys
import textwrap

import numpy as np
import pytest

DESCRIPTION = '''
"""A cart on the floor: position (px, py), heading hd; rolls without side slip."""
import sympy as sp
from nhcodegen.model import Coordinates, KinematicController, Robot

q = Coordinates("px py hd")
px, py, hd = q.q
px_dot, py_dot, hd_dot = q.dq
M, J = sp.symbols("M J")
c, s = sp.cos(hd), sp.sin(hd)
S = sp.Matrix([[c, 0], [s, 0], [0, 1]])
robot = Robot(name="owncart", q=q, pose=(px, py, hd), A=sp.Matrix([[s, -c, 0]]),
              T=M / 2 * (px_dot**2 + py_dot**2) + J / 2 * hd_dot**2, B=S, parameters={M: 4.0, J: 0.5},
              unknown=[M, J], S=S, nu_names=("speed", "turn"), input_names=("push", "twist"),
              units={"px": "m", "py": "m", "hd": "rad", "push": "N", "twist": "N m"})

pxr, pyr, hdr, vref, wref = sp.symbols("pxr pyr hdr vref wref")
kx, ky, kh, k_d, gamma, lambda_ = sp.symbols("kx ky kh k_d gamma lambda_")
err = sp.Matrix([[c, s, 0], [-s, c, 0], [0, 0, 1]]) * sp.Matrix([pxr - px, pyr - py, hdr - hd])
lon, lat, ang = err
controller = KinematicController(
    name="mine", pose=(pxr, pyr, hdr), q_r=(pxr, pyr, hdr), u_r=(vref, wref),
    q_r_dot=sp.Matrix([vref * sp.cos(hdr), vref * sp.sin(hdr), wref]), a_hat=(), a=(),
    nu_c=sp.Matrix([vref * sp.cos(ang) + kx * lon, wref + vref * ky * lat + kh * sp.sin(ang)]),
    T=sp.zeros(0, 1), V1=(lon**2 + lat**2) / 2 + (1 - sp.cos(ang)) / ky,
    gains={kx: 2.0, ky: 6.0, kh: 3.0, k_d: 4.0, gamma: 1.0, lambda_: 1.0},
    outputs={"tracking": (("lon", "lat", "ang"), err)}, units={"lon": "m", "lat": "m", "ang": "rad"})
'''

SCENARIO = '''
name = "own_wave"
robot = "owncart"
t_end = 12.0
dt = 0.002

[robot_params]
M = 5.0
J = 0.4

[gains]
kx = 2.0
ky = 6.0
kh = 3.0
k_d = 4.0
gamma = 1.0
lambda = 1.0

[initial]
px = 0.0
py = -0.3
hd = 0.2
speed = 0.0
turn = 0.0
pxr = 0.0
pyr = 0.0
hdr = 0.0
p1_hat = 2.0
p2_hat = 1.0

[reference]
kind = "expression"
vref = "piecewise(t < 2, 0.25 * t, 0.5)"
wref = "0.3 * sin(2 * pi * t / 12)"

[metrics]
segments = [6.0]
labels = ["first half", "second half"]
'''


@pytest.fixture(scope="module")
def own(tmp_path_factory):
    root = tmp_path_factory.mktemp("own")
    (root / "derive").mkdir()
    (root / "derive" / "owncart.py").write_text(textwrap.dedent(DESCRIPTION))
    (root / "own.toml").write_text(SCENARIO)
    env = {**os.environ, "NHCODEGEN_GENERATED": str(root / "gen")}
    run = lambda *a: subprocess.run([sys.executable, "-m", "nhcodegen.cli", *a], capture_output=True, text=True,  # noqa: E731
                                    cwd=root, env=env)
    proc = run("derive", "--derive-dir", "derive", "--out", "gen")
    assert proc.returncode == 0, proc.stderr
    return root, run


def test_derive_writes_the_users_module(own):
    root, _ = own
    files = sorted(p.name for p in (root / "gen" / "owncart").iterdir())
    assert "__init__.py" in files and "owncart.c" in files and "derivation.md" in files


@pytest.mark.parametrize("backend", ["python", "c"])
def test_simulate_with_figures_on_both_backends(own, backend):
    root, run = own
    proc = run("simulate", "own.toml", "--backend", backend, "--out", f"r_{backend}")
    assert proc.returncode == 0, proc.stderr
    out = root / f"r_{backend}"
    names = {p.name for p in out.iterdir()}
    assert {"path.png", "errors.png", "nu_tilde.png", "inputs.png", "estimates_p_hat.png", "V2.png"} <= names
    assert "estimates_a_hat.png" not in names  # this controller has no kinematic estimates
    m = json.loads((out / "metrics.json").read_text())
    assert m["errors"] == ["lon", "lat", "ang"] and m["controller"] == "mine"
    assert list(m["segments"]) == ["first half [0, 6)", "second half [6, 12]"]
    assert m["V2"]["max_increase_between_samples"] <= 1e-9 * m["V2"]["initial"]
    # the cart starts 0.3 m beside the reference and closes in on it
    assert abs(m["final"]["lat"]) < 0.05 * 0.3
    assert "lon = " in proc.stdout and "e1" not in proc.stdout
    with (out / "trajectory.csv").open() as fh:
        head = next(csv.reader(fh))
    assert head[:4] == ["t", "px", "py", "hd"] and head[-1] == "V2"


def test_backends_agree_on_the_users_robot(own):
    root, _ = own
    a = np.genfromtxt(root / "r_python" / "trajectory.csv", delimiter=",", skip_header=1)
    b = np.genfromtxt(root / "r_c" / "trajectory.csv", delimiter=",", skip_header=1)
    np.testing.assert_allclose(a, b, rtol=0, atol=1e-8)


def test_sweep_reports_the_users_errors(own):
    root, run = own
    proc = run("sweep", "own.toml", "--samples", "4", "--workers", "1", "--out", "sw")
    assert proc.returncode == 0, proc.stderr
    with (root / "sw" / "sweep.csv").open() as fh:
        rows = list(csv.DictReader(fh))
    assert len(rows) == 4 and all(r["status"] == "ok" for r in rows)
    assert {"rms_lon", "rms_lat", "rms_ang", "final_lat"} <= set(rows[0])
    assert "rms_lon" in proc.stdout
