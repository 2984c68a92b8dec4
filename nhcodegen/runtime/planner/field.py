"""A potential field over a set of obstacles, evaluated through the generated potentials module.

Circles (points are circles of radius 0) and walls (segments); the repulsive potentials of all
obstacles add up. ``kind`` is "classic" (Ge & Cui eq. 3) or "new" (the goal-aware potential with
exponent n). Every force evaluation is counted.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from nhcodegen.errors import InputError
from nhcodegen.runtime.loader import load


@dataclass
class Obstacles:
    circles: np.ndarray = field(default_factory=lambda: np.zeros((0, 3)))  # (N, 3): c_x, c_y, R
    walls: np.ndarray = field(default_factory=lambda: np.zeros((0, 4)))  # (M, 4): a_x, a_y, b_x, b_y

    def __post_init__(self) -> None:
        self.circles = np.ascontiguousarray(np.asarray(self.circles, dtype=float).reshape(-1, 3))
        self.walls = np.ascontiguousarray(np.asarray(self.walls, dtype=float).reshape(-1, 4))

    def clearance(self, q) -> float:
        """Distance from q to the nearest obstacle surface (negative inside a circle)."""
        q = np.asarray(q, dtype=float)
        d = [np.inf]
        if len(self.circles):
            d.append(float(np.min(np.hypot(q[0] - self.circles[:, 0], q[1] - self.circles[:, 1]) - self.circles[:, 2])))
        if len(self.walls):
            d.append(float(np.min(_point_segment(q, self.walls))))
        return min(d)

    def move_is_safe(self, a, b) -> bool:
        """The straight move a -> b stays outside every circle and crosses no wall."""
        a, b = np.asarray(a, float), np.asarray(b, float)
        if len(self.circles):
            seg = np.array([[a[0], a[1], b[0], b[1]]])
            for c in self.circles:
                if _point_segment(c[:2], seg)[0] <= c[2]:
                    return False
        if len(self.walls):
            if np.any(_segments_intersect(a, b, self.walls)):
                return False
            if np.min(_point_segment(b, self.walls)) <= 0:
                return False
        return True


def _point_segment(p, segs: np.ndarray) -> np.ndarray:
    a, b = segs[:, :2], segs[:, 2:]
    d = b - a
    L2 = np.einsum("ij,ij->i", d, d)
    t = np.clip(np.einsum("ij,ij->i", p - a, d) / np.where(L2 > 0, L2, 1.0), 0.0, 1.0)
    c = a + t[:, None] * d
    return np.hypot(p[0] - c[:, 0], p[1] - c[:, 1])


def _segments_intersect(p, q, segs: np.ndarray) -> np.ndarray:
    def cross(o, a, b):
        return (a[..., 0] - o[..., 0]) * (b[..., 1] - o[..., 1]) - (a[..., 1] - o[..., 1]) * (b[..., 0] - o[..., 0])

    a, b = segs[:, :2], segs[:, 2:]
    d1, d2 = cross(a, b, p[None]), cross(a, b, q[None])
    d3, d4 = cross(p[None], q[None], a), cross(p[None], q[None], b)
    return (d1 * d2 <= 0) & (d3 * d4 <= 0)


@dataclass
class PotentialField:
    goal: np.ndarray
    obstacles: Obstacles
    xi: float
    eta: float
    rho0: float
    n: float = 2.0
    m: int = 2
    kind: str = "new"
    backend: str = "python"
    evaluations: int = 0

    def __post_init__(self) -> None:
        self.goal = np.asarray(self.goal, dtype=float)
        self._mod = load("potentials", self.backend)
        self._att = np.array([self.xi])
        self._rep = np.array([self.eta, self.rho0]) if self.kind == "classic" else np.array([self.eta, self.rho0, self.n])
        self._sum = self.backend == "c"

    def _rep_terms(self, fname_kind: str, q, what: str):
        """Sum of U or F of the repulsive potentials over all obstacles of each shape."""
        total = None
        for shape, arr in (("circle", self.obstacles.circles), ("wall", self.obstacles.walls)):
            if not len(arr):
                continue
            name = f"{what}_{fname_kind}_{shape}"
            args = (q, arr, self._rep) if fname_kind == "rep" else (q, self.goal, arr, self._rep)
            v = self._mod.sum(name, *args) if self._sum else np.asarray(getattr(self._mod, name)(*args)).sum(axis=0)
            total = v if total is None else total + v
        return total

    def force(self, q) -> np.ndarray:
        """F = -grad (U_att + sum of U_rep) at q.

        At the goal itself the force is its limit where one exists: 0 for the parabolic attraction (m = 2)
        with the classic repulsion or the new one with n > 1 (both of its parts vanish there). For m = 1
        or n <= 1 the limit does not exist (the direction to the goal is undefined, and for n < 1 the
        force grows without bound): an InputError says so. The planner never asks: it stops first."""
        q = np.asarray(q, dtype=float)
        if q.shape == (2,) and np.array_equal(q, self.goal):
            return self._force_at_goal()
        self.evaluations += 1
        F = np.asarray(getattr(self._mod, f"F_att{self.m}")(q, self.goal, self._att), dtype=float)
        rep = self._rep_terms("rep" if self.kind == "classic" else "new", q, "F")
        return F if rep is None else F + rep

    def _force_at_goal(self) -> np.ndarray:
        if self.m != 2:
            raise InputError("force at the goal: the attraction with m = 1 has no limit there (its direction is undefined)")
        if self.kind == "new" and self.n <= 1:
            raise InputError(f"force at the goal: the new repulsion with n = {self.n:g} <= 1 has no limit there")
        self.evaluations += 1
        if self.kind == "classic":
            # the classic repulsion is smooth at the goal (outside every obstacle)
            rep = self._rep_terms("rep", self.goal, "F")
            return np.zeros(2) if rep is None else np.asarray(rep, dtype=float)
        return np.zeros(2)

    def potential(self, q) -> float:
        """The total potential at the point ``q``: attractive plus every obstacle's repulsive term."""
        q = np.asarray(q, dtype=float)
        U = float(np.asarray(getattr(self._mod, f"U_att{self.m}")(q, self.goal, self._att)).ravel()[0])
        rep = self._rep_terms("rep" if self.kind == "classic" else "new", q, "U")
        return U if rep is None else U + float(np.asarray(rep).ravel()[0])

    def potential_grid(self, X: np.ndarray, Y: np.ndarray) -> np.ndarray:
        """U on a grid (batched through the generated functions)."""
        with np.errstate(divide="ignore", invalid="ignore"):  # the goal and obstacle points are singular
            return self._grid(X, Y)

    def _grid(self, X, Y):
        P = np.column_stack([X.ravel(), Y.ravel()])
        mod = load("potentials")
        U = np.asarray(getattr(mod, f"U_att{self.m}")(P, self.goal, self._att)).ravel()
        name = "rep" if self.kind == "classic" else "new"
        for shape, arr in (("circle", self.obstacles.circles), ("wall", self.obstacles.walls)):
            fn = getattr(mod, f"U_{name}_{shape}")
            for ob in arr:
                args = (P, ob, self._rep) if name == "rep" else (P, self.goal, ob, self._rep)
                U = U + np.asarray(fn(*args)).ravel()
        return U.reshape(X.shape)
