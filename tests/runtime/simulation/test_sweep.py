"""Monte-Carlo sweeps: deterministic draws, failures recorded, local pool and Dask equal run for run."""

import json

import numpy as np
import pytest

from nhcodegen.cli import main
from nhcodegen.runtime.simulation.scenario_files import shipped_scenarios
from nhcodegen.runtime.simulation.scenario_schema import load_scenario
from nhcodegen.runtime.simulation.sweep import draw_parameters, sweep


@pytest.fixture(scope="module")
def short():
    return load_scenario("fukao2000").with_(t_end=4.0)


def test_draws_are_within_ranges_and_reproducible(short):
    a, b = draw_parameters(short, 200, seed=3), draw_parameters(short, 200, seed=3)
    assert np.array_equal(a, b)
    base = short.params()
    n_phys = len(short.module().PHYSICAL_NAMES)
    ratio = a[:, :n_phys] / base[:n_phys]
    assert ratio.min() >= 0.7 and ratio.max() <= 1.3 and ratio.std() > 0.1
    assert np.all(a[:, n_phys:] == base[n_phys:])  # the controller's gains are not drawn


def test_failed_runs_are_recorded_not_fatal(short):
    P = draw_parameters(short, 6, seed=1)
    P[2, 3] = -30.0  # a negative body mass: M_bar is not positive-definite, the state becomes NaN
    P[4, 2] = 1e-9  # a vanishing wheel radius: the estimates blow up
    res = sweep(short, 6, params=P, workers=1)
    status = [r["status"] for r in res.rows]
    assert status[2] == "failed" and "non-finite" in res.rows[2]["reason"]
    assert status[4] == "failed" and res.rows[4]["reason"]
    assert [s for i, s in enumerate(status) if i not in (2, 4)] == ["ok"] * 4
    assert res.summary()["failed"] == 2
    for j in (2, 4):  # a failed run reports no metrics, and a max |e| no filter takes for a good run
        row = res.rows[j]
        assert row["max_abs_e1"] == np.inf and np.isnan(row["rms_e1"]) and np.isnan(row["final_V2"])


def test_serial_pool_and_dask_agree_run_for_run(short):
    distributed = pytest.importorskip("distributed")
    serial = sweep(short, 12, seed=5, workers=1, chunk=4)
    pool = sweep(short, 12, seed=5, workers=2, chunk=4)
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, host="127.0.0.1", dashboard_address=None,
                                  processes=True) as cluster:
        dask = sweep(short, 12, seed=5, scheduler=cluster.scheduler_address, chunk=4)
    assert dask.scheduler.startswith("dask tcp://127.0.0.1")
    for a, b, c in zip(serial.rows, pool.rows, dask.rows, strict=True):
        assert a == b == c


def test_cli_sweep(tmp_path):
    p = tmp_path / "short.toml"
    text = shipped_scenarios()["fukao2000"].read_text()
    p.write_text(text.replace("t_end = 60.0", "t_end = 3.0") + "\n[sweep]\nrelative = 0.2\nseed = 7\n")
    assert main(["sweep", str(p), "--samples", "8", "--workers", "1", "--out", str(tmp_path / "s")]) == 0
    s = json.loads((tmp_path / "s" / "summary.json").read_text())
    assert s["samples"] == 8 and s["failed"] == 0 and "rms_e1" in s["metrics"]
    rows = (tmp_path / "s" / "sweep.csv").read_text().splitlines()
    assert len(rows) == 9 and rows[0].startswith("run,status,reason,b,d,r")


BAD_OPTIONS = [
    (["--chunk", "0"], "--chunk must be at least 1, got 0"),
    (["--chunk", "-4"], "--chunk must be at least 1, got -4"),
    (["--seed", "-1"], "--seed must be at least 0, got -1"),
    (["--samples", "0"], "--samples must be at least 1, got 0"),
    (["--samples", "-5"], "--samples must be at least 1, got -5"),
    (["--workers", "0"], "--workers must be at least 1, got 0"),
    (["--workers", "-2"], "--workers must be at least 1, got -2"),
    (["--scheduler", "notaurl"], "--scheduler 'notaurl' is not a scheduler address; expected tcp://HOST:PORT"),
    (["--scheduler", "tcp://127.0.0.1"], "is not a scheduler address"),
    (["--scheduler", "tcp://127.0.0.1:99999"], "is not a scheduler address"),
    (["--scheduler", "http://host:80 x"], "is not a scheduler address"),
    (["--connect-timeout", "0"], "--connect-timeout must be a positive number of seconds"),
    (["--connect-timeout", "inf"], "--connect-timeout must be a positive number of seconds"),
]


@pytest.mark.parametrize(("extra", "words"), BAD_OPTIONS, ids=[" ".join(e) for e, _ in BAD_OPTIONS])
def test_bad_sweep_options_get_one_line(tmp_path, capsys, extra, words):
    args = ["sweep", "fukao2000", "--samples", "3", "--out", str(tmp_path / "o")]
    i = args.index("--samples")
    if extra[0] == "--samples":
        args[i + 1] = extra[1]
        extra = []
    assert main([*args, *extra]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("nhcodegen: error: ") and words in err[0]
    assert not (tmp_path / "o").exists() and not (tmp_path / "o.partial").exists()


@pytest.mark.parametrize(("kw", "words"), [
    ({"chunk": 0}, "--chunk must be at least 1"), ({"chunk": 2.5}, "--chunk must be a whole number"),
    ({"seed": -1}, "--seed must be at least 0"), ({"workers": 0}, "--workers must be at least 1"),
    ({"workers": True}, "--workers must be a whole number"), ({"scheduler": "notaurl"}, "not a scheduler address"),
    ({"connect_timeout": -1.0}, "--connect-timeout must be a positive"),
])
def test_sweep_api_checks_its_options(short, kw, words):
    from nhcodegen.runtime.simulation.sweep import SweepError

    with pytest.raises(SweepError, match=words):
        sweep(short, 3, **kw)
    with pytest.raises(SweepError, match="--samples must be at least 1"):
        sweep(short, 0)
    with pytest.raises(SweepError, match="params has 4 rows"):
        sweep(short, 3, params=draw_parameters(short, 4))


def test_scheduler_without_distributed_is_one_line(tmp_path, capsys, monkeypatch):
    import sys

    monkeypatch.setitem(sys.modules, "distributed", None)  # import distributed raises ImportError
    assert main(["sweep", "fukao2000", "--samples", "2", "--scheduler", "tcp://127.0.0.1:8786",
                 "--out", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert err == ["nhcodegen: error: --scheduler needs dask.distributed (pip install distributed)"]


def test_scheduler_without_workers_is_a_bounded_wait(short):
    distributed = pytest.importorskip("distributed")
    from nhcodegen.runtime.simulation.sweep import SweepError

    with distributed.LocalCluster(n_workers=0, host="127.0.0.1", dashboard_address=None, processes=True) as cluster, \
            pytest.raises(SweepError, match=r"the scheduler has no workers \(waited 0\.3 s\)"):
        sweep(short, 2, scheduler=cluster.scheduler_address, connect_timeout=0.3)


def test_a_negative_nominal_is_drawn_within_its_band():
    """cart_figure8's centre of mass is behind the axle (xc_base_link < 0): +-30 % of it is the band
    [1.3 x, 0.7 x], not an empty one (numpy's uniform refused high < low with a traceback)."""
    sc = load_scenario("cart_figure8").with_(t_end=2.0)
    names = list(sc.module().PARAM_NAMES)
    k = names.index("xc_base_link")
    base = sc.params()[k]
    assert base < 0
    draws = draw_parameters(sc, 50, seed=2)[:, k]
    assert np.all((draws >= 1.3 * base) & (draws <= 0.7 * base)) and draws.std() > 0.05 * abs(base)
    res = sweep(sc, 4, workers=1, seed=2)
    assert [r["status"] for r in res.rows] == ["ok"] * 4


def test_a_sampled_data_scenario_is_refused_not_run_in_continuous_time(capsys):
    """A sweep runs the continuous closed loop in the C lanes; a scenario with [control] (and [sensors],
    [plant]) would have its sampled-data loop silently replaced, so it is refused, naming the tables."""
    assert main(["sweep", "fukao2000_mujoco", "--samples", "2", "--workers", "1"]) == 2
    err = capsys.readouterr().err.strip()
    assert "has [control]" in err and "[plant]" in err and "nhcodegen simulate" in err and "\n" not in err, err
