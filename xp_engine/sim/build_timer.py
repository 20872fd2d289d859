"""Wall-clock seconds of each construction phase (model build, finalize, solver, warm-up, capture).

Set ``XP_ENGINE_BUILD_LOG=1`` to print each phase to stderr as it ends (useful when a slow start is killed by
a time limit before any result is written).
"""

from __future__ import annotations

import os
import sys
import time


class BuildTimer:
    """``timer.mark("finalize")`` records the seconds since the previous mark (or construction) under that name;
    ``timer.seconds`` holds every phase in order."""

    def __init__(self, prefix: str):
        self.prefix = prefix
        self.seconds: dict[str, float] = {}
        self.verbose = os.environ.get("XP_ENGINE_BUILD_LOG", "") not in ("", "0")
        self._last = time.perf_counter()

    def mark(self, name: str) -> float:
        now = time.perf_counter()
        dt, self._last = now - self._last, now
        self.seconds[name] = self.seconds.get(name, 0.0) + dt
        if self.verbose:
            print(f"[{self.prefix}] {name}: {dt:.2f} s", file=sys.stderr, flush=True)
        return dt
