"""Watching the planner: planning.gif, every run's path growing over its potential field."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from nhcodegen.runtime.planner.plan_figures import draw_obstacles, plot_extent
from nhcodegen.runtime.simulation.animate import FPS, SECONDS, save_animation
from nhcodegen.runtime.simulation.run_figures import pyplot


def animate_plans(sc, results, folder: Path, seconds: float = SECONDS) -> list[Path]:
    """planning.gif: every run's path growing over the potential field of the first 'new' run."""
    plt = pyplot()
    fig, ax = plt.subplots(figsize=(6.4, 5.4))
    x0, x1, y0, y1 = plot_extent(sc, [r.path for r in results])
    Xg, Yg = np.meshgrid(np.linspace(x0, x1, 160), np.linspace(y0, y1, 160))
    base = next((r for r in results if r.info.get("kind") == "new"), results[0])
    U = sc.field(base.info["kind"], base.info["n"] or 0.0).potential_grid(Xg, Yg)
    U = np.where(np.isfinite(U) & (U > 0), U, np.nan)
    ax.contour(Xg, Yg, U, levels=np.geomspace(np.nanpercentile(U, 1), np.nanpercentile(U, 99), 20), cmap="viridis",
               linewidths=0.6)
    draw_obstacles(ax, sc)
    lines = [ax.plot([], [], lw=2, color=f"C{k + 1}", label=r.label)[0] for k, r in enumerate(results)]
    ax.set(xlim=(x0, x1), ylim=(y0, y1), xlabel="x [m]", ylabel="y [m]", title=f"{sc.name}: planning")
    ax.set_aspect("equal")
    legend = ax.legend(loc="upper right", fontsize="small")
    longest = max(len(r.path) for r in results)
    n = max(2, int(seconds * FPS))

    def frame(k: int):
        upto = round((k + 1) / n * longest)
        for line, r in zip(lines, results, strict=True):
            P = r.path[: max(1, min(upto, len(r.path)))]
            line.set_data(P[:, 0], P[:, 1])

    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    return save_animation(fig, frame, n, [*lines, legend], folder / "planning.gif", "rendering")
