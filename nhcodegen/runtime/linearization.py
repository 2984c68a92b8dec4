"""Linearization of a generated plant about a steady motion, in its minimal coordinates.

A steady motion is a state x0 = (q0, nu0) with nu_dot = 0 under the torque u0 (the bicycle running
upright and straight at speed v: only x, y, psi and the wheel angles change). The deviations obey
d(dx)/dt = J dx + B du with J = d plant_rhs / dx at x0, exact from the generated CasADi graph (AD, not
a finite difference). That J is larger than the motion needs: it carries

- **ignorable coordinates**: coordinates on which neither nu_dot nor the rates of the kept
  coordinates depend (the bicycle's x, y, psi and wheel angles); found as the fixed point that starts
  from the coordinates nu_dot depends on and adds those the kept rates depend on, judged at x0 and
  at random points near it;
- **holonomic constraints** f(q) = 0 (``Robot(holonomic=...)``): the motion stays on f = 0, so the
  deviations of the kept coordinates lie in the kernel of df/dq; one kept coordinate per constraint
  (the one with the largest gradient entry among those that are not independent velocities, e.g. the
  bicycle's pitch) is written in the others;
- **conserved velocities**: an entry of nu whose row and column of the reduced J both vanish (the
  forward speed of a steady run): a zero eigenvalue, dropped and named.

What is left is the linearization in minimal coordinates (the bicycle's lean-steer system: lean,
steer and their rates, the benchmark's M q_ddot + v C1 q_dot + (g K0 + v^2 K2) q = f).
"""

from __future__ import annotations

import functools
from dataclasses import dataclass, field

import numpy as np

from nhcodegen.errors import InputError, NhcodegenError
from nhcodegen.runtime.scenario_values import physical_values


@dataclass(frozen=True)
class SteadyLinearization:
    """d(dz)/dt = A dz + B du in the minimal coordinates z (names ``states``) of a steady motion."""

    A: np.ndarray
    B: np.ndarray
    states: tuple[str, ...]
    inputs: tuple[str, ...]
    #: what was dropped and why: name -> "ignorable" | "holonomic (written in ...)" | "conserved velocity"
    dropped: dict[str, str] = field(default_factory=dict)
    #: plant_rhs at the steady motion (q_dot, nu_dot with nu_dot = 0)
    rate: np.ndarray = field(default_factory=lambda: np.zeros(0))

    @property
    def eigenvalues(self) -> np.ndarray:
        """The eigenvalues of A, sorted by real part then imaginary part."""
        ev = np.linalg.eigvals(self.A)
        return ev[np.lexsort((ev.imag, ev.real))]


def _model_functions(robot: str):
    import casadi as ca

    from nhcodegen.runtime.loader import load

    m = load(robot, "python")
    if "plant_rhs" not in m.FUNCTIONS:
        raise NhcodegenError(f"{robot}: no generated plant_rhs to linearize")
    return ca, m


@functools.lru_cache(maxsize=16)
def _jacobian(robot: str, p: tuple):
    """(x, u) -> (plant_rhs, d/dx, d/du) for the physical parameters p, built once per robot and p."""
    ca, m = _model_functions(robot)
    f = m.casadi("plant_rhs")
    x, u = ca.SX.sym("x", len(m.Q_NAMES) + len(m.NU_NAMES)), ca.SX.sym("u", len(m.TAU_NAMES))
    out = f(x, u, ca.DM(list(p)))
    return ca.Function("lin", [x, u], [out, ca.jacobian(out, x), ca.jacobian(out, u)])


def steady_linearization(robot: str, x0, u0=None, physical=None, tol: float = 1e-9,
                         keep: tuple[str, ...] = ()) -> SteadyLinearization:
    """The plant of ``robot`` linearized about the steady motion through (x0, u0), in minimal coordinates.

    Args:
        robot: a generated robot with a plant.
        x0: (q0, nu0) in Q_NAMES + NU_NAMES order; nu_dot there must vanish (else InputError).
        u0: the torque (default zero), TAU_NAMES order.
        physical: the physical parameters, a dict by name over PHYSICAL_DEFAULTS or None.
        tol: relative threshold below which a derivative counts as zero.
        keep: names of coordinates or velocities never dropped.
    """
    ca, m = _model_functions(robot)
    qn, nun, taun = tuple(m.Q_NAMES), tuple(m.NU_NAMES), tuple(m.TAU_NAMES)
    nq, nnu = len(qn), len(nun)
    values = physical_values(m, robot, physical)
    p = np.array([values[k] for k in m.PHYSICAL_NAMES], dtype=float)
    x0 = np.asarray(x0, dtype=float).ravel()
    u0 = np.zeros(len(taun)) if u0 is None else np.asarray(u0, dtype=float).ravel()
    if x0.size != nq + nnu or not np.all(np.isfinite(x0)):
        raise InputError(f"{robot}: x0 must be {nq + nnu} finite numbers ({', '.join((*qn, *nun))})")
    if u0.size != len(taun) or not np.all(np.isfinite(u0)):
        raise InputError(f"{robot}: u0 must be {len(taun)} finite numbers ({', '.join(taun)})")
    jac = _jacobian(robot, tuple(p.tolist()))
    rate, J, Bu = (np.array(v, dtype=float) for v in jac(x0, u0))
    rate = rate.ravel()
    scale = max(1.0, float(np.abs(J).max()))
    nu_dot = rate[nq:]
    if np.abs(nu_dot).max(initial=0.0) > tol * scale:
        k = int(np.argmax(np.abs(nu_dot)))
        raise InputError(f"{robot}: x0 is not a steady motion: {nun[k]}_dot = {nu_dot[k]:.3g} (must be 0)")
    # ignorable coordinates: the dependence pattern at x0 and at points near it
    rng = np.random.default_rng(25)
    pattern = np.abs(J) > tol * scale
    for _ in range(3):
        xp = x0 + 1e-3 * rng.standard_normal(x0.size)
        Jp = np.array(jac(xp, u0)[1], dtype=float)
        pattern |= np.abs(Jp) > tol * max(1.0, float(np.abs(Jp).max()))
    kept = {k for k in range(nq) if pattern[nq:, k].any()} | {qn.index(n) for n in keep if n in qn}
    while True:
        more = {k for k in range(nq) if k not in kept and any(pattern[j, k] for j in kept)}
        if not more:
            break
        kept |= more
    K = sorted(kept)
    dropped = {qn[k]: "ignorable" for k in range(nq) if k not in kept}
    # holonomic constraints: the tangent space of f(q) = 0 in the kept coordinates
    T = np.eye(len(K))
    ind = list(range(len(K)))
    if "holonomic" in m.FUNCTIONS:
        h = m.casadi("holonomic")
        qs = ca.SX.sym("q", nq)
        F = np.array(ca.Function("dh", [qs], [ca.jacobian(h(qs, p), qs)])(x0[:nq]), dtype=float)
        if np.abs(np.array(h(x0[:nq], p), dtype=float)).max() > 1e-9:
            raise InputError(f"{robot}: x0 violates the holonomic constraints (f(q0) != 0): make it consistent first")
        FK = F[:, K]
        nu_coords = set(getattr(m, "NU_INDEX", ()) or ())
        dep: list[int] = []
        work = FK.copy()
        for r in range(work.shape[0]):
            cand = [c for c in range(len(K)) if c not in dep and K[c] not in nu_coords and qn[K[c]] not in keep]
            if not cand:
                cand = [c for c in range(len(K)) if c not in dep]
            c = max(cand, key=lambda c: abs(work[r, c]))
            if abs(work[r, c]) <= tol * max(1.0, float(np.abs(F).max())):
                continue  # this constraint does not restrict the kept coordinates
            dep.append(c)
            work = work - np.outer(work[:, c] / work[r, c], work[r]) * (np.arange(work.shape[0]) != r)[:, None]
        ind = [c for c in range(len(K)) if c not in dep]
        if dep:
            Fd, Fi = FK[:, dep], FK[:, ind]
            T = np.zeros((len(K), len(ind)))
            T[ind, range(len(ind))] = 1.0
            T[dep, :] = -np.linalg.lstsq(Fd, Fi, rcond=None)[0]
            written_in = ", ".join(qn[K[c]] for c in ind)
            for c in dep:
                dropped[qn[K[c]]] = f"holonomic (written in {written_in})"
    Kq = [K[c] for c in ind]
    nus = list(range(nq, nq + nnu))
    A = np.block([[J[np.ix_(Kq, K)] @ T, J[np.ix_(Kq, nus)]], [J[np.ix_(nus, K)] @ T, J[np.ix_(nus, nus)]]])
    Bm = np.vstack([Bu[Kq, :], Bu[nus, :]])
    names = [qn[k] for k in Kq] + list(nun)
    A, Bm, names = _integrals(A, Bm, names, len(Kq), set(getattr(m, "NU_INDEX", ()) or ()), qn, keep, dropped, tol)
    # conserved velocities: row and column zero
    sA = max(1.0, float(np.abs(A).max()))
    keep_idx = []
    for i, n in enumerate(names):
        if i >= len(Kq) and n not in keep and np.abs(A[i]).max() <= tol * sA and np.abs(A[:, i]).max() <= tol * sA:
            dropped[n] = "conserved velocity"
            continue
        keep_idx.append(i)
    A = A[np.ix_(keep_idx, keep_idx)]
    Bm = Bm[keep_idx]
    return SteadyLinearization(A=A, B=Bm, states=tuple(names[i] for i in keep_idx), inputs=taun,
                               dropped=dropped, rate=rate)


def _integrals(A, B, names, n_coord: int, nu_coords: set, qn, keep, dropped: dict, tol: float):
    """Drop a coordinate for each linear integral of the coordinates: w with w^T (rows of the
    coordinates' rates) = 0, so that d/dt (w^T dq) = 0 whatever the deviation (a velocity constraint
    that is the derivative of a holonomic one, given as a row of A instead of ``Robot(holonomic=...)``:
    its level set w^T dq = 0 is invariant). Only the kinematic rows are used, so a dynamic eigenvalue
    passing through zero (the bicycle's capsize speed) is never mistaken for one. The coordinate
    dropped is the one with the largest |w| among those whose rates are not independent velocities."""
    names = list(names)
    while n_coord > 0:
        rows = np.hstack([A[:n_coord], B[:n_coord]])
        U, sv, _ = np.linalg.svd(rows)
        scale = max(1.0, float(sv.max(initial=0.0)))
        rank = int((sv > tol * scale).sum())
        if rank >= n_coord:
            break
        w = U[:, rank]  # w^T rows = 0
        cand = [i for i in range(n_coord) if names[i] not in keep and list(qn).index(names[i]) not in nu_coords]
        cand = cand or [i for i in range(n_coord) if names[i] not in keep]
        if not cand or np.abs(w[cand]).max() <= 1e-9:
            break
        d = max(cand, key=lambda i: abs(w[i]))
        rest = [i for i in range(len(names)) if i != d]
        T = np.zeros((len(names), len(rest)))
        T[rest, range(len(rest))] = 1.0
        T[d, :] = [-w[i] / w[d] if i < n_coord else 0.0 for i in rest]
        A, B = A[rest] @ T, B[rest]
        dropped[names[d]] = f"integral of a velocity constraint (written in {', '.join(names[i] for i in rest[:n_coord - 1])})"
        names = [names[i] for i in rest]
        n_coord -= 1
    return A, B, names


def redundant_coordinates(J: np.ndarray, B: np.ndarray, names, nq: int, keep=(), tol: float = 1e-9) -> list[int]:
    """Coordinates (indices < nq) that are integrals of what other coordinates integrate already: no
    equation depends on q_k (its column of J is zero) and its row of [J B] is a combination of the other
    coordinates' rows, so a combination of the q's is constant along every deviation (an uncontrollable
    mode, e.g. a wheel angle of the paper's robot beside x and phi). Chosen from the last coordinate
    backwards, never those in ``keep``; returns their indices."""
    rows = np.hstack([J, B])
    scale = max(1.0, float(np.abs(rows).max(initial=0.0)))
    left = list(range(nq))
    out: list[int] = []
    for k in reversed(range(nq)):
        if names[k] in keep or np.abs(J[:, k]).max() > tol * scale:
            continue
        others = [j for j in left if j != k]
        if not others:
            continue
        Ro = rows[others].T
        coef, *_ = np.linalg.lstsq(Ro, rows[k], rcond=None)
        if np.abs(Ro @ coef - rows[k]).max() <= tol * scale:
            out.append(k)
            left.remove(k)
    return sorted(out)


def uncontrollable_directions(A: np.ndarray, B: np.ndarray, tol: float = 1e-9) -> np.ndarray:
    """An orthonormal basis (rows) of the directions the controllable subspace of (A, B) misses.

    The subspace is built as in the controllability staircase form (Van Dooren): an orthonormal basis
    of range(B), then at each step the part of A times the newest directions orthogonal to all found
    so far, with a singular value counted as a new direction when above ``tol`` times max(1, |B|) for
    range(B) and max(1, |A|) for A's steps (A acts on unit vectors).
    Unlike the rank of [B, AB, ..., A^(n-1) B], whose columns grow like |A|^k (the bicycle at 5 m/s:
    4.7e8, and real directions of 0.03 counted as zero), every test is at the scale of A and B."""
    n = A.shape[0]
    scale_A = tol * max(1.0, float(np.linalg.norm(A, 2)) if n else 0.0)
    scale_B = tol * max(1.0, float(np.linalg.norm(B, 2)) if B.size else 0.0)

    def new_directions(M: np.ndarray, basis: np.ndarray, scale: float) -> np.ndarray:
        for _ in range(2):  # Gram-Schmidt twice: orthogonal to working precision
            M = M - basis @ (basis.T @ M)
        if M.size == 0:
            return np.zeros((n, 0))
        U, s, _ = np.linalg.svd(M, full_matrices=False)
        return U[:, : int((s > scale).sum())]

    basis = new_directions(B, np.zeros((n, 0)), scale_B)  # range(B) at the scale of B
    newest = basis
    while newest.shape[1] and basis.shape[1] < n:
        newest = new_directions(A @ newest, basis, scale_A)  # A times unit directions: at the scale of A
        basis = np.hstack([basis, newest])
    if basis.shape[1] >= n:
        return np.zeros((0, n))
    U, _, _ = np.linalg.svd(basis, full_matrices=True)
    return U[:, basis.shape[1]:].T
