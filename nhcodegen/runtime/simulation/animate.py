"""Watching the robot move: an animated GIF (and an MP4 where ffmpeg exists) of a run (matplotlib
figures, the still parts drawn once and the moving ones blitted over them on each frame, written with
Pillow; planned paths growing over their field: runtime.planner.plan_animation).

The robot is drawn at its declared pose (POSE_NAMES) with the body and wheels its description
declares (DRAWING, lengths resolved from the run's true parameters), its heading as an arrow, and a
translucent ghost at the reference robot's pose (REF_POSE_NAMES) when its controller has one; the
traces of both grow behind them. Defaults: about 6 s at 15 frames per second, 80 dpi (a GIF of a
few MB at most).
"""

from __future__ import annotations

import shutil
from pathlib import Path

import numpy as np

from nhcodegen.errors import NhcodegenError
from nhcodegen.runtime.progress import Progress
from nhcodegen.runtime.simulation.drawing import physical_params, shapes, trailer_axles, trailer_shapes
from nhcodegen.runtime.simulation.run_figures import pyplot

FPS = 15
SECONDS = 6.0
DPI = 80


def _place(shape: np.ndarray, x: float, y: float, heading: float) -> np.ndarray:
    c, s = np.cos(heading), np.sin(heading)
    return shape @ np.array([[c, s], [-s, c]]) + np.array([x, y])


def _redrawn(moving) -> list:
    """The artists to draw on every frame: the moving ones and every still one above the lowest of
    them in its axes, in the order Axes.draw takes them (its children, stably sorted by zorder)."""
    out = []
    for ax in dict.fromkeys(a.axes for a in moving):
        lo = min(a.get_zorder() for a in moving if a.axes is ax)
        kids = [a for a in ax.get_children() if a is not ax.patch and (a in moving or a.get_zorder() >= lo)]
        out += sorted(kids, key=lambda a: a.get_zorder())
    return out


def gif_frame(image):
    """A drawn frame (a Pillow image) as the GIF stores it: RGB in a palette of 256 colours, chosen by
    Pillow's fast octree (its median cut, which the GIF writer takes by default, was most of an
    animation's time, for the few colours of a plot)."""
    from PIL import Image

    return image.convert("RGB").quantize(256, method=Image.Quantize.FASTOCTREE)


def save_animation(fig, frame, frames: int, moving, path: Path, label: str) -> list[Path]:
    """Write the animation of ``fig`` to ``path`` (a GIF; an MP4 beside it where ffmpeg exists); returns
    the files. ``frame(k)`` sets frame k of ``frames`` on the ``moving`` artists (every artist it
    changes). What lies below them is drawn once; each frame redraws the moving artists and the still
    ones above them, in the order of a full draw (blitting: the same pixels), and the GIF is written as
    matplotlib's pillow writer writes it, each frame in its palette (gif_frame)."""
    from PIL import Image

    moving = _redrawn(moving)
    fig.set_dpi(DPI)
    canvas = fig.canvas
    for a in moving:
        a.set_animated(True)
    canvas.draw()  # everything that does not move
    background = canvas.copy_from_bbox(fig.bbox)
    size = canvas.get_width_height()
    bar = Progress(frames, enabled=True, label=label, delay=0.0)
    images = []
    for k in range(frames):
        frame(k)
        canvas.restore_region(background)
        for a in moving:
            fig.draw_artist(a)
        images.append(gif_frame(Image.frombuffer("RGBA", size, bytes(canvas.buffer_rgba()), "raw", "RGBA", 0, 1)))
        bar(k + 1)
    bar.close()
    images[0].save(path, save_all=True, append_images=images[1:], duration=int(1000 / FPS), loop=0)
    out = [path]
    if shutil.which("ffmpeg"):
        from matplotlib.animation import FFMpegWriter, FuncAnimation

        for a in moving:
            a.set_animated(False)
        mp4 = path.with_suffix(".mp4")
        FuncAnimation(fig, frame, frames=frames, interval=1000 / FPS, blit=False).save(
            mp4, writer=FFMpegWriter(fps=FPS), dpi=DPI)
        out.append(mp4)
    pyplot().close(fig)
    return out


def animate_run(res, folder: Path, seconds: float = SECONDS) -> list[Path]:
    """animation.gif (and .mp4 with ffmpeg) of a run of a robot with a declared planar pose."""
    from nhcodegen.runtime.loader import load

    m = load(res.scenario.module_name, "python")
    pose = tuple(getattr(m, "POSE_NAMES", ()))
    if not pose:
        raise NhcodegenError(f"--animate: '{m.ROBOT_NAME}' declares no planar pose (Robot(pose=...)) to draw")
    ref_pose = tuple(getattr(m, "REF_POSE_NAMES", ())) if res.closed_loop else ()
    params = physical_params(m, res.params)
    drawing = dict(getattr(m, "DRAWING", {}))
    body, wheels = shapes(drawing, params)
    X = np.column_stack([res.state(n) for n in pose])
    towed = trailer_axles(drawing, params, X[:, 0], X[:, 1], X[:, 2], res.state)
    towed_shapes = trailer_shapes(drawing, params)
    R = np.column_stack([res.state(n) for n in ref_pose]) if ref_pose else None
    n = max(2, min(len(res.t), int(seconds * FPS)))
    idx = np.linspace(0, len(res.t) - 1, n).round().astype(int)
    plt = pyplot()
    fig, ax = plt.subplots(figsize=(6.4, 5.0))
    pts = np.vstack([X[:, :2], *(np.column_stack(a[:2]) for a in towed), *([R[:, :2]] if R is not None else [])])
    size = float(np.max(np.abs(body))) + 0.1
    lo, hi = pts.min(axis=0) - size, pts.max(axis=0) + size
    ax.set(xlim=(lo[0], hi[0]), ylim=(lo[1], hi[1]), xlabel=f"{pose[0]} [m]", ylabel=f"{pose[1]} [m]")
    ax.set_aspect("equal", adjustable="box")
    ax.grid(alpha=0.3)
    trace, = ax.plot([], [], color="C0", lw=1.5, label="robot")
    ghost_trace = ax.plot([], [], "--", color="0.4", lw=1.2, label="reference robot")[0] if R is not None else None
    body_patch = plt.Polygon(body, closed=True, fc="C0", ec="k", alpha=0.8, zorder=4, label="robot body")
    ax.add_patch(body_patch)
    wheel_patches = [plt.Polygon(w, closed=True, fc="0.15", ec="k", zorder=5) for w in wheels]
    for p in wheel_patches:
        ax.add_patch(p)
    trailer_patches = []
    for k, (tb, tw) in enumerate(towed_shapes):
        bar, = ax.plot([], [], color="k", lw=1.2, zorder=4)
        patch = plt.Polygon(tb, closed=True, fc="C1", ec="k", alpha=0.8, zorder=4, label="trailer" if k == 0 else None)
        ax.add_patch(patch)
        tws = [plt.Polygon(w, closed=True, fc="0.15", ec="k", zorder=5) for w in tw]
        for p in tws:
            ax.add_patch(p)
        trailer_patches.append((bar, patch, tb, tws, tw))
    ghost = None
    if R is not None:
        ghost = plt.Polygon(body, closed=True, fc="0.6", ec="0.3", alpha=0.35, zorder=3, label="reference robot (ghost)")
        ax.add_patch(ghost)
    arrow = ax.annotate("", xy=(0, 0), xytext=(0, 0), arrowprops={"arrowstyle": "->", "color": "C3", "lw": 2}, zorder=6)
    ax.plot([], [], color="C3", lw=2, label="heading")
    title = ax.set_title("")
    # the legend below the axes, where the robot never goes (in a corner of the axes it covered the
    # robot wherever the run passed that corner); it does not move: drawn once with the still parts
    fig.subplots_adjust(bottom=0.24)
    fig.legend(*ax.get_legend_handles_labels(), loc="lower center", ncol=3, fontsize="small", frameon=False)
    moving = [trace, body_patch, *wheel_patches, arrow, title]
    moving += [a for bar, patch, _tb, tws, _tw in trailer_patches for a in (bar, patch, *tws)]
    moving += [a for a in (ghost_trace, ghost) if a is not None]

    def frame(k: int):
        i = idx[k]
        x, y, h = X[i]
        trace.set_data(X[: i + 1, 0], X[: i + 1, 1])
        body_patch.set_xy(_place(body, x, y, h))
        for p, w in zip(wheel_patches, wheels, strict=True):
            p.set_xy(_place(w, x, y, h))
        for (bar, patch, tb, tws, tw), (ax_, ay_, a_, hx, hy) in zip(trailer_patches, towed, strict=True):
            bar.set_data([hx[i], ax_[i]], [hy[i], ay_[i]])
            patch.set_xy(_place(tb, ax_[i], ay_[i], a_[i]))
            for p, w in zip(tws, tw, strict=True):
                p.set_xy(_place(w, ax_[i], ay_[i], a_[i]))
        if R is not None:
            ghost_trace.set_data(R[: i + 1, 0], R[: i + 1, 1])  # type: ignore[union-attr]  # both set when R is given
            ghost.set_xy(_place(body, *R[i]))  # type: ignore[union-attr]
        arrow.set_position((x, y))
        arrow.xy = (x + size * np.cos(h), y + size * np.sin(h))
        title.set_text(f"{res.scenario.name}: t = {res.t[i]:.1f} s")

    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    return save_animation(fig, frame, n, moving, folder / "animation.gif", "rendering")
