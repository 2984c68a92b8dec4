"""The Whipple bicycle's lean-steer eigenvalues against forward speed, beside the benchmark's.

nhcodegen derives the bicycle (derive/bicycle.py) from its energies and constraints; here its plant is
linearized about the upright straight run at each speed v, in minimal coordinates (lean, steer and
their rates; nhcodegen.runtime.linearization), and the eigenvalues are printed and plotted beside
those of the linearized equations published by Meijaard, Papadopoulos, Ruina & Schwab (2007),
M q_ddot + v C1 q_dot + (g K0 + v^2 K2) q = 0 with the paper's M, C1, K0, K2 (their Table 2).

    .venv/bin/python examples/bicycle_eigenvalues.py [FOLDER]   # the figure goes to FOLDER (default results/)
"""

from __future__ import annotations

import sys
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np
from scipy.optimize import brentq

from nhcodegen.runtime.linearization import steady_linearization

M = np.array([[80.81722, 2.31941332208709], [2.31941332208709, 0.29784188199686]])
C1 = np.array([[0.0, 33.86641391492494], [-0.85035641456978, 1.68540397397560]])
K0 = np.array([[-80.95, -2.59951685249872], [-2.59951685249872, -0.80329488458618]])
K2 = np.array([[0.0, 76.59734589573222], [0.0, 2.65431523794604]])
G, R_R = 9.81, 0.3


def paper(v: float) -> np.ndarray:
    A = np.block([[np.zeros((2, 2)), np.eye(2)], [-np.linalg.solve(M, G * K0 + v * v * K2), -np.linalg.solve(M, v * C1)]])
    ev = np.linalg.eigvals(A)
    return ev[np.lexsort((ev.imag, ev.real))]


def derived(v: float) -> np.ndarray:
    x0 = np.zeros(11)
    x0[10] = -v / R_R  # the rear wheel's rate of an upright straight run at speed v
    return steady_linearization("bicycle", x0).eigenvalues


def main(folder: Path) -> None:
    speeds = np.linspace(0.0, 10.0, 201)
    ours = np.array([derived(v) for v in speeds])
    theirs = np.array([paper(v) for v in speeds])
    print("v [m/s] | nhcodegen (bicycle) | Meijaard et al. (2007)")
    for v in (0.0, 2.0, 4.0, 5.0, 6.0, 8.0, 10.0):
        a, b = derived(v), paper(v)
        print(f"{v:5.1f} | " + ", ".join(f"{e:.4f}" for e in a) + " | " + ", ".join(f"{e:.4f}" for e in b))
    print(f"largest difference over v = 0 ... 10 m/s: {np.abs(ours - theirs).max():.1e}")

    def weave(v, eig):
        return max(e.real for e in eig(v) if abs(e.imag) > 1e-6)

    def capsize(v, eig):
        return max(e.real for e in eig(v) if abs(e.imag) <= 1e-9)

    for name, f, lo, hi in (("weave", weave, 4.0, 4.6), ("capsize", capsize, 5.5, 6.5)):
        print(f"{name} speed: {brentq(f, lo, hi, args=(derived,), xtol=1e-13):.9f} m/s "
              f"(the paper's matrices: {brentq(f, lo, hi, args=(paper,), xtol=1e-13):.9f} m/s)")
    fig, ax = plt.subplots(figsize=(7, 4.5))
    ax.plot(speeds, theirs.real, color="0.75", linewidth=4, label="Meijaard et al. (2007), real part")
    ax.plot(speeds, np.abs(theirs.imag), color="0.85", linewidth=4, linestyle=":", label="... imaginary part")
    ax.plot(speeds, ours.real, "k.", markersize=2, label="nhcodegen bicycle, real part")
    ax.plot(speeds, np.abs(ours.imag), "b.", markersize=2, label="... |imaginary part|")
    ax.set_ylim(-10, 10)
    ax.set_xlabel("forward speed v [m/s]")
    ax.set_ylabel("eigenvalue [1/s]")
    ax.axhline(0.0, color="k", linewidth=0.5)
    handles, labels = ax.get_legend_handles_labels()
    keep = {lab: h for h, lab in zip(handles, labels, strict=True)}
    ax.legend(keep.values(), keep.keys(), fontsize=8, loc="lower left")
    folder.mkdir(parents=True, exist_ok=True)
    fig.savefig(folder / "bicycle_eigenvalues.png", dpi=120, bbox_inches="tight")
    print(f"figure: {folder / 'bicycle_eigenvalues.png'}")


if __name__ == "__main__":
    main(Path(sys.argv[1]) if len(sys.argv) > 1 else Path("results"))
