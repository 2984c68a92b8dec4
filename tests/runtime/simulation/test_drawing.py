"""The drawing declaration (Robot(drawing=...)): checked in the description, and the trailers' axles the
figures draw, against the trailer's own no-slip constraint along a run of tractor_trailer."""

from __future__ import annotations

import re

import numpy as np
import pytest

import nhcodegen
from nhcodegen.errors import ModelError
from nhcodegen.model.robot import _check_drawing
from nhcodegen.runtime.simulation import run_figures
from nhcodegen.runtime.simulation.drawing import shapes, trailer_axles, trailer_shapes

PARAMS = {"h", "L", "b"}
Q = {"x", "y", "phi", "phi_1"}


@pytest.mark.parametrize(("drawing", "message"), [
    ({"colour": 1}, "unknown key 'colour' (body, offset, wheels, trailers)"),
    ({"trailers": {"angle": "phi_1"}}, "trailers must be a list of {angle, hitch, length[, body, wheels]}"),
    ({"trailers": [{"angle": "phi_1"}]}, "trailer 1: needs angle and length"),
    ({"trailers": [{"angle": "phi_1", "length": "L", "mass": 3}]}, "unknown key 'mass'"),
    ({"trailers": [{"angle": "psi", "length": "L"}]}, "trailer 1: angle must be a coordinate (its heading), got 'psi'"),
    ({"trailers": [{"angle": "phi_1", "length": "Lx"}]}, "trailer 1: length must be a number or a parameter name"),
    ({"trailers": [{"angle": "phi_1", "length": 1.0, "wheels": [(0, 1)]}]}, "trailer 1: wheels must be a list of"),
])
def test_bad_drawings_are_one_line(drawing, message):
    with pytest.raises(ModelError, match=re.escape(message)):
        _check_drawing(drawing, PARAMS, "cart", Q)


def test_declared_order_and_values_are_kept():
    d = _check_drawing({"body": (2, 1), "trailers": [{"angle": "phi_1", "hitch": "h", "length": "L"}], "offset": "-b"},
                       PARAMS, "cart", Q)
    assert list(d) == ["body", "trailers", "offset"]
    assert d["trailers"] == ({"angle": "phi_1", "hitch": "h", "length": "L"},) and d["offset"] == "-b"


def test_shapes_resolve_lengths():
    body, wheels = shapes({"body": (2.0, 1.0), "offset": "d", "wheels": [(0.0, "-b", "r")]}, {"d": 0.5, "b": 0.7, "r": 0.1})
    assert np.allclose(body[:, 0].min(), 0.5 - 1.0) and np.allclose(body[:, 0].max(), 0.5 + 1.0 + 0.3)
    assert np.allclose(wheels[0].mean(axis=0), [0.0, -0.7])
    (tb, tw), = trailer_shapes({"trailers": [{"angle": "a", "length": "L"}]}, {"L": 2.0})
    assert np.allclose(np.ptp(tb[:, 1]), 1.2) and tw == []  # default body: L long, 0.6 L wide


def test_the_trailer_axle_moves_without_side_slip():
    """tractor_trailer's drawing puts the axle h + L behind P0 when straight; along the run its velocity
    has no component across the trailer (the fourth row of A), to the finite-difference error."""
    res = nhcodegen.simulate("tractor_trailer", backend="c", t_end=30.0)
    m = res.scenario.module()
    params = dict(zip(m.PHYSICAL_NAMES, res.params[: len(m.PHYSICAL_NAMES)], strict=False))
    x, y, phi = (res.state(n) for n in m.POSE_NAMES)
    (ax, ay, a, hx, hy), = trailer_axles(dict(m.DRAWING), params, x, y, phi, res.state)
    h, L = params["h"], params["L"]
    assert np.allclose(hx, x - h * np.cos(phi)) and np.allclose(hy, y - h * np.sin(phi))
    assert np.allclose(ax, hx - L * np.cos(res.state("phi_1")))
    assert np.isclose(np.hypot(ax[0] - x[0], ay[0] - y[0]), h + L)
    vx, vy = np.gradient(ax, res.t), np.gradient(ay, res.t)
    across = -np.sin(a) * vx + np.cos(a) * vy
    speed = np.hypot(vx, vy)
    assert np.abs(across[5:-5]).max() < 1e-3 * max(1.0, speed.max()) and speed.max() > 0.3


def test_path_figure_draws_the_trailer_axle(tmp_path, monkeypatch):
    labels = {}
    real = run_figures.save_figure

    def keep(fig, path):
        labels[path.name] = [ln.get_label() for ax in fig.axes for ln in ax.get_lines()]
        return real(fig, path)

    monkeypatch.setattr(run_figures, "save_figure", keep)
    run_figures.plot_result(nhcodegen.simulate("tractor_trailer", backend="c", t_end=5.0), tmp_path)
    assert "trailer 1 axle" in labels["path.png"]
    run_figures.plot_result(nhcodegen.simulate("fukao2000", backend="c", t_end=5.0), tmp_path)
    assert not any(lab.startswith("trailer") for lab in labels["path.png"])
