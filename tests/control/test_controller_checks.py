"""Each assumption of Theorem III.1 stops a deliberately broken controller description with its name."""

import dataclasses
import re

import pytest
import sympy as sp
from broken_robots import dd, diffdrive

from nhcodegen.errors import ControllerError, ModelError
from nhcodegen.pipeline import run

K = dd.controller


def expect(controller, *fragments, robot=None):
    with pytest.raises(ModelError) as info:
        run(robot or dd.robot, controller)
    msg = str(info.value)
    for f in fragments:
        assert f in msg, msg
    return info.value


def test_assumption_III3_dV1_dq_with_unknown():
    e1 = K.outputs["errors"][1][0]  # the error ahead, eq. (34)
    bad = dataclasses.replace(K, V1=K.V1 + e1**2 / dd.r)
    err = expect(bad, "dV1/dq contains the unknown parameter(s) r", "Assumption III.3")
    assert isinstance(err, ControllerError)


def test_assumption_III1_nu_c_uses_unknown():
    bad = dataclasses.replace(K, nu_c=K.nu_c * dd.b)
    expect(bad, "nu_c contains the unknown parameter(s) b", "Assumption III.1")


def test_update_law_uses_unknown():
    bad = dataclasses.replace(K, T=K.T + sp.Matrix([dd.m_c, 0]))
    expect(bad, "the update law T contains the unknown parameter(s) m_c")


def test_assumption_III2_B_bar_unknown_with_controller():
    robot = diffdrive(B=sp.Matrix([[0, 0], [0, 0], [0, 0], [dd.r, 0], [0, 1]]))
    expect(K, "B_bar contains the unknown parameter(s) r", "Assumption III.2", robot=robot)


def test_missing_backstepping_gain():
    gains = {k: v for k, v in K.gains.items() if str(k) != "k_d"}
    expect(dataclasses.replace(K, gains=gains), "the gains lack 'k_d'")


def test_shape_mismatches():
    expect(dataclasses.replace(K, T=K.T[:1, :]), "T has 1 rows, expected one per estimate (2)")
    expect(dataclasses.replace(K, nu_c=K.nu_c[:1, :]), "nu_c has shape (1, 1), expected (2, 1)")
    expect(dataclasses.replace(K, a=K.a[:1]), "1 true values a for 2 estimates a_hat")


def test_undeclared_symbol_in_nu_c():
    expect(dataclasses.replace(K, nu_c=K.nu_c + sp.Matrix([sp.Symbol("zeta"), 0])), "undeclared symbol(s) zeta")


@pytest.mark.parametrize("name, words", [
    ("tau", "output 'tau' is the name of another generated function"),
    ("closed_loop_rhs_pre", "output 'closed_loop_rhs_pre' would overwrite the 'pre' helper of function 'closed_loop_rhs'"),
    ("nu_c_batch", "would overwrite the 'batch' helper of function 'nu_c'"),
    ("FUNCTIONS", "output 'FUNCTIONS' is a name the generated module defines"),
    ("STATE_NAMES", "is a name the generated module defines"),
    ("simulate_many", "output 'simulate_many' is a name the C library defines"),
    ("simulate_many_float", "output 'simulate_many_float' is a name the C library defines"),
    ("tau_batch_float", "output 'tau_batch_float' is the C symbol of function 'tau' in a float build"),
    ("_hidden", "is not a plain identifier"),
    ("my-errors", "is not a plain identifier"),
])
def test_an_output_named_like_a_generated_name_is_refused(name, words):
    """A controller's outputs become functions of their own names: one that would collide is named."""
    outputs = {**K.outputs, name: K.outputs["errors"]}
    expect(dataclasses.replace(K, outputs=outputs), f"controller '{K.name}'", words, "rename the output")


def test_the_c_names_the_check_knows_are_every_name_the_c_library_defines():
    """function_name_clash's list of C names against the shipped C: every <prefix>_<name> in the library,
    its header and its batch file is a function, a function's _batch / _sum, or one the list knows (and
    each of them with the _float of a float build)."""
    from conftest import ROOT

    from nhcodegen.runtime.loader import load
    from nhcodegen.spec.module_spec import C_NAMES, C_PREFIXES

    for robot in ("diffdrive", "unicycle"):
        functions = set(load(robot, "python").FUNCTIONS)
        text = "".join((ROOT / "generated" / robot / f"{robot}{suffix}").read_text()
                       for suffix in (".c", ".h", "_batch.c"))
        names = set(re.findall(rf"\b{robot}_([A-Za-z0-9_]+)", text))
        assert any(n.endswith("_float") for n in names)  # the float build's names are read too
        names = {n.removesuffix("_float") if n.endswith("_float") and n not in C_NAMES else n for n in names}
        unknown = {n for n in names if n not in functions and n.removesuffix("_batch") not in functions
                   and n.removesuffix("_sum") not in functions and n not in C_NAMES and not n.startswith(C_PREFIXES)}
        assert not unknown, (robot, sorted(unknown))
