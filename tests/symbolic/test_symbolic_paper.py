"""The two-wheeled robot's S, M_bar, V_bar, B_bar, p and theta against the printed eqs. (28)-(30), (52)-(55)."""

import sympy as sp

b, d, r, m_c, m_w, I_c, I_w, I_m = sp.symbols("b d r m_c m_w I_c I_w I_m")
phi, phi_dot = sp.symbols("phi phi_dot")
m = m_c + 2 * m_w
I = m_c * d**2 + 2 * m_w * b**2 + I_c + 2 * I_m
c, s = sp.cos(phi), sp.sin(phi)


def zero(expr) -> bool:
    return sp.simplify(sp.sympify(expr)) == 0


def assert_matrix_equal(a, b):
    assert a.shape == b.shape
    for i in range(a.rows):
        for j in range(a.cols):
            assert zero(a[i, j] - b[i, j]), (i, j, a[i, j], b[i, j])


def test_S_eq28_with_fifth_row(diffdrive):
    S28 = sp.Matrix([[r / 2 * c, r / 2 * c], [r / 2 * s, r / 2 * s], [r / (2 * b), -r / (2 * b)], [1, 0], [0, 1]])
    assert_matrix_equal(diffdrive.derivation.S, S28)


def test_M_bar_V_bar_B_bar_eq29(diffdrive):
    D = diffdrive.derivation
    k = r**2 / (4 * b**2)
    M29 = sp.Matrix([[k * (m * b**2 + I) + I_w, k * (m * b**2 - I)], [k * (m * b**2 - I), k * (m * b**2 + I) + I_w]])
    V29 = sp.Matrix([[0, r**2 / (2 * b) * m_c * d * phi_dot], [-r**2 / (2 * b) * m_c * d * phi_dot, 0]])
    assert_matrix_equal(D.M_bar, M29)
    assert_matrix_equal(D.V_bar, V29)
    assert_matrix_equal(D.B_bar, sp.eye(2))
    assert_matrix_equal(D.G_bar, sp.zeros(2, 1))


def test_p_is_the_papers_p1_p2_p3(diffdrive):
    p = diffdrive.derivation.p
    assert list(p) == ["p1", "p2", "p3"]
    expected = [r**2 / (4 * b**2) * (m * b**2 + I) + I_w, r**2 / (4 * b**2) * (m * b**2 - I), r**2 / (2 * b) * m_c * d]
    for got, want in zip(p.values(), expected, strict=True):
        assert zero(got - want), (got, want)


def test_regressor_is_eq52(diffdrive):
    nu1, nu2, nu1_dot, nu2_dot = sp.symbols("nu1 nu2 nu1_dot nu2_dot")
    Y52 = sp.Matrix([[nu1_dot, nu2_dot, phi_dot * nu2], [nu2_dot, nu1_dot, -phi_dot * nu1]])
    assert_matrix_equal(diffdrive.derivation.Y, Y52)


def test_theta_and_sigma_of_notes(diffdrive):
    D = diffdrive.derivation
    th = D.theta
    assert list(th) == ["theta11", "theta12", "theta21", "theta22"]
    for name, want in zip(th, [r / 2, r / (2 * b), r / 2, r / (2 * b)], strict=True):
        assert zero(th[name] - want)
    k = D.kinematic
    e = lambda *v: sp.Matrix(v)  # noqa: E731
    assert_matrix_equal(k.sigma0[0], e(0, 0, 0, 1, 0))
    assert_matrix_equal(k.sigma0[1], e(0, 0, 0, 0, 1))
    assert_matrix_equal(k.sigma[0][0], e(c, s, 0, 0, 0))
    assert_matrix_equal(k.sigma[0][1], e(0, 0, 1, 0, 0))
    assert_matrix_equal(k.sigma[1][0], e(c, s, 0, 0, 0))
    assert_matrix_equal(k.sigma[1][1], e(0, 0, -1, 0, 0))
    # and S(q, theta) rebuilt from them is S
    assert_matrix_equal(k.S_of([[r / 2, r / (2 * b)], [r / 2, r / (2 * b)]]), D.S)


def test_true_values_of_notes(diffdrive):
    """The table of docs/paper-notes.md: a1 = 6.6667, a2 = 5, p = (0.37955, -0.01455, 0.135), theta = (0.075, 0.1)."""
    D = diffdrive.derivation
    vals = D.robot.parameters
    p = [float(v.subs(vals)) for v in D.p.values()]
    assert abs(p[0] - 0.37955) < 1e-5 and abs(p[1] + 0.01455) < 1e-5 and abs(p[2] - 0.135) < 1e-12
    th = [float(v.subs(vals)) for v in D.theta.values()]
    assert max(abs(a - b) for a, b in zip(th, [0.075, 0.1, 0.075, 0.1], strict=True)) < 1e-15
