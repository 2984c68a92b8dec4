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


def _series(path: Path, t, curves, ylabel: str, title: str, shade: bool = True, truths=(), log: bool = False) -> Path:
    """One figure of time series: ``curves`` are (values, label); ``truths`` dashed true values."""
    plt = _plt()
    fig, ax = plt.subplots(figsize=(6.4, 3.6))
    for i, (values, label) in enumerate(curves):
        (ax.semilogy if log else ax.plot)(t, values, color=f"C{i}", label=label)
    for i, value in enumerate(truths):
        ax.axhline(value, color=f"C{i}", ls="--", lw=1)
    ax.set(xlabel="t [s]", ylabel=ylabel, title=title)
    if shade:
        _segments(ax, t[-1])
    ax.legend()
    ax.grid(alpha=0.3, which="both" if log else "major")
    return _save(fig, path)


def plot_result(res, folder: Path) -> list[Path]:
    """Figs. 3-8 of the paper for a run, and V2(t)."""
    plt = _plt()
    from nhcodegen.runtime.loader import load
    from nhcodegen.runtime.metrics import true_estimates

    folder.mkdir(parents=True, exist_ok=True)
    truth = true_estimates(load(res.scenario.robot, "python"), res.params)
    t = res.t
    title = f"{res.scenario.name} ({res.backend}, {res.method}{'' if res.scenario.adaptation else ', adaptation off'})"
    out = [_series(folder / "fig3.png", t, [(res.reference[:, 0], "$v_r$ [m/s]"), (res.reference[:, 1], "$w_r$ [rad/s]")],
                   "reference input", f"Fig. 3 reference inputs — {title}")]

    fig, ax = plt.subplots(figsize=(6.4, 5.0))
    ax.plot(res.state("x_r"), res.state("y_r"), "--", color="0.3", label="reference robot")
    ax.plot(res.state("x"), res.state("y"), label="robot (P0)")
    ax.plot(res.state("x")[0], res.state("y")[0], "o", color="C0")
    ax.set(xlabel="x [m]", ylabel="y [m]", title=f"Fig. 4 x-y path — {title}")
    ax.set_aspect("equal", adjustable="box")
    ax.legend()
    ax.grid(alpha=0.3)
    out.append(_save(fig, folder / "fig4.png"))

    out.append(_series(folder / "fig5.png", t, [(res.e[:, i], f"$e_{i + 1}$ [{u}]") for i, u in enumerate(("m", "m", "rad"))],
                       "tracking error", f"Fig. 5 tracking errors — {title}"))
    out.append(_series(folder / "fig6.png", t,
                       [(res.state(f"nu{i}") - res.output(f"nu{i}_c"), rf"$\tilde\nu_{i} = \nu_{i} - \nu_{{{i}c}}$")
                        for i in (1, 2)],
                       "velocity error [rad/s]", f"Fig. 6 ideal minus real wheel rates — {title}"))
    a_names = ("a1_hat", "a2_hat")
    out.append(_series(folder / "fig7.png", t, [(res.state("a1_hat"), r"$\hat a_1$ (a$_1$ = 1/r) [1/m]"),
                                                (res.state("a2_hat"), r"$\hat a_2$ (a$_2$ = b/r) [-]")],
                       "estimate", f"Fig. 7 estimates (dashed: true) — {title}", shade=False,
                       truths=[truth[n] for n in a_names]))
    p_names = [k for k in truth if k.startswith("p")]
    out.append(_series(folder / "fig8.png", t, [(res.state(n), rf"$\hat p_{i + 1}$ [kg m$^2$]") for i, n in enumerate(p_names)],
                       "estimate", f"Fig. 8 dynamic estimates (dashed: true) — {title}", shade=False,
                       truths=[truth[n] for n in p_names]))
    out.append(_series(folder / "V2.png", t, [(np.maximum(res.V2, 1e-300), "$V_2$ (eq. 17)")], "$V_2$ [-]",
                       f"V2 along the run — {title}", log=True))
    plt.close("all")
    return out
