"""Monte-Carlo sweeps: the closed loop for many draws of the true robot, on a local process pool or
on a Dask cluster (dask.distributed), with metrics computed as the runs go (no trajectories stored).

Draws: every true physical parameter uniformly within +-``relative`` of the scenario's value, or in
the explicit ``ranges`` of the scenario's [sweep] section; the controller (gains, initial estimates)
is the scenario's. A run whose state becomes non-finite or diverges is recorded as failed, with its
reason; it does not stop the sweep. The same seed gives the same draws, and every backend of the
sweep (serial, process pool, Dask) gives the same numbers run for run.

With ``store`` (a folder), the rows of every chunk are written to ``store/sweep.csv`` as the chunk
finishes (see sweep_store.py), and ``resume=True`` reads them back instead of recomputing them: a
sweep killed at any moment and resumed gives the same table as one never interrupted.
"""

from __future__ import annotations

import hashlib
import json
import math
import numbers
import os
import re
import signal
import sys
import threading
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from nhcodegen.errors import Interrupted, NhcodegenError
from nhcodegen.runtime.simulation.c_reference import half_step_samples_fast
from nhcodegen.runtime.simulation.reference import half_step_samples
from nhcodegen.runtime.simulation.reference_conditions import check_requires, reference_conditions
from nhcodegen.runtime.simulation.scenario import Scenario
from nhcodegen.runtime.simulation.scenario_schema import load_scenario
from nhcodegen.runtime.simulation.simulate import hold_mask
from nhcodegen.runtime.simulation.sweep_store import MANIFEST, TABLE, SweepStore, table_text, write_atomic

DIVERGENCE_BOUND = 1e6
# only plain TCP: tls:// needs a security context, inproc:// and ucx:// a scheduler in this process or UCX
SCHEDULER_ADDRESS = re.compile(r"^(?:(tcp)://)?(\[[0-9a-fA-F:.]+\]|[A-Za-z0-9_.-]+):(\d{1,5})$")


class SweepError(NhcodegenError):
    """A sweep option out of range, or a cluster that cannot be reached."""


def draw_parameters(sc: Scenario, samples: int, seed: int | None = None) -> np.ndarray:
    """(samples, len(PARAM_NAMES)) parameter rows: the true values of the unknown physical parameters
    drawn (within +-relative, or the scenario's [sweep] ranges), the known ones at the scenario's values
    unless a range names them (the controller reads the known ones: they are known), the gains the
    scenario's. A range that leaves a parameter's declared domain is refused."""
    from nhcodegen.domains import describe, in_domain
    from nhcodegen.errors import ScenarioError

    mod = sc.module()
    rng = np.random.default_rng(sc.sweep["seed"] if seed is None else seed)
    base = sc.params()
    P = np.tile(base, (samples, 1))
    rel, ranges = sc.sweep["relative"], sc.sweep["ranges"]
    unknown = set(mod.UNKNOWN_NAMES)
    domains = dict(getattr(mod, "DOMAINS", {}))
    for k, name in enumerate(mod.PHYSICAL_NAMES):
        if name not in unknown and name not in ranges:
            continue
        lo, hi = sorted(ranges.get(name, (base[k] * (1 - rel), base[k] * (1 + rel))))  # a negative nominal too
        rule = domains.get(name)
        if rule and not (in_domain(lo, rule) and in_domain(hi, rule)):
            raise ScenarioError(f"scenario {sc.source}: the sweep draws '{name}' in [{lo:g}, {hi:g}], "
                                f"which leaves its domain ({describe(rule)})")
        P[:, k] = rng.uniform(lo, hi, samples) if hi != lo else lo
    return P


def run_chunk(sc: Scenario, params: np.ndarray, stride: int = 10) -> dict:
    """Run the rows of ``params`` through the generated C loop (one worker's share)."""
    from nhcodegen.runtime.loader import load

    model = load(sc.module_name, "c")
    n_steps = round(sc.t_end / sc.dt)
    ref = half_step_samples_fast(sc.reference, 0.0, sc.dt, n_steps)  # in C for a known reference
    x0 = np.tile(sc.x0(), (len(params), 1))
    out = model.simulate_many(x0, ref, params, sc.dt, n_steps, stride, hold_mask(model, sc.adaptation), DIVERGENCE_BOUND)
    out["dt"] = sc.dt
    return out


@dataclass
class SweepResult:
    scenario: Scenario
    params: np.ndarray
    param_names: tuple[str, ...]
    rows: list[dict]
    wall_time: float
    scheduler: str
    resumed: int = 0
    identity: dict = field(default_factory=dict)
    reference_conditions: dict = field(default_factory=dict)  # as in a run's metrics (conditions.py)

    def reported_keys(self) -> list[str]:
        """The summary's headline metrics: RMS and final value of every declared tracking error."""
        errors = self.scenario.module().ERROR_NAMES
        return [*(f"rms_{n}" for n in errors), *(f"final_{n}" for n in errors)]

    def summary(self) -> dict:
        """Statistics of every metric over the runs that finished; ``resumed`` runs were read from disk,
        and the speed counts only the runs computed by this call."""
        ok = [r for r in self.rows if r["status"] == "ok"]
        stats = {}
        for key in self.rows[0] if self.rows else ():
            if key in ("run", "status", "reason") or key in self.param_names:
                continue
            v = np.array([r[key] for r in ok], dtype=float)
            if v.size:
                stats[key] = {"mean": float(v.mean()), "std": float(v.std()), "min": float(v.min()),
                              "p05": float(np.percentile(v, 5)), "median": float(np.median(v)),
                              "p95": float(np.percentile(v, 95)), "max": float(v.max())}
        computed = len(self.rows) - self.resumed
        return {"scenario": self.scenario.name, "samples": len(self.rows), "failed": len(self.rows) - len(ok),
                "failures": [{"run": r["run"], "reason": r["reason"]} for r in self.rows if r["status"] != "ok"],
                "scheduler": self.scheduler, "resumed": self.resumed, "wall_time_s": self.wall_time,
                "robot_seconds_per_wall_second": computed * self.scenario.t_end / max(self.wall_time, 1e-12),
                "metrics": stats, **({"reference_conditions": self.reference_conditions} if self.reference_conditions
                                     else {})}

    def write(self, folder: Path) -> list[Path]:
        """sweep.csv (one row per run, in run order, floats exact), summary.json and manifest.json; each
        file is replaced whole, so a kill while writing leaves the old file or the new one."""
        folder = Path(folder)
        folder.mkdir(parents=True, exist_ok=True)
        table = folder / TABLE
        write_atomic(table, table_text(list(self.rows[0]) if self.rows else columns(self.scenario), self.rows, header=True))
        summ = folder / "summary.json"
        write_atomic(summ, json.dumps(self.summary(), indent=2) + "\n")
        paths = [table, summ]
        if self.identity:
            man = folder / MANIFEST
            write_atomic(man, json.dumps({"format": 1, **self.identity, "complete": True}, indent=2) + "\n")
            paths.append(man)
        return paths


def columns(sc: Scenario) -> list[str]:
    """The columns of a sweep's table, in order (the keys of every row of ``_rows``)."""
    mod = sc.module()
    cols = ["run", "status", "reason", *mod.PARAM_NAMES]
    for s in mod.ERROR_NAMES:
        cols += [f"rms_{s}", f"max_abs_{s}", f"final_{s}"]
    return [*cols, "final_V2"]


def _rows(sc: Scenario, params: np.ndarray, outs: list[dict], names, first: int = 0) -> list[dict]:
    mod = sc.module()
    out_names = tuple(mod.OUTPUT_NAMES)
    final = np.vstack([o["final"] for o in outs])
    metrics = np.vstack([o["metrics"] for o in outs])
    status = np.concatenate([o["status"] for o in outs])
    rows = []
    for j in range(len(params)):
        st = int(status[j])
        if st == 0:
            reason = ""
        elif st > 0:
            bad = [n for n, v in zip(mod.STATE_NAMES, final[j], strict=True) if not np.isfinite(v)]
            reason = f"non-finite state at t = {st * sc.dt:g} s ({', '.join(bad[:3]) or 'outputs'})"
        else:
            big = mod.STATE_NAMES[int(np.argmax(np.abs(np.nan_to_num(final[j], nan=0.0))))]
            reason = f"diverged: |{big}| > {DIVERGENCE_BOUND:g} at t = {-st * sc.dt:g} s"
        row: dict = {"run": first + j, "status": "ok" if st == 0 else "failed", "reason": reason}
        row.update({n: float(v) for n, v in zip(names, params[j], strict=True)})
        for s in mod.ERROR_NAMES:
            i = out_names.index(s)
            row[f"rms_{s}"] = float(metrics[j, i, 0])
            row[f"max_abs_{s}"] = float(metrics[j, i, 1])
            row[f"final_{s}"] = float(metrics[j, i, 2])
        row["final_V2"] = float(metrics[j, out_names.index("V2"), 2])
        if st != 0:  # a failed run's metrics cover only its samples before the failure: none is reported,
            # and max_abs is inf (it blew up), so that no filter on the columns takes it for a good run
            for s in mod.ERROR_NAMES:
                row[f"rms_{s}"], row[f"max_abs_{s}"], row[f"final_{s}"] = math.nan, math.inf, math.nan
            row["final_V2"] = math.nan
        rows.append(row)
    return rows


MAX_SAMPLES = 10_000_000  # runs of one sweep (its draws and table are held in memory)
MAX_WORKERS = 1024


def _whole(name: str, value, low: int) -> int:
    if isinstance(value, bool) or not isinstance(value, numbers.Integral):
        raise SweepError(f"{name} must be a whole number >= {low}, got {value!r}")
    if value < low:
        raise SweepError(f"{name} must be at least {low}, got {value}")
    return int(value)


def check_options(samples=1, seed=None, workers=1, scheduler=None, chunk=1, connect_timeout=10.0) -> None:
    """One-line SweepErrors for options out of range, before any work (the CLI and ``sweep`` call it)."""
    if samples is not None:
        _whole("--samples", samples, 1)
        if samples > MAX_SAMPLES:
            raise SweepError(f"--samples {samples} is more than the budget of {MAX_SAMPLES} runs of one sweep")
    if seed is not None:
        _whole("--seed", seed, 0)
    _whole("--workers", workers, 1)
    if workers > MAX_WORKERS:
        raise SweepError(f"--workers {workers} is more than the budget of {MAX_WORKERS} processes")
    _whole("--chunk", chunk, 1)
    if isinstance(connect_timeout, bool) or not isinstance(connect_timeout, numbers.Real) \
            or not math.isfinite(connect_timeout) or connect_timeout <= 0:
        raise SweepError(f"--connect-timeout must be a positive number of seconds, got {connect_timeout!r}")
    if scheduler is not None:
        m = SCHEDULER_ADDRESS.match(str(scheduler)) if isinstance(scheduler, str) else None
        if m is None or not 1 <= int(m.group(3)) <= 65535:
            raise SweepError(f"--scheduler {scheduler!r} is not a scheduler address; expected tcp://HOST:PORT "
                             "(e.g. tcp://127.0.0.1:8786; tls://, ucx://, inproc:// and a trailing '/' are not taken)")


def scenario_digest(sc: Scenario) -> str:
    """A digest of everything the runs of a sweep depend on: the generated module, horizon, step,
    initial state, parameters, draw ranges and the reference at every half step."""
    mod = sc.module()
    n_steps = round(sc.t_end / sc.dt)
    meta = {"name": sc.name, "module": sc.module_name, "digest": getattr(mod, "DIGEST", ""), "t_end": sc.t_end,
            "dt": sc.dt, "adaptation": bool(sc.adaptation), "relative": sc.sweep["relative"],
            "ranges": {k: [float(x) for x in v] for k, v in sorted(sc.sweep["ranges"].items())}}
    h = hashlib.sha256(json.dumps(meta, sort_keys=True).encode())
    for a in (sc.x0(), sc.params(), half_step_samples(sc.reference, 0.0, sc.dt, n_steps)):
        h.update(np.ascontiguousarray(a, dtype=np.float64).tobytes())
    return h.hexdigest()


def sweep_identity(sc: Scenario, params: np.ndarray, seed: int | None, chunk: int) -> dict:
    """What a resumed sweep must share with the one it continues (stored in manifest.json)."""
    return {"scenario": sc.name, "scenario_digest": scenario_digest(sc), "samples": len(params), "seed": seed,
            "chunk": chunk, "draws_digest": hashlib.sha256(np.ascontiguousarray(params, dtype=np.float64).tobytes()).hexdigest()}


def prepare(scenario, samples: int | None, seed: int | None = None, chunk: int = 32,
            params: np.ndarray | None = None) -> tuple[Scenario, np.ndarray, int | None, dict]:
    """The scenario, the parameter rows, the seed used (None for given rows) and the sweep's identity."""
    sc = load_scenario(scenario)
    if not sc.closed_loop:
        raise SweepError(f"sweep: '{sc.module_name}' has no controller; a sweep runs the closed loop")
    if sc.control is not None:
        tables = ["[control]", *(["[sensors]"] if sc.sensors != type(sc.sensors)() else []),
                  *(["[plant]"] if sc.plant is not None else []), *(["robust [adaptation] keys"] if sc.robust.active else [])]
        raise SweepError(f"sweep: scenario {sc.source} has {', '.join(tables)}: a sweep runs the continuous closed loop "
                         "of the derived model (the C lanes), not the sampled-data loop they set up; run those with "
                         "`nhcodegen simulate`, or sweep a copy of the scenario without them")
    n_steps = round(sc.t_end / sc.dt)  # the reference checked at every half step, as simulate() does
    check_requires(sc.module(), sc.reference, 0.5 * sc.dt, 2 * n_steps + 1, f"scenario {sc.source}")
    npar = len(sc.module().PARAM_NAMES)
    if params is None:
        if samples is None:
            raise SweepError("sweep: give the number of samples (--samples N) or the parameter rows")
        check_options(samples=samples, seed=seed, chunk=chunk)
        seed = int(sc.sweep["seed"] if seed is None else seed)
        params = draw_parameters(sc, samples, seed)
    else:
        params = np.asarray(params, dtype=float)
        if params.ndim != 2 or params.shape[1] != npar or len(params) < 1:
            raise SweepError(f"sweep: params must have shape (samples >= 1, {npar}), got {params.shape}")
        if samples is not None and samples != len(params):
            raise SweepError(f"sweep: samples is {samples} but params has {len(params)} rows")
        seed = None
    return sc, params, seed, sweep_identity(sc, params, seed, chunk)


def sweep(scenario, samples: int | None, *, seed: int | None = None, workers: int = 2, scheduler: str | None = None,
          chunk: int = 32, params: np.ndarray | None = None, progress=None, store=None, resume: bool = False,
          connect_timeout: float = 10.0) -> SweepResult:
    """Run ``samples`` draws of ``scenario`` (or the given ``params`` rows); see the module docstring.

    ``scheduler``: None for a local process pool of ``workers`` processes (1: in this process), or the
    address of a dask.distributed scheduler ("tcp://host:port"), waited for at most ``connect_timeout``
    seconds (for the connection and for a first worker). ``store``: a folder the rows of every finished
    chunk are appended to; with ``resume`` the rows already there are kept, not recomputed (the folder's
    manifest must have this sweep's identity). Options out of range raise a one-line SweepError; Ctrl-C
    (SIGINT in the main thread) stops the sweep at the next chunk boundary and raises Interrupted, saying
    how many runs finished and where they are kept."""
    check_options(samples=samples, seed=seed, workers=workers,
                  scheduler=scheduler, chunk=chunk, connect_timeout=connect_timeout)
    sc, params, seed, identity = prepare(scenario, samples, seed, chunk, params)
    names = tuple(sc.module().PARAM_NAMES)
    n = len(params)
    spans = [(lo, min(n, lo + chunk)) for lo in range(0, n, chunk)]
    db = SweepStore(store, identity, columns(sc), resume) if store is not None else None
    rows: dict[int, dict] = dict(db.rows) if db is not None else {}
    resumed = len(rows)
    todo = [(lo, hi) for lo, hi in spans if not all(j in rows for j in range(lo, hi))]
    t0 = time.perf_counter()
    if progress is not None and resumed:
        progress(resumed, n)

    def finished(span: tuple[int, int], out: dict) -> None:
        lo, hi = span
        new = _rows(sc, params[lo:hi], [out], names, first=lo)
        if db is not None:
            db.append(new)
        rows.update((r["run"], r) for r in new)
        if progress is not None:
            progress(len(rows), n)

    try:
        with _CtrlC() as stop:
            if scheduler:
                _run_dask(sc, params, todo, scheduler, connect_timeout, finished, stop)
                label = f"dask {scheduler}"
            elif workers <= 1:
                for lo, hi in todo:
                    finished((lo, hi), run_chunk(sc, params[lo:hi]))
                    stop.check()
                label = "serial"
            else:
                _run_pool(sc, params, todo, workers, finished, stop)
                label = f"process pool ({workers})"
    except KeyboardInterrupt:
        kept = (f"kept in {store}: run the same command with --resume to complete the sweep" if store is not None
                else "not kept (no store)")
        raise Interrupted(f"sweep interrupted: {len(rows)} of {n} runs finished, {kept}") from None
    finally:
        if db is not None:
            db.close()
    wall = time.perf_counter() - t0
    ordered = [rows[j] for j in range(n)]
    mod = sc.module()  # the reference is the same for every run: its conditions are judged once
    t = sc.dt * np.arange(0, round(sc.t_end / sc.dt) + 1, 10)
    conditions = reference_conditions(mod, t, np.asarray(sc.reference(t)).reshape(t.size, -1), mod.REF_NAMES)
    return SweepResult(sc, params, names, ordered, wall, label, resumed=resumed, identity=identity,
                       reference_conditions=conditions)


class _CtrlC:
    """Ctrl-C (or SIGTERM) during a sweep, in the main thread: the first stops it at the next chunk boundary (so what
    finished is on disk and counted, and no lock of the pool is left half-taken), a second at once (the
    finished chunks are on disk; a torn last write is repaired by --resume)."""

    def __init__(self) -> None:
        self.requested = False
        self._old: object = None
        self._old_term: object = None
        self._installed = False

    def __enter__(self) -> _CtrlC:
        if threading.current_thread() is threading.main_thread():
            self._old = signal.signal(signal.SIGINT, self._handle)
            # SIGTERM as Ctrl-C: the pool is shut down (its workers end) and what finished is kept
            self._old_term = signal.signal(signal.SIGTERM, self._handle)
            self._installed = True
        return self

    def _handle(self, signum, frame) -> None:
        if self.requested:
            print("nhcodegen: interrupted again: stopped at once", file=sys.stderr, flush=True)
            os._exit(130)
        self.requested = True

    def check(self) -> None:
        """Raise KeyboardInterrupt if Ctrl-C was pressed (call it between chunks)."""
        if self.requested:
            raise KeyboardInterrupt

    def __exit__(self, *exc) -> None:
        if self._installed:
            signal.signal(signal.SIGINT, self._old)  # type: ignore[arg-type]
            signal.signal(signal.SIGTERM, self._old_term)  # type: ignore[arg-type]


def _run_pool(sc: Scenario, params: np.ndarray, todo, workers: int, finished, stop: _CtrlC) -> None:
    from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait
    from concurrent.futures.process import BrokenProcessPool

    if not todo:
        return
    pool = ProcessPoolExecutor(min(workers, len(todo)), initializer=_exit_with_parent)
    try:
        pending = {pool.submit(run_chunk, sc, params[lo:hi]): (lo, hi) for lo, hi in todo}
        while pending:
            done, _ = wait(pending, timeout=0.1, return_when=FIRST_COMPLETED)
            for f in sorted(done, key=lambda f: pending[f]):
                finished(pending.pop(f), f.result())
            stop.check()
    except BrokenProcessPool:
        raise SweepError("a worker process of the sweep died (killed, or out of memory); the chunks finished "
                         "so far are kept: run the same command with --resume to complete the sweep") from None
    finally:  # on Ctrl-C the chunks running finish (a second or so), the others are dropped
        pool.shutdown(wait=True, cancel_futures=True)


def _exit_with_parent() -> None:
    """In a pool worker: leave Ctrl-C to the process that started it (which stops the sweep), and end
    when that process is gone (the sweep killed), instead of lingering as an orphan."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    signal.signal(signal.SIGTERM, signal.SIG_DFL)  # not the parent's handler, inherited through fork
    parent = os.getppid()

    def watch() -> None:
        while os.getppid() == parent:
            time.sleep(0.5)
        os._exit(1)

    threading.Thread(target=watch, daemon=True).start()


def _run_dask(sc: Scenario, params: np.ndarray, todo, scheduler: str, timeout: float, finished, stop: _CtrlC) -> None:
    try:
        from distributed import Client, as_completed
        from distributed.scheduler import KilledWorker
    except ImportError:
        raise SweepError("--scheduler needs dask.distributed (pip install distributed)") from None
    try:
        client = Client(scheduler, timeout=f"{timeout}s")
    except (OSError, TimeoutError) as exc:
        first = str(exc).strip().splitlines()[0] if str(exc).strip() else exc.__class__.__name__
        raise SweepError(f"--scheduler {scheduler}: no dask scheduler answered within {timeout:g} s ({first})") from None
    with client:
        if not todo:
            return
        try:
            client.wait_for_workers(1, timeout=timeout)
        except (OSError, TimeoutError):
            raise SweepError(f"--scheduler {scheduler}: the scheduler has no workers (waited {timeout:g} s)") from None
        futs = {client.submit(run_chunk, sc, params[lo:hi], pure=False): (lo, hi) for lo, hi in todo}
        try:
            for f in as_completed(list(futs)):
                finished(futs[f], f.result())
                stop.check()
        except (ImportError, OSError) as exc:
            raise SweepError(f"--scheduler {scheduler}: a task failed on the cluster "
                             f"({exc.__class__.__name__}: {str(exc).strip().splitlines()[0] if str(exc).strip() else ''}); "
                             "the chunks finished so far are kept (--resume)") from None
        except KilledWorker as exc:
            raise SweepError(f"--scheduler {scheduler}: a chunk killed every worker that ran it ({exc}); the chunks "
                             "finished so far are kept (--resume)") from None
