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
    a, b = load_scenario("fukao2000"), load_scenario("fukao2000")
    assert a == b and a is not b
    for field in ("robot_params", "gains", "initial", "sweep", "metrics", "figures"):
        assert getattr(a, field) is not getattr(b, field), field
    a.gains["K1"] = 99.0
    a.sweep["ranges"]["m_c"] = (1.0, 2.0)
    c = load_scenario("fukao2000")
    assert c.gains["K1"] == b.gains["K1"] != 99.0 and "m_c" not in c.sweep["ranges"]
    assert np.array_equal(c.x0(), b.x0()) and np.array_equal(c.params(), b.params())


def test_a_new_generated_module_is_checked_again(monkeypatch):
    """A module imported anew (a re-derive, a reload) is not the one the scenario was checked against:
    the shipped file is read and checked again."""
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


def test_a_scenario_file_is_read_on_every_call(tmp_path):
    src = tmp_path / "s.toml"
    shipped = scenario_schema.read_toml("fukao2000")[1].read_text()
    src.write_text(shipped.replace("t_end = 60.0", "t_end = 3.0"))
    assert load_scenario(str(src)).t_end == 3.0
    src.write_text(shipped.replace("t_end = 60.0", "t_end = 4.0"))
    assert load_scenario(str(src)).t_end == 4.0
    assert nhcodegen.simulate(str(src), backend="c").t[-1] == 4.0
