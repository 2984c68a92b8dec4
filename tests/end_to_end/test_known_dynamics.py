"""Known dynamics as feedforward (issue 20): M_bar nu_dot + V_bar nu + G_bar = Y p + Y0.

A cart whose body is known and whose load is not derives Y0 (the body) and adapts only the load; a cart
with nothing unknown derives a computed-torque controller (Theorem III.1 with p empty, no update law).
Both are written fresh into a temporary folder, derived and simulated on both backends from the
command line, as a user would (without figures: what is checked is in metrics.json and trajectory.csv,
and the figures of a run are test_generic_runtime.py's)."""

import json
import os
import subprocess
import sys
import textwrap

import numpy as np
import pytest
import sympy as sp

CART = '''
"""A cart: position (px, py), heading hd; {what}."""
import sympy as sp
from nhcodegen.model import Coordinates, KinematicController, Robot

q = Coordinates("px py hd")
px, py, hd = q.q
px_dot, py_dot, hd_dot = q.dq
M, J, m, j = sp.symbols("M J m j")
c, s = sp.cos(hd), sp.sin(hd)
S = sp.Matrix([[c, 0], [s, 0], [0, 1]])
robot = Robot(name="{name}", q=q, pose=(px, py, hd), A=sp.Matrix([[s, -c, 0]]),
              T=(M + m) / 2 * (px_dot**2 + py_dot**2) + (J + j) / 2 * hd_dot**2, B=S,
              parameters={{M: 4.0, J: 0.5, m: 1.5, j: 0.2}}, unknown={unknown}, S=S, nu_names=("speed", "turn"),
              input_names=("push", "twist"))

pxr, pyr, hdr, vref, wref = sp.symbols("pxr pyr hdr vref wref")
kx, ky, kh, k_d, gamma, lambda_ = sp.symbols("kx ky kh k_d gamma lambda_")
err = sp.Matrix([[c, s, 0], [-s, c, 0], [0, 0, 1]]) * sp.Matrix([pxr - px, pyr - py, hdr - hd])
lon, lat, ang = err
controller = KinematicController(
    name="mine", pose=(pxr, pyr, hdr), q_r=(pxr, pyr, hdr), u_r=(vref, wref),
    q_r_dot=sp.Matrix([vref * sp.cos(hdr), vref * sp.sin(hdr), wref]), a_hat=(), a=(),
    nu_c=sp.Matrix([vref * sp.cos(ang) + kx * lon, wref + vref * ky * lat + kh * sp.sin(ang)]),
    T=sp.zeros(0, 1), V1=(lon**2 + lat**2) / 2 + (1 - sp.cos(ang)) / ky,
    gains={{kx: 2.0, ky: 6.0, kh: 3.0, k_d: 4.0, gamma: 1.0, lambda_: 1.0}},
    outputs={{"tracking": (("lon", "lat", "ang"), err)}})
'''

SCENARIO = '''
name = "{name}_wave"
robot = "{name}"
t_end = 12.0
dt = 0.002

[robot_params]
M = 4.0
J = 0.5
m = 1.5
j = 0.2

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
{estimates}

[reference]
kind = "expression"
vref = "piecewise(t < 2, 0.25 * t, 0.5)"
wref = "0.3 * sin(2 * pi * t / 12)"
'''

ROBOTS = {
    "knownbody": ("its body (M, J) is known, its load (m, j) is not", "[m, j]", "p1_hat = 0.5\np2_hat = 0.05"),
    "knowncart": ("everything is known", "[]", ""),
}


@pytest.fixture(scope="module")
def carts(tmp_path_factory):
    root = tmp_path_factory.mktemp("known")
    (root / "derive").mkdir()
    for name, (what, unknown, estimates) in ROBOTS.items():
        (root / "derive" / f"{name}.py").write_text(textwrap.dedent(CART.format(name=name, what=what, unknown=unknown)))
        (root / f"{name}.toml").write_text(SCENARIO.format(name=name, estimates=estimates))
    env = {**os.environ, "NHCODEGEN_GENERATED": str(root / "gen")}

    def run(*a):
        return subprocess.run([sys.executable, "-m", "nhcodegen.cli", *a], capture_output=True, text=True, cwd=root,
                              env=env)

    proc = run("derive", "--derive-dir", "derive", "--out", "gen")
    assert proc.returncode == 0, proc.stderr
    return root, run


def test_known_body_is_feedforward_and_the_load_is_adapted(carts):
    root, _ = carts
    d = json.loads((root / "gen" / "knownbody" / "derivation.json").read_text())
    assert d["p"] == {"p1": "m", "p2": "j"} and d["rank"] == 2
    assert d["Y0"] == [["M*speed_dot"], ["J*turn_dot"]]
    # eq. (13): the known body enters the torque law exactly, no estimate of it
    tau = sp.Matrix([sp.sympify(e) for e in d["controller"]["B_bar_tau"][0]] + [sp.sympify(d["controller"]["B_bar_tau"][1][0])])
    M, J = sp.symbols("M J")
    assert tau[0].coeff(M) == sp.Symbol("speed_c_dot") and tau[1].coeff(J) == sp.Symbol("turn_c_dot")
    assert "Known dynamics, feedforward" in (root / "gen" / "knownbody" / "derivation.md").read_text()


def test_fully_known_robot_derives_computed_torque(carts):
    root, _ = carts
    d = json.loads((root / "gen" / "knowncart" / "derivation.json").read_text())
    assert d["p"] == {} and d["rank"] == 0 and d["controller"]["p_hat_dot"] == []
    assert d["Y0"] == [["M*speed_dot + m*speed_dot"], ["J*turn_dot + j*turn_dot"]]


@pytest.mark.parametrize("name", list(ROBOTS))
@pytest.mark.parametrize("backend", ["python", "c"])
def test_tracks_on_both_backends(carts, name, backend):
    root, run = carts
    proc = run("simulate", f"{name}.toml", "--backend", backend, "--no-figures", "--out", f"r_{name}_{backend}")
    assert proc.returncode == 0, proc.stderr
    m = json.loads((root / f"r_{name}_{backend}" / "metrics.json").read_text())
    assert abs(m["final"]["lat"]) < 0.05 * 0.3 and abs(m["final"]["lon"]) < 0.05
    assert m["V2"]["max_increase_between_samples"] <= 1e-9 * m["V2"]["initial"]


@pytest.mark.parametrize("name", list(ROBOTS))
def test_backends_agree(carts, name):
    root, run = carts
    for backend in ("python", "c"):
        if not (root / f"r_{name}_{backend}").exists():
            assert run("simulate", f"{name}.toml", "--backend", backend, "--no-figures",
                       "--out", f"r_{name}_{backend}").returncode == 0
    a = np.genfromtxt(root / f"r_{name}_python" / "trajectory.csv", delimiter=",", skip_header=1)
    b = np.genfromtxt(root / f"r_{name}_c" / "trajectory.csv", delimiter=",", skip_header=1)
    np.testing.assert_allclose(a, b, rtol=0, atol=1e-8)
