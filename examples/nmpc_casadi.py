"""Nonlinear MPC with casadi.Opti on the generated dynamics of the two-wheeled robot.

The prediction model is the generated plant (eqs. 4-5) as a casadi.Function,
``nhcodegen.load("diffdrive").casadi("plant_rhs")``: states (q, nu), inputs tau. Every ``dt`` the
controller solves a multiple-shooting NLP over ``horizon`` steps (RK4 of plant_rhs) that tracks the
reference robot of the paper's experiment (Section IV-D: accelerate, then 0.5 m/s straight), with
torque bounds, and applies the first torque; the "real" robot is the same plant integrated finely.
Unlike the adaptive controller of Theorem III.1, this controller is given the true parameters.

    .venv/bin/python examples/nmpc_casadi.py [--t-end 10] [--plot nmpc.png]
"""

from __future__ import annotations

import argparse
import itertools
import time

import casadi as ca
import numpy as np

import nhcodegen
from nhcodegen.runtime.simulation.scenario_schema import load_scenario

ROBOT = "diffdrive"


def reference_trajectory(model, t: np.ndarray, q_r0, substeps: int = 10) -> np.ndarray:
    """q_r at the times t: the reference robot (eq. 33, generated reference_rhs) under the paper's
    v_r, w_r, integrated by RK4."""
    ref, design = load_scenario("fukao2000").reference, np.array(list(model.DESIGN_DEFAULTS.values()))
    out = [np.asarray(q_r0, dtype=float)]
    for t0, t1 in itertools.pairwise(t):
        q, h = out[-1].copy(), (t1 - t0) / substeps
        for k in range(substeps):
            s = t0 + k * h
            u0, um, u1 = (ref(s + c * h)[:2] for c in (0.0, 0.5, 1.0))
            k1 = model.reference_rhs(q, u0, design)
            k2 = model.reference_rhs(q + h / 2 * k1, um, design)
            k3 = model.reference_rhs(q + h / 2 * k2, um, design)
            k4 = model.reference_rhs(q + h * k3, u1, design)
            q = q + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
        out.append(q)
    return np.array(out)


def rk4(f, x, u, p, h):
    k1 = f(x, u, p)
    k2 = f(x + h / 2 * k1, u, p)
    k3 = f(x + h / 2 * k2, u, p)
    k4 = f(x + h * k3, u, p)
    return x + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)


class NMPC:
    """min sum_k |p_k - p_r,k|^2 + w_phi (1 - cos(phi_k - phi_r,k)) + w_tau |tau_k|^2 over the horizon,
    subject to x_{k+1} = RK4(plant_rhs)(x_k, tau_k) and |tau| <= tau_max (multiple shooting)."""

    def __init__(self, model, physical, dt: float, horizon: int, tau_max: float = 20.0,
                 w_phi: float = 1.0, w_tau: float = 1e-4) -> None:
        f = model.casadi("plant_rhs")
        nx, nu = f.size1_in(0), f.size1_in(1)
        self.opti = opti = ca.Opti()
        self.X = opti.variable(nx, horizon + 1)
        self.U = opti.variable(nu, horizon)
        self.x0 = opti.parameter(nx)
        self.q_r = opti.parameter(3, horizon + 1)
        p = ca.DM(physical)
        cost = 0
        for k in range(horizon + 1):
            x = self.X[:, k]
            cost += (x[0] - self.q_r[0, k]) ** 2 + (x[1] - self.q_r[1, k]) ** 2
            cost += w_phi * (1 - ca.cos(x[2] - self.q_r[2, k]))
            if k < horizon:
                cost += w_tau * ca.sumsqr(self.U[:, k])
                opti.subject_to(self.X[:, k + 1] == rk4(f, x, self.U[:, k], p, dt))
        opti.subject_to(self.X[:, 0] == self.x0)
        opti.subject_to(opti.bounded(-tau_max, ca.vec(self.U), tau_max))
        opti.minimize(cost)
        opti.solver("ipopt", {"print_time": False, "ipopt.print_level": 0, "ipopt.sb": "yes",
                              "ipopt.max_iter": 200, "ipopt.tol": 1e-8})
        self.horizon = horizon

    def __call__(self, x0, q_r_window):
        """The first torque of the optimal plan from state x0 for the reference window (3, horizon + 1)."""
        o = self.opti
        o.set_value(self.x0, x0)
        o.set_value(self.q_r, q_r_window)
        sol = o.solve()
        X, U = sol.value(self.X), sol.value(self.U).reshape(-1, self.horizon)
        # warm start of the next solve: the plan shifted by one step
        o.set_initial(self.X, np.hstack([X[:, 1:], X[:, -1:]]))
        o.set_initial(self.U, np.hstack([U[:, 1:], U[:, -1:]]))
        return U[:, 0], sol.stats()["iter_count"]


def run(t_end: float = 10.0, dt: float = 0.1, horizon: int = 15, plant_substeps: int = 20,
        x0=(0.0, -0.5, 0.0, 0.0, 0.0, 0.0, 0.0)) -> dict:
    """The closed loop: NMPC every dt, the robot simulated at dt / plant_substeps (RK4 of the
    generated plant_rhs, Python backend). Returns t, states, q_r, errors (e1, e2, e3 of eq. 34,
    generated ``errors``), torques, solver iterations and the wall time."""
    model = nhcodegen.load(ROBOT)
    physical = np.array(list(model.PHYSICAL_DEFAULTS.values()))
    design = np.array(list(model.DESIGN_DEFAULTS.values()))
    n = round(t_end / dt)
    t = dt * np.arange(n + horizon + 1)
    q_r = reference_trajectory(model, t, np.zeros(3))
    mpc = NMPC(model, physical, dt, horizon)
    x = np.asarray(x0, dtype=float)
    states, taus, iters = [x], [], []
    start = time.perf_counter()
    for k in range(n):
        tau, it = mpc(x, q_r[k:k + horizon + 1].T)
        h = dt / plant_substeps
        for _ in range(plant_substeps):
            x = rk4(model.plant_rhs, x, tau, physical, h)
        states.append(x)
        taus.append(tau)
        iters.append(it)
    wall = time.perf_counter() - start
    states = np.array(states)
    nq = len(model.Q_NAMES)
    errors = np.array([model.errors(s[:nq], r, design) for s, r in zip(states, q_r[: n + 1], strict=True)])
    return {"t": t[: n + 1], "states": states, "q_r": q_r[: n + 1], "errors": errors, "tau": np.array(taus),
            "iterations": np.array(iters), "wall_time": wall}


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--t-end", type=float, default=10.0, help="seconds to track (default 10)")
    ap.add_argument("--plot", help="write the x-y path and the errors to this image")
    args = ap.parse_args(argv)
    res = run(args.t_end)
    e, t = res["errors"], res["t"]
    print(f"NMPC on {ROBOT}: {len(t) - 1} solves in {res['wall_time']:.2f} s "
          f"(median {int(np.median(res['iterations']))} IPOPT iterations)")
    for s in np.linspace(0, t[-1], 5):
        k = int(np.argmin(np.abs(t - s)))
        print(f"  t = {t[k]:5.2f} s  e1 = {e[k, 0]:+.4f} m  e2 = {e[k, 1]:+.4f} m  e3 = {e[k, 2]:+.4f} rad")
    if args.plot:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt

        fig, (a, b) = plt.subplots(1, 2, figsize=(10, 4))
        a.plot(res["q_r"][:, 0], res["q_r"][:, 1], "k--", label="reference")
        a.plot(res["states"][:, 0], res["states"][:, 1], label="robot (NMPC)")
        a.set_xlabel("x [m]")
        a.set_ylabel("y [m]")
        a.axis("equal")
        a.legend()
        b.plot(t, e, label=["e1 [m]", "e2 [m]", "e3 [rad]"])
        b.set_xlabel("t [s]")
        b.legend()
        fig.tight_layout()
        fig.savefig(args.plot, dpi=100)
        print(f"wrote {args.plot}")


if __name__ == "__main__":
    main()
