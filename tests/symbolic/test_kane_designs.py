"""KanesMethod oracles (tests/kane_models.py) for diffdrive_offset and tractor_trailer: the generated
plant's nu_dot = M_bar^-1 (B_bar tau - V_bar nu - G_bar) equals KanesMethod's at random states."""

import numpy as np
import pytest
from kane_models import kane

import nhcodegen

KANE_PARAMS = ("b", "d_x", "d_y", "r", "m_c", "m_w", "I_c", "I_w", "I_m", "m_t", "I_t", "h", "L")


@pytest.mark.parametrize("name,trailer", [("diffdrive_offset", False), ("tractor_trailer", True)])
def test_kane_oracle(name, trailer):
    f, n = kane(trailer)
    gen = nhcodegen.load(name)
    rng = np.random.default_rng(11)
    for _ in range(20):
        phys = {k: gen.PHYSICAL_DEFAULTS[k] * rng.uniform(0.7, 1.3) for k in gen.PHYSICAL_NAMES}
        vals = {"d_x": phys.get("d", 0.0), "d_y": 0.0, "m_t": 0.0, "I_t": 0.0, "h": 0.0, "L": 1.0, **phys}
        q = rng.uniform(-2, 2, n)
        nu = rng.uniform(-3, 3, 2)
        tau = rng.uniform(-2, 2, 2)
        ph = np.array([phys[k] for k in gen.PHYSICAL_NAMES])
        u = gen.S(q, ph) @ nu  # constraint-consistent speeds
        MM, F = f(*q, *u, *(vals[k] for k in KANE_PARAMS), *tau)
        sol = np.linalg.solve(np.array(MM, dtype=float), np.array(F, dtype=float).ravel())[n:n + 2]
        rhs = gen.plant_rhs(np.concatenate([q, nu]), tau, ph)
        np.testing.assert_allclose(rhs[-2:], sol, rtol=1e-10, atol=1e-12)
