"""load_scenario of a shipped name: read and checked once per process and generated module, and every
call gets a Scenario of its own (simulate() loads its scenario on each call)."""

from __future__ import annotations

import sys
import types

import numpy as np

import nhcodegen
from nhcodegen.runtime.simulation import scenario_schema
from nhcodegen.runtime.simulation.scenario_schema import load_scenario


def test_each_call_gets_its_own_tables():
    import dataclasses

    a, b = load_scenario("fukao2000"), load_scenario("fukao2000")
    assert a is not b and repr(a.reference) == repr(b.reference)  # references compare by identity
    assert dataclasses.replace(a, reference=None) == dataclasses.replace(b, reference=None)
    for field in ("robot_params", "gains", "initial", "sweep", "metrics", "figures"):
        assert getattr(a, field) is not getattr(b, field), field
    a.gains["K1"] = 99.0
    a.sweep["ranges"]["m_c"] = (1.0, 2.0)
    c = load_scenario("fukao2000")
    assert c.gains["K1"] == b.gains["K1"] != 99.0 and "m_c" not in c.sweep["ranges"]
    assert np.array_equal(c.x0(), b.x0()) and np.array_equal(c.params(), b.params())


def test_a_new_generated_module_is_checked_again(monkeypatch):
    """A module imported anew, or reloaded after a re-derive (the same module object with another
    DIGEST), is not the one the scenario was checked against: the shipped file is read and checked again."""
    load_scenario("fukao2000")
    calls = []
    real = scenario_schema.from_dict
    monkeypatch.setattr(scenario_schema, "from_dict", lambda *a, **k: calls.append(1) or real(*a, **k))
    load_scenario("fukao2000")
    assert calls == []  # the same module: the checked scenario is reused
    old = sys.modules["generated.diffdrive"]
    new = types.ModuleType(old.__name__)
    new.__dict__.update({k: v for k, v in old.__dict__.items() if k != "__name__"})
    monkeypatch.setitem(sys.modules, "generated.diffdrive", new)
    load_scenario("fukao2000")
    assert calls == [1]
    load_scenario("fukao2000")
    assert calls == [1]  # checked against the new module: reused
    monkeypatch.setattr(new, "DIGEST", "a re-derived module's digest")  # what importlib.reload gives
    load_scenario("fukao2000")
    assert calls == [1, 1]


def test_the_reference_is_a_copy_too():
    a = load_scenario("fukao2000")
    a.reference.constants["radius"] = 99.0
    b = load_scenario("fukao2000")
    assert b.reference is not a.reference and b.reference.constants["radius"] != 99.0


def test_a_scenario_file_is_read_on_every_call(tmp_path):
    src = tmp_path / "s.toml"
    shipped = scenario_schema.read_toml("fukao2000")[1].read_text()
    src.write_text(shipped.replace("t_end = 60.0", "t_end = 3.0"))
    assert load_scenario(str(src)).t_end == 3.0
    src.write_text(shipped.replace("t_end = 60.0", "t_end = 4.0"))
    assert load_scenario(str(src)).t_end == 4.0
    assert nhcodegen.simulate(str(src), backend="c").t[-1] == 4.0


def test_a_run_scenario_converts_with_dataclasses_asdict():
    """The module a Scenario caches is a plain attribute, not a field: asdict, replace and pickle see
    the fields only."""
    import dataclasses
    import pickle

    res = nhcodegen.simulate("fukao2000", backend="c", t_end=1.0)
    d = dataclasses.asdict(res.scenario)
    assert "_module" not in d and d["robot"] == "diffdrive"
    assert "_module" not in pickle.loads(pickle.dumps(res.scenario)).__dict__
