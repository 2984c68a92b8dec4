"""Figures of planning: potential contours with obstacles, start, goal and paths; plan-and-track."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from nhcodegen.runtime.simulation.run_figures import pyplot, save_figure


def plot_extent(sc, paths) -> tuple[float, float, float, float]:
    """x0, x1, y0, y1 holding the start, the goal, the paths and the obstacles, with a 1 m margin."""
    pts = [sc.start, sc.goal, *[p for p in paths]]
    P = np.vstack([np.atleast_2d(p) for p in pts])
    if len(sc.obstacles.circles):
        c = sc.obstacles.circles
        P = np.vstack([P, c[:, :2] - c[:, 2:3], c[:, :2] + c[:, 2:3]])
    if len(sc.obstacles.walls):
        P = np.vstack([P, sc.obstacles.walls[:, :2], sc.obstacles.walls[:, 2:]])
    lo, hi = P.min(axis=0) - 1.0, P.max(axis=0) + 1.0
    return lo[0], hi[0], lo[1], hi[1]


def draw_obstacles(ax, sc) -> None:
    """The scenario's obstacles (circles, points, walls), its start and its goal on ``ax``."""
    plt = pyplot()
    for c in sc.obstacles.circles:
        if c[2] > 0:
            ax.add_patch(plt.Circle(c[:2], c[2], color="0.35", zorder=3))
        else:
            ax.plot(c[0], c[1], "x", color="0.2", ms=8, mew=2, zorder=3)
    for w in sc.obstacles.walls:
        ax.plot([w[0], w[2]], [w[1], w[3]], color="0.2", lw=4, solid_capstyle="butt", zorder=3)
    ax.plot(*sc.start, "o", color="C2", ms=7, zorder=4, label="start")
    ax.plot(*sc.goal, "*", color="C3", ms=13, zorder=4, label="goal")


def plot_plans(sc, results, folder: Path, name: str = "field.png") -> Path:
    """One panel per run: log-spaced contours of its total potential, and its path."""
    plt = pyplot()
    k = len(results)
    cols = min(k, 2)
    rows = (k + cols - 1) // cols
    fig, axes = plt.subplots(rows, cols, figsize=(5.2 * cols, 4.8 * rows), squeeze=False)
    for ax in axes.ravel()[k:]:
        ax.set_visible(False)
    x0, x1, y0, y1 = plot_extent(sc, [r.path for r in results])
    X, Y = np.meshgrid(np.linspace(x0, x1, 220), np.linspace(y0, y1, 220))
    for ax, res in zip(axes.ravel()[:k], results, strict=True):
        pf = sc.field(res.info["kind"], res.info["n"] or 0.0)
        U = pf.potential_grid(X, Y)
        U = np.where(np.isfinite(U) & (U > 0), U, np.nan)
        levels = np.geomspace(np.nanpercentile(U, 1), np.nanpercentile(U, 99), 25)
        ax.contour(X, Y, U, levels=levels, cmap="viridis", linewidths=0.7)
        draw_obstacles(ax, sc)
        ax.plot(res.path[:, 0], res.path[:, 1], color="C1", lw=2, label="path")
        if res.stalled_at is not None:
            ax.plot(*res.stalled_at, "s", color="k", ms=6, label="stalled here")
        ax.set(xlim=(x0, x1), ylim=(y0, y1), xlabel="x [m]", ylabel="y [m]",
               title=f"{res.label}: {res.outcome}, {res.final_distance:.3f} m to goal")
        ax.set_aspect("equal")
        ax.legend(loc="lower right", fontsize=7)
    fig.suptitle(f"{sc.name}: total potential (contours) and descent paths")
    out = save_figure(fig, folder / name)
    plt.close("all")
    return out


def plot_plan_track(sc, pt, folder: Path) -> list[Path]:
    """The figure of a plan-then-track run (obstacles, planned path, tracked path) into ``folder``; returns its paths."""
    plt = pyplot()
    res = pt.simulation
    fig, ax = plt.subplots(figsize=(6.4, 5.0))
    draw_obstacles(ax, sc)
    P = pt.tracked_plan.path
    ax.plot(P[:, 0], P[:, 1], ":", color="0.3", lw=1.5, label=f"planned path ({pt.tracked_plan.label})")
    ax.plot(pt.reference.curve[:, 0], pt.reference.curve[:, 1], "--", color="C1", label="reference (smoothed)")
    mod = res.scenario.module()
    px, py = mod.POSE_NAMES[:2]
    ax.plot(res.state(px), res.state(py), color="C0", label=f"tracked robot ({res.scenario.module_name})")
    x0, x1, y0, y1 = plot_extent(sc, [P])
    ax.set(xlim=(x0, x1), ylim=(y0, y1), xlabel="x [m]", ylabel="y [m]",
           title=f"{sc.name}: plan, then track (final distance {pt.final_distance_to_goal:.3f} m)")
    ax.set_aspect("equal")
    ax.legend(loc="lower right", fontsize=8)
    out = [save_figure(fig, folder / "tracked_plan.png")]
    fig, ax = plt.subplots(figsize=(6.4, 3.6))
    units = dict(mod.UNITS)
    for i, n in enumerate(res.error_names):
        ax.plot(res.t, res.e[:, i], label=f"{n} [{units[n]}]" if units.get(n) else n)
    ax.axvline(pt.reference.duration, color="0.5", ls="--", lw=1)
    ax.set(xlabel="t [s]", ylabel="tracking error", title=f"{sc.name}: tracking errors (dashed: reference stops)")
    ax.legend(loc="upper left", bbox_to_anchor=(1.01, 1.0), fontsize="small", frameon=False)
    ax.grid(alpha=0.3)
    out.append(save_figure(fig, folder / "tracking_errors.png"))
    plt.close("all")
    return out
