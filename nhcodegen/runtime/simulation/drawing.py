"""The robot as the figures draw it, from the generated module's DRAWING and a run: lengths resolved
from the run's true parameters, each body's shapes in its own frame (x ahead, y to the left), and the
trailers' axles along the run (path.png draws their paths, the animation their bodies)."""

from __future__ import annotations

import numpy as np

DEFAULT_BODY = (0.5, 0.35)


def physical_params(model, params) -> dict[str, float]:
    """The run's true physical parameters by name (the first PHYSICAL_NAMES entries of its parameters)."""
    return dict(zip(model.PHYSICAL_NAMES, np.asarray(params)[: len(model.PHYSICAL_NAMES)], strict=True))


def length(v, params: dict) -> float:
    """A declared length: a number, or a parameter name with an optional leading minus."""
    if isinstance(v, str):
        return -params[v[1:]] if v.startswith("-") else params[v]
    return float(v)


def shapes(drawing: dict, params: dict, default_body=DEFAULT_BODY) -> tuple[np.ndarray, list[np.ndarray]]:
    """Body polygon (pointing ahead) and wheel rectangles of one body, in its frame."""
    L, W = (length(v, params) for v in drawing.get("body", default_body))
    off = length(drawing.get("offset", 0.0), params)
    body = np.array([[off - L / 2, -W / 2], [off + L / 2, -W / 2], [off + L / 2 + 0.15 * L, 0.0], [off + L / 2, W / 2],
                     [off - L / 2, W / 2]])
    wheels = []
    for x, y, r in drawing.get("wheels", ()):
        x, y, r = length(x, params), length(y, params), abs(length(r, params))
        w = max(0.25 * r, 0.02)
        wheels.append(np.array([[x - r, y - w], [x + r, y - w], [x + r, y + w], [x - r, y + w]]))
    return body, wheels


def trailer_shapes(drawing: dict, params: dict) -> list[tuple[np.ndarray, list[np.ndarray]]]:
    """Each trailer's body and wheels in its frame around its axle (default body: hitch-to-axle long)."""
    out = []
    for t in drawing.get("trailers", ()):
        span = abs(length(t["length"], params))
        out.append(shapes(t, params, default_body=(span, 0.6 * span)))
    return out


def trailer_axles(drawing: dict, params: dict, x, y, heading, state) -> list[tuple]:
    """(x, y, heading, hitch x, hitch y) of each trailer's axle along a run: the hitch lies ``hitch``
    behind the pose point (or the previous trailer's axle) along that body's heading, the axle
    ``length`` behind the hitch along the trailer's own heading ``angle`` (``state(name)`` gives a
    coordinate's samples)."""
    out = []
    px, py, hd = np.asarray(x, float), np.asarray(y, float), np.asarray(heading, float)
    for t in drawing.get("trailers", ()):
        h, L, a = length(t.get("hitch", 0.0), params), length(t["length"], params), np.asarray(state(t["angle"]), float)
        hx, hy = px - h * np.cos(hd), py - h * np.sin(hd)
        ax, ay = hx - L * np.cos(a), hy - L * np.sin(a)
        out.append((ax, ay, a, hx, hy))
        px, py, hd = ax, ay, a
    return out
