"""A controller's gains are its own names: a gain named like a physical parameter (the generated design
vector then carried the parameter's true value, unknown or not, and the gain's default was lost) or a
coordinate is refused, and a domain given to a symbol that has no value in the gains names that."""

import pytest
import sympy as sp

from nhcodegen.control.backstepping import backstepping
from nhcodegen.errors import ControllerError
from nhcodegen.model import Coordinates, KinematicController, Robot
from nhcodegen.symbolic.derivation import derive

q = Coordinates("xs ys phi")
xs, ys, phi = q.q
m, I, L = sp.symbols("m I L")
c, s = sp.cos(phi), sp.sin(phi)
ROBOT = Robot(name="offset", q=q, pose=(xs, ys, phi), A=sp.Matrix([[s, -c, L]]),
              T=m / 2 * ((q.dq[0] + L * s * q.dq[2]) ** 2 + (q.dq[1] - L * c * q.dq[2]) ** 2) + I / 2 * q.dq[2] ** 2, U=0,
              B=sp.Matrix([[c, 0], [s, 0], [0, 1]]), S=sp.Matrix([[c, -L * s], [s, L * c], [0, 1]]),
              parameters={m: 8.0, I: 0.6, L: 0.25}, unknown=[m, I], nu_names=("v", "w"), input_names=("F", "Mz"))
x_r, y_r, u1, u2 = sp.symbols("x_r y_r u1 u2")
K, k_d, gamma, lambda_ = sp.symbols("K k_d gamma lambda_")
E = sp.Matrix([x_r - xs, y_r - ys])
RINV = sp.Matrix([[c, s], [-s / L, c / L]])


def point(gain, **kw):
    return KinematicController(name="point", q_r=(x_r, y_r), q_r_dot=sp.Matrix([u1, u2]), u_r=(u1, u2), a_hat=(), a=(),
                               nu_c=RINV * (sp.Matrix([u1, u2]) + gain * E), T=sp.zeros(0, 1), V1=(E[0]**2 + E[1]**2) / 2,
                               gains={K: 1.0, k_d: 5.0, gamma: 1.0, lambda_: 1.0, **kw.pop("extra", {})}, **kw)


@pytest.mark.parametrize(("symbol", "what"), [(m, "a physical parameter of the robot"),
                                              (L, "a physical parameter of the robot"), (xs, "a coordinate")])
def test_a_gain_named_like_a_parameter_or_coordinate_is_refused(symbol, what):
    D = derive(ROBOT, factor=False)
    with pytest.raises(ControllerError, match=rf"controller 'point': gain '{symbol}' is also {what}; give the gain a name"):
        backstepping(D, point(K * symbol, extra={symbol: 3.0}))


def test_the_design_with_gains_of_their_own_goes_through():
    C = backstepping(derive(ROBOT, factor=False), point(K))
    assert [str(d) for d in C.design] == ["L", "K", "k_d", "gamma", "lambda_"]


def test_a_domain_for_a_symbol_without_a_value_says_so():
    Kx = sp.Symbol("Kx")
    with pytest.raises(ControllerError, match=r"'Kx' has a domain but no value in gains: give gains=\{Kx: \.\.\.\}"):
        point(Kx, domains={Kx: "positive"})


@pytest.mark.parametrize(("name", "what"), [("xs", "'xs' names both a coordinate and a parameter"),
                                            ("phi_dot", "'phi_dot' names both a rate of a coordinate and a parameter"),
                                            ("v", "'v' names both an entry of nu and a parameter"),
                                            ("w_dot", "'w_dot' names both a rate of nu and a parameter"),
                                            ("F", "'F' names both an input and a parameter")])
def test_a_parameter_named_like_a_signal_of_the_robot_is_refused(name, what):
    """A parameter named like a coordinate, a rate, an entry of nu or an input was one symbol with it: the
    generated code read the parameter's value where the state was meant, on both backends alike."""
    from nhcodegen.errors import ModelError

    with pytest.raises(ModelError, match=rf"{what}: give the parameter a name of its own"):
        Robot(name="offset", q=q, pose=(xs, ys, phi), A=ROBOT.A, T=ROBOT.T, U=0, B=ROBOT.B, S=ROBOT.S,
              parameters={m: 8.0, I: 0.6, L: 0.25, sp.Symbol(name): 0.1}, unknown=[m, I], nu_names=("v", "w"),
              input_names=("F", "Mz"))


@pytest.mark.parametrize(("name", "what"), [("x_r", "reference state"), ("u1", "reference input"),
                                            ("u1_dot", "rate of a reference input")])
def test_a_parameter_named_like_a_symbol_of_the_design_is_refused(name, what):
    sym = sp.Symbol(name)
    robot = Robot(name="offset", q=q, pose=(xs, ys, phi), A=ROBOT.A, T=ROBOT.T, U=0, B=ROBOT.B, S=ROBOT.S,
                  parameters={m: 8.0, I: 0.6, L: 0.25, sym: 0.1}, unknown=[m, I], nu_names=("v", "w"),
                  input_names=("F", "Mz"))
    D = derive(robot, factor=False)
    with pytest.raises(ControllerError, match=rf"controller 'point': '{name}' names both a physical parameter and a "
                                              rf"{what}; rename one of them"):
        backstepping(D, point(K))


def test_a_parameter_named_like_an_estimate_is_refused():
    robot = Robot(name="offset", q=q, pose=(xs, ys, phi), A=ROBOT.A, T=ROBOT.T, U=0, B=ROBOT.B, S=ROBOT.S,
                  parameters={m: 8.0, I: 0.6, L: 0.25, sp.Symbol("p1_hat"): 0.1}, unknown=[m, I], nu_names=("v", "w"),
                  input_names=("F", "Mz"))
    D = derive(robot, factor=False)
    with pytest.raises(ControllerError, match="'p1_hat' names both a physical parameter and an estimate"):
        backstepping(D, point(K))


def _renamed(**kw):
    """point() with its reference inputs, outputs or gains renamed."""
    u = kw.pop("u", (u1, u2))
    gains = kw.pop("gains", {K: 1.0, k_d: 5.0, gamma: 1.0, lambda_: 1.0})
    return KinematicController(name="point", q_r=(x_r, y_r), q_r_dot=sp.Matrix(list(u)), u_r=u, a_hat=(), a=(),
                               nu_c=RINV * (sp.Matrix(list(u)) + K * E), T=sp.zeros(0, 1), V1=(E[0]**2 + E[1]**2) / 2,
                               gains=gains, **kw)


@pytest.mark.parametrize(("kw", "message"), [
    ({"u": sp.symbols("v w")}, "'v' names both an entry of nu and a reference input"),
    ({"u": (u1, sp.Symbol("p1_hat"))}, "'p1_hat' names both a reference input and an estimate"),
    ({"outputs": {"tracking": (("e1", "V2"), E)}}, "'V2' names both an output of the controller and the closed loop's"),
    ({"outputs": {"tracking": (("xs", "e2"), E)}}, "'xs' names both a coordinate and an output of the controller"),
    ({"outputs": {"tracking": (("e1", "F"), E)}}, "'F' names both an input and an output of the controller"),
    ({"gains": {K: 1.0, sp.Symbol("K_"): 2.0, k_d: 5.0, gamma: 1.0, lambda_: 1.0}},
     "'K' \\(a gain\\) and 'K_' \\(a gain\\) are one name once a trailing '_' is dropped"),
])
def test_every_name_of_the_design_is_one_thing(kw, message):
    """nu named like the reference inputs drove the reference robot by the wheel rates (closed_loop_rhs off by
    614); an output named V2 made the summary report e2 as V2; two gains k, k_ became one column."""
    D = derive(ROBOT, factor=False)
    with pytest.raises(ControllerError, match=rf"controller 'point': {message}.*rename one of them"):
        backstepping(D, _renamed(**kw))


def test_a_gain_named_like_an_entry_of_nu_is_refused():
    D = derive(ROBOT, factor=False)
    gains = {K: 1.0, sp.Symbol("v"): 2.0, k_d: 5.0, gamma: 1.0, lambda_: 1.0}
    with pytest.raises(ControllerError, match="controller 'point': gain 'v' is also an entry of nu; give the gain a name"):
        backstepping(D, _renamed(gains=gains))
