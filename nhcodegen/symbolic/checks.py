"""Checks that stop a derivation with a message naming the model and the offending item.

Numeric checks (rank, definiteness, singularity) are made at sampled configurations with the
parameters at their nominal values; symbolic ones (A S = 0, symmetry) on the normal form.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
import sympy as sp

from nhcodegen.errors import ModelError
from nhcodegen.symbolic.simplify import trig_normal

N_SAMPLES = 12
_SEED = 20000  # fixed: checks are deterministic


def sample_points(symbols: Sequence[sp.Symbol], n: int = N_SAMPLES, scale: float = np.pi) -> np.ndarray:
    """``n`` fixed pseudo-random points, uniform in [-scale, scale] for each of ``symbols``; shape (n, len(symbols))."""
    rng = np.random.default_rng(_SEED)
    return rng.uniform(-scale, scale, size=(n, len(symbols)))


def evaluate_samples(expr: sp.Matrix, symbols: Sequence[sp.Symbol], points: np.ndarray) -> np.ndarray:
    """Evaluate a matrix expression at each row of ``points``; shape (n_points, rows, cols)."""
    # the "math" printer: a numpy lambdify costs ~0.1 s of printer set-up on its first call
    f = sp.lambdify(list(symbols), sp.Matrix(expr).tolist(), modules="math", docstring_limit=0)
    out = []
    for p in points:
        try:
            out.append(np.array(f(*p), dtype=float))
        except (ZeroDivisionError, ValueError, OverflowError):
            out.append(np.full(sp.Matrix(expr).shape, np.nan))
    return np.array(out)


def _numeric(robot, expr: sp.Matrix, extra: Sequence[sp.Symbol] = ()) -> np.ndarray:
    """Samples of expr over q (and ``extra`` symbols) with the parameters at nominal values."""
    e = sp.Matrix(expr).xreplace({k: sp.Float(v) for k, v in robot.parameters.items()})
    syms = list(robot.q.q) + list(extra)
    return evaluate_samples(e, syms, sample_points(syms))


def vanishes(robot, expr: sp.Expr) -> bool:
    """expr == 0 as a function of q: the trig normal form first; then with tan written as sin/cos and
    sums of angles expanded; last, numerically at sampled configurations (an identity our normal form
    does not see, such as sin(phi + psi) cos(phi) - ..., must not stop a valid model)."""
    if trig_normal(expr, robot.q.q) == 0:
        return True
    e = sp.expand_trig(sp.sympify(expr).replace(sp.tan, lambda a: sp.sin(a) / sp.cos(a)))
    if trig_normal(e, robot.q.q) == 0:
        return True
    vals = _numeric(robot, sp.Matrix([expr]))
    return bool(np.all(np.isfinite(vals)) and np.abs(vals).max() < 1e-9)


def check_constraints(robot) -> None:
    """A(q) must have full row rank m (eq. 2)."""
    vals = _numeric(robot, robot.A)
    rank = max(int(np.linalg.matrix_rank(a)) for a in vals)
    if rank < robot.m:
        raise ModelError(robot.name, f"A(q) has rank {rank}, expected {robot.m} (its rows must be independent)")


def check_explicit_S(robot, S: sp.Matrix) -> None:
    """An explicit S must satisfy A S = 0 and have full column rank n - m (eq. 4)."""
    AS = robot.A * S
    for i in range(AS.rows):
        for j in range(AS.cols):
            if not vanishes(robot, AS[i, j]):
                raise ModelError(
                    robot.name, f"A(q) S(q) is not zero: entry ({i + 1}, {j + 1}) is {sp.sstr(AS[i, j])}"
                )
    vals = _numeric(robot, S)
    rank = min(int(np.linalg.matrix_rank(s)) for s in vals)
    if rank < S.cols:
        raise ModelError(robot.name, f"S(q) has rank {rank}, expected {S.cols} (its columns must be independent)")


def check_mass_matrix(robot, M: sp.Matrix) -> None:
    """M(q) symmetric (symbolically) and positive-definite at sampled configurations (Property 1)."""
    for i in range(M.rows):
        for j in range(i + 1, M.cols):
            if not vanishes(robot, M[i, j] - M[j, i]):
                raise ModelError(robot.name, f"M(q) is not symmetric: M[{i + 1},{j + 1}] != M[{j + 1},{i + 1}]")
    for k, m in enumerate(_numeric(robot, M)):
        eig = np.linalg.eigvalsh(m)
        if not np.all(np.isfinite(eig)) or eig.min() <= 1e-12 * max(1.0, abs(eig).max()):
            raise ModelError(
                robot.name,
                f"M(q) is not positive-definite at sampled configuration {k + 1} "
                f"(smallest eigenvalue {eig.min():.3g})",
            )


def check_input_matrix(robot, B_bar: sp.Matrix) -> None:
    """B_bar = S^T B must be square, free of unknown parameters and nonsingular (Assumption III.2)."""
    if B_bar.rows != B_bar.cols:
        raise ModelError(
            robot.name,
            f"B_bar is {B_bar.rows}x{B_bar.cols}; the paper's case r = n - m needs {B_bar.rows} inputs",
        )
    bad = sorted(str(u) for u in B_bar.free_symbols & set(robot.unknown))
    if bad:
        raise ModelError(
            robot.name, f"B_bar contains the unknown parameter(s) {', '.join(bad)} (Assumption III.2)"
        )
    dets = [np.linalg.cond(b) for b in _numeric(robot, B_bar)]
    if max(dets) > 1e12:
        raise ModelError(robot.name, "B_bar is singular (Assumption III.2)")
