"""The symbolic pipeline's stages, observable and bounded: time and size printed, a time budget each,
every failure one line naming the stage (and the entry, where a stage names it).

``derive`` runs each step (S, M, V, G, the checks, the reduction, the regressor) in
``stages.stage(name)``. On a terminal (or with ``NHCODEGEN_PROGRESS=1``) each finished stage prints
``<robot>: <stage> <seconds> s, <nodes> nodes`` (distinct subexpressions) on stderr, as ``simulate`` prints its
progress. ``NHCODEGEN_STAGE_BUDGET=<seconds>`` (or ``derive(..., stage_budget=...)``) stops a stage
that runs longer with ``<robot>: stage '<stage>' exceeded its time budget of <s> s``. An unexpected
exception inside a stage (a sympy error, say) becomes ``<robot>: stage '<stage>'[, entry <e>]:
<what>``, never a traceback.
"""

from __future__ import annotations

import os
import signal
import sys
import threading
import time
from collections.abc import Iterator
from contextlib import contextmanager

from nhcodegen.errors import ModelError, NhcodegenError
from nhcodegen.symbolic.simplify import ENTRY_ATTR, dag_nodes


def size(obj) -> int:
    """The distinct subexpressions of an expression or of the entries of a matrix (or of a tuple of
    them): the size of the graph with shared subtrees (:func:`~nhcodegen.symbolic.simplify.dag_nodes`)."""
    if obj is None:
        return 0
    try:
        return dag_nodes(obj)
    except (TypeError, AttributeError):
        return 0


class _OverBudget(BaseException):
    """Raised by the timer inside a stage (a BaseException: no ``except Exception`` swallows it)."""


class Stages:
    """Per-stage timing, printing and time budget for one robot's derivation."""

    def __init__(self, model: str, budget: float | None = None, stream=None, verbose: bool | None = None) -> None:
        self.model = model
        env = os.environ.get("NHCODEGEN_STAGE_BUDGET", "")
        self.budget = budget if budget is not None else (float(env) if env.strip() else None)
        self.stream = stream if stream is not None else sys.stderr
        if verbose is None:
            verbose = os.environ.get("NHCODEGEN_PROGRESS", "") == "1" or bool(getattr(self.stream, "isatty", bool)())
        self.verbose = verbose
        self.times: dict[str, float] = {}
        self.sizes: dict[str, int] = {}
        self.entry: str = ""  # names the entry a failure came from (else read from the failure, simplify.name_entry)

    @contextmanager
    def stage(self, name: str, passthrough: tuple[type[BaseException], ...] = ()) -> Iterator[dict]:
        """Run the body as stage ``name``; put its result in the yielded dict's "out" for its size.
        Exceptions of the ``passthrough`` types leave the stage unchanged (a fallback's signal)."""
        box: dict = {}
        self.entry = ""
        t0 = time.perf_counter()
        timer = self.budget is not None and threading.current_thread() is threading.main_thread()
        old = None
        if timer:
            def _alarm(signum, frame):
                raise _OverBudget()
            old = signal.signal(signal.SIGALRM, _alarm)
            signal.setitimer(signal.ITIMER_REAL, float(self.budget))  # type: ignore[arg-type]  # set when timer
        try:
            yield box
        except _OverBudget as exc:
            self.entry = self.entry or getattr(exc, ENTRY_ATTR, "")
            raise ModelError(self.model, f"stage '{name}' exceeded its time budget of {self.budget:g} s"
                                         f"{self._where()} (NHCODEGEN_STAGE_BUDGET)") from None
        except (NhcodegenError, KeyboardInterrupt):
            raise
        except Exception as exc:  # any failure of sympy inside the stage, in one line
            if isinstance(exc, passthrough):
                raise
            self.entry = self.entry or getattr(exc, ENTRY_ATTR, "")
            first = (str(exc).strip().splitlines() or [type(exc).__name__])[0]
            raise ModelError(self.model, f"stage '{name}'{self._where()}: {type(exc).__name__}: {first[:200]}") from None
        finally:
            if timer:
                signal.setitimer(signal.ITIMER_REAL, 0)
                signal.signal(signal.SIGALRM, old)
        dt = time.perf_counter() - t0
        self.times[name] = dt
        self.sizes[name] = size(box.get("out"))
        if self.verbose:
            print(f"{self.model}: {name} {dt:.1f} s, {self.sizes[name]} nodes", file=self.stream, flush=True)

    def _where(self) -> str:
        return f", entry {self.entry}" if self.entry else ""
