"""An oracle nobody here wrote: sympy.physics.mechanics (KanesMethod with the velocity constraints).

The two-wheeled robot is modelled afresh from rigid bodies (body with its centre of mass d ahead of
the axle, two wheels spinning about the axle); its independent accelerations must equal the
generated nu_dot = M_bar^-1 (B_bar tau - V_bar nu - G_bar) at random states.
"""


import numpy as np
from kane_diffdrive import kane_diffdrive  # the oracle lives in tests/ (benchmarks run it as a baseline)

import nhcodegen


def _check(name: str, incline: bool):
    f, _ = kane_diffdrive(incline)
    gen = nhcodegen.load(name)
    rng = np.random.default_rng(7)
    phys = np.array([gen.PHYSICAL_DEFAULTS[k] for k in gen.PHYSICAL_NAMES])
    for _ in range(25):
        q = rng.uniform(-2, 2, 5)
        nu = rng.uniform(-3, 3, 2)
        tau = rng.uniform(-2, 2, 2)
        S = gen.S(q, phys)
        u = S @ nu  # constraint-consistent generalized speeds
        vals = dict(zip(gen.PHYSICAL_NAMES, phys, strict=True))
        g_al = [vals.get("g", 0.0), vals.get("alpha", 0.0)]
        MM, F = f(*q, *u, *phys[:8], *g_al, *tau)
        MM, F = np.array(MM, dtype=float), np.array(F, dtype=float).ravel()
        # KanesMethod orders the speeds independent first: u_dot = (u4, u5, u1, u2, u3)
        sol = np.linalg.solve(MM, F)[5:7]
        rhs = gen.plant_rhs(np.concatenate([q, nu]), tau, phys)
        np.testing.assert_allclose(rhs[-2:], sol, rtol=1e-10, atol=1e-12)


def test_kane_oracle_diffdrive():
    _check("diffdrive", incline=False)


def test_kane_oracle_incline():
    _check("diffdrive_incline", incline=True)
