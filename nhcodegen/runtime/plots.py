"""Figures like the paper's Figs. 3-8, plus V2(t) (matplotlib, headless)."""

from __future__ import annotations

from pathlib import Path

import numpy as np


def _plt():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def _save(fig, path: Path) -> Path:
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    fig.clf()
    return path


def _segments(ax, t_end):
    for a, b in ((25, 35),):
        if t_end > a:
            ax.axvspan(a, min(b, t_end), color="0.92", zorder=0, lw=0)


def plot_result(res, folder: Path) -> list[Path]:
    plt = _plt()
    from nhcodegen.runtime.loader import load
    from nhcodegen.runtime.metrics import true_estimates

    folder.mkdir(parents=True, exist_ok=True)
    model = load(res.scenario.robot, "python")
    truth = true_estimates(model, res.params)
    t = res.t
    title = f"{res.scenario.name} ({res.backend}, {res.method}{'' if res.scenario.adaptation else ', adaptation off'})"
    out = []

    fig, ax = plt.subplots(figsize=(6.4, 3.6))
    ax.plot(t, res.reference[:, 0], label="$v_r$ [m/s]")
    ax.plot(t, res.reference[:, 1], label="$w_r$ [rad/s]")
    ax.set(xlabel="t [s]", ylabel="reference input", title=f"Fig. 3 reference inputs — {title}")
    _segments(ax, t[-1])
    ax.legend()
    ax.grid(alpha=0.3)
    out.append(_save(fig, folder / "fig3.png"))

    fig, ax = plt.subplots(figsize=(6.4, 5.0))
    ax.plot(res.state("x_r"), res.state("y_r"), "--", color="0.3", label="reference robot")
    ax.plot(res.state("x"), res.state("y"), label="robot (P0)")
    ax.plot(res.state("x")[0], res.state("y")[0], "o", color="C0")
    ax.set(xlabel="x [m]", ylabel="y [m]", title=f"Fig. 4 x-y path — {title}")
    ax.set_aspect("equal", adjustable="box")
    ax.legend()
    ax.grid(alpha=0.3)
    out.append(_save(fig, folder / "fig4.png"))

    fig, ax = plt.subplots(figsize=(6.4, 3.6))
    for i, unit in enumerate(("m", "m", "rad")):
        ax.plot(t, res.e[:, i], label=f"$e_{i + 1}$ [{unit}]")
    ax.set(xlabel="t [s]", ylabel="tracking error", title=f"Fig. 5 tracking errors — {title}")
    _segments(ax, t[-1])
    ax.legend()
    ax.grid(alpha=0.3)
    out.append(_save(fig, folder / "fig5.png"))

    fig, ax = plt.subplots(figsize=(6.4, 3.6))
    for i in (1, 2):
        ax.plot(t, res.state(f"nu{i}") - res.output(f"nu{i}_c"), label=rf"$\tilde\nu_{i} = \nu_{i} - \nu_{{{i}c}}$")
    ax.set(xlabel="t [s]", ylabel="velocity error [rad/s]", title=f"Fig. 6 ideal minus real wheel rates — {title}")
    _segments(ax, t[-1])
    ax.legend()
    ax.grid(alpha=0.3)
    out.append(_save(fig, folder / "fig6.png"))

    fig, ax = plt.subplots(figsize=(6.4, 3.6))
    for i, (n, label) in enumerate((("a1_hat", r"$\hat a_1$ (a$_1$ = 1/r) [1/m]"), ("a2_hat", r"$\hat a_2$ (a$_2$ = b/r) [-]"))):
        ax.plot(t, res.state(n), color=f"C{i}", label=label)
        ax.axhline(truth[n], color=f"C{i}", ls="--", lw=1)
    ax.set(xlabel="t [s]", ylabel="estimate", title=f"Fig. 7 estimates (dashed: true) — {title}")
    ax.legend()
    ax.grid(alpha=0.3)
    out.append(_save(fig, folder / "fig7.png"))

    fig, ax = plt.subplots(figsize=(6.4, 3.6))
    for i, n in enumerate(k for k in truth if k.startswith("p")):
        ax.plot(t, res.state(n), color=f"C{i}", label=rf"$\hat p_{i + 1}$ [kg m$^2$]")
        ax.axhline(truth[n], color=f"C{i}", ls="--", lw=1)
    ax.set(xlabel="t [s]", ylabel="estimate", title=f"Fig. 8 dynamic estimates (dashed: true) — {title}")
    ax.legend()
    ax.grid(alpha=0.3)
    out.append(_save(fig, folder / "fig8.png"))

    fig, ax = plt.subplots(figsize=(6.4, 3.6))
    ax.semilogy(t, np.maximum(res.V2, 1e-300), label="$V_2$ (eq. 17)")
    ax.set(xlabel="t [s]", ylabel="$V_2$ [-]", title=f"V2 along the run — {title}")
    _segments(ax, t[-1])
    ax.legend()
    ax.grid(alpha=0.3, which="both")
    out.append(_save(fig, folder / "V2.png"))
    plt.close("all")
    return out
