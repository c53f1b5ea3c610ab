"""Backstepping/PD baseline with the nominal model and no learning.

``u = B^-1 (-L + alpha1_dot - z1 - K2 z2)`` with ``alpha_1 = -K1 z1 + xd_dot``:
the certainty-equivalent law for (4) when ``dL = 0`` and ``d = 0``, which makes
``V = z1'z1/2 + z2'z2/2`` decrease as ``-K1 |z1|^2 - K2 |z2|^2``.  It is a PD
law on ``z1`` with gravity/damping compensation and feed-forward of ``xd_ddot``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from heli_sim.model import VOLTAGE_LIMIT, PlantParams

from .irlc_params import ControllerConfigError
from .reference import Reference

__all__ = ["PDParams", "PDController"]


@dataclass(frozen=True)
class PDParams:
    k1: tuple[float, float] = (10.0, 10.0)
    k2: tuple[float, float] = (8.0, 8.0)
    voltage_limit: float = VOLTAGE_LIMIT
    # the identification run's signal on each rotor (heli_control.loop_kernel.multisine; 0 V: none)
    excitation_amplitude: float = 0.0
    excitation_band: tuple[float, float] = (0.05, 2.0)  # Hz

    def validate(self) -> "PDParams":
        for name in ("k1", "k2"):
            v = getattr(self, name)
            if len(v) != 2 or not all(0.0 < g <= 1e4 for g in v):
                raise ControllerConfigError(f"{name} must be 2 values in (0, 10000], got {v!r}")
        if not self.voltage_limit > 0.0:
            raise ControllerConfigError(f"voltage_limit must be in (0, inf], got {self.voltage_limit!r}")
        if not 0.0 <= self.excitation_amplitude <= VOLTAGE_LIMIT:
            raise ControllerConfigError(f"excitation_amplitude must be in [0, {VOLTAGE_LIMIT:g}] V, got "
                                        f"{self.excitation_amplitude!r}")
        lo, hi = (tuple(self.excitation_band) + (math.nan, math.nan))[:2]
        if len(self.excitation_band) != 2 or not 0.0 < lo < hi <= 100.0:
            raise ControllerConfigError(f"excitation_band must be [low, high] Hz with 0 < low < high <= 100, got "
                                        f"{self.excitation_band!r}")
        return self

    def packed(self) -> np.ndarray:
        """heli_control.loop_kernel.pd_law's ``gains``: k1, k2, the excitation's amplitude and band."""
        return np.array((*self.k1, *self.k2, self.excitation_amplitude, *self.excitation_band), dtype=np.float64)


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
        """``u`` of heli_control.loop_kernel.pd_law (compiled, the one home of the law)."""
        from .loop_kernel import pd_law

        p = self.params
        internals = np.empty(len(LABELS))
        u0, u1 = pd_law(float(t), np.asarray(y, dtype=np.float64), ref.xd, ref.xd_dot, ref.xd_ddot, p.packed(),
                        p.voltage_limit, self.plant.packed, internals)
        self._internals = internals
        return np.array([u0, u1])
