"""A sweep on a real Dask cluster (a `dask scheduler` and two `dask worker` processes on 127.0.0.1):
one worker killed with SIGKILL while it runs a chunk costs nothing; every sample is recorded and
equals the serial result."""

from __future__ import annotations

import json
import os
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from nhcodegen.runtime.simulation.scenario_files import shipped_scenarios
from nhcodegen.runtime.simulation.sweep import sweep

distributed = pytest.importorskip("distributed")

DASK = shutil.which("dask", path=str(Path(sys.executable).parent)) or shutil.which("dask")


def wait_until(cond, what: str, timeout: float = 90.0, every: float = 0.02):
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        got = cond()
        if got:
            return got
        time.sleep(every)
    raise AssertionError(f"timed out waiting for {what}")


def rows_on_disk(table: Path) -> int:
    try:
        return max(0, table.read_text().count("\n") - 1)
    except OSError:
        return 0


@pytest.fixture()
def cluster(tmp_path):
    """A scheduler on a random free port (--port 0, address read from the scheduler file) and two
    single-threaded workers without nannies (a killed worker stays dead); every process is killed at the end."""
    if DASK is None:
        pytest.skip("the dask command is not installed")
    procs: dict[str, subprocess.Popen] = {}
    sched_file = tmp_path / "scheduler.json"
    log = (tmp_path / "dask.log").open("w")

    def start(name: str, *args: str) -> None:
        procs[name] = subprocess.Popen([DASK, *args], cwd=tmp_path, stdout=log, stderr=subprocess.STDOUT,
                                       start_new_session=True)

    try:
        start("scheduler", "scheduler", "--host", "127.0.0.1", "--port", "0", "--no-dashboard",
              "--scheduler-file", str(sched_file))
        address = wait_until(lambda: sched_file.exists() and json.loads(sched_file.read_text() or "{}").get("address"),
                             "the scheduler file")
        for name in ("wA", "wB"):
            start(name, "worker", "--scheduler-file", str(sched_file), "--host", "127.0.0.1", "--nthreads", "1",
                  "--no-nanny", "--no-dashboard", "--name", name)
        with distributed.Client(address, timeout="60s") as client:
            client.wait_for_workers(2, timeout=90)
            yield address, procs
    finally:
        for p in procs.values():
            try:
                os.killpg(p.pid, signal.SIGKILL)
            except ProcessLookupError:
                pass
            p.wait(timeout=30)
        log.close()


def test_a_worker_killed_mid_sweep_costs_nothing(tmp_path, cluster):
    address, procs = cluster
    scen = tmp_path / "s5.toml"
    scen.write_text(shipped_scenarios()["fukao2000"].read_text().replace("t_end = 60.0", "t_end = 5.0"))
    samples, chunk = 400, 5
    table = tmp_path / "o.partial" / "sweep.csv"
    run = subprocess.Popen([sys.executable, "-m", "nhcodegen.cli", "sweep", str(scen), "--samples", str(samples),
                            "--chunk", str(chunk), "--scheduler", address, "--out", "o"], cwd=tmp_path,
                           stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, start_new_session=True)
    try:
        with distributed.Client(address, timeout="30s") as client:
            names = {a: w["name"] for a, w in client.scheduler_info()["workers"].items()}
            wait_until(lambda: rows_on_disk(table) >= 2 * chunk or run.poll() is not None, "the first chunks")
            busy = wait_until(lambda: [a for a, keys in client.processing().items() if keys] or run.poll() is not None,
                              "a busy worker", every=0.001)
            assert run.poll() is None, "the sweep ended before a worker could be killed"
            victim = names[busy[0]]
            done_at_kill = rows_on_disk(table)
            os.kill(procs[victim].pid, signal.SIGKILL)
            procs[victim].wait(timeout=30)
        _, err = run.communicate(timeout=120)
    finally:
        if run.poll() is None:
            os.killpg(run.pid, signal.SIGKILL)
            run.wait(timeout=30)
    assert run.returncode == 0, err
    assert done_at_kill < samples
    text = (tmp_path / "o" / "sweep.csv").read_text()
    assert [int(line.split(",", 1)[0]) for line in text.splitlines()[1:]] == list(range(samples))
    serial = sweep(scen, samples, workers=1, chunk=chunk)
    serial.write(tmp_path / "serial")
    assert (tmp_path / "serial" / "sweep.csv").read_text() == text  # every sample, bit for bit
    summary = json.loads((tmp_path / "o" / "summary.json").read_text())
    assert summary["samples"] == samples and summary["failed"] == 0 and summary["scheduler"] == f"dask {address}"
