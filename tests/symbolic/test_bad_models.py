"""Each check of the derivation stops a deliberately broken model with a message naming the item."""

import pytest
import sympy as sp
from broken_robots import dd, diffdrive, uni, unicycle
from conftest import ROOT

from nhcodegen.errors import ModelError
from nhcodegen.model import Coordinates, Robot
from nhcodegen.pipeline import derive_file
from nhcodegen.symbolic.derivation import derive


def expect(robot_or_thunk, *fragments):
    with pytest.raises(ModelError) as info:
        r = robot_or_thunk() if callable(robot_or_thunk) else robot_or_thunk
        derive(r)
    msg = str(info.value)
    assert msg.startswith("broken: "), msg
    for f in fragments:
        assert f in msg, msg
    assert "\n" not in msg


def test_A_rank_deficient():
    A = dd.A.copy()
    A[2, :] = A[1, :]
    expect(diffdrive(A=A), "A(q) has rank 2, expected 3")


def test_A_rank_deficient_meets_a_library_controller_first():
    """A description's library controller (derive/diffdrive.py's) looks for S before the derivation
    runs: dependent rows of A(q) say so there too, not "choose other independent velocities"."""
    from nhcodegen.control import library

    A = dd.A.copy()
    A[2, :] = A[1, :]
    robot = diffdrive(A=A, pose=dd.robot.pose)
    with pytest.raises(ModelError, match=r"^broken: A\(q\) has rank 2, expected 3"):
        library.paper(robot)


def test_an_unknown_named_twice():
    expect(lambda: diffdrive(unknown=[*dd.robot.unknown, dd.robot.unknown[0]]), f"unknown names {dd.robot.unknown[0]} twice")


def test_explicit_S_not_in_null_space():
    S = uni.S.copy()
    S[2, 1] = 0
    S[1, 0] = 0
    expect(unicycle(S=S), "A(q) S(q) is not zero", "entry (1, 1)")


def test_explicit_S_rank_deficient():
    c, s = sp.cos(uni.phi), sp.sin(uni.phi)
    expect(unicycle(S=sp.Matrix([[c, c], [s, s], [0, 0]])), "S(q) has rank 1, expected 2")


def test_independent_velocities_leave_A_singular():
    # x_dot and y_dot cannot both be independent: the no-side-slip row then has no dependent part
    expect(lambda: diffdrive(independent_velocities=[dd.x, dd.y]), "remaining columns of A(q) are singular")


def test_M_not_symmetric():
    m, I = uni.m, uni.I
    M = sp.Matrix([[m, 0, 1], [0, m, 0], [0, 0, I]])
    expect(unicycle(T=None, M=M), "M(q) is not symmetric", "M[1,3]")


def test_M_not_positive_definite():
    expect(unicycle(parameters={uni.m: -1.0, uni.I: 2.0}), "M(q) is not positive-definite")


def test_unknown_parameter_enters_nonlinearly():
    k, g = sp.symbols("k g")
    params = {**uni.robot.parameters, k: 2.0, g: 9.81}
    expect(unicycle(U=uni.m * g * sp.sin(k * uni.x), parameters=params, unknown=[uni.m, uni.I, k]),
           "parameter 'k' enters M_bar nu_dot + V_bar nu + G_bar non-linearly")


def test_B_bar_singular():
    B = sp.Matrix([[0, 0], [0, 0], [0, 0], [1, 1], [1, 1]])
    expect(diffdrive(B=B), "B_bar is singular")


def test_B_bar_with_unknown_parameter():
    B = sp.Matrix([[0, 0], [0, 0], [0, 0], [dd.r, 0], [0, 1]])
    expect(diffdrive(B=B), "B_bar contains the unknown parameter(s) r", "Assumption III.2")


def test_description_errors():
    with pytest.raises(ModelError, match="A\\(q\\) has 4 columns, expected 5"):
        diffdrive(A=dd.A[:, :4])
    with pytest.raises(ModelError, match="undeclared symbol"):
        diffdrive(T=dd.T + sp.Symbol("zeta") * dd.x_dot**2)
    with pytest.raises(ModelError, match="unknown parameter 'q0' is not among the parameters"):
        diffdrive(unknown=[sp.Symbol("q0")])
    with pytest.raises(ModelError, match="nu has 3 entries, expected n - m"):
        diffdrive(independent_velocities=[dd.phi, dd.theta_r, dd.theta_l])
    with pytest.raises(ModelError, match="either the kinetic energy T or the mass matrix M"):
        Robot(name="broken", q=Coordinates("x"), A=sp.zeros(0, 1), B=sp.Matrix([[1]]), parameters={},
              independent_velocities=[sp.Symbol("x")])


def test_failed_derivation_leaves_generated_untouched(tmp_path):
    """A broken description must not leave a half-written generated/<robot>/ folder."""
    good = tmp_path / "derive"
    good.mkdir()
    (good / "uni.py").write_text((ROOT / "derive" / "unicycle.py").read_text().replace('name="unicycle"', 'name="uni"'))
    out = tmp_path / "generated"
    derive_file(good / "uni.py", out)
    before = {p.name: p.read_bytes() for p in (out / "uni").iterdir()}
    (good / "uni.py").write_text((good / "uni.py").read_text().replace("S=S,", "S=sp.Matrix([[c, c], [s, s], [0, 0]]),"))
    # the library's Kanayama law meets the broken S first: (v, w) = J nu with J singular
    with pytest.raises(ModelError, match=r"S\(q\) has rank 1|J nu with J = .* singular"):
        derive_file(good / "uni.py", out)
    after = {p.name: p.read_bytes() for p in (out / "uni").iterdir()}
    assert before == after
    assert sorted(p.name for p in out.iterdir()) == ["__init__.py", "uni"]


def test_linear_form_with_function_atoms_in_denominators():
    """Known functions of the signals in denominators (1/cos) stay in Y; unknowns stay in p."""
    from nhcodegen.symbolic.linear import linear_form

    x, psi, m, L = sp.symbols("x psi m L")
    E = sp.Matrix([m * x / sp.cos(psi) ** 2 + x * m / L / sp.cos(psi)])
    f = linear_form(E, [m, L], {x, psi}, model="t", what="E")
    assert f.p == (m, m / L)
    assert sp.simplify(f.Y[0, 0] - x / sp.cos(psi) ** 2) == 0 and sp.simplify(f.Y[0, 1] - x / sp.cos(psi)) == 0
    assert not f.Y.free_symbols & {m, L}
