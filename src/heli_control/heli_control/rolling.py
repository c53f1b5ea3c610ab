"""What a retune did, as the status line shows it: the RMS tracking error over the last second of step
time, and over the steps since a mark (a live parameter change), per axis.  No ROS."""

from __future__ import annotations

import math
from collections import deque

__all__ = ["RollingRms"]


class RollingRms:
    """RMS of two errors over the last ``window`` s (step time) and since :meth:`mark`."""

    def __init__(self, window: float = 1.0):
        self.window = window
        self.reset()

    def reset(self) -> None:
        self._q: deque[tuple[float, float, float]] = deque()
        self._sum = [0.0, 0.0]
        self._since = [0.0, 0.0]
        self._n_since = 0

    def add(self, t: float, e0: float, e1: float) -> None:
        """One step's errors at step time ``t``; a time going back (a restarted controller) starts over."""
        if self._q and t < self._q[-1][0]:
            self.reset()
        s0, s1 = e0 * e0, e1 * e1
        if not (math.isfinite(s0) and math.isfinite(s1)):
            return
        self._q.append((t, s0, s1))
        self._sum[0] += s0
        self._sum[1] += s1
        self._since[0] += s0
        self._since[1] += s1
        self._n_since += 1
        while self._q and self._q[0][0] <= t - self.window:
            _t, a, b = self._q.popleft()
            self._sum[0] -= a
            self._sum[1] -= b

    def rms(self) -> tuple[float, float]:
        """Over the last window (NaN before the first step)."""
        n = len(self._q)
        return tuple(math.sqrt(max(s, 0.0) / n) if n else math.nan for s in self._sum)

    def mark(self) -> None:
        """Start the since-a-mark RMS afresh (a live change landed)."""
        self._since = [0.0, 0.0]
        self._n_since = 0

    def since(self) -> tuple[float, float]:
        n = self._n_since
        return tuple(math.sqrt(s / n) if n else math.nan for s in self._since)
