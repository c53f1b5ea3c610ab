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
    """``x_d = amplitude * sin(frequency * t)`` per axis (Section IV: pi/9, pi/12, 1 rad/s).

    Its analytic derivatives feed ``alpha_1`` and ``alpha_1_dot`` (paper-notes 9).
    """

    amplitude: tuple[float, float] = (math.pi / 9.0, math.pi / 12.0)
    frequency: float = 1.0

    def __call__(self, t: float) -> Reference:
        w = self.frequency
        a = np.asarray(self.amplitude, dtype=float)
        s, c = math.sin(w * t), math.cos(w * t)
        return Reference(xd=a * s, xd_dot=a * (w * c), xd_ddot=a * (-w * w * s))
