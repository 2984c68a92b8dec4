"""Resumable sweeps: a real `nhcodegen sweep` killed with SIGKILL and resumed gives the table of an
uninterrupted run; torn progress files are repaired; a resume with other options is refused."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from nhcodegen.cli import main
from nhcodegen.runtime.simulation.scenario_files import shipped_scenarios
from nhcodegen.runtime.simulation.scenario_schema import load_scenario
from nhcodegen.runtime.simulation.sweep import sweep
from nhcodegen.runtime.simulation.sweep_store import SweepStoreError

# options of a summary that describe the run, not the results
RUN_KEYS = ("scheduler", "resumed", "wall_time_s", "robot_seconds_per_wall_second")


@pytest.fixture()
def scenario5(tmp_path) -> Path:
    """The paper's scenario with t_end = 5 s (about 3 ms a run)."""
    p = tmp_path / "s5.toml"
    text = shipped_scenarios()["fukao2000"].read_text()
    assert "t_end = 60.0" in text
    p.write_text(text.replace("t_end = 60.0", "t_end = 5.0"))
    return p


def cli(*args, cwd: Path, timeout: float = 120) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "nhcodegen.cli", *args], capture_output=True, text=True, cwd=cwd,
                          timeout=timeout)


def rows_on_disk(table: Path) -> int:
    try:
        return max(0, table.read_text().count("\n") - 1)
    except OSError:
        return 0


def trusted_rows(partial: Path, chunk: int) -> int:
    """Rows a resume reads back: a row counts once its digest line is in the sums file (written after the
    rows, so a kill between the two writes leaves a chunk that is computed again), whole chunks only."""
    sums = partial.with_name(partial.name + ".sha256")
    try:
        digests = sums.read_text().count("\n")
    except OSError:
        digests = 0
    return min(rows_on_disk(partial), digests) // chunk * chunk


def live_in_group(pgid: int) -> list[int]:
    """Processes of the process group ``pgid`` that still run (zombies left out); [] without /proc."""
    pids = []
    for stat in Path("/proc").glob("[0-9]*/stat"):
        try:
            fields = stat.read_text().rsplit(")", 1)[1].split()
        except OSError:
            continue
        if int(fields[2]) == pgid and fields[0] != "Z":
            pids.append(int(stat.parent.name))
    return pids


def results_only(summary: dict) -> dict:
    return {k: v for k, v in summary.items() if k not in RUN_KEYS}


def test_killed_sweep_resumes_to_the_uninterrupted_table(tmp_path, scenario5):
    opts = ["sweep", str(scenario5), "--samples", "600", "--chunk", "5", "--workers", "2"]
    partial = tmp_path / "killed.partial" / "sweep.csv"
    proc = subprocess.Popen([sys.executable, "-m", "nhcodegen.cli", *opts, "--out", "killed"], cwd=tmp_path,
                            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, start_new_session=True)
    try:
        deadline = time.monotonic() + 60
        while trusted_rows(partial, 5) < 15 and proc.poll() is None and time.monotonic() < deadline:
            time.sleep(0.002)
        assert proc.poll() is None, "the sweep ended before it could be killed"
        os.kill(proc.pid, signal.SIGKILL)  # the main process only, as a kill -9 would
        proc.wait(timeout=30)
        deadline = time.monotonic() + 30
        while live_in_group(proc.pid) and time.monotonic() < deadline:
            time.sleep(0.05)
        assert not live_in_group(proc.pid), "pool workers outlived the killed sweep"
    finally:
        try:
            os.killpg(proc.pid, signal.SIGKILL)  # and its pool workers
        except ProcessLookupError:
            pass
    assert rows_on_disk(partial) % 5 == 0  # whole chunks only: each chunk is one write
    kept = trusted_rows(partial, 5)
    assert 15 <= kept < 600
    assert not (tmp_path / "killed").exists()  # a killed sweep installs nothing

    again = cli(*opts, "--out", "killed", cwd=tmp_path)  # without --resume: refused, nothing lost
    assert again.returncode == 2 and "add --resume" in again.stderr and "Traceback" not in again.stderr
    assert trusted_rows(partial, 5) == kept

    resumed = cli(*opts, "--out", "killed", "--resume", cwd=tmp_path)
    assert resumed.returncode == 0, resumed.stderr
    assert f"{kept} read back" in resumed.stdout
    whole = cli(*opts, "--out", "whole", cwd=tmp_path)
    assert whole.returncode == 0, whole.stderr
    a, b = tmp_path / "killed", tmp_path / "whole"
    assert (a / "sweep.csv").read_text() == (b / "sweep.csv").read_text()
    sa, sb = json.loads((a / "summary.json").read_text()), json.loads((b / "summary.json").read_text())
    assert sa["resumed"] == kept and sb["resumed"] == 0
    assert results_only(sa) == results_only(sb) and sa["samples"] == 600
    assert json.loads((a / "manifest.json").read_text())["complete"] is True
    assert not (tmp_path / "killed.partial").exists()


@pytest.mark.parametrize("workers", ["1", "2"])
def test_ctrl_c_stops_a_sweep_with_one_line_and_keeps_what_finished(tmp_path, scenario5, workers):
    """Ctrl-C (SIGINT to the whole process group, as a terminal sends it): exit status 130, one line
    saying how many runs finished and how to resume, no traceback from the sweep or its workers, no
    worker left running; --resume completes it."""
    opts = ["sweep", str(scenario5), "--samples", "600", "--chunk", "5", "--workers", workers]
    partial = tmp_path / "stopped.partial" / "sweep.csv"
    proc = subprocess.Popen([sys.executable, "-m", "nhcodegen.cli", *opts, "--out", "stopped"], cwd=tmp_path,
                            stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True, start_new_session=True)
    try:
        deadline = time.monotonic() + 60
        while rows_on_disk(partial) < 15 and proc.poll() is None and time.monotonic() < deadline:
            time.sleep(0.002)
        assert proc.poll() is None, "the sweep ended before it could be stopped"
        os.killpg(proc.pid, signal.SIGINT)
        _, err = proc.communicate(timeout=60)
    finally:
        try:
            os.killpg(proc.pid, signal.SIGKILL)
        except ProcessLookupError:
            pass
    lines = [line for line in err.splitlines() if line.strip() and "sweeping" not in line]
    assert proc.returncode == 130, err
    assert len(lines) == 1 and "Traceback" not in err, err
    kept = rows_on_disk(partial)
    assert lines[0] == (f"nhcodegen: sweep interrupted: {kept} of 600 runs finished, kept in {partial.parent}: "
                        "run the same command with --resume to complete the sweep")
    assert 15 <= kept < 600 and not (tmp_path / "stopped").exists()
    deadline = time.monotonic() + 30
    while live_in_group(proc.pid) and time.monotonic() < deadline:
        time.sleep(0.05)
    assert not live_in_group(proc.pid)
    resumed = cli(*opts, "--out", "stopped", "--resume", cwd=tmp_path)
    assert resumed.returncode == 0 and f"{kept} read back" in resumed.stdout, resumed.stderr


def test_torn_progress_file_is_repaired_and_rows_are_not_recomputed(tmp_path, monkeypatch):
    sc = load_scenario("fukao2000").with_(t_end=2.0)
    whole = sweep(sc, 9, seed=4, workers=1, chunk=3)
    store = tmp_path / "p"
    sweep(sc, 9, seed=4, workers=1, chunk=3, store=store)
    lines = (store / "sweep.csv").read_text().splitlines(keepends=True)
    # chunk 0 whole, chunk 1 with one row only, then a line torn by the kill
    (store / "sweep.csv").write_text("".join(lines[:5]) + lines[7][:40])
    import nhcodegen.runtime.simulation.sweep as sw

    ran = []
    real = sw.run_chunk
    monkeypatch.setattr(sw, "run_chunk", lambda s, p, *a: ran.append(len(p)) or real(s, p, *a))
    res = sweep(sc, 9, seed=4, workers=1, chunk=3, store=store, resume=True)
    assert ran == [3, 3]  # chunks 1 and 2 again, chunk 0 read back
    assert res.resumed == 3 and res.rows == whole.rows
    assert results_only(res.summary()) == results_only(whole.summary())


def test_resume_with_other_options_is_refused(tmp_path):
    sc = load_scenario("fukao2000").with_(t_end=1.0)
    store = tmp_path / "p"
    sweep(sc, 6, seed=1, workers=1, chunk=2, store=store)
    for kw, word in (({"samples": 7}, "--samples 6 (this command: 7)"), ({"seed": 2}, "--seed 1 (this command: 2)"),
                     ({"chunk": 3}, "--chunk 2 (this command: 3)")):
        opts = {"samples": 6, "seed": 1, "chunk": 2, **kw}
        with pytest.raises(SweepStoreError, match="started with " + word.replace("(", r"\(").replace(")", r"\)")):
            sweep(sc, opts.pop("samples"), workers=1, store=store, resume=True, **opts)
    with pytest.raises(SweepStoreError, match="a different scenario content"):
        sweep(sc.with_(dt=sc.dt / 2), 6, seed=1, chunk=2, workers=1, store=store, resume=True)


def test_cli_resume_refuses_a_changed_scenario_in_one_line(tmp_path, scenario5, capsys):
    partial = tmp_path / "o.partial"
    sc = load_scenario(scenario5)
    sweep(sc, 4, seed=0, workers=1, chunk=2, store=partial)  # as a killed run leaves it (rows, no final files)
    changed = tmp_path / "changed.toml"
    changed.write_text(scenario5.read_text().replace("t_end = 5.0", "t_end = 4.0"))
    assert main(["sweep", str(changed), "--samples", "4", "--chunk", "2", "--workers", "1", "--seed", "0",
                 "--out", str(tmp_path / "o"), "--resume"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "a different scenario content" in err[0] and str(partial) in err[0]
    # the same options complete it
    assert main(["sweep", str(scenario5), "--samples", "4", "--chunk", "2", "--workers", "1", "--seed", "0",
                 "--out", str(tmp_path / "o"), "--resume"]) == 0
    assert "4 read back" in capsys.readouterr().out
    assert rows_on_disk(tmp_path / "o" / "sweep.csv") == 4 and not partial.exists()


def test_resume_of_a_complete_sweep_recomputes_nothing(tmp_path, scenario5, capsys):
    args = ["sweep", str(scenario5), "--samples", "3", "--workers", "1", "--out", str(tmp_path / "o")]
    assert main(args) == 0
    before = (tmp_path / "o" / "summary.json").read_text()
    capsys.readouterr()
    assert main([*args, "--resume"]) == 0
    assert "already complete" in capsys.readouterr().out
    assert (tmp_path / "o" / "summary.json").read_text() == before


def test_a_failed_connection_leaves_no_progress_folder(tmp_path, scenario5, capsys):
    import socket

    pytest.importorskip("distributed")
    with socket.socket() as s:  # a free port that nobody listens on
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    assert main(["sweep", str(scenario5), "--samples", "3", "--scheduler", f"tcp://127.0.0.1:{port}",
                 "--connect-timeout", "1", "--out", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "no dask scheduler answered within 1 s" in err[0]
    assert not (tmp_path / "o.partial").exists() and not (tmp_path / "o").exists()


def test_two_sweeps_never_write_the_same_progress_folder(tmp_path):
    from nhcodegen.runtime.simulation.sweep_store import SweepStore

    pytest.importorskip("fcntl")
    sc = load_scenario("fukao2000").with_(t_end=1.0)
    store = tmp_path / "p"
    first = SweepStore(store, {"samples": 2, "chunk": 1}, ["run"], resume=False)
    try:
        with pytest.raises(SweepStoreError, match="another sweep is writing to"):
            sweep(sc, 2, workers=1, chunk=1, store=store, resume=True)
    finally:
        first.close()
    assert len(sweep(sc, 2, workers=1, chunk=1, store=store).rows) == 2  # the lock went with it
    assert not (store / ".lock").exists()
