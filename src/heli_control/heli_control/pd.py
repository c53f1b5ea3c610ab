"""Backstepping/PD baseline with the nominal model and no learning.

``u = B^-1 (-L + alpha1_dot - z1 - K2 z2)`` with ``alpha_1 = -K1 z1 + xd_dot``:
the certainty-equivalent law for (4) when ``dL = 0`` and ``d = 0``, which makes
``V = z1'z1/2 + z2'z2/2`` decrease as ``-K1 |z1|^2 - K2 |z2|^2``.  It is a PD
law on ``z1`` with gravity/damping compensation and feed-forward of ``xd_ddot``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from heli_sim.model import VOLTAGE_LIMIT, PlantParams, nominal_terms_scalar

from .irlc import ControllerConfigError
from .reference import Reference

__all__ = ["PDParams", "PDController"]


@dataclass(frozen=True)
class PDParams:
    k1: tuple[float, float] = (10.0, 10.0)
    k2: tuple[float, float] = (8.0, 8.0)
    voltage_limit: float = VOLTAGE_LIMIT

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
        """Written with floats: every numpy call on a 2-vector pays its dispatch cost (docs/performance.md)."""
        p = self.params
        (k10, k11), (k20, k21) = p.k1, p.k2
        th, ph, thd, phd = float(y[0]), float(y[1]), float(y[2]), float(y[3])
        xd, xv, xa = ref.xd, ref.xd_dot, ref.xd_ddot
        z10, z11 = th - float(xd[0]), ph - float(xd[1])
        z20 = thd - (-k10 * z10 + float(xv[0]))  # z2 = x2 - alpha_1
        z21 = phd - (-k11 * z11 + float(xv[1]))
        a0 = -k10 * (thd - float(xv[0])) + float(xa[0])  # alpha_1_dot
        a1 = -k11 * (phd - float(xv[1])) + float(xa[1])
        l0, l1, b00, b01, b10, b11 = nominal_terms_scalar(th, thd, phd, self.plant)
        r0 = -l0 + a0 - z10 - k20 * z20  # u = B^-1 r
        r1 = -l1 + a1 - z11 - k21 * z21
        det = b00 * b11 - b01 * b10
        u0, u1 = (b11 * r0 - b01 * r1) / det, (-b10 * r0 + b00 * r1) / det
        peak = max(abs(u0), abs(u1))
        saturated = peak > p.voltage_limit
        if saturated:
            s = p.voltage_limit / peak
            u0, u1 = u0 * s, u1 * s
        self._internals = np.array([z10, z11, z20, z21, 1.0 if saturated else 0.0])
        return np.array([u0, u1])
