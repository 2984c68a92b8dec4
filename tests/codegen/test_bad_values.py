"""Bad values get one behaviour on every backend and call interface (Python module, C extension, C
through ctypes; one call, batches, ``.lists``): a wrong argument raises InputError naming the
function, the argument and the expected shape; numbers follow IEEE arithmetic (NaN in -> NaN out,
x / 0 -> inf or NaN), never an exception; zero-length batches give zero-length results."""

from __future__ import annotations

import inspect
import re

import numpy as np
import pytest
from conftest import ROBOTS

import nhcodegen
from nhcodegen.errors import InputError

MODULES = [*ROBOTS, "potentials"]


def interfaces(robot: str) -> dict:
    """name -> callable(function name) for the three ways to call a generated function."""
    py, c = nhcodegen.load(robot, "python"), nhcodegen.load(robot, "c")
    assert c.call_interface == "extension"
    return {"python": lambda f: getattr(py, f), "c": lambda f: getattr(c, f), "ctypes": lambda f: c._ctypes[f]}


def sample_args(groups, rng, n=None):
    return [rng.uniform(0.5, 1.5, size if n is None else (n, size)) for _, size in groups]


BAD = [  # (value, words of the message)
    (1.5, "is a scalar"),
    (np.float64(2.0), "is a scalar"),
    (None, "is None"),
    ("abc", "is a string"),
    (b"abc", "is a string"),
    ("complex", "has complex entries"),
    ("3-D", r"has shape \(2, 3, {n}\)"),
    ("short", r"has shape \({m},\)"),
    ("columns", r"has shape \(4, {m}\)"),
    ("ragged", r"is not an array of numbers \(ragged\?\)"),
    ("objects", "has entries of type object"),
]


def _bad_value(kind, size):
    if kind == "complex":
        return np.zeros(size, complex)
    if kind == "3-D":
        return np.zeros((2, 3, size))
    if kind == "short":
        return np.zeros(size - 1) if size > 1 else np.zeros(2)
    if kind == "columns":
        return np.zeros((4, size - 1 if size > 1 else 2))
    if kind == "ragged":
        return [[1.0] * size, [1.0] * (size + 1)]
    if kind == "objects":
        return [None] * size
    return kind


@pytest.mark.parametrize("robot", ["diffdrive", "potentials"])
@pytest.mark.parametrize("iface", ["python", "c", "ctypes"])
@pytest.mark.parametrize("value, words", BAD, ids=[f"bad{i}" for i in range(len(BAD))])
def test_bad_argument_is_named_with_its_expected_shape(robot, iface, value, words, rng):
    get = interfaces(robot)[iface]
    mod = nhcodegen.load(robot)
    for fname, (groups, _shape, _eq) in mod.FUNCTIONS.items():
        for k, (gname, size) in enumerate(groups):
            args = sample_args(groups, rng)
            args[k] = _bad_value(value, size) if isinstance(value, str) and value != "abc" else value
            m = size - 1 if size > 1 else 2
            pattern = (rf"{fname}: argument '{gname}' " + words.format(n=size, m=m)
                       + rf", expected real numbers of shape \({size},\) or \(N, {size}\)")
            with pytest.raises(InputError, match=pattern):
                get(fname)(*args)
            if isinstance(value, bytes) and iface == "python":
                continue  # the Python .lists reads any sequence of numbers: bytes are one (of byte values)
            with pytest.raises(InputError, match=pattern):  # .lists answers the same
                get(fname).lists(*[a.tolist() if isinstance(a, np.ndarray) else a for a in args])


@pytest.mark.parametrize("iface", ["python", "c", "ctypes"])
def test_rows_that_do_not_match(iface, rng):
    f = interfaces("diffdrive")[iface]("closed_loop_rhs")
    with pytest.raises(InputError, match="closed_loop_rhs: argument 'ref' has 5 rows, expected 3"):
        f(np.zeros((3, 19)), np.zeros((5, 4)), np.ones(17))


@pytest.mark.parametrize("iface", ["python", "c"])
def test_wrong_number_of_arguments_is_a_type_error(iface):
    f = interfaces("diffdrive")[iface]("closed_loop_rhs")
    with pytest.raises(TypeError):
        f(np.zeros(19), np.zeros(4))
    with pytest.raises(TypeError):
        f(np.zeros(19), np.zeros(4), np.ones(17), np.ones(1))


def test_integer_boolean_and_strided_arrays_are_converted(rng):
    ifs = interfaces("diffdrive")
    q = np.array([1, 2, 0, 0, 0])
    phys = np.arange(1, 9)
    want = ifs["python"]("M_bar")(q.astype(float), phys.astype(float))
    wide = np.zeros((5, 3))
    wide[:, 1] = q
    for name, get in ifs.items():
        np.testing.assert_array_equal(get("M_bar")(q, phys), want, err_msg=name)
        np.testing.assert_array_equal(get("M_bar")(wide[:, 1], phys), want, err_msg=name)
        np.testing.assert_array_equal(get("S")(q.astype(bool), phys), ifs["python"]("S")(np.ones(5) * q.astype(bool),
                                                                                           phys.astype(float)))
        assert get("M_bar")(q.tolist(), phys.tolist()).tolist() == want.tolist()


def test_keywords_as_in_python(rng):
    ifs = interfaces("diffdrive")
    x, ref, p = rng.uniform(0.5, 1.5, 19), rng.uniform(0.5, 1.5, 4), rng.uniform(0.5, 1.5, 17)
    want = ifs["python"]("closed_loop_rhs")(x, ref, p)
    for name in ("python", "c"):
        f = ifs[name]("closed_loop_rhs")
        np.testing.assert_array_equal(f(x, params=p, ref=ref), want)
        with pytest.raises(TypeError):
            f(x, ref, p, x=x)
        with pytest.raises(TypeError):
            f(x, ref, parameters=p)


# ----------------------------------------------------------------------------------- IEEE values
def _same(a, b):
    """Equal where finite, the same class (NaN, +inf, -inf) where not."""
    a, b = np.asarray(a), np.asarray(b)
    assert a.shape == b.shape
    assert (np.isnan(a) == np.isnan(b)).all(), (a, b)
    fin = np.isfinite(a) & np.isfinite(b)
    assert (np.isinf(a) == np.isinf(b)).all() and (a[~fin & ~np.isnan(a)] == b[~fin & ~np.isnan(b)]).all(), (a, b)
    np.testing.assert_allclose(a[fin], b[fin], rtol=1e-12, atol=1e-300)


def _all_paths(robot, fname, args):
    """The result through every backend and path: one call, a batch of 3 rows, .lists."""
    out = []
    for get in interfaces(robot).values():
        f = get(fname)
        one = f(*args)
        batch = f(*[np.tile(a, (3, 1)) for a in args])
        for row in batch:
            _same(row, one)
        _same(np.array(f.lists(*[a.tolist() for a in args])), one.ravel())
        out.append(one)
    for o in out[1:]:
        _same(o, out[0])
    return out[0]


def test_zero_masses_give_nan_on_both_backends_not_an_exception(rng):
    py = nhcodegen.load("diffdrive")
    x = rng.uniform(0.2, 1.0, 19)
    ref = np.array([0.3, 0.1, 0.0, 0.0])
    p = np.array([*py.PHYSICAL_DEFAULTS.values(), *py.DESIGN_DEFAULTS.values()])
    p[[3, 4, 5, 6, 7]] = 0.0  # every mass and inertia zero: M_bar = 0
    out = _all_paths("diffdrive", "closed_loop_rhs", [x, ref, p])
    assert np.isnan(out[5:7]).all()  # nu_dot = M_bar^-1 (...): no answer
    assert np.isfinite(out[:5]).all()  # the kinematics do not need the masses
    for fname in ("plant_rhs", "p_true", "M_bar"):
        groups = py.FUNCTIONS[fname][0]
        args = [p[:8] if g == "physical" else rng.uniform(0.2, 1.0, s) for g, s in groups]
        _all_paths("diffdrive", fname, args)


def test_division_by_zero_is_ieee(rng):
    py = nhcodegen.load("diffdrive")
    phys = np.array(list(py.PHYSICAL_DEFAULTS.values()))
    phys[0] = 0.0  # b = 0: theta12 = r / (2 b)
    th = _all_paths("diffdrive", "theta_true", [phys])
    assert th[1] == np.inf and th[3] == np.inf and th[0] == phys[2] / 2
    phys[0] = -0.0
    assert _all_paths("diffdrive", "theta_true", [phys])[1] == -np.inf
    phys[[0, 2]] = 0.0  # 0 / 0
    assert np.isnan(_all_paths("diffdrive", "theta_true", [phys])[1])


def _branches(mod, fname) -> bool:
    """Whether the generated function selects between values (a piecewise definition: C's c ? a : 0)."""
    src = inspect.getsource(mod._module)
    body = src[src.index(f"def _{fname}_"):src.index(f"def {fname}(")]
    return re.search(r"\b_where\(", body) is not None


@pytest.mark.parametrize("robot", MODULES)
def test_nan_in_nan_out(robot, rng):
    """All-NaN arguments give NaN in every output entry that depends on the arguments at all (on
    every path, both backends); entries that are constants stay the constants."""
    mod = nhcodegen.load(robot)
    for fname, (groups, _shape, _eq) in mod.FUNCTIONS.items():
        a1, a2 = sample_args(groups, rng), sample_args(groups, rng)
        constant = getattr(mod, fname)(*a1) == getattr(mod, fname)(*a2)
        out = _all_paths(robot, fname, [np.full(s, np.nan) for _, s in groups])
        if not _branches(mod, fname):
            assert np.isnan(out[~constant]).all(), fname
        else:  # IEEE: a comparison with NaN is false, so a piecewise function takes its other branch
            assert np.isnan(out[~constant]).any() or (out[~constant] == 0).any(), fname
        # one NaN entry reaches exactly the outputs that depend on it, the same on both backends
        for k, (_g, s) in enumerate(groups):
            if s == 0:
                continue
            args = sample_args(groups, rng)
            args[k][rng.integers(s)] = np.nan
            _all_paths(robot, fname, args)


@pytest.mark.parametrize("robot", MODULES)
def test_zero_length_batches(robot):
    mod = nhcodegen.load(robot)
    for name, get in interfaces(robot).items():
        for fname, (groups, shape, _eq) in mod.FUNCTIONS.items():
            rows, cols = shape
            tail = (rows,) if cols == 1 else (rows, cols)
            empty = [np.zeros((0, s)) for _, s in groups]
            assert get(fname)(*empty).shape == (0, *tail), (name, fname)
            if groups:  # one empty batch argument, the others broadcast
                mixed = [np.zeros((0, groups[0][1])), *[np.ones(s) for _, s in groups[1:]]]
                assert get(fname)(*mixed).shape == (0, *tail), (name, fname)
                assert get(fname).lists(*empty) == [], (name, fname)


def test_the_parameter_cache_follows_every_change(rng):
    """The Python closed loop caches its parameter-only part for the last parameter vector (keyed by
    its bytes): alternating vectors, +0 against -0, NaN parameters, lists and arrays all give the C
    backend's answer, which computes that part afresh on every call."""
    py, c = nhcodegen.load("diffdrive", "python"), nhcodegen.load("diffdrive", "c")
    x, ref = rng.uniform(0.2, 1.0, 19), np.array([0.3, 0.1, 0.0, 0.0])
    p1 = np.array([*py.PHYSICAL_DEFAULTS.values(), *py.DESIGN_DEFAULTS.values()])
    p2 = p1 * 1.1
    pz, pm = p1.copy(), p1.copy()
    pz[9], pm[9] = 0.0, -0.0  # K2 = +0 and -0: 1 / K2 is +inf and -inf
    pn = p1.copy()
    pn[3] = np.nan
    for p in (p1, p2, p1, pz, pm, pz, pn, pn, p2):
        want = c.closed_loop_rhs(x, ref, p)
        _same(py.closed_loop_rhs(x, ref, p), want)
        _same(py.closed_loop_rhs.lists(x.tolist(), ref.tolist(), p.tolist()), want)
    # the +0 / -0 pair matters: a cache keyed by == (0.0 == -0.0) would have answered wrongly
    assert not np.array_equal(c.closed_loop_rhs(x, ref, pz), c.closed_loop_rhs(x, ref, pm), equal_nan=True)
