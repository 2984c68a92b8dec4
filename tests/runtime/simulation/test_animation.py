"""save_animation (nhcodegen/runtime/simulation/animate.py) draws the still parts once and only the moving
artists on each frame: its frames must be the pixels of a full draw of the same figure, including
still artists that lie above a moving one (a start marker over a path) and a legend over the robot."""

from __future__ import annotations

import numpy as np
from PIL import Image, ImageSequence

from nhcodegen.runtime.simulation.animate import DPI, gif_frame, save_animation
from nhcodegen.runtime.simulation.run_figures import pyplot


def _figure():
    plt = pyplot()
    fig, ax = plt.subplots(figsize=(3.2, 2.5))
    ax.set(xlim=(-1.2, 1.2), ylim=(-1.2, 1.2), title="still title")
    ax.grid(alpha=0.3)
    ax.plot([0.0], [1.0], "o", color="C2", ms=12, zorder=4, label="start")  # on the moving path, above it
    path, = ax.plot([], [], lw=3, color="C1", label="path")
    body = plt.Polygon([[0, 0], [0.2, 0], [0.1, 0.2]], closed=True, fc="C0", alpha=0.8, zorder=4)
    ax.add_patch(body)
    text = ax.text(-1.0, -1.0, "")
    legend = ax.legend(loc="upper left")
    s = np.linspace(0, 2 * np.pi, 40)

    def frame(k: int):
        path.set_data(np.cos(s[: k + 2]), np.sin(s[: k + 2]))
        body.set_xy(np.array([[0, 0], [0.2, 0], [0.1, 0.2]]) + np.array([np.cos(s[k]), np.sin(s[k])]))
        text.set_text(f"frame {k}")

    return fig, frame, [path, body, text, legend]


def _full_draw(fig) -> np.ndarray:
    fig.canvas.draw()
    return np.asarray(Image.frombuffer("RGBA", fig.canvas.get_width_height(), bytes(fig.canvas.buffer_rgba()),
                                       "raw", "RGBA", 0, 1).convert("RGB"))


def test_blitted_frames_are_the_full_draws(tmp_path):
    fig, frame, moving = _figure()
    n = 12
    files = save_animation(fig, frame, n, moving, tmp_path / "a.gif", "test")
    assert files[0] == tmp_path / "a.gif"
    with Image.open(tmp_path / "a.gif") as im:
        got = [np.asarray(f.convert("RGB")).astype(int) for f in ImageSequence.Iterator(im)]
    assert len(got) == n
    fig, frame, _moving = _figure()  # the same figure drawn whole, frame by frame
    fig.set_dpi(DPI)
    for k in range(n):
        frame(k)
        full = _full_draw(fig)
        want = np.asarray(gif_frame(Image.fromarray(full)).convert("RGB")).astype(int)
        assert got[k].shape == want.shape
        assert np.abs(got[k] - want).max() <= 8, k  # the same pixels in the same palette
        assert np.abs(got[k] - full.astype(int)).max() <= 16, k  # and the palette keeps the picture's colours
    pyplot().close(fig)
