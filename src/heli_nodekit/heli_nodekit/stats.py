"""Loop statistics for the diagnostics, free of ROS (the driver's loop and the sim use them)."""

from __future__ import annotations

import numpy as np

__all__ = ["Window"]


class Window:
    """The last ``size`` samples of a duration (s) for the diagnostics' statistics: a ring buffer, so
    adding costs nothing in the loop and a summary is one numpy call (summarising a deque of 5000
    floats was slow enough to delay a 500 Hz step)."""

    def __init__(self, size: int = 5000):
        self._buf = np.empty(size)
        self._count = 0

    def add(self, seconds: float) -> None:
        self._buf[self._count % len(self._buf)] = seconds
        self._count += 1

    def __len__(self) -> int:
        return min(self._count, len(self._buf))

    def mean(self) -> float:
        return float(np.mean(self._buf[:len(self)]))

    def summary_ms(self, name: str, with_max: bool = False) -> dict[str, float]:
        """``{name_ms_p50, name_ms_p99[, name_ms_max]}`` in milliseconds (empty without samples)."""
        d = self._buf[:len(self)]
        if not len(d):
            return {}
        p50, p99 = np.percentile(d, (50.0, 99.0)) * 1e3
        out = {f"{name}_ms_p50": float(p50), f"{name}_ms_p99": float(p99)}
        if with_max:
            out[f"{name}_ms_max"] = float(d.max() * 1e3)
        return out
