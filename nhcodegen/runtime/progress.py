"""A small progress bar on stderr, for long simulations, sweeps and renders."""

from __future__ import annotations

import sys
import time


class Progress:
    """A progress bar on stderr, shown once the work has taken more than ``delay`` seconds."""

    def __init__(self, total: int, enabled: bool, label: str = "simulating", delay: float = 0.5) -> None:
        # a bar of carriage returns belongs on a terminal, not in a log file
        enabled = enabled and sys.stderr.isatty()
        self.total, self.enabled, self.t0, self.last = max(1, total), enabled, time.perf_counter(), -1
        self.label, self.delay = label, delay

    def __call__(self, done: int) -> None:
        if not self.enabled or time.perf_counter() - self.t0 < self.delay:
            return
        pct = min(100, int(100 * done / self.total))
        if pct != self.last:
            self.last = pct
            bar = "#" * (pct // 4)
            sys.stderr.write(f"\r  {self.label} [{bar:<25}] {pct:3d}%")
            sys.stderr.flush()

    def close(self) -> None:
        """End the progress line (a newline on stderr) if one was drawn."""
        if self.enabled and self.last >= 0:
            sys.stderr.write("\n")
