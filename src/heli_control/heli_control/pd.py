"""Backstepping/PD baseline with the nominal model and no learning.

``u = B^-1 (-L + alpha1_dot - z1 - K2 z2)`` with ``alpha_1 = -K1 z1 + xd_dot``:
the certainty-equivalent law for (4) when ``dL = 0`` and ``d = 0``, which makes
``V = z1'z1/2 + z2'z2/2`` decrease as ``-K1 |z1|^2 - K2 |z2|^2``.  It is a PD
law on ``z1`` with gravity/damping compensation and feed-forward of ``xd_ddot``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from heli_sim.model import PlantParams, nominal_terms

from .irlc import ControllerConfigError
from .reference import Reference

__all__ = ["PDParams", "PDController"]


@dataclass(frozen=True)
class PDParams:
    k1: tuple[float, float] = (10.0, 10.0)
    k2: tuple[float, float] = (8.0, 8.0)
    voltage_limit: float = 24.0

    def validate(self) -> "PDParams":
        for name in ("k1", "k2"):
            v = getattr(self, name)
            if len(v) != 2 or not all(0.0 < g <= 1e4 for g in v):
                raise ControllerConfigError(f"{name} must be 2 values in (0, 10000], got {v!r}")
        if not self.voltage_limit > 0.0:
            raise ControllerConfigError(f"voltage_limit must be in (0, inf], got {self.voltage_limit!r}")
        return self


LABELS = ("z1_pitch", "z1_yaw", "z2_pitch", "z2_yaw", "saturated")


class PDController:
    name = "pd"

    def __init__(self, params: PDParams, plant: PlantParams):
        self.params = params.validate()
        self.plant = plant
        self.reset()

    def set_params(self, params: PDParams) -> None:
        self.params = params.validate()

    def reset(self) -> None:
        self._internals = np.zeros(len(LABELS))

    def internals(self) -> np.ndarray:
        return self._internals.copy()

    def update(self, t: float, dt: float, y, ref: Reference) -> np.ndarray:
        p = self.params
        k1, k2 = np.asarray(p.k1), np.asarray(p.k2)
        x1 = np.asarray(y[:2], dtype=float)
        x2 = np.asarray(y[2:4], dtype=float)
        z1 = x1 - ref.xd
        z2 = x2 - (-k1 * z1 + ref.xd_dot)
        alpha1_dot = -k1 * (x2 - ref.xd_dot) + ref.xd_ddot
        L, B = nominal_terms(y, self.plant)
        u = np.linalg.solve(B, -L + alpha1_dot - z1 - k2 * z2)
        peak = float(np.abs(u).max())
        saturated = peak > p.voltage_limit
        if saturated:
            u *= p.voltage_limit / peak
        self._internals[:2] = z1
        self._internals[2:4] = z2
        self._internals[4] = 1.0 if saturated else 0.0
        return u
