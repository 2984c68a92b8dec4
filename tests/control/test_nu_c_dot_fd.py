"""nu_c_dot (exact, symbolic) against a central finite difference of nu_c along the closed-loop flow."""

import numpy as np

import nhcodegen


def test_nu_c_dot_matches_finite_difference_along_flow():
    g = nhcodegen.load("diffdrive")
    rng = np.random.default_rng(11)
    phys = np.array([g.PHYSICAL_DEFAULTS[k] for k in g.PHYSICAL_NAMES])
    gains = np.array([g.DESIGN_DEFAULTS[k] for k in g.DESIGN_NAMES])
    params = np.concatenate([phys, gains])
    for _ in range(30):
        x = np.concatenate([rng.uniform(-1, 1, 5), rng.uniform(-3, 3, 2), rng.uniform(-1, 1, 3),
                            rng.uniform(0.3, 8, 2), rng.uniform(0, 0.3, 4), rng.uniform(-0.5, 0.5, 3)])
        u, u_dot = rng.uniform(-1, 1, 2), rng.uniform(-1, 1, 2)

        def nu_c_at(h, x=x, u=u, u_dot=u_dot):
            # move the state along its flow and the reference inputs along their derivative
            xh = x + h * g.closed_loop_rhs(x, np.concatenate([u, u_dot]), params)
            return g.nu_c(xh[:5], xh[7:10], xh[10:12], u + h * u_dot, gains)

        h = 1e-6
        fd = (nu_c_at(h) - nu_c_at(-h)) / (2 * h)
        q_dot = g.S(x[:5], phys) @ x[5:7]
        exact = g.nu_c_dot(x[:5], q_dot, x[7:10], x[10:12], u, u_dot, gains)
        np.testing.assert_allclose(exact, fd, rtol=1e-6, atol=1e-6)
