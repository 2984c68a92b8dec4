"""Figures of a run, chosen from what the generated module declares (matplotlib, headless).

A closed-loop run gets: the reference inputs, the x-y path (when the robot declares a planar pose;
the reference robot's too when its controller does), the declared tracking errors, every other
declared output group, nu_tilde = nu - nu_c, the inputs tau, the estimates (a_hat, theta_hat, p_hat;
one figure each) beside their true values, and V2 (eq. 17). An open-loop
run gets q, nu, the inputs and the path. For the paper's robot these are its Figs. 3-8 (reference,
path, errors, nu_tilde, estimates) plus the inputs and V2.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from nhcodegen.runtime.simulation.drawing import physical_params, trailer_axles


def pyplot():
    """matplotlib.pyplot on the headless Agg backend (imported on first use)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def save_figure(fig, path: Path, dpi: int = 110) -> Path:
    """Lay out, save at ``dpi`` and close ``fig``; returns ``path``."""
    # laid out at the dpi it is saved at: the layout pass and the drawing then measure every text at
    # one resolution, and the drawing finds the layout's measurements in matplotlib's cache (a tenth of
    # the figures' time)
    fig.set_dpi(dpi)
    fig.tight_layout()
    # tight_layout leaves a placeholder layout engine, for which savefig draws the figure once more
    # before drawing it (the same pixels either way): none, one draw
    fig.set_layout_engine(None)
    fig.savefig(path, dpi=dpi)
    pyplot().close(fig)
    return path


def _label(name: str, units) -> str:
    u = units.get(name, "")
    return f"{name} [{u}]" if u else name


def _series(path: Path, t, curves, ylabel: str, title: str, shade=(), truths=(), log: bool = False) -> Path:
    """One figure of time series: ``curves`` are (values, label); ``truths`` (value, label) are drawn as
    dashed lines in the colour of the curve with the same index; the legend sits outside the axes."""
    plt = pyplot()
    fig, ax = plt.subplots(figsize=(7.4, 3.8))
    for i, (values, label) in enumerate(curves):
        (ax.semilogy if log else ax.plot)(t, values, color=f"C{i % 10}", label=label)
    for i, (value, label) in enumerate(truths):
        ax.axhline(value, color=f"C{i % 10}", ls="--", lw=1.4, alpha=0.9, label=label, zorder=3)
    ax.set(xlabel="t [s]", ylabel=ylabel)
    ax.set_title(title, fontsize="medium")
    ax.margins(y=0.08)  # true-value lines at the extremes stay visible
    for lo, hi in shade:
        if t[-1] > lo:
            ax.axvspan(lo, min(hi, t[-1]), color="0.92", zorder=0, lw=0)
    if curves:
        ax.legend(loc="upper left", bbox_to_anchor=(1.01, 1.0), fontsize="small", frameon=False)
    ax.grid(alpha=0.3, which="both" if log else "major")
    return save_figure(fig, path)


def _path(path: Path, res, pose, ref_pose, title: str, drawing: dict, params: dict) -> Path:
    plt = pyplot()
    fig, ax = plt.subplots(figsize=(6.4, 5.0))
    x, y = res.state(pose[0]), res.state(pose[1])
    if ref_pose:
        ax.plot(res.state(ref_pose[0]), res.state(ref_pose[1]), "--", color="0.3", label="reference robot")
    ax.plot(x, y, color="C0", label="robot")
    ax.plot(x[0], y[0], "o", color="C0", label="start")
    if drawing.get("trailers"):
        for k, (tx, ty, *_) in enumerate(trailer_axles(drawing, params, x, y, res.state(pose[2]), res.state), 1):
            ax.plot(tx, ty, ":", color=f"C{k}", label=f"trailer {k} axle")
    if ref_pose:
        ax.plot(res.state(ref_pose[0])[0], res.state(ref_pose[1])[0], "s", color="0.3", label="reference start")
    ax.set(xlabel=f"{pose[0]} [m]", ylabel=f"{pose[1]} [m]")
    ax.set_title(title, fontsize="medium")
    ax.set_aspect("equal", adjustable="box")
    ax.legend(loc="best", fontsize="small")
    ax.grid(alpha=0.3)
    return save_figure(fig, path)


def plot_result(res, folder: Path) -> list[Path]:
    """The figures of a run (see the module docstring) into ``folder``; returns their paths."""
    from nhcodegen.runtime.loader import load
    from nhcodegen.runtime.simulation.metrics import true_estimates

    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    sc = res.scenario
    m = res.model if res.model is not None else load(sc.module_name, "python")
    units = dict(m.UNITS)
    eqs = dict(getattr(m, "EQUATIONS", {}))
    shade = sc.figures["shade"]
    t = res.t
    off = "" if not res.closed_loop or sc.adaptation else ", adaptation off"
    title = f"{sc.name} ({res.backend}, {res.method}{off})"
    out: list[Path] = []

    def eq(key: str) -> str:
        return f" ({eqs[key]})" if key in eqs else ""

    pose = tuple(getattr(m, "POSE_NAMES", ()))
    drawing = dict(getattr(m, "DRAWING", {}))
    params = physical_params(m, res.params)
    if not res.closed_loop:
        plant_groups = (("q", m.Q_NAMES, "coordinates q"), ("nu", m.NU_NAMES, "velocities nu"))
        for key, names, what in plant_groups:
            out.append(_series(folder / f"{key}.png", t, [(res.state(n), _label(n, units)) for n in names], what,
                               f"{what} — {title}", shade))
        out.append(_series(folder / "inputs.png", t, [(res.output(n), _label(n, units)) for n in res.output_names],
                           "input", f"inputs (open loop) — {title}", shade))
        if pose:
            out.append(_path(folder / "path.png", res, pose, (), f"x-y path — {title}", drawing, params))
        return out

    u_names = res.reference_names[: len(res.reference_names) // 2]
    out.append(_series(folder / "reference.png", t, [(res.reference[:, i], _label(n, units)) for i, n in enumerate(u_names)],
                       "reference input", f"reference inputs — {title}", shade))
    if pose:
        out.append(_path(folder / "path.png", res, pose, tuple(getattr(m, "REF_POSE_NAMES", ())), f"x-y path — {title}",
                         drawing, params))
    groups = dict(m.OUTPUT_GROUPS)
    errors = tuple(m.ERROR_NAMES)
    if errors:
        key = next(k for k, v in groups.items() if tuple(v) == errors)
        out.append(_series(folder / "errors.png", t, [(res.output(n), _label(n, units)) for n in errors],
                           "tracking error", f"tracking errors{eq(key)} — {title}", shade))
    for key, names in groups.items():
        if tuple(names) == errors or key in ("nu_c", "tau", "V2"):
            continue
        out.append(_series(folder / f"output_{key}.png", t, [(res.output(n), _label(n, units)) for n in names],
                           key, f"{key}{eq(key)} — {title}", shade))
    nu = m.STATE_GROUPS["nu"]
    out.append(_series(folder / "nu_tilde.png", t,
                       [(res.state(n) - res.output(c), f"{n} − {c}") for n, c in zip(nu, groups["nu_c"], strict=True)],
                       "velocity error", f"ν̃ = ν − ν_c (real minus ideal){eq('nu_c')} — {title}", shade))
    out.append(_series(folder / "inputs.png", t, [(res.output(n), _label(n, units)) for n in groups["tau"]],
                       "input", f"inputs τ{eq('tau')} — {title}", shade))
    truth = true_estimates(m, res.params)
    for key, what in (("a_hat", "kinematic controller's estimates â"), ("theta_hat", "estimates θ̂ of S"),
                      ("p_hat", "dynamic estimates p̂")):
        names = list(m.STATE_GROUPS[key])
        if names:
            out.append(_series(folder / f"estimates_{key}.png", t, [(res.state(n), n) for n in names], "estimate",
                               f"{what}, dashed: true values — {title}",
                               truths=[(truth[n], f"{n} true = {truth[n]:.4g}") for n in names]))
    out.append(_series(folder / "V2.png", t, [(np.maximum(res.V2, 1e-300), "V2")], "V2", f"V2 along the run (eq. 17) — {title}",
                       shade, log=True))
    if res.signals:  # a sampled-data run: measured against true, commanded against sent torque
        from nhcodegen.runtime.simulation.sampled_figures import plot_sampled

        out += plot_sampled(res, folder, title, pyplot(), save_figure, shade)
    return out
