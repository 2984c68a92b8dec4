"""Parameterization: the regressor Y p of Property 2'' (eq. 8) and the theta of Assumption II.1 (eq. 7)."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import sympy as sp

from nhcodegen.symbolic.base_parameters import base_parameters
from nhcodegen.symbolic.linear import linear_form
from nhcodegen.symbolic.simplify import trig_normal, trig_normal_matrix


@dataclass(frozen=True)
class Regressor:
    """M_bar nu_dot + V_bar nu + G_bar = Y(q, q_dot, nu, nu_dot) p + Y0(q, q_dot, nu, nu_dot) (eq. 8).

    Y0 is the part free of unknown parameters (known dynamics, zero in the paper's robots); the torque
    law of Theorem III.1 includes it as feedforward and adapts nothing of it. ``rank`` is the rank of
    Y stacked along motions (q_dot = S nu), equal to len(p) once ``derive`` has checked it; ``folded``
    names the columns folded into others as base parameters (see ``base_parameters``)."""

    Y: sp.Matrix
    p: tuple[sp.Expr, ...]
    names: tuple[str, ...]
    Y0: sp.Matrix | None = None
    rank: int | None = None
    folded: tuple[str, ...] = ()

    @property
    def feedforward(self) -> sp.Matrix:
        """Y0, zeros when the dynamics have no known part."""
        return self.Y0 if self.Y0 is not None else sp.zeros(self.Y.rows, 1)


@dataclass(frozen=True)
class KinematicParameters:
    """S(q, theta) = sum_i (sigma_i0 + sum_j theta_ij sigma_ij) nu_i (eq. 7).

    ``theta[i]`` and ``sigma[i]`` hold theta_i1.. and sigma_i1.. of column i; ``sigma0[i]`` is sigma_i0.
    """

    sigma0: tuple[sp.Matrix, ...]
    sigma: tuple[tuple[sp.Matrix, ...], ...]
    theta: tuple[tuple[sp.Expr, ...], ...]
    names: tuple[tuple[str, ...], ...]

    def S_of(self, theta_symbols: Sequence[Sequence[sp.Symbol]]) -> sp.Matrix:
        """S(q, theta) with the given symbols (or values) in place of theta_ij."""
        cols = []
        for s0, sig, th in zip(self.sigma0, self.sigma, theta_symbols, strict=True):
            col = sp.Matrix(s0)
            for sj, tj in zip(sig, th, strict=True):
                col += tj * sj
            cols.append(col)
        return sp.Matrix.hstack(*cols)


def _dynamic_key(nu_dot: Sequence[sp.Symbol]):
    """Order the known parts: accelerations first, in the order of nu, then the rest."""
    nd = list(nu_dot)

    def key(k: sp.Expr):
        present = [i for i, s in enumerate(nd) if k.has(s)]
        return (0 if present else 1, present, sp.default_sort_key(k))

    return key


def regressor(robot, M_bar, V_bar, G_bar) -> Regressor:
    """Y, the base parameters p and the known part Y0 with M_bar nu_dot + V_bar nu + G_bar = Y p + Y0
    (Property 2'', eq. 8): p is minimal over the motions, see :mod:`base_parameters`."""
    nu, nu_dot = sp.Matrix(robot.nu), sp.Matrix(robot.nu_dot)
    E = M_bar * nu_dot + V_bar * nu + G_bar  # expanded by linear_form (in a polynomial ring when it can)
    if not robot.unknown:  # a fully known robot: p is empty, all of the dynamics is feedforward
        Y0 = trig_normal_matrix(E.applyfunc(sp.expand), robot.q.q, "Y0")
        return Regressor(Y=sp.zeros(len(robot.nu), 0), p=(), names=(), Y0=Y0)
    signals = set(robot.q.q) | set(robot.q.dq) | set(robot.nu) | set(robot.nu_dot) | set(robot.known)
    form = linear_form(
        E, robot.unknown, signals, model=robot.name, what="M_bar nu_dot + V_bar nu + G_bar",
        key_order=_dynamic_key(robot.nu_dot),
    )
    Y0 = trig_normal_matrix(form.E0, robot.q.q, "Y0")  # known dynamics: feedforward, not adapted
    p = tuple(sp.factor_terms(sp.together(pj)) for pj in form.p)
    Y = trig_normal_matrix(form.Y, robot.q.q, "Y")
    Y, p, base = base_parameters(robot, Y, p)
    names = tuple(f"p{j + 1}" for j in range(len(p)))
    folded = tuple(f"column {k + 1}" for k in sorted(base.folded))
    return Regressor(Y=Y, p=p, names=names, Y0=Y0 if any(e != 0 for e in Y0) else None, folded=folded)


def kinematic_parameters(robot, S: sp.Matrix) -> KinematicParameters:
    """theta_ij and sigma_ij of Assumption II.1, per column of S, theta normalized to positive sign."""
    signals = set(robot.q.q) | set(robot.known)
    sigma0, sigma, theta, names = [], [], [], []
    for i in range(S.cols):
        form = linear_form(
            S[:, i], robot.unknown, signals, model=robot.name, what=f"column {i + 1} of S(q)",
            normalize_sign=True,
        )
        sigma0.append(form.E0.applyfunc(lambda e: trig_normal(e, robot.q.q)))
        sigma.append(tuple(form.Y[:, j] for j in range(form.Y.cols)))
        theta.append(tuple(sp.factor_terms(sp.together(t)) for t in form.p))
        names.append(tuple(f"theta{i + 1}{j + 1}" for j in range(len(form.p))))
    return KinematicParameters(tuple(sigma0), tuple(sigma), tuple(theta), tuple(names))
