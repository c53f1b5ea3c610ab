"""Desired trajectory of Section IV: ``x_d = [A_p sin(w t), A_y sin(w t)]``."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

__all__ = ["Reference", "SineReference"]


@dataclass(frozen=True)
class Reference:
    """One sample of the reference: ``x_d``, ``x_d_dot``, ``x_d_ddot`` (each (2,))."""

    xd: np.ndarray
    xd_dot: np.ndarray
    xd_ddot: np.ndarray


@dataclass(frozen=True)
class SineReference:
    """``x_d = e(t) * amplitude * sin(frequency * t)`` per axis (Section IV: pi/9, pi/12, 1 rad/s).

    ``e(t)`` is a smooth ramp-in ``(1 - cos(pi t / ramp)) / 2`` over the first ``ramp``
    seconds (0: none, the paper's reference, whose velocity jumps at t = 0).
    Its analytic derivatives feed ``alpha_1`` and ``alpha_1_dot`` (docs/algorithm.md, "Reference").
    """

    amplitude: tuple[float, float] = (math.pi / 9.0, math.pi / 12.0)
    frequency: float = 1.0
    ramp: float = 0.0

    def __call__(self, t: float) -> Reference:
        w = self.frequency
        a0, a1 = self.amplitude
        s, c = math.sin(w * t), math.cos(w * t)
        if 0.0 <= t < self.ramp:  # product rule with the envelope e(t)
            k = math.pi / self.ramp
            e, e1, e2 = 0.5 * (1.0 - math.cos(k * t)), 0.5 * k * math.sin(k * t), 0.5 * k * k * math.cos(k * t)
            p, v, acc = e * s, e1 * s + e * w * c, e2 * s + 2.0 * e1 * w * c - e * w * w * s
        else:
            p, v, acc = s, w * c, -w * w * s
        return Reference(xd=np.array((a0 * p, a1 * p)), xd_dot=np.array((a0 * v, a1 * v)),
                         xd_ddot=np.array((a0 * acc, a1 * acc)))
