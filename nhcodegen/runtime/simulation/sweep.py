"""Monte-Carlo sweeps: the closed loop for many draws of the true robot, on a local process pool or
on a Dask cluster (dask.distributed), with metrics computed as the runs go (no trajectories stored).

Draws: every true physical parameter uniformly within +-``relative`` of the scenario's value, or in
the explicit ``ranges`` of the scenario's [sweep] section; the controller (gains, initial estimates)
is the scenario's. A run whose state becomes non-finite or diverges is recorded as failed, with its
reason; it does not stop the sweep. The same seed gives the same draws, and every backend of the
sweep (serial, process pool, Dask) gives the same numbers run for run.
"""

from __future__ import annotations

import csv
import json
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from nhcodegen.errors import NhcodegenError
from nhcodegen.runtime.simulation.reference import half_step_samples
from nhcodegen.runtime.simulation.scenario import Scenario, load_scenario
from nhcodegen.runtime.simulation.simulate import hold_mask

DIVERGENCE_BOUND = 1e6


def draw_parameters(sc: Scenario, samples: int, seed: int | None = None) -> np.ndarray:
    """(samples, len(PARAM_NAMES)) parameter rows: drawn true physical parameters, the scenario's gains."""
    mod = sc.module()
    rng = np.random.default_rng(sc.sweep["seed"] if seed is None else seed)
    base = sc.params()
    P = np.tile(base, (samples, 1))
    rel, ranges = sc.sweep["relative"], sc.sweep["ranges"]
    for k, name in enumerate(mod.PHYSICAL_NAMES):
        lo, hi = ranges.get(name, (base[k] * (1 - rel), base[k] * (1 + rel)))
        P[:, k] = rng.uniform(lo, hi, samples) if hi != lo else lo
    return P


def run_chunk(sc: Scenario, params: np.ndarray, stride: int = 10) -> dict:
    """Run the rows of ``params`` through the generated C loop (one worker's share)."""
    from nhcodegen.runtime.loader import load

    model = load(sc.module_name, "c")
    n_steps = round(sc.t_end / sc.dt)
    ref = half_step_samples(sc.reference, 0.0, sc.dt, n_steps)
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

    def reported_keys(self) -> list[str]:
        """The summary's headline metrics: RMS and final value of every declared tracking error."""
        errors = self.scenario.module().ERROR_NAMES
        return [*(f"rms_{n}" for n in errors), *(f"final_{n}" for n in errors)]

    def summary(self) -> dict:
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
        return {"scenario": self.scenario.name, "samples": len(self.rows), "failed": len(self.rows) - len(ok),
                "failures": [{"run": r["run"], "reason": r["reason"]} for r in self.rows if r["status"] != "ok"],
                "scheduler": self.scheduler, "wall_time_s": self.wall_time,
                "robot_seconds_per_wall_second": len(self.rows) * self.scenario.t_end / max(self.wall_time, 1e-12),
                "metrics": stats}

    def write(self, folder: Path) -> list[Path]:
        folder = Path(folder)
        folder.mkdir(parents=True, exist_ok=True)
        table = folder / "sweep.csv"
        with table.open("w", newline="") as fh:
            w = csv.DictWriter(fh, fieldnames=list(self.rows[0]))
            w.writeheader()
            for r in self.rows:
                w.writerow({k: (f"{v:.10g}" if isinstance(v, float) else v) for k, v in r.items()})
        summ = folder / "summary.json"
        summ.write_text(json.dumps(self.summary(), indent=2) + "\n")
        return [table, summ]


def _rows(sc: Scenario, params: np.ndarray, outs: list[dict], names) -> list[dict]:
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
        row = {"run": j, "status": "ok" if st == 0 else "failed", "reason": reason}
        row.update({n: float(v) for n, v in zip(names, params[j], strict=True)})
        for s in mod.ERROR_NAMES:
            i = out_names.index(s)
            row[f"rms_{s}"] = float(metrics[j, i, 0])
            row[f"max_abs_{s}"] = float(metrics[j, i, 1])
            row[f"final_{s}"] = float(metrics[j, i, 2])
        row["final_V2"] = float(metrics[j, out_names.index("V2"), 2])
        rows.append(row)
    return rows


def sweep(scenario, samples: int, *, seed: int | None = None, workers: int = 2, scheduler: str | None = None,
          chunk: int = 25, params: np.ndarray | None = None, progress=None) -> SweepResult:
    """Run ``samples`` draws of ``scenario`` (or the given ``params`` rows); see the module docstring.

    ``scheduler``: None for a local process pool of ``workers`` processes (1: in this process), or the
    address of a dask.distributed scheduler ("tcp://host:port")."""
    sc = load_scenario(scenario)
    if not sc.closed_loop:
        raise NhcodegenError(f"sweep: '{sc.module_name}' has no controller; a sweep runs the closed loop")
    if params is None:
        if samples < 1:
            raise NhcodegenError(f"--samples must be at least 1, got {samples}")
        params = draw_parameters(sc, samples, seed)
    params = np.asarray(params, dtype=float)
    chunks = [params[i:i + chunk] for i in range(0, len(params), chunk)]
    t0 = time.perf_counter()
    done = 0

    def tick(n):
        nonlocal done
        done += n
        if progress is not None:
            progress(done, len(params))

    if scheduler:
        try:
            from distributed import Client, as_completed
        except ImportError:
            raise NhcodegenError("--scheduler needs dask.distributed (pip install distributed)") from None
        with Client(scheduler, timeout="10s") as client:
            futs = [client.submit(run_chunk, sc, c, pure=False) for c in chunks]
            index = {f.key: k for k, f in enumerate(futs)}
            outs = [None] * len(chunks)
            for f in as_completed(futs):
                outs[index[f.key]] = f.result()
                tick(len(chunks[index[f.key]]))
        label = f"dask {scheduler}"
    elif workers <= 1:
        outs = []
        for c in chunks:
            outs.append(run_chunk(sc, c))
            tick(len(c))
        label = "serial"
    else:
        from concurrent.futures import ProcessPoolExecutor

        with ProcessPoolExecutor(workers) as pool:
            futs = [pool.submit(run_chunk, sc, c) for c in chunks]
            outs = []
            for f, c in zip(futs, chunks, strict=True):
                outs.append(f.result())
                tick(len(c))
        label = f"process pool ({workers})"
    wall = time.perf_counter() - t0
    names = tuple(sc.module().PARAM_NAMES)
    return SweepResult(sc, params, names, _rows(sc, params, outs, names), wall, label)
